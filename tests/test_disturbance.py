"""Disturbances, measurement noise and the new metrics, end to end from Python, against
independent truth: the closed forms of the disturbance terms, the Ornstein-Uhlenbeck
statistics, and numpy computations from runs logged at the control rate."""

from __future__ import annotations

import math

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn

START = np.array([0.12, 0.0, 0.2, 0.15, 0.0, 0.0])
END = np.array([0.15, 0.0, 0.1, 0.3, 0.1, 0.0])
FREE = [0, 2, 3, 4]
OFFSET = np.array([0.005, 0.0, -0.004, 0.02, 0.01, 0.0])
D = coopctl.Disturbance


@pytest.fixture(scope="module")
def system() -> coopctl.DualArm:
    return coopctl.DualArm.paper()


def hold(system: coopctl.DualArm, duration: float, offset: np.ndarray = OFFSET, **kw: object) -> coopctl.SimResult:
    return coopctl.simulate(
        coopctl.Plant(system, START + offset),
        coopctl.Controller.pd(system),
        coopctl.Trajectory.hold(START[FREE]),
        duration=duration,
        **kw,  # type: ignore[arg-type]
    )


def test_every_term_applies_its_closed_form_at_every_plant_step(system: coopctl.DualArm) -> None:
    h, duration = 5e-4, 0.6
    amp = np.linspace(-0.4, 0.5, 10)
    d = D.paper(0.3) + D.sinusoid(amp, 5.0, phase=0.7) + D.step(0.8, at=0.25) + D.step([0.1] * 10, at=0.5)
    assert len(d) == 4
    tr = coopctl.Trajectory.quintic(START, END, 0.5, system=system)
    r = coopctl.simulate(
        coopctl.Plant(system, START), coopctl.Controller.pd(system), tr, duration=duration, plant_step=h, log_period=h, disturbance=d
    )
    assert r.outcome == "completed" and len(r) == 1201
    t = r.t[:, None]
    want = (
        (1 + 0.3 * np.sin(np.pi * t / duration)) * r.tau
        + amp[None, :] * np.sin(2 * np.pi * 5.0 * t + 0.7)
        + 0.8 * (t >= 0.25)
        + 0.1 * (t >= 0.5)
    )
    np.testing.assert_allclose(r.tau_applied, want, rtol=0, atol=1e-13)
    assert (r.t >= 0.25).sum() == 701


def test_torque_noise_follows_its_seed_and_the_ou_law(system: coopctl.DualArm) -> None:
    std, bw, h = 0.2, 50.0, 5e-4

    def noise(seed: int) -> np.ndarray:
        r = hold(system, 2.0, plant_step=h, log_period=h, disturbance=D.noise(std, bw, seed=seed))
        assert r.outcome == "completed"
        out: np.ndarray = (r.tau_applied - r.tau)[:-1]
        return out

    a, b, c = noise(11), noise(11), noise(12)
    np.testing.assert_array_equal(a, b)
    assert np.all(a != c)
    # Stationary std and lag-1 correlation exp(-2 pi bw h) of the OU process, pooled over
    # the 10 joints; 40000 samples at a = 0.855 are about 3100 independent ones, so the
    # sample std is good to about 1.3 % and rho to about 0.005.
    rho_want = math.exp(-2 * math.pi * bw * h)
    s = np.sqrt(np.mean(a**2))
    rho = np.sum(a[1:] * a[:-1]) / np.sum(a**2)
    assert s == pytest.approx(std, rel=0.07)
    assert rho == pytest.approx(rho_want, abs=0.02)
    # Independent joints.
    corr = np.corrcoef(a.T)
    assert np.abs(corr - np.eye(10)).max() < 0.2


def test_measurement_noise_changes_pd_torques_reproducibly_and_metrics_stay_true(system: coopctl.DualArm) -> None:
    noise = coopctl.MeasurementNoise(position=1e-4, velocity=1e-3, seed=3)
    assert (noise.position, noise.velocity, noise.seed) == (1e-4, 1e-3, 3)
    clean = hold(system, 0.5, log_period=1e-3)
    a = hold(system, 0.5, log_period=1e-3, measurement_noise=noise)
    b = hold(system, 0.5, log_period=1e-3, measurement_noise=coopctl.MeasurementNoise(position=1e-4, velocity=1e-3, seed=3))
    c = hold(system, 0.5, log_period=1e-3, measurement_noise=coopctl.MeasurementNoise(position=1e-4, velocity=1e-3, seed=4))
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.x0, b.x0)
    assert np.abs(a.tau - c.tau).max() > 1e-3
    assert np.abs(a.tau - clean.tau).max() > 1e-3
    assert a.config["measurement_noise_position"] == 1e-4
    # The logs are the true state: the first row is the true initial pose, and y and yaw,
    # which the closed chain holds at 0 (noise of 0.1 mm would show), stay 0. The metrics
    # are those of the logged errors.
    np.testing.assert_array_equal(a.x0[0], clean.x0[0])
    assert np.abs(a.x0[:, [1, 5]]).max() < 1e-9
    err = a.error_history
    np.testing.assert_allclose(a.metrics["rms_error"], np.sqrt(np.mean(err**2, axis=0)), rtol=1e-12)
    np.testing.assert_array_equal(a.metrics["max_error"], np.abs(err).max(axis=0))


def test_torque_variation_and_chatter_are_the_numpy_sums_at_the_control_rate(system: coopctl.DualArm) -> None:
    tr = coopctl.Trajectory.quintic(START, END, 1.0, system=system)
    d = D.sinusoid(0.2, 3.0) + D.noise(0.05, 100.0, seed=1)
    r = coopctl.simulate(
        coopctl.Plant(system, START + OFFSET), coopctl.Controller.pd(system), tr, duration=1.5, log_period=1e-3, disturbance=d
    )
    tau = r.tau[:-1]  # the control samples; the closing row repeats the held torque
    assert len(tau) == 1500
    tv = np.abs(np.diff(tau, axis=0)).sum(axis=0) / 1.5
    ch = np.abs(np.diff(tau, n=2, axis=0)).sum(axis=0) / 1.5
    np.testing.assert_allclose(r.metrics["torque_variation"], tv, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r.metrics["torque_chatter"], ch, rtol=1e-12, atol=1e-14)
    assert tv.max() > 0.1 and ch.max() > 0.1
    # Hold phase: from the path's end on, per second of the phase.
    assert r.metrics["hold_start"] == 1.0
    i = int(np.searchsorted(r.t, 1.0 - 1e-9))
    held = tau[i:]
    np.testing.assert_allclose(r.metrics["hold_torque_chatter"], np.abs(np.diff(held, n=2, axis=0)).sum(axis=0) / 0.5, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(r.metrics["hold_torque_variation"], np.abs(np.diff(held, axis=0)).sum(axis=0) / 0.5, rtol=1e-12, atol=1e-14)
    err = r.error_history[i:]
    assert r.metrics["hold_samples"] == len(err) == 501
    np.testing.assert_allclose(r.metrics["hold_rms_error"], np.sqrt(np.mean(err**2, axis=0)), rtol=1e-12)
    np.testing.assert_array_equal(r.metrics["hold_max_error"], np.abs(err).max(axis=0))
    # The windows: the whole run is `metrics`, the hold window the hold block.
    w = r.metrics_window(0.0)
    assert set(w) == {k for k in r.metrics if not k.startswith("hold_") and k != "control_time"}
    for k in ("rms_error", "max_error", "final_error", "torque_variation", "torque_chatter", "settling_time"):
        np.testing.assert_allclose(w[k], r.metrics[k], rtol=1e-12, atol=1e-15, err_msg=k)
    assert w["samples"] == r.metrics["samples"]
    hw = r.metrics_window(r.metrics["hold_start"])
    for k in ("rms_error", "max_error", "torque_variation", "torque_chatter"):
        np.testing.assert_allclose(hw[k], r.metrics[f"hold_{k}"], rtol=1e-12, atol=1e-15, err_msg=k)
    assert hw["samples"] == r.metrics["hold_samples"]
    # A window in the middle: the rows with 0.2 <= t <= 0.7.
    mid = r.metrics_window(0.2, 0.7)
    rows = (r.t >= 0.2 - 1e-9) & (r.t <= 0.7 + 1e-9)
    assert mid["samples"] == rows.sum() == 501
    np.testing.assert_allclose(mid["rms_error"], np.sqrt(np.mean(r.error_history[rows] ** 2, axis=0)), rtol=1e-12)
    np.testing.assert_allclose(mid["torque_chatter"], np.abs(np.diff(r.tau[rows], n=2, axis=0)).sum(axis=0) / 0.5, rtol=1e-12, atol=1e-14)
    with pytest.raises(ValueError, match="stop"):
        r.metrics_window(1.0, 0.5)
    with pytest.raises(ValueError, match=r"^start: 5 s is after the run's end") as info:
        r.metrics_window(5.0)  # no stop given: the message names only what was
    assert "stop" not in str(info.value)


def test_settling_time_of_a_pd_hold_from_an_offset(system: coopctl.DualArm) -> None:
    tol = 2e-4
    r = hold(system, 2.0, log_period=1e-3, settling_tolerance=tol)
    assert r.config["settling_tolerance"] == tol
    err = np.abs(r.error_history)
    want = []
    for j in range(4):
        outside = np.nonzero(err[:, j] >= tol)[0]
        want.append(0.0 if len(outside) == 0 else (math.nan if outside[-1] == len(err) - 1 else r.t[outside[-1] + 1]))
    np.testing.assert_array_equal(r.metrics["settling_time"], want)
    # Every coordinate starts outside the band (5 mm, 4 mm, 20 mrad, 10 mrad) and settles.
    assert np.all(np.isfinite(want)) and np.all(np.asarray(want) > 0.0)
    # A band nothing reaches: never settled.
    tight = hold(system, 0.3, settling_tolerance=1e-12)
    assert np.all(np.isnan(tight.metrics["settling_time"]))
    # A hold path holds from 0: the hold block is the whole run.
    assert r.metrics["hold_start"] == 0.0 and r.metrics["hold_samples"] == r.metrics["samples"]
    np.testing.assert_array_equal(r.metrics["hold_rms_error"], r.metrics["rms_error"])


def test_diagnostics_are_logged_with_their_names(system: coopctl.DualArm) -> None:
    r = hold(system, 0.1)
    assert r.diagnostics.shape == (len(r), 0)
    assert r.diagnostic_names == []


def test_disturbance_api_and_its_errors(system: coopctl.DualArm) -> None:
    d = D.paper() + D.sinusoid(2.0, 3.0) + D.step([1.0, 2.0], at=1.5) + D.noise(0.5, 20.0, seed=7)
    assert repr(d) == (
        "Disturbance.paper(0.1) + Disturbance.sinusoid(2.0, 3.0, phase=0.0) + Disturbance.step([1.0, 2.0], at=1.5)"
        " + Disturbance.noise(0.5, 20.0, seed=7)"
    )
    assert D.paper() == D.paper(0.1) and D.paper() != D.paper(0.2)
    assert repr(D.none()) == "Disturbance.none()" and len(D.none()) == 0
    assert repr(coopctl.MeasurementNoise(position=1e-3)) == "MeasurementNoise(position=0.001, velocity=0.0, seed=0)"
    for make, exc, field in [
        (lambda: D.paper(math.nan), ValueError, "amplitude"),
        (lambda: D.sinusoid(1.0, -2.0), ValueError, "frequency"),
        (lambda: D.sinusoid([1.0, math.inf], 2.0), ValueError, "amplitude"),
        (lambda: D.sinusoid("loud", 2.0), TypeError, "amplitude"),
        (lambda: D.sinusoid(1.0, 2.0, phase=math.nan), ValueError, "phase"),
        (lambda: D.step(True, at=1.0), TypeError, "amplitude"),
        (lambda: D.step(1.0, at=math.nan), ValueError, "at"),
        (lambda: D.noise(-0.1, 10.0), ValueError, "std"),
        (lambda: D.noise(0.1, 0.0), ValueError, "bandwidth"),
        (lambda: D.noise(0.1, 10.0, seed=-1), ValueError, "seed"),
        (lambda: D.noise(0.1, 10.0, seed=1.5), TypeError, "seed"),
        (lambda: D.paper() + 1.0, TypeError, "Disturbance"),
        (lambda: coopctl.MeasurementNoise(position=-1.0), ValueError, "position"),
        (lambda: coopctl.MeasurementNoise(velocity=math.inf), ValueError, "velocity"),
    ]:
        with pytest.raises(exc, match=field):
            make()
    plant = coopctl.Plant(system, START)
    ctl = coopctl.Controller.pd(system)
    tr = coopctl.Trajectory.hold(START[FREE])
    with pytest.raises(ValueError, match="disturbance sinusoid amplitude.*10"):
        coopctl.simulate(plant, ctl, tr, duration=0.1, disturbance=D.sinusoid([1.0, 2.0, 3.0], 1.0))
    with pytest.raises(TypeError, match="measurement_noise"):
        coopctl.simulate(plant, ctl, tr, duration=0.1, measurement_noise=0.1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="settling_tolerance"):
        coopctl.simulate(plant, ctl, tr, duration=0.1, settling_tolerance=0.0)
    assert plant.t == 0.0
    # What simulate took before still works, and a Disturbance equals its spelled-out form.
    a = coopctl.simulate(coopctl.Plant(system, START), ctl, tr, duration=0.2, disturbance="paper")
    b = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), tr, duration=0.2, disturbance=D.paper(0.1))
    c = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), tr, duration=0.2, disturbance=0.1)
    np.testing.assert_array_equal(a.tau_applied, b.tau_applied)
    np.testing.assert_array_equal(a.tau_applied, c.tau_applied)
    assert a.config["disturbance"] == "Disturbance.paper(0.1)"


TERMS = """
[trajectory]
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
end = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
duration = 0.2
[simulation]
duration = 0.3
settling_tolerance = 0.0005
[disturbance]
kind = "paper"
amplitude = 0.2
[[disturbance.terms]]
kind = "sinusoid"
amplitude = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
frequency = 3.0
[[disturbance.terms]]
kind = "step"
amplitude = 0.5
at = 0.1
[[disturbance.terms]]
kind = "noise"
std = 0.1
bandwidth = 20.0
seed = 4
[measurement_noise]
position = 1e-5
velocity = 1e-4
seed = 9
[[controllers]]
kind = "pd"
"""


def test_scenario_terms_and_noise_round_trip_and_run(system: coopctl.DualArm) -> None:
    s = scn.loads(TERMS)
    assert s.disturbance == 0.2
    assert [t.kind for t in s.disturbance_terms] == ["sinusoid", "step", "noise"]
    np.testing.assert_allclose(s.disturbance_terms[0].amplitude, 0.1 * np.arange(1, 11), rtol=1e-15)
    assert s.measurement_noise == scn.MeasurementNoiseSpec(position=1e-5, velocity=1e-4, seed=9)
    assert s.settling_tolerance == 5e-4
    assert scn.loads(s.to_toml()) == s
    d = s.build_disturbance()
    assert d == D.paper(0.2) + D.sinusoid(list(s.disturbance_terms[0].amplitude), 3.0) + D.step(0.5, 0.1) + D.noise(0.1, 20.0, seed=4)  # type: ignore[arg-type]
    run = scn.run_scenario(s).runs[0].result
    assert run.outcome == "completed"
    assert run.config["measurement_noise_seed"] == 9 and run.config["settling_tolerance"] == 5e-4
    direct = coopctl.simulate(
        coopctl.Plant(system, START),
        coopctl.Controller.pd(system),
        coopctl.Trajectory.quintic(START, END, 0.2, system=system),
        duration=0.3,
        disturbance=d,
        measurement_noise=coopctl.MeasurementNoise(position=1e-5, velocity=1e-4, seed=9),
    )
    np.testing.assert_array_equal(run.tau_applied, direct.tau_applied)


@pytest.mark.parametrize(
    ("extra", "where"),
    [
        ('[[disturbance.terms]]\nkind = "wind"\n', "[disturbance.terms #1] kind"),
        ('[[disturbance.terms]]\nkind = "sinusoid"\namplitude = 1.0\n', "[disturbance.terms #1] frequency"),
        ('[[disturbance.terms]]\nkind = "sinusoid"\namplitude = 1.0\nfrequency = -1.0\n', "[disturbance.terms #1] frequency"),
        ('[[disturbance.terms]]\nkind = "step"\namplitude = [1.0, 2.0]\nat = 1.0\n', "[disturbance.terms #1] amplitude"),
        ('[[disturbance.terms]]\nkind = "step"\namplitude = 1.0\nat = 1.0\nphase = 0.0\n', "[disturbance.terms #1] phase"),
        ('[[disturbance.terms]]\nkind = "noise"\nstd = 1.0\nbandwidth = 0.0\n', "[disturbance.terms #1] bandwidth"),
        ('[[disturbance.terms]]\nkind = "noise"\nstd = -1.0\nbandwidth = 1.0\n', "[disturbance.terms #1] std"),
        ('[[disturbance.terms]]\nkind = "noise"\nstd = 1.0\nbandwidth = 1.0\nseed = -2\n', "[disturbance.terms #1] seed"),
        ('[[disturbance.terms]]\nkind = "paper"\n[[disturbance.terms]]\nkind = "step"\nat = 1.0\n', "[disturbance.terms #2] amplitude"),
        ("[measurement_noise]\nposition = -1.0\n", "[measurement_noise] position"),
        ("[measurement_noise]\nvelocity = \"x\"\n", "[measurement_noise] velocity"),
        ("[measurement_noise]\nseed = 1.5\n", "[measurement_noise] seed"),
        ("[measurement_noise]\nangle = 1.0\n", "[measurement_noise] angle"),
        ("[simulation]\nsettling_tolerance = 0.0\n", "[simulation] settling_tolerance"),
    ],
)
def test_scenario_disturbance_errors_name_the_key(extra: str, where: str) -> None:
    base = TERMS.split("[simulation]")[0] + '[[controllers]]\nkind = "pd"\n'
    with pytest.raises(scn.ScenarioError) as info:
        scn.loads(base + extra, source="t.toml")
    assert str(info.value).startswith("t.toml: ") and where in str(info.value), str(info.value)


def test_the_diagnostics_figure_draws_one_panel_per_named_series() -> None:
    from types import SimpleNamespace

    from coopctl import plots

    t = np.linspace(0.0, 1.0, 11)
    result = SimpleNamespace(
        t=t, diagnostics=np.stack([t, t**2, np.sin(t), -t], axis=1), diagnostic_names=["a", "b", "c", "V"],
        outcome="completed", failure_time=None,
    )
    fig = plots.diagnostics_figure(SimpleNamespace(result=result, label="x"))  # type: ignore[arg-type]
    titles = [ax.get_title() for ax in fig.axes if ax.axison]
    assert titles == ["a", "b", "c", "V"]
    np.testing.assert_array_equal(fig.axes[3].lines[0].get_ydata(), -t)
