"""coopctl: two cooperating robot arms carrying one rigid payload.

All physics lives in the compiled core ``coopctl._core``; this package re-exports it
and adds scenarios, the command line and plots.
"""

from coopctl._core import (
    DH,
    Arm,
    BusyError,
    Controller,
    ControllerError,
    ConvergenceError,
    CoopctlError,
    DivergenceError,
    Disturbance,
    DualArm,
    InfeasibleError,
    InternalError,
    JointLimitError,
    Link,
    Measurement,
    MeasurementNoise,
    ObjectModel,
    OrientationError,
    Payload,
    Plant,
    Reference,
    SimResult,
    SingularityError,
    Trajectory,
    UnreachableError,
    UnsupportedError,
    scaled_system,
    simulate,
)

# After the core: the scenario package refers to the names above at call time.
from coopctl.scenario import Scenario, ScenarioError, run_batch, run_scenario

__all__ = [
    "DH",
    "Arm",
    "BusyError",
    "Controller",
    "ControllerError",
    "ConvergenceError",
    "CoopctlError",
    "DivergenceError",
    "Disturbance",
    "DualArm",
    "InfeasibleError",
    "InternalError",
    "JointLimitError",
    "Link",
    "Measurement",
    "MeasurementNoise",
    "ObjectModel",
    "OrientationError",
    "Payload",
    "Plant",
    "Reference",
    "Scenario",
    "ScenarioError",
    "SimResult",
    "SingularityError",
    "Trajectory",
    "UnreachableError",
    "UnsupportedError",
    "run_batch",
    "run_scenario",
    "scaled_system",
    "simulate",
]
