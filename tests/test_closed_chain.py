"""The cooperative system from Python: closed-chain kinematics, the plant and the
object-space model, each checked against an independent truth."""

import numpy as np
import pytest

import coopctl

X_INITIAL = np.array([0.12, 0.0, 0.2, 0.15, 0.0, 0.0])
X_FINAL = np.array([0.15, 0.0, 0.1, 0.3, 0.1, 0.0])
V0 = np.array([0.05, 0.0, -0.04, 0.3, -0.2, 0.0])


def rpy_matrix(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def object_pose(x0):
    t = np.eye(4)
    t[:3, :3] = rpy_matrix(*x0[3:])
    t[:3, 3] = x0[:3]
    return t


@pytest.fixture(scope="module")
def system():
    return coopctl.DualArm.paper()


def test_paper_free_coordinates_are_computed_as_x_z_roll_pitch(system):
    assert system.free_coordinates == ["x", "z", "roll", "pitch"]
    q1, q2 = system.joints(X_INITIAL)
    basis = system.feasible_velocities(q1, q2, X_INITIAL)
    assert basis.shape == (6, 4)
    # y and yaw rates are not feasible; x, z, roll, pitch are (the projector is I there).
    proj = basis @ basis.T
    np.testing.assert_allclose(np.diag(proj), [1, 0, 1, 1, 1, 0], atol=1e-9)


def test_both_arms_reach_every_pose_of_the_plate_path_with_the_default_grasp(system):
    a1, a2 = system.arms
    g1, g2 = system.grasps
    seeds = system.joints(X_INITIAL)
    for s in np.linspace(0.0, 1.0, 101):
        x0 = X_INITIAL + s * (X_FINAL - X_INITIAL)
        q1, q2 = system.joints(x0, seeds=seeds)
        t_obj = object_pose(x0)
        np.testing.assert_allclose(a1.base @ a1.fk(q1), t_obj @ g1, atol=1e-12)
        np.testing.assert_allclose(a2.base @ a2.fk(q2), t_obj @ g2, atol=1e-12)
        seeds = (q1, q2)


def test_the_system_jacobian_annihilates_every_feasible_motion(system):
    q1, q2 = system.joints(X_INITIAL)
    j = system.system_jacobian(q1, q2, X_INITIAL)
    assert j.shape == (12, 16)
    om = system.object_model([0.12, 0.2, 0.15, 0.0], [0.1, -0.2, 0.3, 0.4])
    np.testing.assert_allclose(j @ om.velocity, 0.0, atol=1e-12)


def test_passive_plant_conserves_energy_and_holds_the_grasps(system):
    plant = coopctl.Plant(system, X_INITIAL, V0)
    e0 = sum(plant.energy())
    zero = np.zeros(5)
    plant.run(zero, zero, 1e-3, 2000)
    assert plant.t == pytest.approx(2.0)
    e1 = sum(plant.energy())
    assert abs(e1 - e0) < 1e-8 * plant.energy()[0]
    pos, vel = plant.constraint_violation()
    assert pos < 1e-9 and vel < 1e-9
    s = plant.state
    assert abs(s["x0"][1]) < 1e-9 and abs(s["x0"][5]) < 1e-9


def test_plant_acceleration_matches_the_object_model(system):
    plant = coopctl.Plant(system, X_INITIAL, V0)
    tau1 = np.array([0.1, -0.3, 0.2, 0.05, 0.01])
    tau2 = np.array([-0.2, 0.4, -0.1, 0.02, -0.03])
    acc = plant.object_acceleration(tau1, tau2)
    s = plant.state
    idx = system.free_indices
    om = system.object_model(s["x0"][idx], s["x0_dot"][idx], seeds=(s["q1"], s["q2"]))
    pred = om.predicted_acceleration(np.concatenate([tau1, tau2]))
    np.testing.assert_allclose(pred, acc[idx], rtol=1e-8, atol=1e-9)
    # M_bar xi_dd + C_bar xi_d + G_bar = B tau, written out.
    lhs = om.m_bar @ acc[idx] + om.c_bar @ s["x0_dot"][idx] + om.g_bar
    np.testing.assert_allclose(lhs, om.b @ np.concatenate([tau1, tau2]), rtol=1e-8, atol=1e-9)


def test_distribution_reproduces_the_generalised_force_and_null_torques_only_squeeze(system):
    plant = coopctl.Plant(system, X_INITIAL)
    s = plant.state
    idx = system.free_indices
    om = system.object_model(s["x0"][idx], s["x0_dot"][idx], seeds=(s["q1"], s["q2"]))
    tau_bar = np.array([1.0, -0.5, 0.2, 0.3])
    tau = om.distribute(tau_bar)
    np.testing.assert_allclose(om.b @ tau, tau_bar, atol=1e-10)
    # Minimum norm: tau is orthogonal to the null space of B.
    null = om.squeeze_directions()
    assert null.shape == (10, 6)
    np.testing.assert_allclose(null.T @ tau, 0.0, atol=1e-10)
    acc0 = plant.object_acceleration(tau[:5], tau[5:])
    f0 = plant.grasp_wrenches(tau[:5], tau[5:])
    squeeze_tau = tau + 3.0 * null[:, 0]
    acc1 = plant.object_acceleration(squeeze_tau[:5], squeeze_tau[5:])
    f1 = plant.grasp_wrenches(squeeze_tau[:5], squeeze_tau[5:])
    np.testing.assert_allclose(acc1, acc0, atol=1e-9)
    # ... and what they change is internal: [F1; F2] moves, its internal part by as much.
    _, int0 = plant.internal_wrench(tau[:5], tau[5:])
    _, int1 = plant.internal_wrench(squeeze_tau[:5], squeeze_tau[5:])
    change = np.linalg.norm(np.concatenate(f1) - np.concatenate(f0))
    assert change > 1e-3
    assert np.linalg.norm(int1 - int0) == pytest.approx(change, rel=1e-9)
    # The weighted right inverse minimises tau^T W tau among all torques giving tau_bar.
    w = np.array([1.0, 2.0, 3.0, 1.0, 0.5, 1.0, 2.0, 3.0, 1.0, 0.5])
    tw = om.distribute(tau_bar, weights=w)
    np.testing.assert_allclose(om.b @ tw, tau_bar, atol=1e-10)
    rng = np.random.default_rng(3)
    for _ in range(20):
        other = tw + null @ rng.normal(size=6)
        assert other @ (w * other) > tw @ (w * tw)


def test_bad_input_raises_the_right_exception_and_leaves_the_plant_untouched(system):
    plant = coopctl.Plant(system, X_INITIAL, V0)
    before = plant.state
    with pytest.raises(ValueError, match="tau1"):
        plant.step([0.0, np.nan, 0, 0, 0], np.zeros(5), 1e-3)
    with pytest.raises(ValueError, match="tau2"):
        plant.step(np.zeros(5), np.zeros(4), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        plant.step(np.zeros(5), np.zeros(5), 0.0)
    after = plant.state
    for k in before:
        np.testing.assert_array_equal(before[k], after[k])
    bad = X_INITIAL.copy()
    bad[1] = 0.02
    with pytest.raises(coopctl.CoopctlError, match="robot1"):
        system.joints(bad)
    with pytest.raises(coopctl.InfeasibleError, match="velocity"):
        coopctl.Plant(system, X_INITIAL, [0, 0.1, 0, 0, 0, 0])
    with pytest.raises(coopctl.UnreachableError):
        coopctl.Plant(system, [1.0, 0, 0.2, 0, 0, 0])
    with pytest.raises(ValueError, match="pose"):
        coopctl.Plant(system, [0.1, 0.2])


def test_object_regressor_is_linear_in_the_system_parameters(system):
    om = system.object_model([0.13, 0.16, 0.22, 0.05], [0.04, -0.07, 0.25, -0.15])
    zeta, zeta_dot = np.array([0.1, 0.2, -0.3, 0.05]), np.array([-0.4, 0.3, 0.2, 0.6])
    y = om.regressor(system, zeta, zeta_dot)
    rho = system.parameters()
    assert y.shape == (4, 110) and rho.shape == (110,)
    np.testing.assert_allclose(y @ rho, om.m_bar @ zeta_dot + om.c_bar @ zeta + om.g_bar, rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="zeta"):
        om.regressor(system, [0.0, 1.0], zeta_dot)


def test_first_joints_only_squeeze_the_plate(system):
    # DESIGN.md 3.2: along the path both first joints stay fixed, so a joint-1 torque
    # moves nothing: its columns of B vanish and it lies in the squeeze directions.
    q1, q2 = system.joints(X_INITIAL)
    om = system.object_model(X_INITIAL[[0, 2, 3, 4]], np.zeros(4), seeds=(q1, q2))
    np.testing.assert_allclose(om.b[:, [0, 5]], 0.0, atol=1e-12)
    null = om.squeeze_directions()
    for j in (0, 5):
        e = np.zeros(10)
        e[j] = 1.0
        np.testing.assert_allclose(null @ (null.T @ e), e, atol=1e-10)
    plant = coopctl.Plant(system, X_INITIAL)
    zero = np.zeros(5)
    twist = zero.copy()
    twist[0] = 2.0
    a0 = plant.object_acceleration(zero, zero)
    f0 = plant.grasp_wrenches(zero, zero)
    a1 = plant.object_acceleration(twist, zero)
    f1 = plant.grasp_wrenches(twist, zero)
    np.testing.assert_allclose(a1, a0, atol=1e-9)
    assert np.linalg.norm(f1[0] - f0[0]) > 0.1
    s0, _ = plant.internal_wrench(zero, zero)
    s1, _ = plant.internal_wrench(twist, zero)
    assert s0 == pytest.approx(s1, abs=1e-9)  # a joint-1 torque pushes sideways, not along the plate
    with pytest.raises(ValueError, match="both or neither"):
        plant.grasp_wrenches(zero)


def test_dual_arm_construction_validates_its_fields():
    a = coopctl.Arm.paper()
    b = a.with_base(np.array([[-1.0, 0, 0, 0.5], [0, -1.0, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]))
    ok = coopctl.DualArm.paper()
    g1, g2 = ok.grasps
    home = (np.zeros(5), np.zeros(5))
    base = dict(arms=(a, b), payload=coopctl.Payload.paper(), grasps=(g1, g2), home=home, reference_pose=X_INITIAL)
    built = coopctl.DualArm(**base)
    assert built.free_coordinates == ["x", "z", "roll", "pitch"]
    bad_grasp = g1.copy()
    bad_grasp[:3, :3] *= 2.0
    with pytest.raises(ValueError, match=r"^grasps\[0\]"):
        coopctl.DualArm(**{**base, "grasps": (bad_grasp, g2)})
    with pytest.raises(ValueError, match=r"^home\[1\]"):
        coopctl.DualArm(**{**base, "home": (np.zeros(5), np.zeros(4))})
    with pytest.raises(ValueError, match=r"^home\[0\]\[2\] is not finite"):
        coopctl.DualArm(**{**base, "home": (np.array([0, 0, np.nan, 0, 0]), np.zeros(5))})
    with pytest.raises(ValueError, match=r"^reference_pose"):
        coopctl.DualArm(**{**base, "reference_pose": [0.1, 0.2]})
    with pytest.raises(coopctl.CoopctlError):  # a reference pose the arms cannot take
        coopctl.DualArm(**{**base, "reference_pose": [0.12, 0.05, 0.2, 0.15, 0.0, 0.0]})


def test_two_puma_like_arms_give_the_object_six_freedoms():
    # Robot 1 at the origin in a generic pose, the object held ahead of its tool, robot 2's
    # base placed so that a generic joint vector of it holds the other grasp.
    a1 = coopctl.Arm.puma560()
    q1 = np.array([0.3, -0.6, 0.4, 0.5, -0.7, 0.2])
    q2 = np.array([-0.4, -0.5, 0.6, -0.3, 0.8, -0.1])
    g1, g2 = np.eye(4), np.eye(4)
    g1[:3, :3] = rpy_matrix(0.0, np.pi / 2, 0.0)
    g1[:3, 3] = [-0.15, 0, 0]
    g2[:3, :3] = rpy_matrix(0.0, -np.pi / 2, 0.0)
    g2[:3, 3] = [0.15, 0, 0]
    t_obj = a1.fk(q1) @ np.linalg.inv(g1)
    base2 = t_obj @ g2 @ np.linalg.inv(a1.fk(q2))
    a2 = a1.with_base(base2)
    r = t_obj[:3, :3]
    x0 = [*t_obj[:3, 3], np.arctan2(r[2, 1], r[2, 2]), np.arcsin(-r[2, 0]), np.arctan2(r[1, 0], r[0, 0])]
    system = coopctl.DualArm(arms=(a1, a2), payload=coopctl.Payload.paper(), grasps=(g1, g2), home=(q1, q2), reference_pose=x0)
    assert system.free_coordinates == ["x", "y", "z", "roll", "pitch", "yaw"]
    j1, j2 = system.joints(x0, seeds=(q1, q2))
    np.testing.assert_allclose(j1, q1, atol=1e-9)
    np.testing.assert_allclose(j2, q2, atol=1e-9)
    assert system.feasible_velocities(j1, j2, x0).shape == (6, 6)
    plant = coopctl.Plant(system, x0, [0.01, -0.02, 0.03, 0.1, -0.1, 0.2], seeds=(q1, q2))
    e0 = sum(plant.energy())
    plant.run(np.zeros(6), np.zeros(6), 1e-3, 200)
    assert abs(sum(plant.energy()) - e0) < 1e-8 * max(1.0, plant.energy()[0])
    assert max(plant.constraint_violation()) < 1e-9
