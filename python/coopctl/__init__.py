"""coopctl: two cooperating robot arms carrying one rigid payload.

All physics lives in the compiled core ``coopctl._core``; this package re-exports it
and adds scenarios, the command line and plots.
"""

from coopctl._core import (
    DH,
    Arm,
    Controller,
    ConvergenceError,
    CoopctlError,
    DivergenceError,
    DualArm,
    InfeasibleError,
    JointLimitError,
    Link,
    ObjectModel,
    OrientationError,
    Payload,
    Plant,
    SingularityError,
    UnreachableError,
    UnsupportedError,
)

__all__ = [
    "DH",
    "Arm",
    "Controller",
    "ConvergenceError",
    "CoopctlError",
    "DivergenceError",
    "DualArm",
    "InfeasibleError",
    "JointLimitError",
    "Link",
    "ObjectModel",
    "OrientationError",
    "Payload",
    "Plant",
    "SingularityError",
    "UnreachableError",
    "UnsupportedError",
]
