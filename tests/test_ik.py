"""Inverse kinematics of one arm (Arm.ik, Arm.ik_numeric) against independent truth:
forward kinematics by a numpy standard-DH product, poses built from known joint
vectors, and reach distances from the paper's link lengths (Table 1)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from conftest import reference_frames

import coopctl

D1, A2, A3, D5 = 0.125, 0.200, 0.200, 0.148  # paper, Table 1 (m)


def dh_rows(arm: coopctl.Arm) -> list[tuple[float, float, float, float]]:
    return [(r.d, r.a, r.alpha, r.offset) for r in arm.dh]


def ref_fk(arm: coopctl.Arm, q: np.ndarray) -> np.ndarray:
    return reference_frames(dh_rows(arm), q)[-1]


def wrapped(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + math.pi) % (2 * math.pi) - math.pi


def rot_about(axis: np.ndarray, angle: float) -> np.ndarray:
    k = axis / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def assert_pose_close(a: np.ndarray, b: np.ndarray, tol: float = 1e-12) -> None:
    assert np.abs(a[:3, 3] - b[:3, 3]).max() < tol
    assert np.abs(a[:3, :3] - b[:3, :3]).max() < tol


def test_closed_form_reproduces_random_reachable_poses(paper_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    for _ in range(300):
        q = rng.uniform(-math.pi, math.pi, 5)
        target = ref_fk(paper_arm, q)
        sols = paper_arm.ik(target)
        assert isinstance(sols, np.ndarray)
        assert sols.shape == (4, 5)
        assert np.all(sols > -math.pi) and np.all(sols <= math.pi)
        for s in sols:
            assert_pose_close(ref_fk(paper_arm, s), target)
        # The original configuration is among them, modulo 2 pi.
        assert min(np.abs(wrapped(s - q)).max() for s in sols) < 1e-9
        # Four different configurations.
        for i in range(4):
            for j in range(i):
                assert np.abs(wrapped(sols[i] - sols[j])).max() > 1e-6


def test_elbow_up_and_front_follow_the_documented_order(paper_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    for _ in range(50):
        q = rng.uniform(-math.pi, math.pi, 5)
        target = ref_fk(paper_arm, q)
        p_w = target[:3, 3] - D5 * target[:3, 2]
        for k, s in enumerate(paper_arm.ik(target)):
            frames = reference_frames(dh_rows(paper_arm), s)
            x1 = frames[1][:3, 0]
            front = float(x1[:2] @ p_w[:2]) > 0
            assert front == (k < 2)
            h = x1 if front else -x1
            shoulder, elbow = frames[1][:3, 3], frames[2][:3, 3]
            m = np.cross([0.0, 0.0, 1.0], h)
            up = float(np.cross(elbow - shoulder, p_w - shoulder) @ m) > 0
            assert up == (k % 2 == 0)


def test_straight_elbow_gives_two_solutions(paper_arm: coopctl.Arm) -> None:
    q = np.array([0.4, -0.6, 0.0, 0.9, -1.3])
    target = ref_fk(paper_arm, q)
    sols = paper_arm.ik(target)
    assert isinstance(sols, np.ndarray)
    assert sols.shape == (2, 5)
    for s in sols:
        assert_pose_close(ref_fk(paper_arm, s), target)


def test_out_of_reach_reports_the_excess(paper_arm: coopctl.Arm) -> None:
    # Approach axis straight down, wrist centre 0.5 m from the shoulder: 0.1 m beyond
    # a2 + a3 = 0.4 m.
    rot = np.diag([1.0, -1.0, -1.0])
    p_w = np.array([0.5 * math.cos(0.3), 0.5 * math.sin(0.3), D1])
    target = np.eye(4)
    target[:3, :3] = rot
    target[:3, 3] = p_w + D5 * rot[:, 2]
    with pytest.raises(coopctl.UnreachableError) as info:
        paper_arm.ik(target)
    numbers = [float(v) for v in re.findall(r"\d+\.\d+", str(info.value))]
    assert any(abs(v - 0.1) < 1e-6 for v in numbers), str(info.value)
    assert any(abs(v - 0.5) < 1e-6 for v in numbers), str(info.value)
    assert isinstance(info.value, coopctl.CoopctlError)


def test_out_of_plane_orientation_raises_or_projects(paper_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    done = 0
    for _ in range(100):
        q = rng.uniform(-math.pi, math.pi, 5)
        reachable = ref_fk(paper_arm, q)
        p = reachable[:3, 3]
        if np.hypot(p[0], p[1]) < 1e-3:
            continue
        # Tilt about the horizontal in-plane direction through the tool: the approach
        # axis leaves the vertical plane through the base axis and the tool.
        horiz = np.array([p[0], p[1], 0.0])
        target = reachable.copy()
        target[:3, :3] = rot_about(horiz, rng.uniform(0.01, 0.5)) @ reachable[:3, :3]
        with pytest.raises(coopctl.OrientationError):
            paper_arm.ik(target)
        try:
            result = paper_arm.ik(target, nearest=True)
        except coopctl.UnreachableError:
            continue  # the projected approach axis may move the wrist centre out of reach
        assert isinstance(result, tuple)
        sols, attained = result
        assert attained.shape == (4, 4) and sols.shape[1] == 5 and sols.shape[0] >= 1
        for s in sols:
            assert_pose_close(ref_fk(paper_arm, s), attained)
        np.testing.assert_array_equal(attained[:3, 3], target[:3, 3])
        n = np.cross([0.0, 0.0, 1.0], horiz)
        n /= np.linalg.norm(n)
        a = target[:3, 2]
        proj = a - (a @ n) * n
        np.testing.assert_allclose(attained[:3, 2], proj / np.linalg.norm(proj), atol=1e-14)
        # Still a rotation.
        np.testing.assert_allclose(attained[:3, :3].T @ attained[:3, :3], np.eye(3), atol=1e-14)
        done += 1
    assert done > 30


def test_attainable_pose_with_nearest_is_returned_unchanged(paper_arm: coopctl.Arm) -> None:
    target = ref_fk(paper_arm, np.array([0.3, -0.4, 0.8, 0.1, 0.6]))
    sols, attained = paper_arm.ik(target, nearest=True)
    np.testing.assert_allclose(attained, target, atol=1e-15)
    assert sols.shape == (4, 5)


def test_numeric_ik_converges_for_the_puma(puma_arm: coopctl.Arm, rng: np.random.Generator) -> None:
    solved = 0
    while solved < 50:
        q = rng.uniform(-math.pi, math.pi, 6)
        # Near-singular targets (a stretched elbow) converge only linearly: not this test.
        if np.linalg.svd(puma_arm.jacobian(q), compute_uv=False).min() < 1e-4:
            continue
        solved += 1
        target = ref_fk(puma_arm, q)
        seed = q + rng.uniform(-0.1, 0.1, 6)
        sol = puma_arm.ik_numeric(target, seed)
        assert sol.shape == (6,)
        assert_pose_close(ref_fk(puma_arm, sol), target)


def test_numeric_ik_of_an_unattainable_orientation_raises(paper_arm: coopctl.Arm) -> None:
    q = np.array([0.3, -0.5, 0.9, 0.2, 0.1])
    reachable = ref_fk(paper_arm, q)
    p = reachable[:3, 3]
    target = reachable.copy()
    target[:3, :3] = rot_about(np.array([p[0], p[1], 0.0]), 0.2) @ reachable[:3, :3]
    with pytest.raises(coopctl.ConvergenceError):
        paper_arm.ik_numeric(target, q)
    # The attainable pose converges from the same seed.
    sol = paper_arm.ik_numeric(reachable, q + 0.05)
    assert_pose_close(ref_fk(paper_arm, sol), reachable)


def test_closed_form_refuses_other_structures(puma_arm: coopctl.Arm) -> None:
    with pytest.raises(coopctl.UnsupportedError, match="numeric"):
        puma_arm.ik(np.eye(4))


def test_joint_limits_filter_solutions() -> None:
    paper = coopctl.Arm.paper()
    limits = [(-math.pi, math.pi), (-math.pi, math.pi), (0.0, math.pi), (-math.pi, math.pi), (-math.pi, math.pi)]
    limited = coopctl.Arm(dh=paper.dh, links=paper.links, limits=limits)
    target = ref_fk(paper, np.array([0.2, -0.9, 1.1, 0.4, 0.5]))
    all_sols = paper.ik(target)
    assert isinstance(all_sols, np.ndarray)
    got = limited.ik(target)
    assert isinstance(got, np.ndarray)
    expected = all_sols[all_sols[:, 2] >= 0.0]
    np.testing.assert_allclose(got, expected, atol=1e-15)
    blocked = coopctl.Arm(dh=paper.dh, links=paper.links, limits=[(1.0, 1.5)] + limits[1:])
    with pytest.raises(coopctl.JointLimitError):
        blocked.ik(target)


@pytest.mark.parametrize(
    "bad",
    [
        np.eye(3),
        np.eye(4)[:, :3],
        np.full((4, 4), np.nan),
        np.diag([1.0, 1.0, 2.0, 1.0]),  # not a rotation
        np.diag([1.0, 1.0, -1.0, 1.0]),  # a reflection
        np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], dtype=float),  # bottom row
    ],
)
def test_bad_pose_is_a_value_error(paper_arm: coopctl.Arm, bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match=r"^T[\[:]"):
        paper_arm.ik(bad)
    with pytest.raises(ValueError, match=r"^T[\[:]"):
        paper_arm.ik_numeric(bad, np.zeros(5))


def test_bad_seed_and_options_are_value_errors(puma_arm: coopctl.Arm) -> None:
    target = ref_fk(puma_arm, np.zeros(6))
    with pytest.raises(ValueError, match="seed"):
        puma_arm.ik_numeric(target, np.zeros(5))
    with pytest.raises(ValueError, match="seed"):
        puma_arm.ik_numeric(target, [0.0, 0.0, np.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="tolerance"):
        puma_arm.ik_numeric(target, np.zeros(6), tolerance=-1.0)
    with pytest.raises(ValueError, match="orientation_weight"):
        puma_arm.ik_numeric(target, np.zeros(6), orientation_weight=float("nan"))
    with pytest.raises(ValueError, match="max_iterations"):
        puma_arm.ik_numeric(target, np.zeros(6), max_iterations=0)
    with pytest.raises(ValueError, match="orientation_tolerance"):
        coopctl.Arm.paper().ik(np.eye(4), orientation_tolerance=-1.0)
    with pytest.raises(TypeError):
        puma_arm.ik_numeric("not a pose", np.zeros(6))


def test_numeric_ik_of_a_limited_arm_keeps_the_limits_and_names_the_arm_out_of_reach(puma_arm: coopctl.Arm) -> None:
    q = np.array([0.4, -0.7, 0.5, 0.3, 0.9, -0.2])
    target = puma_arm.fk(q)
    limited = coopctl.Arm(dh=puma_arm.dh, links=puma_arm.links, limits=[(v - 0.5, v + 0.5) for v in q])
    sol = limited.ik_numeric(target, q + 0.05)
    np.testing.assert_allclose(limited.fk(sol), target, atol=1e-12)
    away = [(v - 0.5, v + 0.5) for v in q]
    away[2] = (q[2] + 1.0, q[2] + 2.0)  # joint 3 kept off the solution near the seed
    tight = coopctl.Arm(dh=puma_arm.dh, links=puma_arm.links, limits=away)
    with pytest.raises(coopctl.JointLimitError, match="violates the joint limits"):
        tight.ik_numeric(target, q + 0.05)
    far = target.copy()
    far[:3, 3] *= 3.0 / np.linalg.norm(far[:3, 3])
    with pytest.raises(coopctl.UnreachableError, match=r"the tool is 3\.0+ m from the base, the arm reaches at most"):
        puma_arm.ik_numeric(far, q)
    # In a pair: which robot, before any plant exists.
    pair = coopctl.DualArm.paper(arm="puma560")
    with pytest.raises(coopctl.UnreachableError, match=r"^robot1: pose out of reach"):
        pair.joints([1.5, 0, 0.2, 0, 0, 0])
    with pytest.raises(coopctl.UnreachableError, match=r"^robot1: pose out of reach"):
        coopctl.Plant(pair, [1.5, 0, 0.2, 0, 0, 0])
