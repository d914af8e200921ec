"""The adaptive-robust law's preset "discrete" from Python: options, diagnostics, and
its run on the paper scenario against the printed law (issue 7)."""

import numpy as np
import pytest

import coopctl

X0 = [0.12, 0, 0.2, 0.15, 0, 0]


@pytest.fixture(scope="module")
def system():
    return coopctl.DualArm.paper()


def test_options_of_the_printed_law_are_refused_by_discrete(system):
    for kw in ({"eps_min": 0.1}, {"modification": "sigma", "sigma_mod": 1.0}, {"weighting": "inertia"},
               {"theta_max": 10.0}, {"gravity_feedforward": True}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            coopctl.Controller.adaptive_robust(system, preset="discrete", **kw)
    with pytest.raises(ValueError, match="kappa"):
        coopctl.Controller.adaptive_robust(system, kappa=0.5)
    with pytest.raises(ValueError, match="kappa"):
        coopctl.Controller.adaptive_robust(system, preset="discrete", kappa=2.0)
    with pytest.raises(TypeError, match="kd"):
        coopctl.Controller.adaptive_robust(system, preset="discrete", kd=[1, 2, 3, 4])
    with pytest.raises(ValueError, match="discrete"):
        coopctl.Controller.adaptive_robust(system, preset="nope")


def test_diagnostics_are_named_and_follow_the_law(system):
    law = coopctl.Controller.adaptive_robust(system, preset="discrete")
    assert law.name == "adaptive_robust"
    assert law.diagnostics.size == 0 or np.all(law.diagnostics == 0)
    names = law.diagnostic_names
    assert names[:4] == ["sigma_0", "sigma_1", "sigma_2", "sigma_3"]
    assert {"eta_hat", "accel_gain", "accel_gain_limit", "eps", "V_sigma", "V_eps"} <= set(names)
    plant = coopctl.Plant(system, [0.125, 0, 0.195, 0.17, 0.01, 0])
    xi_d, zero = np.array([0.12, 0.2, 0.15, 0.0]), np.zeros(4)
    dt = 1e-3
    for _ in range(50):
        tau1, tau2 = law.compute(plant, xi_d, zero, zero, dt)
        plant.step(tau1, tau2, dt)
    d = dict(zip(names, law.diagnostics))
    s = plant.state
    xi, xi_dot = s["x0"][[0, 2, 3, 4]], s["x0_dot"][[0, 2, 3, 4]]
    # sigma is x_tilde_dot + A x_tilde with A = 10/s, measured before the last step.
    assert d["accel_gain"] <= d["accel_gain_limit"] == pytest.approx(0.5 / dt)
    assert d["V_sigma"] >= 0.0
    est = law.estimates
    assert est.shape == (8,) and np.all(est[:3] >= 0.0)
    assert np.isfinite(xi).all() and np.isfinite(xi_dot).all()


def test_discrete_tracks_where_the_printed_law_fails(system):
    start, end = X0, [0.15, 0, 0.1, 0.3, 0.1, 0]
    path = coopctl.Trajectory.quintic(start, end, 2.0, system=system)
    belief = coopctl.scaled_system(system, payload_mass=0.8, link_mass=0.9)
    x_start = np.array(start) + [0.005, 0, -0.005, 0.02, -0.02, 0]
    out = {}
    for preset in ("paper", "discrete"):
        law = coopctl.Controller.adaptive_robust(belief, preset=preset)
        res = coopctl.simulate(coopctl.Plant(system, x_start), law, path, duration=4.0, plant_step=1e-3,
                               control_period=1e-3, disturbance="paper")
        out[preset] = res
    assert out["paper"].outcome == "failed"
    d = out["discrete"]
    assert d.outcome == "completed"
    # Hold phase (after 2 s): sub-micrometre in x and z from a 5 mm start.
    err = np.abs(d.xi - d.xi_d)[d.t >= 3.5]
    assert err.max() < 1e-5, err.max(axis=0)


def test_a_gain_the_control_period_cannot_carry_is_refused_before_the_run(system):
    # k_D = 20/s against kappa/dt = 0.5/0.05 = 10/s: compute refuses it at every sample,
    # so simulate refuses the set-up (ValueError) and leaves the plant where it was.
    law = coopctl.Controller.adaptive_robust(system, preset="discrete")
    assert law.gains["kd"] == 20.0 and law.gains["kappa"] == 0.5
    start = [0.125, 0, 0.19, 0.2, 0.04, 0]
    plant = coopctl.Plant(system, start)
    hold = coopctl.Trajectory.hold([0.125, 0.19, 0.2, 0.04])
    with pytest.raises(ValueError, match=r"kd: .*sampled limit kappa/dt = 10/s at the control period 0.05 s"):
        coopctl.simulate(plant, law, hold, duration=0.2, control_period=0.05)
    assert plant.state["t"] == 0.0
    # Just inside the limit (dt = 0.02 s: 25/s) the same law runs.
    r = coopctl.simulate(plant, law, hold, duration=0.2, control_period=0.02)
    assert r.outcome == "completed", r.error
