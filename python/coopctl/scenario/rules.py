"""The scenario's rules: its error type, its constants, and the checks every field
obeys, shared by the TOML reader and the dataclasses (one home each)."""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from coopctl._core import MAX_GRAVITY as _MAX_GRAVITY
from coopctl._core import Controller as _Controller
from coopctl._core import CoopctlError as _CoopctlError


#: Controller kinds a scenario may name (the constructors of ``coopctl.Controller``): the
#: core's list, ``Controller.kinds()``, its one home.
CONTROLLER_KINDS = tuple(_Controller.kinds())
#: The kind of a controller written in Python: ``callable = "module:attribute"`` names it.
PYTHON_KIND = "python"
SYSTEMS = ("paper",)
Pose = tuple[float, float, float, float, float, float]


#: Joint torques N of each system (per-joint disturbance amplitudes have 1 or N values).
SYSTEM_JOINTS = {"paper": 10}
#: Arm presets of ``[system] arm`` (``DualArm.paper(arm=...)``) and their joint counts.
ARM_PRESETS = {"paper": 5, "puma560": 6}
#: ``[trajectory]`` kinds.
TRAJECTORY_KINDS = ("quintic", "hold", "via", "sampled", "callable")
#: Kinds of ``[[disturbance.terms]]`` and their keys: (required, optional with default).
DISTURBANCE_KINDS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "paper": ((), {"amplitude": 0.1}),
    "sinusoid": (("amplitude", "frequency"), {"phase": 0.0}),
    "step": (("amplitude", "at"), {}),
    "noise": (("std", "bandwidth"), {"seed": 0}),
}
JointValue = float | tuple[float, ...]


#: What a scenario may expect of a run: to complete, or to fail (a law shown breaking).
EXPECTATIONS = ("completes", "fails")


def _file_key(label: str) -> str:
    """The file-name form of a label (as plots._slug makes it): case and punctuation
    folded, so two labels with one key would overwrite each other's files."""
    return "".join(c if c.isalnum() else "-" for c in label).strip("-").lower() or "run"


class ScenarioError(_CoopctlError, ValueError):
    """A scenario file or value that is invalid; the message names the key. Both a
    ``coopctl.CoopctlError`` and a ``ValueError``."""


class _Invalid(Exception):
    """A value breaking one of the rules below: ``reason``, at ``at`` (an index suffix
    such as ``"[2]"``); ``type_error`` for a value of the wrong type. The TOML reader
    turns it into a ``ScenarioError`` naming file, section and key; the dataclasses'
    ``__post_init__`` into a ``TypeError`` or ``ScenarioError`` naming the field."""

    def __init__(self, reason: str, at: str = "", type_error: bool = False) -> None:
        super().__init__(reason)
        self.reason, self.at, self.type_error = reason, at, type_error


def _finite(x: Any) -> bool:
    """``math.isfinite``, False for an int too large for a float (not an OverflowError)."""
    try:
        return math.isfinite(x)
    except OverflowError:
        return False


def _rule_number(v: Any) -> float:
    """A finite real number (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        raise _Invalid(f"must be a number, got {v!r}", type_error=True)
    if not _finite(v):
        raise _Invalid(f"must be finite, got {v!r}")
    return float(v)


def _rule_positive(v: Any) -> float:
    x = _rule_number(v)
    if x <= 0.0:
        raise _Invalid(f"must be positive, got {x!r}")
    return x


def _rule_gravity(v: Any) -> float:
    """The magnitude of g along world -z (a signed -9.81 would turn the world upside down)."""
    x = _rule_number(v)
    if not 0.0 <= x <= _MAX_GRAVITY:
        raise _Invalid(f"is the magnitude of g along world -z in m/s^2 (9.81 on Earth), from 0 to {_MAX_GRAVITY:g}, got {x!r}")
    return x


def _rule_byte_count(v: Any) -> int:
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise _Invalid(f"must be a positive number of bytes, got {v!r}", type_error=True)
    n = int(v)
    if not 0 < n < 2**63:
        raise _Invalid(f"must be a positive number of bytes, got {v!r}")
    return n


def _rule_string(v: Any) -> str:
    if not isinstance(v, str):
        raise _Invalid(f"must be a string, got {v!r}", type_error=True)
    return v


def _number_list(v: Any, what: str, n: int | None) -> tuple[float, ...]:
    """``v`` (a list, tuple or 1-D array) as a tuple of floats: ``n`` entries if given,
    else one or more, each a finite real number (not a bool); ``what`` is the message for
    the wrong container or length, an entry's error names its index."""
    if isinstance(v, np.ndarray):
        if v.ndim != 1:
            raise _Invalid(what)
        v = v.tolist()
    if not isinstance(v, (list, tuple)):
        raise _Invalid(what, type_error=True)
    if (n is not None and len(v) != n) or not v:
        raise _Invalid(what)
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            raise _Invalid(f"must be a finite number, got {x!r}", at=f"[{i}]", type_error=True)
        if not _finite(x):
            raise _Invalid(f"must be a finite number, got {x!r}", at=f"[{i}]")
        out.append(float(x))
    return tuple(out)


def _rule_pose(v: Any) -> Pose:
    """6 finite numbers [x, y, z, roll, pitch, yaw] (a list, tuple or 1-D array)."""
    return _number_list(v, f"must be a list of 6 numbers [x, y, z, roll, pitch, yaw], got {v!r}", 6)  # type: ignore[return-value]


def _rule_numbers(n: int | None = None) -> Callable[[Any], tuple[float, ...]]:
    """A list (tuple, 1-D array) of finite numbers, ``n`` of them if given (else one or
    more), stored as a tuple of floats."""

    def rule(v: Any) -> tuple[float, ...]:
        return _number_list(v, f"must be a list of {n or 'one or more'} numbers, got {v!r}", n)

    return rule


def _rule_rows(width: int | None = None) -> Callable[[Any], tuple[tuple[float, ...], ...]]:
    """One or more equally long rows of finite numbers (``width`` wide if given, else as
    wide as the first), stored as tuples of floats."""

    def rule(v: Any) -> tuple[tuple[float, ...], ...]:
        if isinstance(v, np.ndarray):
            v = v.tolist() if v.ndim == 2 else [v.tolist()] if v.ndim == 1 else v
        if not isinstance(v, (list, tuple)) or not v or not all(isinstance(r, (list, tuple, np.ndarray)) for r in v):
            raise _Invalid(f"must be a list of rows (lists of numbers), got {v!r}", type_error=not isinstance(v, (list, tuple)))
        row = _rule_numbers(width or len(v[0]))
        out = []
        for i, r in enumerate(v):
            try:
                out.append(row(r))
            except _Invalid as exc:
                raise _Invalid(exc.reason, at=f"[{i}]{exc.at}", type_error=exc.type_error) from None
        return tuple(out)

    return rule


def _rule_inertia(v: Any) -> tuple[tuple[float, float, float], ...]:
    """3 principal moments or a 3x3 matrix (kg m^2), stored as rows of 3x3."""
    rows = v.tolist() if isinstance(v, np.ndarray) else v
    if isinstance(rows, (list, tuple)) and len(rows) == 3:
        if all(not isinstance(x, (list, tuple)) for x in rows):
            d = _rule_numbers(3)(rows)
            return ((d[0], 0.0, 0.0), (0.0, d[1], 0.0), (0.0, 0.0, d[2]))
        return _rule_rows(3)(rows)  # type: ignore[return-value]
    raise _Invalid(f"must be 3 principal moments or a 3x3 matrix (kg m^2), got {v!r}", type_error=not isinstance(rows, (list, tuple)))


def _rule_nonnegative(unit: str = "") -> Callable[[Any], float]:
    """A finite number >= 0 (``unit`` for the message)."""

    def rule(v: Any) -> float:
        x = _rule_number(v)
        if x < 0.0:
            raise _Invalid(f"must be >= 0{' ' + unit if unit else ''}, got {x!r}")
        return x

    return rule


def _rule_seed(v: Any) -> int:
    """A random seed: an integer (a numpy one too) in [0, 2**64)."""
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise _Invalid(f"must be an integer seed in [0, 2**64), got {v!r}", type_error=True)
    if not 0 <= int(v) < 2**64:
        raise _Invalid(f"must be an integer seed in [0, 2**64), got {v!r}")
    return int(v)


def _rule_joint_values(unit: str | None = None) -> Callable[[Any], JointValue]:
    """One number for every joint torque or a list of them (one per joint: how many is
    ``_joint_count_problem``'s rule, which knows the system); ``unit`` given: each >= 0."""

    def rule(v: Any) -> JointValue:
        if isinstance(v, (list, tuple, np.ndarray)):
            values = _rule_numbers()(v)
        else:
            values = (_rule_number(v),)
        if unit is not None:
            for i, x in enumerate(values):
                if x < 0.0:
                    raise _Invalid(f"must be >= 0 {unit}, got {x!r}", at=f"[{i}]" if isinstance(v, (list, tuple, np.ndarray)) else "")
        return values if isinstance(v, (list, tuple, np.ndarray)) else values[0]

    return rule


def _joint_count_problem(v: JointValue, joints: int) -> str | None:
    """Per-joint values come one for all or one per joint torque of the system."""
    if isinstance(v, tuple) and len(v) not in (1, joints):
        return f"must be one number or {joints} (one per joint torque), got {len(v)} values"
    return None


def _rule_target(v: Any) -> str:
    """``"module:attribute"`` naming a Python object (``load_callable``)."""
    if not isinstance(v, str):
        raise _Invalid(f'must be a string "module:attribute", got {type(v).__name__} {v!r}', type_error=True)
    module, _, attr = v.partition(":")
    if not module or not attr:
        raise _Invalid(f'must be "module:attribute" (a module and an attribute of it), got {v!r}')
    return v


def _rule_label(v: Any) -> str:
    """A controller's label: it names the run's figures and npz keys."""
    label = _rule_string(v)
    if not any(ch.isalnum() for ch in label):
        # An empty label would silently become the kind, and name the files so.
        raise _Invalid(f"must name the run (its figures and npz keys), got {label!r}; leave it out to use the kind")
    return label


def _rule_squeeze(v: Any) -> float:
    """A controller's target squeeze force (N): ``_rule_number``, its unit named."""
    try:
        return _rule_number(v)
    except _Invalid as exc:
        raise _Invalid(f"must be a finite number of N, got {v!r}", type_error=exc.type_error) from None


def _rule_gains(v: Any) -> dict[str, Any]:
    """A controller's gains: keyword arguments (identifiers) with values a TOML file can
    hold, a number, a string, a bool or a list of numbers (numpy ones as Python's)."""
    if not isinstance(v, Mapping):
        raise _Invalid(f"must be a table (mapping) of keyword arguments, got {type(v).__name__} {v!r}", type_error=True)
    out = {}
    for k, gv in v.items():
        if not isinstance(k, str) or not k.isidentifier():
            raise _Invalid(f"must be keyword arguments (identifiers), got the key {k!r}", type_error=not isinstance(k, str))
        gv = _plain(gv)
        ok = isinstance(gv, (int, float, str, bool)) or (
            isinstance(gv, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in gv)
        )
        if not ok:
            raise _Invalid(f"must be a number, a string, a bool or a list of numbers, got {gv!r}", at=f".{k}", type_error=True)
        out[k] = gv
    return out


def _controller_keys_problem(kind: str, has_callable: bool, has_squeeze: bool) -> tuple[str, str] | None:
    """The keys a controller of ``kind`` may not have: ``callable`` is the Python kind's
    only, ``squeeze`` the built-in laws'. The key at fault and why, or None."""
    if kind != PYTHON_KIND and has_callable:
        return "callable", f'is a key of kind = "python" only (this entry is {kind!r})'
    if kind == PYTHON_KIND and has_squeeze:
        return "squeeze", "applies to the built-in laws only"
    return None


def _check_fields(owner: object, rules: Mapping[str, Callable[[Any], Any]], optional: Sequence[str] = ()) -> None:
    """Applies ``rules`` to the fields of a frozen dataclass ``owner`` (``None`` allowed
    for those in ``optional``), storing the normalised values; a broken rule raises a
    ``TypeError`` or a ``ScenarioError`` (a ``ValueError``) naming the class and field."""
    cls = type(owner).__name__
    for name, rule in rules.items():
        v = getattr(owner, name)
        if v is None and name in optional:
            continue
        try:
            object.__setattr__(owner, name, rule(v))
        except _Invalid as exc:
            msg = f"{cls}: {name}{exc.at}: {exc.reason}"
            raise (TypeError(msg) if exc.type_error else ScenarioError(msg)) from None


def _step_problem(v: float, step: float, key: str) -> str | None:
    """The core's rule (``SimConfig::schedule``) for ``key`` = ``v`` s against the plant
    step: None if it holds, else why not (the reader and ``Scenario`` say where)."""
    r = v / step
    if not math.isfinite(r):
        # (round() of an infinite ratio was an OverflowError naming nothing.)
        return f"{key} = {v:g} s is {r} plant steps of {step:g} s; give a plant step that divides it a finite number of times"
    n = round(r)
    if n < 1:
        return f"the plant step {step:g} s is longer than {key} = {v:g} s; it must divide it"
    if abs(r - n) > 1e-6 * n:
        return f"{v:g} s must be an integer multiple of plant_step = {step:g} s (ratio {r:.6g})"
    return None


def _plain(v: Any) -> Any:
    """A gain value with numpy scalars and arrays as Python numbers and lists, and a tuple
    (or a list of numpy numbers) as a list of Python numbers."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (list, tuple)):
        return [x.item() if isinstance(x, np.generic) else x for x in v]
    return v


def _frozen(v: Any) -> Any:
    """``v`` hashable, equal where ``v`` is equal (a list as a tuple): a hash of ``repr``
    told 1 from 1.0, which compare equal."""
    if isinstance(v, (list, tuple)):
        return tuple(_frozen(x) for x in v)
    return v


def _a(name: str) -> str:
    return f"an {name}" if name[0] in "AEIOU" else f"a {name}"


def _rule_instance(cls: type) -> Callable[[Any], Any]:
    def rule(v: Any) -> Any:
        if not isinstance(v, cls):
            raise _Invalid(f"must be {_a(cls.__name__)}, got {type(v).__name__} {v!r}", type_error=True)
        return v

    return rule


def _rule_tuple_of(cls: type) -> Callable[[Any], Any]:
    """A tuple (or list) of ``cls`` instances, stored as a tuple."""
    def rule(v: Any) -> tuple[Any, ...]:
        if not isinstance(v, (tuple, list)):
            raise _Invalid(f"must be a tuple of {cls.__name__}, got {type(v).__name__} {v!r}", type_error=True)
        for i, x in enumerate(v):
            if not isinstance(x, cls):
                raise _Invalid(f"must be {_a(cls.__name__)}, got {type(x).__name__} {x!r}", at=f"[{i}]", type_error=True)
        return tuple(v)

    return rule


#: The keys of each ``[trajectory]`` kind (besides ``kind``).
_TRAJECTORY_KEYS = {
    "quintic": ("start", "end", "duration"),
    "hold": ("start",),
    "via": ("start", "points", "times"),
    "sampled": ("start", "t", "xi"),
    "callable": ("start", "callable", "duration", "dt"),
}


#: The defaults of a trajectory's ``duration`` (s) and ``dt`` (s), for a key not given
#: (the reader's and ``TrajectorySpec``'s, where None is "not given"); a callable
#: trajectory has no default duration (the span it is sampled over).
_TRAJECTORY_DEFAULTS = {"duration": 4.0, "dt": 0.01}


def _not_a_trajectory_key(kind: str) -> str:
    return f"is not a key of a {kind} trajectory (its keys: kind, {', '.join(_TRAJECTORY_KEYS[kind])})"
