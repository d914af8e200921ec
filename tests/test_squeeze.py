"""Squeeze regulation (beyond the paper, DESIGN.md §3.11): a controller holds a target
squeeze force with null-space torques, checked against the plant's own grasp wrenches."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parents[1]
X0 = [0.12, 0, 0.2, 0.15, 0, 0]


def test_the_plant_sees_the_target_squeeze_and_the_same_motion():
    system = coopctl.DualArm.paper()
    plant = coopctl.Plant(system, X0, [0.02, 0, -0.01, 0.1, 0.05, 0])
    free, held = coopctl.Controller.pd(system), coopctl.Controller.pd(system)
    held.set_squeeze(6.0)
    xi_d, zero = np.array([0.123, 0.203, 0.153, 0.003]), np.zeros(4)
    for _ in range(100):
        t_free = np.concatenate(free.compute(plant, xi_d, zero, zero, 1e-3))
        t_held = np.concatenate(held.compute(plant, xi_d, zero, zero, 1e-3))
        s_held, _ = plant.internal_wrench(t_held[:5], t_held[5:])
        assert s_held == pytest.approx(6.0, abs=1e-8)
        np.testing.assert_allclose(
            plant.object_acceleration(t_held[:5], t_held[5:]), plant.object_acceleration(t_free[:5], t_free[5:]), atol=1e-8
        )
        plant.step(t_held[:5], t_held[5:], 1e-3)
    s_free, _ = plant.internal_wrench(t_free[:5], t_free[5:])
    assert abs(s_free - 6.0) > 0.5  # without regulation the squeeze is elsewhere
    held.set_squeeze(None)  # back to the paper's minimum norm
    t_back = np.concatenate(held.compute(plant, xi_d, zero, zero, 1e-3))
    np.testing.assert_allclose(t_back, np.concatenate(free.compute(plant, xi_d, zero, zero, 1e-3)), atol=1e-12)
    with pytest.raises(ValueError, match="squeeze"):
        held.set_squeeze(float("nan"))


def test_a_scenario_can_ask_for_a_squeeze(tmp_path):
    base = scn.load(ROOT / "examples" / "pd_quick.toml")
    spec = scn.ControllerSpec(kind="pd", label="pd-squeeze", squeeze=5.0)
    s = dataclasses.replace(base, duration=0.3, uncertainty=scn.Uncertainty(), controllers=(spec,))
    path = tmp_path / "s.toml"
    path.write_text(s.to_toml())
    again = scn.load(path)
    assert again.controllers[0].squeeze == 5.0
    run = scn.run_scenario(again).runs[0]
    assert run.result.outcome == "completed"
    # With the exact model the logged squeeze is the target (the disturbance scales the
    # applied torques, and with them the squeeze, by 1 + 0.1 sin(pi t / T)).
    sq = run.result.squeeze
    t = run.result.t
    scale = 1 + 0.1 * np.sin(np.pi * t / 0.3)
    np.testing.assert_allclose(sq[1:] / scale[1:], 5.0, rtol=0.05)
    bad = path.read_text().replace("squeeze = 5.0", 'squeeze = "tight"')
    path.write_text(bad)
    with pytest.raises(scn.ScenarioError, match="squeeze"):
        scn.load(path)
