"""Messages that misled (issue 8, item 8), each fixed where the check knows what the user
wrote: the file, section and key; the argument; the robot and joint."""

from __future__ import annotations

import re

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn

BASE = """
[trajectory]
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
end = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
[[controllers]]
kind = "pd"
"""
X0 = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]


def test_an_initial_error_off_the_free_coordinates_names_the_key_not_nearest() -> None:
    with pytest.raises(scn.ScenarioError) as info:
        scn.loads(BASE + "[initial]\nerror = [0.0, 0.01, 0.0, 0.0, 0.0, 0.0]\n", source="s.toml")
    msg = str(info.value)
    assert msg.startswith("s.toml: [initial] error:"), msg
    assert "moves y" in msg and "free coordinates: x, z, roll, pitch" in msg, msg
    assert "nearest" not in msg, msg
    with pytest.raises(scn.ScenarioError, match=r"s.toml: \[trajectory\] start"):
        scn.loads(BASE.replace("0.12, 0.0, 0.2,", "0.9, 0.0, 0.2,"), source="s.toml")


def test_the_nearest_hint_is_given_only_where_the_option_exists() -> None:
    system = coopctl.DualArm.paper()
    with pytest.raises(coopctl.OrientationError) as info:
        system.joints([0.12, 0.01, 0.2, 0.15, 0.0, 0.0])
    assert "nearest" not in str(info.value)
    arm = coopctl.Arm.paper()
    target = arm.fk(np.array([0.3, -0.6, 1.1, -0.9, 0.4]))
    target[:3, :3] = target[:3, :3] @ np.array([[1, 0, 0], [0, np.cos(0.3), -np.sin(0.3)], [0, np.sin(0.3), np.cos(0.3)]])
    with pytest.raises(coopctl.OrientationError, match="use nearest=True"):
        arm.ik(target)


def test_a_period_that_is_not_a_multiple_names_file_section_and_key() -> None:
    with pytest.raises(scn.ScenarioError) as info:
        scn.loads(BASE + "[simulation]\nplant_step = 0.0005\ncontrol_period = 0.0007\n", source="s.toml")
    assert str(info.value).startswith("s.toml: [simulation] control_period: 0.0007 s must be an integer multiple"), str(info.value)
    # A plant step longer than the default periods blames the plant step.
    with pytest.raises(scn.ScenarioError, match=r"s.toml: \[simulation\] plant_step: the plant step 0.02 s is longer than control_period"):
        scn.loads(BASE + "[simulation]\nplant_step = 0.02\n", source="s.toml")


def test_simulate_blames_the_plant_step_it_was_given() -> None:
    system = coopctl.DualArm.paper()
    path = coopctl.Trajectory.hold(np.asarray(X0)[system.free_indices])
    with pytest.raises(ValueError) as info:
        coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), path, duration=0.1, plant_step=0.02)
    assert str(info.value).startswith("plant_step: 0.02 s is longer than control_period = 0.001 s"), str(info.value)


def test_plant_run_names_a_negative_step_count() -> None:
    plant = coopctl.Plant(coopctl.DualArm.paper(), X0)
    with pytest.raises(ValueError, match=r"^steps: must be a non-negative integer.*, got -5$"):
        plant.run(np.zeros(5), np.zeros(5), 1e-3, -5)
    plant.run(np.zeros(5), np.zeros(5), 1e-3, 0)
    assert plant.t == 0.0


def test_an_unknown_controller_kind_is_unknown_and_lists_the_known_ones() -> None:
    with pytest.raises(scn.ScenarioError) as info:
        scn.ControllerSpec(kind="PD")
    msg = str(info.value)
    assert "unknown controller kind 'PD'" in msg and "did you mean 'pd'" in msg, msg
    assert "pd, computed_torque, robust, adaptive, adaptive_robust, python" in msg, msg
    assert "not available" not in msg


def test_failures_name_the_robot_and_its_joint() -> None:
    system = coopctl.DualArm.paper()
    path = coopctl.Trajectory.hold(np.asarray(X0)[system.free_indices])

    def kick(t: float, m: coopctl.Measurement, r: coopctl.Reference) -> tuple[np.ndarray, np.ndarray]:
        return np.zeros(5), np.array([0.0, 0.0, 0.0, 0.0, 200.0])

    res = coopctl.simulate(coopctl.Plant(system, X0), kick, path, duration=1.0)
    assert res.outcome == "failed"
    assert re.search(r"robot[12] joint [1-5] moves at", str(res.error)), res.error


def test_a_step_that_overflows_the_state_says_so_and_names_dt() -> None:
    """An RK4 step of 1e300 s overflows its stages' angles: the message names dt, not a
    'mass matrix not positive definite' of the NaN angles; the state is kept."""
    plant = coopctl.Plant(coopctl.DualArm.paper(), X0)
    q0 = np.concatenate([plant.state["q1"], plant.state["q2"]])
    with pytest.raises(coopctl.DivergenceError, match=r"the plant step: an RK4 step of 1e300 s overflowed the state: robot[12] joint [1-5]'s (angle|rate) is not finite at stage [234] of 4"):
        plant.step(np.zeros(5), np.zeros(5), 1e300)
    # A step long enough to leave the manifold far behind, not to overflow: the
    # projection's failure says which step left it there.
    with pytest.raises(coopctl.DivergenceError, match=r"manifold projection did not converge.*, after an RK4 step of 100 s"):
        plant.step(np.zeros(5), np.zeros(5), 100.0)
    assert np.array_equal(np.concatenate([plant.state["q1"], plant.state["q2"]]), q0) and plant.t == 0.0


def test_a_plate_too_heavy_for_double_precision_is_not_blamed_on_a_singular_arm() -> None:
    """A 1e20 kg plate on 1 kg links makes Phi M^-1 Phi^T singular in floating point at
    a regular configuration (the grasp Jacobian's singular values say it is regular):
    the message says the masses, not a singular configuration."""
    plant = coopctl.Plant(coopctl.DualArm.paper(plate_mass=1e20), X0)
    with pytest.raises(coopctl.DivergenceError, match=r"infeasible plant dynamics: the grasp constraints' Phi M\^-1 Phi\^T is not positive definite in double precision at a regular configuration .*masses are too far apart \(from [0-9.e]+ kg to 1e20 kg, the plate's 1e20 kg\)"):
        plant.step(np.zeros(5), np.zeros(5), 1e-3)
