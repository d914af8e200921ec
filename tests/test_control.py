"""The control laws from Python: constructors, a short closed loop on the exact plant,
and gain validation. The laws' own properties (closed-form error dynamics, Lyapunov
balance, the paper law's breakdown at 1 kHz) are tested in Rust beside each law."""

from __future__ import annotations

import math

import numpy as np
import pytest

import coopctl
from conftest import error_text

PAPER_INITIAL_POSE = np.array([0.12, 0.0, 0.2, 0.15, 0.0, 0.0])
LAWS = ["pd", "computed_torque", "robust", "adaptive", "adaptive_robust"]


@pytest.fixture(scope="module")
def system() -> coopctl.DualArm:
    return coopctl.DualArm.paper()


def uncertain(system: coopctl.DualArm) -> coopctl.DualArm:
    """The controller's belief: payload mass x2 (the arms as the plant)."""
    p = system.payload
    return coopctl.DualArm(
        arms=system.arms,
        payload=coopctl.Payload(mass=2.0 * p.mass, com=p.com, inertia=p.inertia),
        grasps=system.grasps,
        home=([0.0, -1.3, -2.5, 2.2, 0.0], [0.0, -1.6, 2.3, -2.2, 0.0]),
        reference_pose=system.reference_pose,
    )


def build(name: str, model: coopctl.DualArm) -> coopctl.Controller:
    if name == "adaptive_robust":
        # The paper's law as printed is not stable when sampled at 1 kHz for long
        # (DESIGN.md §3.9); the sampled preset is.
        return coopctl.Controller.adaptive_robust(model, preset="sampled")
    return getattr(coopctl.Controller, name)(model)


def regulate(law: coopctl.Controller, system: coopctl.DualArm, seconds: float) -> tuple[float, float]:
    """Holds the paper's initial pose from a start 1 cm / 0.03 rad off; returns the
    initial and final error norms on the free coordinates."""
    free = system.free_indices
    start = PAPER_INITIAL_POSE.copy()
    start[[0, 2, 3, 4]] += [0.01, -0.01, 0.03, -0.02]
    plant = coopctl.Plant(system, start)
    xi_d = PAPER_INITIAL_POSE[free]
    zero = np.zeros(len(free))
    dt = 1e-3

    def error() -> float:
        return float(np.linalg.norm(plant.state["x0"][free] - xi_d))

    e0 = error()
    for _ in range(int(round(seconds / dt))):
        tau1, tau2 = law.compute(plant, xi_d, zero, zero, dt)
        plant.step(tau1, tau2, dt)
    return e0, error()


def test_registry_names_every_law(system: coopctl.DualArm) -> None:
    assert coopctl.Controller.kinds() == LAWS
    for name in LAWS:
        assert coopctl.Controller.from_name(system, name).name == name
    with pytest.raises(ValueError, match="unknown law"):
        coopctl.Controller.from_name(system, "lqr")


@pytest.mark.parametrize("name", LAWS)
def test_each_law_reduces_the_error_in_a_short_closed_loop(name: str, system: coopctl.DualArm) -> None:
    law = build(name, uncertain(system))
    assert law.name == name
    e0, e1 = regulate(law, system, 1.0)
    # The passivity loops decay at ~10/s (A) and the PD-like ones at 10 rad/s: after
    # 1 s an exact loop is at e^-10; the model error leaves a sag of order 1e-4.
    assert e1 < 0.05 * e0, f"{name}: error {e0:.3e} -> {e1:.3e}"
    assert np.all(np.isfinite(law.tau_bar)) and law.tau_bar.shape == (4,)


def test_estimates_have_the_documented_layout(system: coopctl.DualArm) -> None:
    assert coopctl.Controller.pd(system).estimates.shape == (0,)
    ad = coopctl.Controller.adaptive(system)
    assert ad.estimates.shape == (110,)
    np.testing.assert_array_equal(ad.estimates, system.parameters())
    ar = coopctl.Controller.adaptive_robust(system, theta0=[1.0, 2.0, 3.0], eps0=0.5)
    np.testing.assert_array_equal(ar.estimates, [1.0, 2.0, 3.0, 0.5])


def test_adaptive_robust_bounds_only_grow(system: coopctl.DualArm) -> None:
    law = coopctl.Controller.adaptive_robust(system, preset="sampled")
    plant = coopctl.Plant(system, PAPER_INITIAL_POSE + [0.005, 0, 0, 0, 0, 0])
    free = system.free_indices
    xi_d, zero = PAPER_INITIAL_POSE[free], np.zeros(4)
    prev = law.estimates.copy()
    for _ in range(200):
        tau1, tau2 = law.compute(plant, xi_d, zero, zero, 1e-3)
        est = law.estimates
        assert np.all(est[:3] >= prev[:3]) and est[3] <= prev[3]
        prev = est.copy()
        plant.step(tau1, tau2, 1e-3)
    assert prev[0] > 0.0


def test_the_leak_is_integrated_exactly_and_keeps_the_bounds_positive(system: coopctl.DualArm) -> None:
    # theta_dot = g - r theta with the growth g held over the sample has the closed form
    # theta0 e^(-r dt) + g (1 - e^(-r dt)) / r; g is read off a law without the leak
    # (theta0 + dt g) at the same state, which does not depend on theta.
    plant = coopctl.Plant(system, PAPER_INITIAL_POSE + [0.004, 0, -0.003, 0.01, 0.02, 0])
    xi_d, zero = PAPER_INITIAL_POSE[system.free_indices], np.zeros(4)
    theta0, dt = np.array([5.0, 1.0, 1.0]), 1e-3
    growth_law = coopctl.Controller.adaptive_robust(system, preset="sampled", theta0=theta0)
    growth_law.compute(plant, xi_d, zero, zero, dt)
    g = (growth_law.estimates[:3] - theta0) / dt
    assert np.all(g > 0)
    for r in (1.0, 500.0, 2500.0, 1e5):  # r dt from 1e-3 to 100: Euler flips sign past 1
        law = coopctl.Controller.adaptive_robust(system, preset="sampled", theta0=theta0, modification="sigma", sigma_mod=r)
        law.compute(plant, xi_d, zero, zero, dt)
        decay = math.exp(-r * dt)
        np.testing.assert_allclose(law.estimates[:3], theta0 * decay + g * (1 - decay) / r, rtol=1e-12)
        assert np.all(law.estimates[:3] > 0)


def test_a_strong_leak_does_not_turn_the_robust_term_around(system: coopctl.DualArm) -> None:
    path = coopctl.Trajectory.quintic(PAPER_INITIAL_POSE, [0.15, 0, 0.1, 0.3, 0.1, 0], 3.0, system=system)
    law = coopctl.Controller.adaptive_robust(system, preset="sampled", modification="sigma", sigma_mod=2500.0)
    r = coopctl.simulate(coopctl.Plant(system, PAPER_INITIAL_POSE + [0.005, 0, -0.005, 0.02, 0.02, 0]), law, path,
                         duration=1.0, log_period=1e-3, disturbance="paper")
    assert r.outcome == "completed", r.error
    assert np.all(r.estimates[:, :3] >= 0)
    assert np.all(r.diagnostics[:, r.diagnostic_names.index("robust_gain")] >= 0)


@pytest.mark.parametrize(
    ("ctor", "kwargs", "gain"),
    [
        ("computed_torque", {"kp": -1.0}, "kp"),
        ("computed_torque", {"kd": [1.0, 2.0]}, "kd"),
        ("robust", {"eta": math.nan}, "eta"),
        ("robust", {"eps": 0.0}, "eps"),
        ("robust", {"a": [10.0, 10.0, -1.0, 10.0]}, "a"),
        ("robust", {"term": "huge"}, "term"),
        ("robust", {"weighting": "mass"}, "weighting"),
        ("adaptive", {"gamma": -2.0}, "gamma"),
        ("adaptive", {"gamma": np.ones(5)}, "gamma"),
        ("adaptive", {"kd": [1.0, math.nan, 1.0, 1.0]}, "kd"),
        ("adaptive_robust", {"gamma": [1.0, -1.0, 1.0]}, "gamma"),
        ("adaptive_robust", {"eps_min": 5.0}, "eps_min"),
        ("adaptive_robust", {"modification": "sigma"}, "sigma_mod"),
        ("adaptive_robust", {"sigma_mod": -1.0}, "sigma_mod"),
        ("adaptive_robust", {"theta_max": [1.0, 1.0]}, "theta_max"),
        ("adaptive_robust", {"preset": "best"}, "preset"),
    ],
)
def test_bad_gains_raise_value_error_naming_the_gain(
    ctor: str, kwargs: dict[str, object], gain: str, system: coopctl.DualArm
) -> None:
    with pytest.raises(ValueError) as info:
        getattr(coopctl.Controller, ctor)(system, **kwargs)
    assert error_text(info.value).startswith(gain), error_text(info.value)


def test_wrong_length_reference_and_bad_period_raise(system: coopctl.DualArm) -> None:
    law = coopctl.Controller.adaptive(system)
    plant = coopctl.Plant(system, PAPER_INITIAL_POSE)
    with pytest.raises(ValueError, match="xi_d"):
        law.compute(plant, [0.1, 0.2], np.zeros(4), np.zeros(4), 1e-3)
    with pytest.raises(ValueError, match="dt"):
        law.compute(plant, PAPER_INITIAL_POSE[[0, 2, 3, 4]], np.zeros(4), np.zeros(4), -1e-3)


def test_an_update_that_overflows_the_estimates_is_refused_and_they_are_kept() -> None:
    """Gains far too large for the errors overflowed an adaptive law's estimates while
    compute returned finite torques: the NaN stayed in the law and the next sample failed
    blaming an internal rho[10]; the adaptive-robust laws kept inf. Now the sample
    raises naming the gains and the estimates are what they were before it. (The discrete
    law's gain cap kappa/dt bounds its growth; it checks the same way.)"""
    s = coopctl.DualArm.paper()
    x0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])
    plant = coopctl.Plant(s, x0 + [0.004, 0, -0.003, 0.01, 0.005, 0], velocity=[0.01, 0, 0.02, 0.03, 0.01, 0])
    xi, z = x0[s.free_indices], np.zeros(4)
    for law, dt, name in (
        (coopctl.Controller.adaptive(s, a=1e160), 1e-3, r"adaptive law's update at this sample makes rho_hat\[\d+\] = (NaN|-?inf)"),
        (coopctl.Controller.adaptive_robust(s, gamma=[1e90, 1e90, 1e90]), 1e250, r"adaptive-robust law's update at this sample makes \[theta_hat; eps\]\[\d\] = (NaN|-?inf)"),
    ):
        before = law.estimates.copy()
        with pytest.raises(ValueError, match=r"^gains: the " + name):
            law.compute(plant, xi, z, z, dt)
        np.testing.assert_array_equal(law.estimates, before)
        assert np.all(np.isfinite(law.estimates))
    # A run with such a law fails as diverged at its first sample, naming the gains.
    r = coopctl.simulate(coopctl.Plant(s, x0 + [0.004, 0, -0.003, 0.01, 0.005, 0]), coopctl.Controller.adaptive(s, a=1e160),
                         coopctl.Trajectory.hold(xi), duration=0.1)
    assert r.outcome == "failed" and r.failure_time == 0.0 and "gains: the adaptive law's update" in r.error
