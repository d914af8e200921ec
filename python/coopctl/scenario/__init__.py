"""Scenarios: what to simulate, as dataclasses read from (and written to) TOML.

A scenario states every choice the paper leaves open (DESIGN.md §3.6): the total time
``T``, the initial error, the control rate, the plant step, the disturbance, the
controllers' model uncertainty and the controllers with their gains. ``load(path)``
reads one; ``Scenario.paper()`` is the paper's (``coopctl/scenarios/paper.toml``, the
same file as ``examples/paper.toml``). ``run_scenario`` and ``run_batch`` run them: all
physics is in the compiled core, this module only wires it together.

TOML layout (every key optional except where noted)::

    [scenario]      name, description, system ("paper"), gravity (m/s^2)
    [system]        the plant's system (``SystemSpec``; every key optional, the paper's
                    set-up without it): arm ("paper" | "puma560", or [[system.dh]]
                    rows d, a, alpha, offset (and lower, upper joint limits, on
                    every row or none) with [[system.links]] mass, com (3),
                    inertia (3 principal moments or 3x3) for an arm of your own);
                    arm2, [[system.dh2]], [[system.links2]] the same for robot 2
                    where it differs (then home1, home2 and reference_pose);
                    [system.plate] mass (kg), size (3, m: a uniform cuboid), inertia
                    (3 or 3x3, kg m^2 about the centre of mass); base1, base2 (each
                    robot's base in the world), grasp1, grasp2 (tool frames in the
                    object frame), all poses [x, y, z, roll, pitch, yaw]; home1, home2
                    (branch references, joint vectors); reference_pose (6): see
                    ``coopctl.DualArm``
    [trajectory]    kind ("quintic" | "hold" | "via" | "sampled" | "callable"), start (6,
                    required except for via, whose start is points[0], and sampled with
                    6-wide rows, whose start is xi[0]), end (6, quintic), duration (s,
                    quintic, callable); via: points (m x 6 poses), times (m, s); sampled:
                    t (m, s), xi (m rows: k free coordinates or 6-pose rows); callable:
                    callable = "module:attribute" of f(t), dt (s, default 0.01)
    [initial]       error (6): the plant starts at start + error, at rest
    [simulation]    duration (s, T), plant_step (s), control_period (s), log_period (s),
                    settling_tolerance (m or rad, the band of the settling time),
                    max_log_bytes (bytes the native log of a run may take, default 2 GiB)
    [disturbance]   kind ("none" | "paper"), amplitude: the paper's multiplicative law
    [[disturbance.terms]]  further terms, added to it (see ``DisturbanceSpec``):
                    kind = "paper": amplitude
                    kind = "sinusoid": amplitude (N m, number or one per joint),
                                       frequency (Hz), phase (rad, default 0)
                    kind = "step": amplitude (N m, number or one per joint), at (s)
                    kind = "noise": std (N m, number or one per joint), bandwidth (Hz),
                                    seed (integer, default 0)
    [measurement_noise]  position (m, rad), velocity (m/s, rad/s), seed: white noise on
                    what the controllers measure
    [uncertainty]   payload_mass, payload_inertia, link_mass, link_inertia (factors)
    [[controllers]] kind (required), label, and a [controllers.gains] table of keyword
                    arguments for coopctl.Controller.<kind>(system, **gains); kind =
                    "python" with callable = "module:attribute" runs a controller
                    written in Python (a class gets (system, **gains))
"""

from __future__ import annotations

from coopctl.scenario.rules import (
    CONTROLLER_KINDS, PYTHON_KIND, SYSTEMS, Pose, SYSTEM_JOINTS, ARM_PRESETS,
    TRAJECTORY_KINDS, DISTURBANCE_KINDS, JointValue, EXPECTATIONS, ScenarioError,
)
from coopctl.scenario.spec import (
    TrajectorySpec, DhSpec, LinkSpec, SystemSpec, Uncertainty, DisturbanceSpec,
    MeasurementNoiseSpec, ControllerSpec, Scenario,
)
from coopctl.scenario.reader import load, loads
from coopctl.scenario.modules import load_callable
from coopctl.scenario.run import (
    RunResult, ScenarioResult, available_controllers, check_controllers, build_system,
    build_python_controller, build_controller, build_trajectory, path_pose, run_controller,
    run_scenario, run_batch,
)

# The public classes print and pickle as coopctl.scenario.X, where users import them
# (pickles of earlier versions, made before the package was split, still load).
for _cls in (ScenarioError, TrajectorySpec, DhSpec, LinkSpec, SystemSpec, Uncertainty, DisturbanceSpec,
             MeasurementNoiseSpec, ControllerSpec, Scenario, RunResult, ScenarioResult):
    _cls.__module__ = __name__
del _cls

__all__ = ["CONTROLLER_KINDS", "PYTHON_KIND", "SYSTEMS", "Pose", "SYSTEM_JOINTS", "ARM_PRESETS", "TRAJECTORY_KINDS", "DISTURBANCE_KINDS", "JointValue", "EXPECTATIONS", "ScenarioError", "TrajectorySpec", "DhSpec", "LinkSpec", "SystemSpec", "Uncertainty", "DisturbanceSpec", "MeasurementNoiseSpec", "ControllerSpec", "Scenario", "load", "loads", "load_callable", "RunResult", "ScenarioResult", "available_controllers", "check_controllers", "build_system", "build_python_controller", "build_controller", "build_trajectory", "path_pose", "run_controller", "run_scenario", "run_batch"]
