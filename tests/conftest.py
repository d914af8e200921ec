"""Shared fixtures and independent reference formulas for the Python tests.

The helpers here re-derive what the compiled core computes (standard-DH products,
axis-angle of a rotation) in a few lines of numpy, so that tests compare the core
against a second formulation rather than against its own output.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import coopctl


@pytest.fixture
def paper_arm() -> coopctl.Arm:
    return coopctl.Arm.paper()


@pytest.fixture
def puma_arm() -> coopctl.Arm:
    return coopctl.Arm.puma560()


@pytest.fixture(params=["paper", "puma560"])
def any_arm(request: pytest.FixtureRequest) -> coopctl.Arm:
    return getattr(coopctl.Arm, request.param)()


@pytest.fixture
def rng() -> np.random.Generator:
    # Fixed seed: a failure reproduces.
    return np.random.default_rng(20240521)


def dh_transform(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard (distal) DH: Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -st * ca, st * sa, a * ct],
            [st, ct * ca, -ct * sa, a * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def reference_frames(dh_rows: list[tuple[float, float, float, float]], q: np.ndarray) -> list[np.ndarray]:
    """Frames 0..n in the base, from rows (d, a, alpha, offset)."""
    t = np.eye(4)
    out = [t]
    for (d, a, alpha, offset), qi in zip(dh_rows, q):
        t = t @ dh_transform(qi + offset, d, a, alpha)
        out.append(t)
    return out


def rotation_log(r: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) of a rotation matrix with angle < pi."""
    cos_angle = np.clip((np.trace(r) - 1.0) / 2.0, -1.0, 1.0)
    angle = math.acos(cos_angle)
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2.0
    if angle < 1e-12:
        return w
    return w * angle / math.sin(angle)


def finite_difference_jacobian(arm: coopctl.Arm, q: np.ndarray, h: float = 1e-6) -> np.ndarray:
    """Central differences of fk: linear rows from the tool origin, angular rows from
    the relative rotation R(q + h e_i) R(q - h e_i)^T = exp(2 h [omega_i]x), in the base."""
    n = q.size
    jac = np.zeros((6, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        tp, tm = arm.fk(q + e), arm.fk(q - e)
        jac[:3, i] = (tp[:3, 3] - tm[:3, 3]) / (2 * h)
        jac[3:, i] = rotation_log(tp[:3, :3] @ tm[:3, :3].T) / (2 * h)
    return jac


def error_text(exc: BaseException) -> str:
    """The message a user sees: str(exc) plus any notes (pyo3 >= 0.30 names the failing
    argument of a conversion in a note, "while processing 'd'")."""
    return " ".join([str(exc), *getattr(exc, "__notes__", [])])
