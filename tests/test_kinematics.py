"""Kinematics of one arm (fk, frames, jacobian, jacobian_dot_qd) against independent truth:
a numpy standard-DH product, central finite differences, and the paper's tables."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import finite_difference_jacobian, reference_frames

import coopctl

# Paper, Table 1 (mm converted to m): d, a, alpha per joint; theta_i = q_i.
PAPER_DH = [
    (0.125, 0.0, -math.pi / 2),
    (0.0, 0.200, 0.0),
    (0.0, 0.200, 0.0),
    (0.0, 0.0, -math.pi / 2),
    (0.148, 0.0, 0.0),
]
# Paper, Table 2: mass (kg) and principal moments Ixx, Iyy, Izz (kg m^2), with the
# centres of mass DESIGN.md section 3.3 adds (middle of each DH segment, frame i).
PAPER_LINKS = [
    (1.9, (0.0, 0.0625, 0.0), (1.05, 0.722, 0.707)),
    (1.6, (-0.100, 0.0, 0.0), (0.27, 4.4, 4.349)),
    (1.3, (-0.100, 0.0, 0.0), (0.035, 0.619, 0.614)),
    (0.6, (0.0, 0.0, 0.0), (0.0397, 0.0417, 0.008)),
    (0.45, (0.0, 0.0, -0.074), (0.228, 0.222, 0.022)),
]


def dh_rows(arm: coopctl.Arm) -> list[tuple[float, float, float, float]]:
    return [(r.d, r.a, r.alpha, r.offset) for r in arm.dh]


def random_configurations(rng: np.random.Generator, n: int, count: int = 8) -> list[np.ndarray]:
    return [rng.uniform(-math.pi, math.pi, n) for _ in range(count)]


def test_fk_matches_a_numpy_dh_product(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    rows = dh_rows(any_arm)
    for q in random_configurations(rng, any_arm.dof):
        expected = reference_frames(rows, q)[-1]
        np.testing.assert_allclose(any_arm.fk(q), expected, atol=1e-12)


def test_fk_is_a_rigid_transform(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    for q in random_configurations(rng, any_arm.dof):
        t = any_arm.fk(q)
        assert t.shape == (4, 4)
        np.testing.assert_allclose(t[3], [0, 0, 0, 1], atol=0)
        np.testing.assert_allclose(t[:3, :3].T @ t[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0, abs=1e-12)


def test_frames_start_at_identity_and_end_at_the_tool(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    rows = dh_rows(any_arm)
    for q in random_configurations(rng, any_arm.dof):
        frames = any_arm.frames(q)
        assert frames.shape == (any_arm.dof + 1, 4, 4)
        np.testing.assert_array_equal(frames[0], np.eye(4))
        np.testing.assert_allclose(frames[-1], any_arm.fk(q), atol=1e-15)
        for got, expected in zip(frames, reference_frames(rows, q)):
            np.testing.assert_allclose(got, expected, atol=1e-12)


def test_paper_arm_zero_configuration_points_the_tool_down(paper_arm: coopctl.Arm) -> None:
    # By hand from Table 1: the shoulder is 0.125 m up, links 2 and 3 lie along x
    # (0.4 m), and the wrist's alpha_4 = -pi/2 turns z_4 to -z, so d_5 = 0.148 m goes down.
    t = paper_arm.fk(np.zeros(5))
    np.testing.assert_allclose(t[:3, 3], [0.4, 0.0, -0.023], atol=1e-12)
    np.testing.assert_allclose(t[:3, 2], [0.0, 0.0, -1.0], atol=1e-12)


def test_jacobian_matches_finite_differences(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    for q in random_configurations(rng, any_arm.dof):
        jac = any_arm.jacobian(q)
        assert jac.shape == (6, any_arm.dof)
        # Central differences with h = 1e-6 carry O(h^2) truncation and O(eps/h) rounding.
        np.testing.assert_allclose(jac, finite_difference_jacobian(any_arm, q), atol=1e-8)


def test_jacobian_of_paper_arm_at_zero_by_hand(paper_arm: coopctl.Arm) -> None:
    # Joint 1 turns about z0 through the tool at (0.4, 0, -0.023): v = z x p = (0, 0.4, 0).
    jac = paper_arm.jacobian(np.zeros(5))
    np.testing.assert_allclose(jac[:, 0], [0, 0.4, 0, 0, 0, 1], atol=1e-12)
    # Joint 5 spins the tool about its own approach axis (-z) without moving its origin.
    np.testing.assert_allclose(jac[:, 4], [0, 0, 0, 0, 0, -1], atol=1e-12)


def test_jacobian_dot_qd_matches_finite_differences(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    h = 1e-6
    for q in random_configurations(rng, any_arm.dof):
        qd = rng.uniform(-2.0, 2.0, any_arm.dof)
        # Along q(t) = q + t qd, d/dt (J(q) qd) = Jdot qd.
        expected = (any_arm.jacobian(q + h * qd) - any_arm.jacobian(q - h * qd)) @ qd / (2 * h)
        got = any_arm.jacobian_dot_qd(q, qd)
        assert got.shape == (6,)
        np.testing.assert_allclose(got, expected, atol=1e-7)


def test_jacobian_dot_qd_is_quadratic_in_qd(paper_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    q = rng.uniform(-1, 1, 5)
    qd = rng.uniform(-1, 1, 5)
    np.testing.assert_allclose(paper_arm.jacobian_dot_qd(q, np.zeros(5)), np.zeros(6), atol=0)
    np.testing.assert_allclose(
        paper_arm.jacobian_dot_qd(q, 3.0 * qd), 9.0 * paper_arm.jacobian_dot_qd(q, qd), rtol=1e-12, atol=1e-14
    )


def build_paper_arm_by_hand(**kwargs: object) -> coopctl.Arm:
    dh = [coopctl.DH(d=d, a=a, alpha=alpha) for d, a, alpha in PAPER_DH]
    links = [coopctl.Link(mass=m, com=list(c), inertia=np.diag(i)) for m, c, i in PAPER_LINKS]
    return coopctl.Arm(dh=dh, links=links, **kwargs)  # type: ignore[arg-type]


def test_hand_built_arm_equals_the_paper_preset(paper_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    arm = build_paper_arm_by_hand(name="by_hand")
    assert arm.name == "by_hand"
    assert arm.dof == paper_arm.dof == 5
    for row, (d, a, alpha) in zip(paper_arm.dh, PAPER_DH):
        assert (row.d, row.a, row.alpha, row.offset) == pytest.approx((d, a, alpha, 0.0), abs=1e-15)
    for link, (m, c, i) in zip(paper_arm.links, PAPER_LINKS):
        assert link.mass == pytest.approx(m)
        np.testing.assert_allclose(link.com, c, atol=1e-15)
        np.testing.assert_allclose(link.inertia, np.diag(i), atol=1e-15)
    for q in random_configurations(rng, 5):
        np.testing.assert_allclose(arm.fk(q), paper_arm.fk(q), atol=1e-15)
        np.testing.assert_allclose(arm.jacobian(q), paper_arm.jacobian(q), atol=1e-15)


def test_dh_offset_shifts_the_joint_angle(rng: np.random.Generator) -> None:
    base = build_paper_arm_by_hand()
    offsets = [0.3, -0.2, 0.0, 0.5, 1.0]
    dh = [coopctl.DH(d=d, a=a, alpha=alpha, offset=o) for (d, a, alpha), o in zip(PAPER_DH, offsets)]
    shifted = coopctl.Arm(dh=dh, links=base.links)
    q = rng.uniform(-1, 1, 5)
    np.testing.assert_allclose(shifted.fk(q), base.fk(q + np.array(offsets)), atol=1e-14)


def rot_z(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_with_base_keeps_fk_in_the_base_frame(any_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    # Arm.fk is documented as "Tool pose (DH frame n) in the base frame": moving the base
    # changes Arm.base, not fk or the (base-frame) Jacobian. The world pose is base @ fk.
    base = np.eye(4)
    base[:3, :3] = rot_z(math.pi)
    base[:3, 3] = [0.5, 0.0, 0.0]
    moved = any_arm.with_base(base)
    np.testing.assert_allclose(moved.base, base, atol=0)
    np.testing.assert_array_equal(any_arm.base, np.eye(4))
    for q in random_configurations(rng, any_arm.dof, count=3):
        np.testing.assert_allclose(moved.fk(q), any_arm.fk(q), atol=1e-15)
        np.testing.assert_allclose(moved.jacobian(q), any_arm.jacobian(q), atol=1e-15)
        np.testing.assert_allclose(moved.frames(q), any_arm.frames(q), atol=1e-15)


def test_constructor_base_equals_with_base(rng: np.random.Generator) -> None:
    base = np.eye(4)
    base[:3, :3] = rot_z(0.7)
    base[:3, 3] = [0.1, -0.2, 0.3]
    a = build_paper_arm_by_hand(base=base)
    b = build_paper_arm_by_hand().with_base(base)
    np.testing.assert_allclose(a.base, b.base, atol=0)
    q = rng.uniform(-1, 1, 5)
    np.testing.assert_allclose(a.fk(q), b.fk(q), atol=0)


def test_limits_round_trip() -> None:
    limits = [(-1.0, 1.0), (-2.0, 0.5), (-0.1, 0.1), (-3.0, 3.0), (0.0, 1.0)]
    arm = build_paper_arm_by_hand(limits=limits)
    assert arm.limits == limits
    assert build_paper_arm_by_hand().limits is None


def test_arrays_of_any_real_dtype_are_accepted(paper_arm: coopctl.Arm) -> None:
    q = [0, 1, -1, 0, 2]
    expected = paper_arm.fk(np.array(q, dtype=float))
    for value in (q, tuple(q), np.array(q, dtype=np.int32), np.array(q, dtype=np.float32)):
        np.testing.assert_allclose(paper_arm.fk(value), expected, atol=1e-15)


def test_readme_python_examples_run() -> None:
    # The README's quickstart is documentation a user copies: it must keep working.
    from pathlib import Path

    readme = Path(__file__).resolve().parents[1] / "README.md"
    text = readme.read_text()
    blocks = [b.split("```", 1)[0] for b in text.split("```python\n")[1:]]
    assert blocks, "README.md has no python example"
    namespaces: list[dict[str, object]] = []
    for block in blocks:
        namespace: dict[str, object] = {}
        exec(compile(block, str(readme), "exec"), namespace)  # noqa: S102
        namespaces.append(namespace)
    # The first block is the kinematics quickstart.
    namespace = namespaces[0]
    arm = namespace["arm"]
    assert isinstance(arm, coopctl.Arm)
    np.testing.assert_allclose(namespace["F"][-1], namespace["T"], atol=0)  # type: ignore[index]
