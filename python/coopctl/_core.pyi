"""Typed stubs of the compiled core ``coopctl._core`` (checked by mypy.stubtest).

Every section that adds a public name to the module also appends it to ``__all__``
(``__all__ += ["Name"]``): pyo3 lists each added class in the runtime ``__all__`` and
stubtest compares the two. pyo3 classes cannot be subclassed, hence ``@final``.
"""

from typing import Sequence, final

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

# Stub-only alias (allowlisted for stubtest in scripts/stubtest-allowlist.txt).
F64Array = npt.NDArray[np.float64]

__all__ = [
    "CoopctlError",
    "UnreachableError",
    "OrientationError",
    "JointLimitError",
    "ConvergenceError",
    "SingularityError",
    "InfeasibleError",
    "UnsupportedError",
    "DivergenceError",
    "DH",
    "Link",
    "Arm",
]

class CoopctlError(Exception): ...
class UnreachableError(CoopctlError): ...
class OrientationError(CoopctlError): ...
class JointLimitError(CoopctlError): ...
class ConvergenceError(CoopctlError): ...
class SingularityError(CoopctlError): ...
class InfeasibleError(CoopctlError): ...
class UnsupportedError(CoopctlError): ...
class DivergenceError(CoopctlError): ...

@final
class DH:
    d: float
    a: float
    alpha: float
    offset: float
    def __new__(cls, *, d: float, a: float, alpha: float, offset: float = 0.0) -> DH: ...

@final
class Link:
    def __new__(cls, *, mass: float, com: ArrayLike, inertia: ArrayLike) -> Link: ...
    @property
    def mass(self) -> float: ...
    @property
    def com(self) -> F64Array: ...
    @property
    def inertia(self) -> F64Array: ...

@final
class Arm:
    def __new__(
        cls,
        *,
        dh: Sequence[DH],
        links: Sequence[Link],
        base: ArrayLike | None = None,
        limits: Sequence[tuple[float, float]] | None = None,
        name: str = ...,  # "arm"
    ) -> Arm: ...
    @staticmethod
    def paper() -> Arm: ...
    @staticmethod
    def puma560() -> Arm: ...
    def with_base(self, base: ArrayLike) -> Arm: ...
    @property
    def name(self) -> str: ...
    @property
    def dof(self) -> int: ...
    @property
    def base(self) -> F64Array: ...
    @property
    def dh(self) -> list[DH]: ...
    @property
    def links(self) -> list[Link]: ...
    @property
    def limits(self) -> list[tuple[float, float]] | None: ...
    def fk(self, q: ArrayLike) -> F64Array: ...
    def frames(self, q: ArrayLike) -> F64Array: ...
    def jacobian(self, q: ArrayLike) -> F64Array: ...
    def jacobian_dot_qd(self, q: ArrayLike, qd: ArrayLike) -> F64Array: ...
    # --- ik (rust/python/ik.rs) ---
    # --- end ik ---
    # --- dynamics (rust/python/dynamics.rs) ---
    # --- end dynamics ---

# --- payload (rust/python/payload.rs) ---
# --- end payload ---

# --- closed chain (rust/python/dual.rs) ---
# --- end closed chain ---
