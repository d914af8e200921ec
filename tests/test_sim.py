"""coopctl.simulate against a second formulation of the same loop written here in
Python (Controller.compute + Plant.step), the quintic against its closed form, the
disturbance law, and failures that keep what was computed."""

from __future__ import annotations

import math

import numpy as np
import pytest

import coopctl

START = np.array([0.12, 0.0, 0.2, 0.15, 0.0, 0.0])
END = np.array([0.15, 0.0, 0.1, 0.3, 0.1, 0.0])
FREE = [0, 2, 3, 4]


def quintic(t: float, a: np.ndarray, b: np.ndarray, d: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk rest-to-rest closed form, written independently of the core."""
    if t <= 0.0:
        return a.copy(), np.zeros_like(a), np.zeros_like(a)
    if t >= d:
        return b.copy(), np.zeros_like(a), np.zeros_like(a)
    u = t / d
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    sd = (30 * u**2 - 60 * u**3 + 30 * u**4) / d
    sdd = (60 * u - 180 * u**2 + 120 * u**3) / d**2
    return a + (b - a) * s, (b - a) * sd, (b - a) * sdd


@pytest.fixture(scope="module")
def system() -> coopctl.DualArm:
    return coopctl.DualArm.paper()


def test_trajectory_samples_the_closed_form_quintic(system: coopctl.DualArm) -> None:
    tr = coopctl.Trajectory.quintic(START, END, 2.0, system=system)
    assert len(tr) == 4
    for t in (-0.5, 0.0, 0.3, 1.0, 1.7, 2.0, 3.0):
        got = tr.sample(t)
        want = quintic(t, START[FREE], END[FREE], 2.0)
        for g, w in zip(got, want):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-14)
    hold = coopctl.Trajectory.hold(START[FREE])
    np.testing.assert_array_equal(hold.sample(1.0)[0], START[FREE])
    with pytest.raises(coopctl.InfeasibleError, match="yaw"):
        coopctl.Trajectory.quintic(START, END + [0, 0, 0, 0, 0, 0.1], 2.0, system=system)
    with pytest.raises(ValueError, match="duration"):
        coopctl.Trajectory.quintic(START[FREE], END[FREE], -1.0)


def test_pd_hold_keeps_the_plate_still(system: coopctl.DualArm) -> None:
    plant = coopctl.Plant(system, START)
    r = coopctl.simulate(plant, coopctl.Controller.pd(system), coopctl.Trajectory.hold(START[FREE]), duration=1.0)
    assert r.outcome == "completed" and r.error is None and r.failure_time is None
    assert len(r) == 101 and r.x0.shape == (101, 6) and r.tau.shape == (101, 10)
    assert r.free_coordinates == ["x", "z", "roll", "pitch"]
    assert np.abs(r.x0 - START).max() < 1e-8
    assert np.abs(r.x0_dot).max() < 1e-7
    np.testing.assert_allclose(r.t, np.arange(101) * 0.01, atol=1e-12)
    assert plant.t == pytest.approx(1.0)
    # Holding a 0.25 kg plate and the arms takes torque; nothing moves, so no energy change.
    assert np.abs(r.tau).max() > 0.5
    e = r.kinetic + r.potential
    assert np.ptp(e) < 1e-8


def python_loop(
    system: coopctl.DualArm,
    controller: coopctl.Controller,
    duration: float,
    h: float,
    every: int,
    log_every: int,
    amplitude: float,
    path_time: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closed loop by hand: measure, control every `every` steps (ZOH), disturb,
    step. Returns logged x0, commanded and applied torques at every `log_every` steps."""
    plant = coopctl.Plant(system, START + [0.004, 0, -0.003, 0.01, 0.005, 0])
    steps = round(duration / h)
    xs, taus, applied = [], [], []
    tau = np.zeros(10)
    for i in range(steps):
        t = i * h
        if i % every == 0:
            xd, xdd, xddd = quintic(t, START[FREE], END[FREE], path_time)
            t1, t2 = controller.compute(plant, xd, xdd, xddd, every * h)
            tau = np.concatenate([t1, t2])
        f = 1.0 + amplitude * math.sin(math.pi * t / duration)
        if i % log_every == 0:
            xs.append(plant.state["x0"])
            taus.append(tau)
            applied.append(f * tau)
        plant.step(f * tau[:5], f * tau[5:], h)
    xs.append(plant.state["x0"])
    return np.array(xs), np.array(taus), np.array(applied)


def test_simulate_agrees_with_the_loop_written_in_python(system: coopctl.DualArm) -> None:
    duration, h, every, log_every, a = 0.4, 5e-4, 4, 10, 0.1
    xs, taus, applied = python_loop(system, coopctl.Controller.pd(system), duration, h, every, log_every, a, 1.0)
    plant = coopctl.Plant(system, START + [0.004, 0, -0.003, 0.01, 0.005, 0])
    tr = coopctl.Trajectory.quintic(START[FREE], END[FREE], 1.0)
    r = coopctl.simulate(
        plant,
        coopctl.Controller.pd(system),
        tr,
        duration=duration,
        plant_step=h,
        control_period=every * h,
        log_period=log_every * h,
        disturbance=a,
    )
    assert r.outcome == "completed"
    assert len(r) == len(xs) == round(duration / h) // log_every + 1
    np.testing.assert_allclose(r.x0, xs, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.tau[:-1], taus, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.tau_applied[:-1], applied, rtol=0, atol=1e-12)
    # Metrics from the logs agree with the reported ones (the RMS is over the control
    # samples, a superset of the rows, so only bounds are exact here).
    err = r.xi - r.xi_d
    np.testing.assert_allclose(r.error_history, err, atol=1e-15)
    assert np.all(r.metrics["max_error"] >= np.abs(err).max(axis=0) - 1e-15)
    np.testing.assert_allclose(r.metrics["final_error"], err[-1], atol=1e-15)
    assert np.all(r.metrics["peak_tau"] >= np.abs(r.tau_applied[:-1]).max(axis=0) - 1e-12)
    assert r.metrics["peak_squeeze"] == pytest.approx(np.abs(r.squeeze).max())


def test_the_disturbance_scales_the_applied_torques(system: coopctl.DualArm) -> None:
    tr = coopctl.Trajectory.quintic(START, END, 1.0, system=system)
    r = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), tr, duration=1.0, disturbance="paper")
    assert r.config["disturbance_amplitude"] == 0.1
    f = 1.0 + 0.1 * np.sin(np.pi * r.t / 1.0)
    np.testing.assert_allclose(r.tau_applied[:-1], f[:-1, None] * r.tau[:-1], rtol=1e-14, atol=1e-14)
    assert np.abs(r.tau_applied - r.tau).max() > 0.05
    clean = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), tr, duration=1.0)
    assert clean.config["disturbance_amplitude"] == 0.0
    np.testing.assert_array_equal(clean.tau_applied, clean.tau)
    assert np.abs(clean.x0 - r.x0).max() > 1e-6


def test_a_diverging_controller_fails_and_keeps_its_partial_logs(system: coopctl.DualArm) -> None:
    # kp = 3000 and no damping on every coordinate: the light roll axis (M ~ 0.04 kg m^2)
    # then oscillates at ~270 rad/s, which a 1 kHz zero-order hold destabilises; the
    # joints run away within a fraction of a second.
    def run(max_speed: float) -> coopctl.SimResult:
        ctl = coopctl.Controller.pd(system, kp=3000.0, kd=0.0)
        plant = coopctl.Plant(system, START + [0, 0, 0, 0.01, 0, 0])
        return coopctl.simulate(
            plant, ctl, coopctl.Trajectory.hold(START[FREE]), duration=2.0, log_period=1e-3, max_joint_speed=max_speed
        )

    r = run(50.0)
    assert r.outcome == "failed"
    assert r.error is not None and "max_joint_speed" in r.error
    assert r.failure_time is not None and 0.01 < r.failure_time < 2.0
    assert r.failure_step is not None and r.steps == r.failure_step
    assert len(r) == r.steps + 1
    # failure_time is the time the message states (the state after the step that
    # exceeded the speed); the last row is the state before that step (issue 9).
    assert f"t = {r.failure_time:.6f} s" in r.error
    assert r.t[-1] == pytest.approx(r.failure_time - 1e-3)
    for a in (r.x0, r.tau, r.squeeze, r.kinetic):
        assert len(a) == len(r) and np.all(np.isfinite(a))
    # The oscillation grew before the stop: the kept rows show it.
    assert np.abs(r.error_history[-1, 2]) > np.abs(r.error_history[0, 2])
    with pytest.raises(coopctl.DivergenceError):
        r.raise_if_failed()
    # The kept rows are the run's own: a run allowed to go on agrees with them.
    longer = run(1e4)
    n = len(r)
    assert len(longer) > n
    np.testing.assert_array_equal(longer.x0[:n], r.x0)
    np.testing.assert_array_equal(longer.tau[:n], r.tau)


def test_bad_set_ups_raise_value_errors(system: coopctl.DualArm) -> None:
    plant = coopctl.Plant(system, START)
    ctl = coopctl.Controller.pd(system)
    tr = coopctl.Trajectory.hold(START[FREE])
    with pytest.raises(ValueError, match="control_period"):
        coopctl.simulate(plant, ctl, tr, duration=1.0, control_period=1.5e-3)
    with pytest.raises(ValueError, match="disturbance"):
        coopctl.simulate(plant, ctl, tr, duration=1.0, disturbance="loud")
    with pytest.raises(TypeError, match="disturbance"):
        coopctl.simulate(plant, ctl, tr, duration=1.0, disturbance=True)
    with pytest.raises(ValueError, match="duration"):
        coopctl.simulate(plant, ctl, tr, duration=-1.0)
    with pytest.raises(ValueError, match="trajectory"):
        coopctl.simulate(plant, ctl, coopctl.Trajectory.hold([0.1, 0.2]), duration=1.0)
    assert plant.t == 0.0


def test_scaled_system_scales_every_inertial_parameter(system: coopctl.DualArm) -> None:
    rho = system.parameters()
    scaled = coopctl.scaled_system(system, payload_mass=1.3, link_mass=1.3)
    # [m, m c, I about the frame origin] are all linear in (m, I_com) at fixed c.
    np.testing.assert_allclose(scaled.parameters(), 1.3 * rho, rtol=1e-12, atol=1e-15)
    light = coopctl.scaled_system(system, payload_mass=0.8)
    assert light.payload.mass == pytest.approx(0.2)
    np.testing.assert_array_equal(light.parameters()[:100], rho[:100])
    assert light.free_coordinates == system.free_coordinates
    with pytest.raises(ValueError, match="link_mass"):
        coopctl.scaled_system(system, link_mass=0.0)


def test_a_rows_estimates_are_those_its_torques_were_computed_from(system: coopctl.DualArm) -> None:
    # The rows logged the estimates after the sample's update: row 0 never held the
    # initial estimates, and a row's eta_hat (from theta_hat before the update) did not
    # follow from the same row's theta_hat. The paper's bound estimate, eq. (53):
    # eta_hat = theta0 + theta1 |e| + theta2 |e|^2, with |e|^2 = sum(e^2 + e_dot^2).
    theta0, eps0 = [0.5, 2.0, 30.0], 0.7
    law = coopctl.Controller.adaptive_robust(system, theta0=theta0, eps0=eps0, gamma=[50.0, 500.0, 5000.0])
    np.testing.assert_array_equal(law.estimates, theta0 + [eps0])
    plant = coopctl.Plant(system, START + [0.004, 0, -0.003, 0.01, 0.005, 0])
    hold = coopctl.Trajectory.hold(START[FREE])
    r = coopctl.simulate(plant, law, hold, duration=0.05, plant_step=1e-3, control_period=1e-3, log_period=1e-3)
    assert r.outcome == "completed" and len(r) == 51
    np.testing.assert_array_equal(r.estimates[0], theta0 + [eps0])
    e = r.x0[:, FREE] - START[FREE]
    e_dot = r.x0_dot[:, FREE]  # a hold: the reference's rate is zero
    norm = np.sqrt((e**2 + e_dot**2).sum(axis=1))
    th = r.estimates[:, :3]
    eta = th[:, 0] + th[:, 1] * norm + th[:, 2] * norm**2
    eta_logged = r.diagnostics[:, r.diagnostic_names.index("eta_hat")]
    # (The last row, at the end time, is the final state under the last sample's held
    # torques and diagnostics, as with tau: no sample is taken there.)
    np.testing.assert_allclose(eta_logged[:-1], eta[:-1], rtol=1e-12, atol=0)
    assert np.all(np.diff(th[:-1, 0]) > 0)  # theta_hat grows: the rows do differ
    # The controller keeps the update of the last sample, which no row shows.
    assert np.all(law.estimates[:3] > r.estimates[-1, :3])

    # The adaptive law likewise: its first row is its model's parameters, before any
    # update.
    adaptive = coopctl.Controller.adaptive(system)
    rho0 = adaptive.estimates.copy()
    plant = coopctl.Plant(system, START + [0.004, 0, -0.003, 0.01, 0.005, 0])
    r = coopctl.simulate(plant, adaptive, hold, duration=0.01, plant_step=1e-3, control_period=1e-3, log_period=1e-3)
    assert r.outcome == "completed"
    np.testing.assert_array_equal(r.estimates[0], rho0)
    assert not np.array_equal(r.estimates[1], rho0)


def test_a_failed_run_reports_no_coordinate_settled(system: coopctl.DualArm) -> None:
    # A run that failed reported a settling time for coordinates that were in the band
    # until the stop (the paper's printed law "settled" in x at 2.17 s and diverged at
    # 2.66 s). Here a hold that starts exactly on its pose, then a torque the run refuses.
    pd = coopctl.Controller.pd(system)

    def law(t, m, r):
        tau1, tau2 = pd.compute_from(m, r, 1e-3)
        if t >= 0.2:
            tau1 = tau1 + 1e13
        return tau1, tau2

    hold = coopctl.Trajectory.hold(START[FREE])
    r = coopctl.simulate(coopctl.Plant(system, START), law, hold, duration=1.0)
    assert r.outcome == "failed" and r.failure_time == pytest.approx(0.2)
    assert np.all(np.abs(r.error_history) < 1e-4)  # in the band at every logged row
    assert np.all(np.isnan(r.metrics["settling_time"]))
    # and so does a window that reaches the failure; one that ends before it settles at once
    assert np.all(np.isnan(r.metrics_window(0.0)["settling_time"]))
    np.testing.assert_array_equal(r.metrics_window(0.0, 0.1)["settling_time"], 0.0)
    # The same hold, completed, settles at once.
    done = coopctl.simulate(coopctl.Plant(system, START), pd, hold, duration=0.2)
    assert done.outcome == "completed"
    np.testing.assert_array_equal(done.metrics["settling_time"], 0.0)
