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

import contextlib
import dataclasses
import functools
import importlib
import math
import numbers
import os
import re
import sys
import threading
import time
import tomllib
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import CancelledError, Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

import coopctl
from coopctl._core import GRAVITY as _GRAVITY
from coopctl._core import MAX_GRAVITY as _MAX_GRAVITY
from coopctl._core import SIM_DEFAULTS as _SIM_DEFAULTS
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


def _rule_pose(v: Any) -> Pose:
    """6 finite numbers [x, y, z, roll, pitch, yaw] (a list, tuple or 1-D array)."""
    what = f"must be a list of 6 numbers [x, y, z, roll, pitch, yaw], got {v!r}"
    if isinstance(v, np.ndarray):
        if v.ndim != 1:
            raise _Invalid(what)
        v = v.tolist()
    if not isinstance(v, (list, tuple)):
        raise _Invalid(what, type_error=True)
    if len(v) != 6:
        raise _Invalid(what)
    out = []
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            raise _Invalid(f"must be a finite number, got {x!r}", at=f"[{i}]", type_error=True)
        if not _finite(x):
            raise _Invalid(f"must be a finite number, got {x!r}", at=f"[{i}]")
        out.append(float(x))
    return tuple(out)  # type: ignore[return-value]


def _rule_numbers(n: int | None = None) -> Callable[[Any], tuple[float, ...]]:
    """A list (tuple, 1-D array) of finite numbers, ``n`` of them if given (else one or
    more), stored as a tuple of floats."""

    def rule(v: Any) -> tuple[float, ...]:
        what = f"must be a list of {n or 'one or more'} numbers, got {v!r}"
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


@dataclass(frozen=True)
class TrajectorySpec:
    """The desired plate motion, as full object poses x0 = [x y z roll pitch yaw]:
    ``quintic`` from ``start`` to ``end`` in ``duration``; ``hold`` at ``start``; ``via``
    through ``points`` at ``times`` (``coopctl.Trajectory.via``); ``sampled``, the spline
    through rows ``xi`` at ``t`` (``coopctl.Trajectory.sampled``: free coordinates, or
    6-wide poses); ``callable``, the function ``"module:attribute"`` of time names
    (``coopctl.Trajectory.from_callable``: sampled every ``dt`` s over ``duration``).
    ``start`` is where the plant starts (plus the initial error). The fields are checked
    where the spec is made, by the ``[trajectory]`` reader's rules (rows stored as tuples
    of floats; the keys of another kind left at their defaults). None is "not given",
    for ``duration`` and ``dt`` too: the default (4 s, 0.01 s), as a missing key is to
    the reader (which requires a callable's duration), so that a kind change needs only
    None for the old kind's fields, e.g. ``replace(q, kind="hold", end=None,
    duration=None)``."""

    start: Pose
    end: Pose | None = None
    #: s, the time of the motion (it then rests at ``end``); None: 4 s.
    duration: float | None = None
    kind: str = "quintic"
    #: via: the via-point poses and their times (s).
    points: tuple[Pose, ...] = ()
    times: tuple[float, ...] = ()
    #: sampled: the sample times (s) and rows.
    t: tuple[float, ...] = ()
    xi: tuple[tuple[float, ...], ...] = ()
    #: callable: ``"module:attribute"`` of ``f(t) -> xi`` (or ``(xi, xi_dot, xi_ddot)``)
    #: and its sampling step (s; None: 0.01 s).
    callable: str | None = None
    dt: float | None = None

    def __post_init__(self) -> None:
        # An unknown kind ran a quintic, and a missing field failed late (AssertionError,
        # IndexError): the kind and what it needs are checked here, as the reader does.
        _check_fields(self, {"kind": _rule_string})
        for name in ("points", "times", "t", "xi"):
            if getattr(self, name) is None:  # None: not given, as () is (to_toml writes neither)
                object.__setattr__(self, name, ())
        if self.kind not in TRAJECTORY_KINDS:
            raise ScenarioError(f"TrajectorySpec: kind: must be one of {', '.join(TRAJECTORY_KINDS)}, got {self.kind!r}")
        # None: not given, the default (duration=None was a TypeError, and a kind change
        # had to know to set the old kind's duration back to 4.0).
        if self.kind == "callable" and self.duration is None:
            raise ScenarioError("TrajectorySpec: duration: is required for a callable trajectory (the span it is sampled over, s)")
        for name, default in _TRAJECTORY_DEFAULTS.items():
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        _check_fields(self, {"start": _rule_pose, "end": _rule_pose, "duration": _rule_positive, "dt": _rule_positive}, optional=("end",))
        needs = {"quintic": ("end",), "via": ("points", "times"), "sampled": ("t", "xi"), "callable": ("callable",)}
        for name in needs.get(self.kind, ()):
            v = getattr(self, name)
            if _unset(v):
                raise ScenarioError(f"TrajectorySpec: {name}: is required for a {self.kind} trajectory")
        # The reader's rules for the rows, stored as tuples of floats: a numpy array made
        # == raise ("operands could not be broadcast"), and strings or NaN rows ran.
        if self.kind == "via":
            _check_fields(self, {"points": _rule_rows(6)})
            _check_fields(self, {"times": _rule_numbers(len(self.points))})
        elif self.kind == "sampled":
            _check_fields(self, {"xi": _rule_rows()})
            _check_fields(self, {"t": _rule_numbers(len(self.xi))})
        _check_fields(self, {"callable": _rule_target}, optional=("callable",))
        # A key of another kind: to_toml drops it (or writes one loads refuses).
        # (duration and dt have defaults: another kind's must keep them, or be None.)
        own = _TRAJECTORY_KEYS[self.kind]
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            unset = _unset(v) or (f.name in _TRAJECTORY_DEFAULTS and v == _TRAJECTORY_DEFAULTS[f.name])
            if f.name != "kind" and f.name not in own and not unset:
                raise ScenarioError(f"TrajectorySpec: {f.name}: {_not_a_trajectory_key(self.kind)}, got {v!r}")


def _unset(v: Any) -> bool:
    """A field left out: None or an empty sequence (a 0-d array is a value, for the rules
    to name: len() of it was a TypeError naming nothing)."""
    if isinstance(v, np.ndarray):
        return v.ndim > 0 and v.size == 0
    return v is None or (isinstance(v, (tuple, list)) and len(v) == 0)


def _limits_problem(lower: float | None, upper: float | None) -> tuple[str, str] | None:
    """A joint's limits: both or neither, ``lower`` below ``upper`` (rad). The key at
    fault and why, or None."""
    if (lower is None) != (upper is None):
        return ("upper" if upper is None else "lower"), "give lower and upper together (rad)"
    if lower is not None and upper is not None and not lower < upper:
        return "upper", f"must be above lower = {lower:g} rad, got {upper:g}"
    return None


def _limited_rows_problem(limited: Sequence[bool]) -> int | None:
    """Joint limits go on every DH row of an arm or on none: the first row that breaks
    the rule (0-based), or None."""
    return next((i for i, has in enumerate(limited) if has != limited[0]), None)


_LIMITED_ROWS = "joint limits go on every row of the arm or on none"


@dataclass(frozen=True)
class DhSpec:
    """One standard DH row of an arm of your own (m, rad), with the joint's limits
    ``lower``, ``upper`` (rad; both or neither, and on every row or none)."""

    d: float
    a: float
    alpha: float
    offset: float = 0.0
    lower: float | None = None
    upper: float | None = None

    def __post_init__(self) -> None:
        # The [[system.dh]] reader's rules: a string d was written by to_toml into a file
        # loads refused, and a lower limit without an upper one was silently dropped.
        _check_fields(self, {k: _rule_number for k in ("d", "a", "alpha", "offset", "lower", "upper")}, optional=("lower", "upper"))
        problem = _limits_problem(self.lower, self.upper)
        if problem is not None:
            raise ScenarioError(f"DhSpec: {problem[0]}: {problem[1]}")


@dataclass(frozen=True)
class LinkSpec:
    """Inertial data of one link in its DH frame: kg, centre of mass (m), inertia about
    the centre of mass (kg m^2, 3 principal moments or rows of 3x3, stored as rows)."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

    def __post_init__(self) -> None:
        # The [[system.links]] reader's rules (values stored as tuples of floats).
        _check_fields(self, {"mass": _rule_positive, "com": _rule_numbers(3), "inertia": _rule_inertia})


#: ``SystemSpec`` fields that are poses [x, y, z, roll, pitch, yaw].
_SYSTEM_POSES = ("base1", "base2", "grasp1", "grasp2", "reference_pose")
#: Keyword of ``DualArm.paper`` -> key of ``[system]`` (for messages).
_SYSTEM_KEYS = {
    "arm": "arm",
    "payload": "plate",
    "plate_mass": "plate.mass",
    "plate_size": "plate.size",
    "plate_inertia": "plate.inertia",
    "base1": "base1",
    "base2": "base2",
    "grasps[0]": "grasp1",
    "grasps[1]": "grasp2",
    "grasps": "grasp1",
    "home[0]": "home1",
    "home[1]": "home2",
    "home": "home1",
    "reference_pose": "reference_pose",
}


def _rule_arm(suffix: str) -> Callable[[Any], str]:
    """``arm{suffix}``: a preset of ``ARM_PRESETS`` or ``"dh"`` (an arm of one's own)."""

    def rule(v: Any) -> str:
        arm = _rule_string(v)
        if arm != "dh" and arm not in ARM_PRESETS:
            raise _Invalid(f"unknown arm {arm!r} (known: {', '.join(ARM_PRESETS)}; or [[system.dh{suffix}]] rows for an arm of your own)")
        return arm

    return rule


def _arm_tables_problem(arm: str | None, suffix: str, dh: Sequence[Any] | None, links: Sequence[Any] | None) -> tuple[str, str] | None:
    """The rule tying ``arm{suffix}`` to its ``dh{suffix}`` rows and ``links{suffix}``
    tables (``None``: not given): an arm of one's own (``"dh"``) has one DH row and one
    link per joint, a preset (or ``arm2 = None``, robot 1's arm) none. ``None`` if it
    holds, else the key at fault and why."""
    dk, lk = f"dh{suffix}", f"links{suffix}"
    if arm != "dh":
        given = [f"[[system.{k}]]" for k, v in ((dk, dh), (lk, links)) if v is not None]
        if not given:
            return None
        return f"arm{suffix}", f"is {arm!r} but {' and '.join(given)} tables are given (an arm of your own: arm{suffix} = \"dh\" or leave it out)"
    for k, v in ((dk, dh), (lk, links)):
        if not v:
            return k, f"an arm of your own needs [[system.{k}]] tables, one per joint"
    assert dh is not None and links is not None
    if len(links) != len(dh):
        return lk, f"has {len(links)} tables for {len(dh)} [[system.{dk}]] rows"
    return None


#: ``[system]`` keys given together or not at all (one alone was silently ignored).
_SYSTEM_PAIRS = (("grasp1", "grasp2"), ("home1", "home2"))


def _pair_problem(values: Mapping[str, Any]) -> tuple[str, str] | None:
    """The key of a ``_SYSTEM_PAIRS`` pair given without its partner and why, or None."""
    for a, b in _SYSTEM_PAIRS:
        if (values[a] is None) != (values[b] is None):
            return (b if values[b] is None else a), f"give {a} and {b} together"
    return None


@dataclass(frozen=True)
class SystemSpec:
    """The plant's dual-arm system: ``coopctl.DualArm.paper(...)`` with these keywords
    (``None``: the preset's value). ``arm`` is a preset (``"paper"``, ``"puma560"``) or
    ``"dh"`` with ``dh`` and ``links`` for an arm of your own (both robots are that arm;
    ``home1``, ``home2`` and ``reference_pose`` are then required). Poses are
    ``[x, y, z, roll, pitch, yaw]`` (m, rad). ``home1``/``home2`` are the branch
    references and ``reference_pose`` the pose the free coordinates are computed at
    (see ``coopctl.DualArm``); ``grasp1``/``grasp2`` and ``home1``/``home2`` are given
    together or not at all. The fields are checked where the spec is made, by the
    ``[system]`` reader's rules, and numbers (numpy ones too) stored as tuples of floats."""

    arm: str = "paper"
    dh: tuple[DhSpec, ...] = ()
    links: tuple[LinkSpec, ...] = ()
    #: Robot 2's arm where it differs from robot 1's (``None``: the same), as ``arm``,
    #: ``dh`` and ``links`` are for robot 1 (TOML ``arm2``, ``[[system.dh2]]``,
    #: ``[[system.links2]]``). Two different arms need home1, home2 and reference_pose.
    arm2: str | None = None
    dh2: tuple[DhSpec, ...] = ()
    links2: tuple[LinkSpec, ...] = ()
    plate_mass: float | None = None
    plate_size: tuple[float, float, float] | None = None
    plate_inertia: tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]] | None = None
    base1: Pose | None = None
    base2: Pose | None = None
    grasp1: Pose | None = None
    grasp2: Pose | None = None
    home1: tuple[float, ...] | None = None
    home2: tuple[float, ...] | None = None
    reference_pose: Pose | None = None

    def __post_init__(self) -> None:
        # The [system] reader's rules, for systems made in Python: grasp1 or home1 alone
        # was accepted and silently dropped by kwargs(), NaN poses ran, a bool plate mass
        # ran as 1 kg, and numpy arrays made is_default (so to_toml) raise.
        optional = ("arm2", "plate_mass", "plate_size", "plate_inertia", *_SYSTEM_POSES, "home1", "home2")
        _check_fields(
            self,
            {
                "arm": _rule_arm(""),
                "dh": _rule_tuple_of(DhSpec),
                "links": _rule_tuple_of(LinkSpec),
                "arm2": _rule_arm("2"),
                "dh2": _rule_tuple_of(DhSpec),
                "links2": _rule_tuple_of(LinkSpec),
                "plate_mass": _rule_positive,
                "plate_size": _rule_numbers(3),
                "plate_inertia": _rule_inertia,
                **{k: _rule_pose for k in _SYSTEM_POSES},
            },
            optional=optional,
        )
        for arm, suffix, dh, links in ((self.arm, "", self.dh, self.links), (self.arm2, "2", self.dh2, self.links2)):
            problem = _arm_tables_problem(arm, suffix, dh or None, links or None)
            if problem is not None:
                raise ScenarioError(f"SystemSpec: {problem[0]}: {problem[1]}")
        for name in ("dh", "dh2"):
            rows = getattr(self, name)
            i = _limited_rows_problem([r.lower is not None for r in rows]) if rows else None
            if i is not None:
                raise ScenarioError(f"SystemSpec: {name}[{i}]: {_LIMITED_ROWS}")
        _check_fields(self, {"home1": _rule_numbers(self.arm_joints(1)), "home2": _rule_numbers(self.arm_joints(2))}, optional=optional)
        problem = _pair_problem({k: getattr(self, k) for pair in _SYSTEM_PAIRS for k in pair})
        if problem is not None:
            raise ScenarioError(f"SystemSpec: {problem[0]}: {problem[1]}")

    @property
    def is_default(self) -> bool:
        return self == SystemSpec()

    def arm_joints(self, robot: int) -> int:
        """Joints of robot 1 or 2."""
        arm, dh = (self.arm, self.dh) if robot == 1 or self.arm2 is None else (self.arm2, self.dh2)
        return len(dh) if arm == "dh" else ARM_PRESETS.get(arm, 5)

    @property
    def joints(self) -> int:
        """The number of joints of both arms together (robot 1's plus robot 2's): the
        length of a joint-torque vector, e.g. of a per-joint disturbance amplitude."""
        return self.arm_joints(1) + self.arm_joints(2)

    def kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``coopctl.DualArm.paper``."""
        kw: dict[str, Any] = {}

        def numbered(name: str, i: int, make: Callable[[], Any]) -> Any:
            # A DH row or link refuses itself as "Link: <field>: <reason>"; the reader
            # names the table row from the arm's form, "<arm>: <field> of link <i>: ...".
            try:
                return make()
            except ValueError as e:
                kind, _, rest = str(e).partition(": ")
                field, _, reason = rest.partition(": ")
                if kind not in ("DH", "Link") or not reason:
                    raise
                raise ValueError(f"{name}: {field} of link {i}: {reason}") from None

        def own(dh: tuple[DhSpec, ...], links: tuple[LinkSpec, ...], name: str) -> coopctl.Arm:
            limited = all(r.lower is not None and r.upper is not None for r in dh)
            return coopctl.Arm(
                dh=[numbered(name, i, lambda r=r: coopctl.DH(d=r.d, a=r.a, alpha=r.alpha, offset=r.offset)) for i, r in enumerate(dh, start=1)],
                links=[
                    numbered(name, i, lambda lk=lk: coopctl.Link(mass=lk.mass, com=list(lk.com), inertia=[list(r) for r in lk.inertia]))
                    for i, lk in enumerate(links, start=1)
                ],
                limits=[(r.lower, r.upper) for r in dh] if limited else None,
                name=name,
            )

        if self.arm == "dh":
            kw["arm"] = own(self.dh, self.links, "dh")
        elif self.arm != "paper":
            kw["arm"] = self.arm
        if self.arm2 == "dh":
            kw["arm2"] = own(self.dh2, self.links2, "dh2")
        elif self.arm2 is not None:
            kw["arm2"] = self.arm2
        for k in ("plate_mass", "plate_size", "plate_inertia", "base1", "base2", "reference_pose"):
            v = getattr(self, k)
            if v is not None:
                kw[k] = v
        if self.grasp1 is not None and self.grasp2 is not None:
            kw["grasps"] = (self.grasp1, self.grasp2)
        if self.home1 is not None and self.home2 is not None:
            kw["home"] = (self.home1, self.home2)
        return kw

    def build(self) -> coopctl.DualArm:
        """``coopctl.DualArm.paper(**self.kwargs())``."""
        return coopctl.DualArm.paper(**self.kwargs())

    def describe(self) -> str:
        """One line for the report."""
        def name(arm: str, dh: tuple[DhSpec, ...]) -> str:
            return f"a {len(dh)}-joint DH arm of the scenario's" if arm == "dh" else f"the {arm!r} arm preset"

        if self.arm2 is None:
            parts = [f"two robots of {name(self.arm, self.dh)}"]
        else:
            parts = [f"robot 1 of {name(self.arm, self.dh)}, robot 2 of {name(self.arm2, self.dh2)}"]
        for k in ("plate_mass", "plate_size", "base1", "base2", "grasp1", "grasp2", "home1", "home2", "reference_pose"):
            v = getattr(self, k)
            if v is not None:
                parts.append(f"{_SYSTEM_KEYS.get(k, k).replace('plate_', 'plate.')} = {list(v) if isinstance(v, tuple) else v}")
        return ", ".join(parts)


@dataclass(frozen=True)
class Uncertainty:
    """The controllers' model as factors on the plant's inertial parameters (1 = exact).
    ``None`` inertia factors follow the mass factor (a uniformly lighter body)."""

    payload_mass: float = 1.0
    payload_inertia: float | None = None
    link_mass: float = 1.0
    link_inertia: float | None = None

    def __post_init__(self) -> None:
        # The rules of the [uncertainty] table: positive factors.
        _check_fields(self, {k: _rule_positive for k in ("payload_mass", "payload_inertia", "link_mass", "link_inertia")},
                      optional=("payload_inertia", "link_inertia"))


#: The rule of each key of each ``[[disturbance.terms]]`` kind (``DISTURBANCE_KINDS``).
_DISTURBANCE_RULES: dict[str, dict[str, Callable[[Any], Any]]] = {
    "paper": {"amplitude": _rule_number},
    "sinusoid": {"amplitude": _rule_joint_values(), "frequency": _rule_nonnegative("Hz"), "phase": _rule_number},
    "step": {"amplitude": _rule_joint_values(), "at": _rule_number},
    "noise": {"std": _rule_joint_values("N m"), "bandwidth": _rule_positive, "seed": _rule_seed},
}


def _rule_disturbance_kind(v: Any) -> str:
    kind = _rule_string(v)
    if kind not in DISTURBANCE_KINDS:
        raise _Invalid(f"unknown disturbance kind {kind!r} (known: {', '.join(DISTURBANCE_KINDS)})")
    return kind


@dataclass(frozen=True)
class DisturbanceSpec:
    """One term of a scenario's torque disturbance (``coopctl.Disturbance.<kind>``); only
    the fields of its kind are used: ``paper``: amplitude (factor); ``sinusoid``:
    amplitude (N m), frequency (Hz), phase (rad); ``step``: amplitude (N m), at (s);
    ``noise``: std (N m), bandwidth (Hz), seed. Amplitudes and std are one number for
    every joint or one per joint. The fields are checked where the term is made, by the
    ``[[disturbance.terms]]`` reader's rules; the fields of other kinds keep their
    defaults. Every field's default, None, is "not given", as a missing key is to the
    reader: an optional key then takes ``DISTURBANCE_KINDS``' default, the reader's (a
    paper term's amplitude 0.1: it was 0.0, no disturbance at all), and a required one
    is refused (a sinusoid made without a frequency ran at 0 Hz)."""

    kind: str
    amplitude: JointValue | None = None
    frequency: float | None = None
    phase: float | None = None
    at: float | None = None
    std: JointValue | None = None
    bandwidth: float | None = None
    seed: int | None = None

    def __post_init__(self) -> None:
        # The [[disturbance.terms]] reader's rules: an unknown kind was accepted and
        # fields() and to_toml raised KeyError; a field of another kind, which to_toml
        # does not write, is refused (it would not come back).
        _check_fields(self, {"kind": _rule_disturbance_kind})
        required, optional = DISTURBANCE_KINDS[self.kind]
        for name in required:
            if getattr(self, name) is None:
                raise ScenarioError(f"DisturbanceSpec: {name}: is required for a {self.kind} term")
        for name, default in optional.items():  # not given: the kind's default, the reader's
            if getattr(self, name) is None:
                object.__setattr__(self, name, default)
        _check_fields(self, _DISTURBANCE_RULES[self.kind])
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name != "kind" and f.name not in (*required, *optional) and v is not None:
                raise ScenarioError(
                    f"DisturbanceSpec: {f.name}: is not a key of a {self.kind} term (its keys: {', '.join((*required, *optional))}), got {v!r}"
                )

    def fields(self) -> dict[str, Any]:
        """The keys of this kind and their values (what the TOML entry holds)."""
        required, optional = DISTURBANCE_KINDS[self.kind]
        return {k: getattr(self, k) for k in (*required, *optional)}

    def build(self) -> coopctl.Disturbance:
        d = coopctl.Disturbance
        if self.kind == "paper":
            return d.paper(float(self.amplitude))  # type: ignore[arg-type]
        if self.kind == "sinusoid":
            return d.sinusoid(self.amplitude, self.frequency, self.phase)
        if self.kind == "step":
            return d.step(self.amplitude, self.at)
        if self.kind == "noise":
            return d.noise(self.std, self.bandwidth, self.seed)
        raise ScenarioError(f"unknown disturbance kind {self.kind!r} (known: {', '.join(DISTURBANCE_KINDS)})")


@dataclass(frozen=True)
class MeasurementNoiseSpec:
    """White Gaussian noise on what the controllers measure (``coopctl.MeasurementNoise``):
    standard deviations on positions (m, rad) and velocities (m/s, rad/s), >= 0 (0:
    none), and an integer seed in [0, 2**64)."""

    position: float = 0.0
    velocity: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        # The [measurement_noise] reader's rules (a negative or NaN deviation, a float
        # seed were accepted and failed in the run or did not come back from to_toml).
        _check_fields(self, {"position": _rule_nonnegative(), "velocity": _rule_nonnegative(), "seed": _rule_seed})

    @property
    def is_none(self) -> bool:
        return self.position == 0.0 and self.velocity == 0.0


@dataclass(frozen=True)
class ControllerSpec:
    """One controller to compare: ``coopctl.Controller.<kind>(system, **gains)``. Its
    fields are checked where it is made, by the ``[[controllers]]`` reader's rules."""

    kind: str
    label: str = ""
    gains: Mapping[str, Any] = field(default_factory=dict)
    #: "completes" (default) or "fails": a run that is in the scenario to show a law
    #: breaking (e.g. the paper's adaptive-robust law as printed, sampled at 1 kHz) is
    #: expected to fail; then its failure does not make ``coopctl run`` exit non-zero,
    #: and an unexpected outcome either way does.
    expect: str = "completes"
    #: Target squeeze force in N held with null-space torques (beyond the paper,
    #: ``Controller.set_squeeze``); ``None``: the paper's minimum-norm distribution.
    squeeze: float | None = None
    #: ``kind = "python"`` only: ``"module:attribute"`` of the controller. A class is
    #: instantiated as ``cls(system, **gains)`` on the controller's (uncertain) model; any
    #: other object is the controller ``f(t, measurement, reference) -> (tau1, tau2)``.
    callable: str | None = None

    def __post_init__(self) -> None:
        # numpy values as Python ones (an array in the gains made == raise numpy's "truth
        # value is ambiguous"); values a file cannot hold were written by to_toml into one
        # loads refused (a list with a string) or made it raise (None).
        _check_fields(self, {"gains": _rule_gains})
        # The [[controllers]] reader's rules: a None kind was an AttributeError, a label
        # of numbers one from isalnum, and a list label, a callable on a built-in law or a
        # squeeze on a Python one were written by to_toml into a file loads refused.
        _check_fields(self, {"kind": _rule_string, "expect": _rule_string, "callable": _rule_target, "squeeze": _rule_squeeze},
                      optional=("callable", "squeeze"))
        if self.label != "":  # "" (the default): the kind names the run
            _check_fields(self, {"label": _rule_label})
        known = (*CONTROLLER_KINDS, PYTHON_KIND)
        if self.kind not in known:
            hint = f" (did you mean {self.kind.lower()!r}?)" if self.kind.lower() in known else ""
            raise ScenarioError(f"ControllerSpec: kind: unknown controller kind {self.kind!r}{hint} (known: {', '.join(known)})")
        if self.expect not in EXPECTATIONS:
            raise ScenarioError(f"ControllerSpec: expect: must be one of {', '.join(EXPECTATIONS)}, got {self.expect!r}")
        if self.kind == PYTHON_KIND and not self.callable:
            raise ScenarioError("ControllerSpec: callable: is required for kind = 'python' ('module:attribute')")
        problem = _controller_keys_problem(self.kind, self.callable is not None, self.squeeze is not None)
        if problem is not None:
            raise ScenarioError(f"ControllerSpec: {problem[0]}: {problem[1]}")

    def __hash__(self) -> int:
        # The gains are a dict: hashed by their items, lists as tuples (equal specs, equal
        # hashes: 1 and 1.0 compare equal and hash alike).
        gains = tuple(sorted((k, _frozen(v)) for k, v in self.gains.items()))
        return hash((self.kind, self.label, gains, self.expect, self.squeeze, self.callable))

    @property
    def name(self) -> str:
        return self.label or self.kind


@dataclass(frozen=True)
class Scenario:
    """A whole run description: the system, the path, the controllers to compare, the
    simulation's steps, the disturbance, uncertainty and measurement noise (the TOML
    file's sections; ``load``/``loads`` read one, ``to_toml`` writes it). It is checked
    where it is made (the constructor, ``dataclasses.replace``) by the reader's rules:
    every field, the steps against each other, and the plant's start (the path's start
    plus ``initial_error``), which the arms must be able to hold: a ``ScenarioError``
    names the field."""

    trajectory: TrajectorySpec
    controllers: tuple[ControllerSpec, ...]
    name: str = "scenario"
    description: str = ""
    system: str = "paper"
    #: The ``[system]`` table: arm, plate, bases, grasps, home, reference pose.
    system_spec: SystemSpec = field(default_factory=SystemSpec)
    #: m/s^2 along world -z (the core's default, 9.81).
    gravity: float = _GRAVITY
    #: Offset of the plant's initial pose from the path start (m, rad).
    initial_error: Pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    # The run's defaults are the core's (``coopctl._core.SIM_DEFAULTS``, one home).
    #: s, the paper's T (also the T of its disturbance): 5 s by default.
    duration: float = _SIM_DEFAULTS["duration"]
    #: s, RK4 step of the plant: 1 ms by default.
    plant_step: float = _SIM_DEFAULTS["plant_step"]
    #: s, controller period (1 kHz by default, DESIGN.md §4).
    control_period: float = _SIM_DEFAULTS["control_period"]
    #: s, period of the logs: 10 ms by default.
    log_period: float = _SIM_DEFAULTS["log_period"]
    #: Amplitude a of the applied torque (1 + a sin(pi t / T)) tau; 0 switches it off.
    disturbance: float = 0.0
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    #: Further disturbance terms (``[[disturbance.terms]]``), combined with the above.
    disturbance_terms: tuple[DisturbanceSpec, ...] = ()
    measurement_noise: MeasurementNoiseSpec = field(default_factory=MeasurementNoiseSpec)
    #: m or rad, the band of ``metrics["settling_time"]`` (the core's default, 1e-4).
    settling_tolerance: float = _SIM_DEFAULTS["settling_tolerance"]
    #: Bytes each run's native log may take (``simulate``'s ``max_log_bytes``); ``None``:
    #: the core's default, 2 GiB.
    max_log_bytes: int | None = None
    #: The directory the scenario was read from (``load``: the file's, absolute;
    #: ``loads(text, directory=...)``; ``None``: none). Its ``module:attribute`` names
    #: (``kind = "python"`` controllers, a callable trajectory) are looked for there
    #: first, then on ``sys.path`` and in the current directory, in whichever process
    #: runs it (it is
    #: pickled with the scenario to ``ProcessPoolExecutor`` or dask workers). Where the
    #: scenario came from, not what it simulates: ``to_toml`` does not write it and
    #: equality ignores it (``loads(s.to_toml()) == s``).
    directory: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        # The TOML reader's rules (one home each: the _rule_* functions), for scenarios
        # made or changed in Python (the constructor, dataclasses.replace).
        if self.directory is not None:
            if not isinstance(self.directory, (str, os.PathLike)):
                raise TypeError(f"Scenario: directory: must be a path (str or os.PathLike) or None, got {type(self.directory).__name__} {self.directory!r}")
            # Absolute: a relative one would resolve against whatever the cwd is at run time.
            object.__setattr__(self, "directory", os.path.abspath(os.fspath(self.directory)))
        _check_fields(
            self,
            {
                "trajectory": _rule_instance(TrajectorySpec),
                "controllers": _rule_tuple_of(ControllerSpec),
                "name": _rule_string,
                "description": _rule_string,
                "system": _rule_string,
                "system_spec": _rule_instance(SystemSpec),
                "gravity": _rule_gravity,
                "initial_error": _rule_pose,
                "duration": _rule_positive,
                "plant_step": _rule_positive,
                "control_period": _rule_positive,
                "log_period": _rule_positive,
                "disturbance": _rule_number,
                "uncertainty": _rule_instance(Uncertainty),
                "disturbance_terms": _rule_tuple_of(DisturbanceSpec),
                "measurement_noise": _rule_instance(MeasurementNoiseSpec),
                "settling_tolerance": _rule_positive,
                "max_log_bytes": _rule_byte_count,
                "directory": _rule_string,
            },
            optional=("max_log_bytes", "directory"),
        )
        # The reader's rules across fields, for scenarios made in Python too.
        if self.system not in SYSTEMS:
            raise ScenarioError(f"Scenario: system: unknown system {self.system!r} (known: {', '.join(SYSTEMS)})")
        if not self.controllers:
            raise ScenarioError("Scenario: controllers: at least one controller is required")
        seen: set[str] = set()
        for i, c in enumerate(self.controllers):
            key = _file_key(c.name)
            if key in seen:
                raise ScenarioError(
                    f"Scenario: controllers[{i}]: label {c.name!r} is used twice (labels are compared as file names, "
                    f"ignoring case and punctuation: {key!r}); give each controller its own label"
                )
            seen.add(key)
        for i, term in enumerate(self.disturbance_terms):
            for k in ("amplitude", "std"):
                count = _joint_count_problem(getattr(term, k), self.system_spec.joints)
                if count is not None:
                    raise ScenarioError(f"Scenario: disturbance_terms[{i}].{k}: {count}")
        for key in ("duration", "control_period", "log_period"):
            problem = _step_problem(getattr(self, key), self.plant_step, key)
            if problem is not None:
                raise ScenarioError(f"Scenario: {key}: {problem}")
        # The plant's start, as the reader checks it: an unreachable one is refused where
        # the scenario is made, not when its first run builds the plant.
        built = _system_problem(self.system_spec)
        if built is not None:
            section, key, reason = built
            # The spec's own field names (plate_mass, not the file's plate.mass).
            where = key.replace("plate.", "plate_") if section == "system" else f"{section.removeprefix('system.')} {key}"
            raise ScenarioError(f"Scenario: system_spec.{where}: {reason}")
        start = _start_problem(_spec_system(self.system_spec), self.trajectory.start, self.initial_error)
        if start is not None:
            key, why = start
            raise ScenarioError(f"Scenario: {'trajectory.start' if key == 'start' else 'initial_error'}: {why}")

    def build_disturbance(self) -> coopctl.Disturbance | None:
        """The run's ``coopctl.Disturbance`` (None without any term)."""
        terms = [DisturbanceSpec(kind="paper", amplitude=self.disturbance)] if self.disturbance != 0.0 else []
        terms += list(self.disturbance_terms)
        if not terms:
            return None
        out = terms[0].build()
        for t in terms[1:]:
            out = out + t.build()
        return out

    def build_measurement_noise(self) -> coopctl.MeasurementNoise | None:
        m = self.measurement_noise
        return None if m.is_none else coopctl.MeasurementNoise(position=m.position, velocity=m.velocity, seed=m.seed)

    @staticmethod
    def paper() -> Scenario:
        """The paper's scenario (section 5) with the choices it leaves open stated."""
        text = resources.files("coopctl").joinpath("scenarios/paper.toml").read_text(encoding="utf-8")
        return loads(text, source="paper.toml")

    @property
    def start_pose(self) -> np.ndarray:
        """Initial plant pose: the path start plus the initial error."""
        start: np.ndarray = np.asarray(self.trajectory.start, dtype=float) + np.asarray(self.initial_error, dtype=float)
        return start

    def to_toml(self) -> str:
        """The scenario as TOML that ``loads`` reads back to an equal scenario."""
        return _dump(self)


# --- reading -----------------------------------------------------------------------

_SECTIONS = (
    "scenario",
    "system",
    "trajectory",
    "initial",
    "simulation",
    "disturbance",
    "measurement_noise",
    "uncertainty",
    "controllers",
)


def load(path: str | Path) -> Scenario:
    """Reads a scenario file; a bad file raises ``ScenarioError`` naming the key (a
    ``path`` that is not a ``str`` or ``os.PathLike``, a ``TypeError``)."""
    if not isinstance(path, (str, os.PathLike)):
        raise TypeError(f"load: path: must be a path (str or os.PathLike), got {type(path).__name__} {path!r}")
    p = Path(path)
    if not p.exists():
        raise ScenarioError(f"scenario file {str(p)!r} does not exist")
    if not p.is_file():
        raise ScenarioError(f"scenario {str(p)!r} is not a file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{str(p)}: not a text (UTF-8) file: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{str(p)}: cannot be read: {exc.strerror or exc}") from None
    return loads(text, source=str(p), directory=str(p.absolute().parent))


def loads(text: str, source: str = "<string>", directory: str | os.PathLike[str] | None = None) -> Scenario:
    """Parses scenario TOML (see the module docs for the layout); ``directory`` becomes
    the scenario's ``directory``, where its ``module:attribute`` names are looked for
    (``load`` passes the file's). ``text`` is the TOML text as a ``str`` (``load`` reads
    a file, as UTF-8); anything else raises ``TypeError``."""
    if not isinstance(text, str):
        hint = " (decode it first, e.g. data.decode('utf-8'), or read the file with load(path))" if isinstance(text, (bytes, bytearray)) else ""
        raise TypeError(f"loads: text: must be the TOML text as a str, got {type(text).__name__}{hint}")
    if not isinstance(source, str):
        raise TypeError(f"loads: source: must be a str (the name errors give the text), got {type(source).__name__} {source!r}")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: not valid TOML: {exc}") from None
    except RecursionError:  # tomllib's parser recurses once per level of nesting
        raise ScenarioError(f"{source}: not valid TOML: arrays or tables nested too deeply") from None
    r = _Reader(source)
    r.keys("", doc, _SECTIONS)
    sc = r.table(doc, "scenario")
    r.keys("scenario", sc, ("name", "description", "system", "gravity"))
    tr = r.table(doc, "trajectory")
    r.keys("trajectory", tr, ("kind", "start", "end", "duration", "points", "times", "t", "xi", "callable", "dt"))
    ini = r.table(doc, "initial")
    r.keys("initial", ini, ("error",))
    sim = r.table(doc, "simulation")
    r.keys("simulation", sim, ("duration", "plant_step", "control_period", "log_period", "settling_tolerance", "max_log_bytes"))
    dist = r.table(doc, "disturbance")
    r.keys("disturbance", dist, ("kind", "amplitude", "terms"))
    mn = r.table(doc, "measurement_noise")
    r.keys("measurement_noise", mn, ("position", "velocity", "seed"))
    unc = r.table(doc, "uncertainty")
    r.keys("uncertainty", unc, ("payload_mass", "payload_inertia", "link_mass", "link_inertia"))

    system = r.string(sc, "scenario", "system", "paper")
    if system not in SYSTEMS:
        r.fail("scenario", "system", f"unknown system {system!r} (known: {', '.join(SYSTEMS)})")
    system_spec = r.system(r.table(doc, "system"))
    traj = r.trajectory(tr)
    dkind = r.string(dist, "disturbance", "kind", "none")
    if dkind == "none":
        if "amplitude" in dist:
            r.fail("disturbance", "amplitude", "is given but kind is 'none'")
        amplitude = 0.0
    elif dkind == "paper":
        amplitude = r.number(dist, "disturbance", "amplitude", DISTURBANCE_KINDS["paper"][1]["amplitude"])
    else:
        r.fail("disturbance", "kind", f"must be 'none' or 'paper', got {dkind!r}")
    terms = r.disturbance_terms(dist.get("terms"), system_spec.joints)
    noise = MeasurementNoiseSpec(
        position=r.nonnegative(mn, "measurement_noise", "position"),
        velocity=r.nonnegative(mn, "measurement_noise", "velocity"),
        seed=r.seed(mn, "measurement_noise", "seed"),
    )
    controllers = r.controllers(doc.get("controllers"))
    plant_step = r.positive(sim, "simulation", "plant_step", _SIM_DEFAULTS["plant_step"])
    for key in ("duration", "control_period", "log_period"):
        r.multiple_of_step(sim, key, _SIM_DEFAULTS[key], plant_step, "plant_step" in sim)
    r.check_start(system_spec, traj, r.pose(ini, "initial", "error") if "error" in ini else None)
    return Scenario(
        name=r.string(sc, "scenario", "name", "scenario"),
        description=r.string(sc, "scenario", "description", ""),
        system=system,
        system_spec=system_spec,
        gravity=r.gravity(sc),
        trajectory=traj,
        initial_error=r.pose(ini, "initial", "error") if "error" in ini else (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        duration=r.positive(sim, "simulation", "duration", _SIM_DEFAULTS["duration"]),
        plant_step=plant_step,
        control_period=r.positive(sim, "simulation", "control_period", _SIM_DEFAULTS["control_period"]),
        log_period=r.positive(sim, "simulation", "log_period", _SIM_DEFAULTS["log_period"]),
        disturbance=amplitude,
        disturbance_terms=terms,
        measurement_noise=noise,
        settling_tolerance=r.positive(sim, "simulation", "settling_tolerance", _SIM_DEFAULTS["settling_tolerance"]),
        max_log_bytes=r.byte_count(sim, "simulation", "max_log_bytes"),
        uncertainty=Uncertainty(
            payload_mass=r.positive(unc, "uncertainty", "payload_mass", 1.0),
            payload_inertia=r.positive(unc, "uncertainty", "payload_inertia", None),
            link_mass=r.positive(unc, "uncertainty", "link_mass", 1.0),
            link_inertia=r.positive(unc, "uncertainty", "link_inertia", None),
        ),
        controllers=controllers,
        directory=directory,
    )


class _Reader:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, section: str, key: str, reason: str) -> NoReturn:
        where = f"[{section}] {key}" if section else key
        raise ScenarioError(f"{self.source}: {where}: {reason}")

    def keys(self, section: str, table: Mapping[str, Any], allowed: Sequence[str]) -> None:
        for k in table:
            if k not in allowed:
                what = "section" if not section else "key"
                self.fail(section, k, f"unknown {what} (allowed: {', '.join(allowed)})")

    def table(self, doc: Mapping[str, Any], name: str) -> Mapping[str, Any]:
        t = doc.get(name, {})
        if not isinstance(t, dict):
            self.fail("", name, "must be a table [" + name + "]")
        return t

    def rule(self, rule: Callable[[Any], Any], v: Any, section: str, key: str) -> Any:
        """``rule(v)`` (a ``_rule_*`` function), its failure named by file, section and key."""
        try:
            return rule(v)
        except _Invalid as exc:
            self.fail(section, key + exc.at, exc.reason)

    def number(self, t: Mapping[str, Any], section: str, key: str, default: float) -> float:
        return self.rule(_rule_number, t.get(key, default), section, key)  # type: ignore[no-any-return]

    def positive(self, t: Mapping[str, Any], section: str, key: str, default: Any) -> Any:
        if key not in t:
            return default
        return self.rule(_rule_positive, t[key], section, key)

    def nonnegative(self, t: Mapping[str, Any], section: str, key: str) -> float:
        return self.rule(_rule_nonnegative(), t.get(key, 0.0), section, key)  # type: ignore[no-any-return]

    def gravity(self, sc: Mapping[str, Any]) -> float:
        """``[scenario] gravity``: the magnitude of g along world -z (a signed -9.81 would
        turn the world upside down)."""
        return self.rule(_rule_gravity, sc.get("gravity", _GRAVITY), "scenario", "gravity")  # type: ignore[no-any-return]

    def byte_count(self, t: Mapping[str, Any], section: str, key: str) -> int | None:
        if key not in t:
            return None
        return self.rule(_rule_byte_count, t[key], section, key)  # type: ignore[no-any-return]

    def seed(self, t: Mapping[str, Any], section: str, key: str) -> int:
        return self.rule(_rule_seed, t.get(key, 0), section, key)  # type: ignore[no-any-return]

    def disturbance_terms(self, v: Any, joints: int) -> tuple[DisturbanceSpec, ...]:
        if v is None:
            return ()
        if not isinstance(v, list) or not all(isinstance(c, dict) for c in v):
            self.fail("disturbance", "terms", "must be an array of tables [[disturbance.terms]]")
        out = []
        for i, c in enumerate(v):
            sec = f"disturbance.terms #{i + 1}"
            if "kind" not in c:
                self.fail(sec, "kind", f"is required (one of {', '.join(DISTURBANCE_KINDS)})")
            kind = self.rule(_rule_disturbance_kind, c["kind"], sec, "kind")
            required, optional = DISTURBANCE_KINDS[kind]
            self.keys(sec, c, ("kind", *required, *optional))
            for k in required:
                if k not in c:
                    self.fail(sec, k, f"is required for a {kind} term")
            values: dict[str, Any] = {}
            for k, rule in _DISTURBANCE_RULES[kind].items():
                values[k] = self.rule(rule, c[k], sec, k) if k in c else optional[k]
                problem = _joint_count_problem(values[k], joints)
                if problem is not None:
                    self.fail(sec, k, problem)
            out.append(DisturbanceSpec(kind=kind, **values))
        return tuple(out)

    def numbers(self, t: Mapping[str, Any], section: str, key: str, n: int | None = None) -> tuple[float, ...]:
        """A list of finite numbers (of length ``n`` if given)."""
        return self.rule(_rule_numbers(n), t[key], section, key)  # type: ignore[no-any-return]

    def rows(self, t: Mapping[str, Any], section: str, key: str, width: int | None = None) -> tuple[tuple[float, ...], ...]:
        """A list of equally long lists of finite numbers."""
        return self.rule(_rule_rows(width), t[key], section, key)  # type: ignore[no-any-return]

    def inertia(self, t: Mapping[str, Any], section: str, key: str) -> Any:
        """3 principal moments or a 3x3 matrix, as rows of 3x3."""
        return self.rule(_rule_inertia, t[key], section, key)

    def own_arm(self, t: Mapping[str, Any], suffix: str) -> tuple[str, list[DhSpec], list[LinkSpec]]:
        """Robot 1's (``suffix`` "") or robot 2's ("2") arm: ``arm{suffix}`` a preset, or
        ``[[system.dh{suffix}]]`` rows (with optional ``lower``, ``upper`` limits) and
        ``[[system.links{suffix}]]`` tables for an arm of one's own."""
        sec = "system"
        dk, lk = f"dh{suffix}", f"links{suffix}"
        arm = self.string(t, sec, f"arm{suffix}", "dh" if dk in t else "paper")
        dh: list[DhSpec] = []
        links: list[LinkSpec] = []
        if arm == "dh" or dk in t or lk in t:
            problem = _arm_tables_problem(arm, suffix, t.get(dk), t.get(lk)) if arm != "dh" else None
            if problem is not None:
                self.fail(sec, *problem)
            for k in (dk, lk):
                if not isinstance(t.get(k), list) or not t[k] or not all(isinstance(r, dict) for r in t[k]):
                    self.fail(sec, k, f"an arm of your own needs [[system.{k}]] tables, one per joint")
            for i, row in enumerate(t[dk]):
                s = f"system.{dk} #{i + 1}"
                self.keys(s, row, ("d", "a", "alpha", "offset", "lower", "upper"))
                for k in ("d", "a", "alpha"):
                    if k not in row:
                        self.fail(s, k, "is required (m or rad)")
                lower, upper = (self.number(row, s, k, 0.0) if k in row else None for k in ("lower", "upper"))
                problem = _limits_problem(lower, upper)
                if problem is not None:
                    self.fail(s, *problem)
                if _limited_rows_problem([r.lower is not None for r in dh] + [lower is not None]) is not None:
                    self.fail(s, "lower", _LIMITED_ROWS)
                dh.append(DhSpec(*(self.number(row, s, k, 0.0) for k in ("d", "a", "alpha", "offset")), lower, upper))
            problem = _arm_tables_problem(arm, suffix, dh, t[lk])
            if problem is not None:
                self.fail(sec, *problem)
            for i, row in enumerate(t[lk]):
                s = f"system.{lk} #{i + 1}"
                self.keys(s, row, ("mass", "com", "inertia"))
                for k in ("mass", "com", "inertia"):
                    if k not in row:
                        self.fail(s, k, "is required")
                links.append(LinkSpec(self.positive(row, s, "mass", None), self.numbers(row, s, "com", 3), self.inertia(row, s, "inertia")))  # type: ignore[arg-type]
        else:
            self.rule(_rule_arm(suffix), arm, sec, f"arm{suffix}")
        return arm, dh, links

    def system(self, t: Mapping[str, Any]) -> SystemSpec:
        sec = "system"
        self.keys(sec, t, ("arm", "dh", "links", "arm2", "dh2", "links2", "plate", *_SYSTEM_POSES, "home1", "home2"))
        arm, dh, links = self.own_arm(t, "")
        second = any(k in t for k in ("arm2", "dh2", "links2"))
        arm2, dh2, links2 = self.own_arm(t, "2") if second else (None, [], [])
        plate = self.table(t, "plate") if "plate" in t else {}
        self.keys("system.plate", plate, ("mass", "size", "inertia"))
        n1 = len(dh) if arm == "dh" else ARM_PRESETS[arm]
        n2 = n1 if arm2 is None else (len(dh2) if arm2 == "dh" else ARM_PRESETS[arm2])
        values: dict[str, Any] = {k: (self.pose(t, sec, k) if k in t else None) for k in _SYSTEM_POSES}
        for k, n in (("home1", n1), ("home2", n2)):
            values[k] = self.numbers(t, sec, k, n) if k in t else None
        problem = _pair_problem(values)
        if problem is not None:
            self.fail(sec, *problem)
        spec = SystemSpec(
            arm=arm,
            dh=tuple(dh),
            links=tuple(links),
            arm2=arm2,
            dh2=tuple(dh2),
            links2=tuple(links2),
            plate_mass=self.positive(plate, "system.plate", "mass", None),
            plate_size=self.numbers(plate, "system.plate", "size", 3) if "size" in plate else None,  # type: ignore[arg-type]
            plate_inertia=self.inertia(plate, "system.plate", "inertia") if "inertia" in plate else None,
            **values,
        )
        if not spec.is_default:
            self.check_system(spec)
        return spec

    def check_system(self, spec: SystemSpec) -> None:
        """Builds the system once so that the file, section and key are in its errors."""
        problem = _system_problem(spec)
        if problem is not None:
            self.fail(*problem)

    def multiple_of_step(self, sim: Mapping[str, Any], key: str, default: float, step: float, step_given: bool) -> None:
        """The core's rule (``SimConfig::schedule``), checked where the file is known."""
        v = self.positive(sim, "simulation", key, default)
        problem = _step_problem(v, step, key)
        if problem is not None:
            given = "" if key in sim else f" (the default {key})"
            # A step longer than the period is the step's fault, if the file gave one.
            # (An infinite ratio is the step's too: far too short.)
            where = "plant_step" if step_given and not (math.isfinite(v / step) and round(v / step) >= 1) else key
            self.fail("simulation", where, problem + given)

    def check_start(self, spec: SystemSpec, traj: TrajectorySpec, error: Pose | None) -> None:
        """The plant's start pose (path start plus [initial] error) must be one the arms
        can take; the core says why not, this says which key."""
        problem = _start_problem(_spec_system(spec), traj.start, error)
        if problem is not None:
            key, why = problem
            self.fail(*(("trajectory", "start") if key == "start" else ("initial", "error")), why)

    def trajectory(self, tr: Mapping[str, Any]) -> TrajectorySpec:
        sec = "trajectory"
        kind = self.string(tr, sec, "kind", "quintic")
        if kind not in TRAJECTORY_KINDS:
            self.fail(sec, "kind", f"must be one of {', '.join(TRAJECTORY_KINDS)}, got {kind!r}")
        for k in tr:
            if k != "kind" and k not in _TRAJECTORY_KEYS[kind]:
                self.fail(sec, k, _not_a_trajectory_key(kind))
        points: tuple[Pose, ...] = ()
        times: tuple[float, ...] = ()
        ts: tuple[float, ...] = ()
        xi: tuple[tuple[float, ...], ...] = ()
        start: Pose | None = self.pose(tr, sec, "start") if "start" in tr else None
        if kind == "via":
            for k in ("points", "times"):
                if k not in tr:
                    self.fail(sec, k, "is required for a via trajectory")
            points = self.rows(tr, sec, "points", 6)  # type: ignore[assignment]
            times = self.numbers(tr, sec, "times", len(points))
            start = start or points[0]
        elif kind == "sampled":
            for k in ("t", "xi"):
                if k not in tr:
                    self.fail(sec, k, "is required for a sampled trajectory")
            xi = self.rows(tr, sec, "xi")
            ts = self.numbers(tr, sec, "t", len(xi))
            if start is None:
                if len(xi[0]) != 6:
                    self.fail(sec, "start", "is required when xi holds free coordinates (the plant's full start pose)")
                start = xi[0]  # type: ignore[assignment]
        if start is None:
            self.fail(sec, "start", "is required (the plate pose [x, y, z, roll, pitch, yaw], m and rad)")
        end = self.pose(tr, sec, "end") if "end" in tr else None
        if kind == "quintic" and end is None:
            self.fail(sec, "end", "is required for a quintic trajectory")
        target: str | None = None
        if kind == "callable":
            if "callable" not in tr:
                self.fail(sec, "callable", 'is required with kind = "callable": "module:attribute"')
            target = self.rule(_rule_target, tr["callable"], sec, "callable")
            if "duration" not in tr:
                self.fail(sec, "duration", "is required for a callable trajectory (the span it is sampled over, s)")
        return TrajectorySpec(
            kind=kind, start=start, end=end, duration=self.positive(tr, sec, "duration", None),
            points=points, times=times, t=ts, xi=xi, callable=target, dt=self.positive(tr, sec, "dt", None),
        )

    def string(self, t: Mapping[str, Any], section: str, key: str, default: str) -> str:
        return self.rule(_rule_string, t.get(key, default), section, key)  # type: ignore[no-any-return]

    def pose(self, t: Mapping[str, Any], section: str, key: str) -> Pose:
        return self.rule(_rule_pose, t[key], section, key)  # type: ignore[no-any-return]

    def controllers(self, v: Any) -> tuple[ControllerSpec, ...]:
        if v is None:
            self.fail("", "controllers", "at least one [[controllers]] entry with a kind is required")
        if not isinstance(v, list) or not all(isinstance(c, dict) for c in v):
            self.fail("", "controllers", "must be an array of tables [[controllers]]")
        specs = []
        labels: set[str] = set()
        for i, c in enumerate(v):
            sec = f"controllers #{i + 1}"
            self.keys(sec, c, ("kind", "label", "gains", "expect", "squeeze", "callable"))
            known = ", ".join((*CONTROLLER_KINDS, PYTHON_KIND))
            if "kind" not in c:
                self.fail(sec, "kind", f"is required (one of {known})")
            kind = self.string(c, sec, "kind", "")
            if kind not in CONTROLLER_KINDS and kind != PYTHON_KIND:
                self.fail(sec, "kind", f"unknown controller kind {kind!r} (known: {known})")
            problem = _controller_keys_problem(kind, "callable" in c, "squeeze" in c)
            if problem is not None:
                self.fail(sec, *problem)
            target = None
            if kind == PYTHON_KIND:
                if "callable" not in c:
                    self.fail(sec, "callable", 'is required with kind = "python": "module:attribute"')
                target = self.rule(_rule_target, c["callable"], sec, "callable")
            gains = self.rule(_rule_gains, c.get("gains", {}), sec, "gains")
            expect = self.string(c, sec, "expect", "completes")
            if expect not in EXPECTATIONS:
                self.fail(sec, "expect", f"must be one of {', '.join(EXPECTATIONS)}, got {expect!r}")
            squeeze = self.rule(_rule_squeeze, c["squeeze"], sec, "squeeze") if "squeeze" in c else None
            label = self.rule(_rule_label, c["label"], sec, "label") if "label" in c else ""
            spec = ControllerSpec(
                kind=kind,
                label=label,
                gains=dict(gains),
                expect=expect,
                squeeze=squeeze,
                callable=target,
            )
            # Labels name the output files (figures, npz keys): two labels that differ only
            # in case or punctuation ("PD", "pd") would write the same files.
            key = _file_key(spec.name)
            if key in labels:
                self.fail(sec, "label", f"{spec.name!r} is used twice (labels are compared as file names, ignoring case and punctuation: {key!r}); give each controller its own label")
            labels.add(key)
            specs.append(spec)
        return tuple(specs)


# --- writing -----------------------------------------------------------------------


def _key(k: str) -> str:
    """A TOML key: bare if TOML allows it (A-Za-z0-9_-), else quoted (an identifier such
    as "kα" is a Python keyword argument a bare TOML key cannot be)."""
    return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else _value(k)


def _value(v: Any) -> str:
    if isinstance(v, np.generic):  # a numpy scalar (a seed from rng.integers, say) as its Python value
        v = v.item()
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        # A TOML basic string: backslash, quote and every control character escaped
        # (a raw \r or \x7f made output that loads could not read back).
        out = []
        for ch in v:
            if ch in ('"', "\\"):
                out.append("\\" + ch)
            elif ch == "\n":
                out.append("\\n")
            elif ord(ch) < 0x20 or ord(ch) == 0x7F:
                out.append(f"\\u{ord(ch):04X}")
            else:
                out.append(ch)
        return '"' + "".join(out) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    raise ScenarioError(f"cannot write {v!r} to TOML")


def _dump_system(y: SystemSpec) -> list[str]:
    lines = ["[system]", f"arm = {_value(y.arm)}"]
    if y.arm2 is not None:
        lines.append(f"arm2 = {_value(y.arm2)}")
    for k in (*_SYSTEM_POSES, "home1", "home2"):
        v = getattr(y, k)
        if v is not None:
            lines.append(f"{k} = {_value(list(v))}")
    plate = [(k, getattr(y, f"plate_{k}")) for k in ("mass", "size", "inertia")]
    if any(v is not None for _, v in plate):
        lines += ["", "[system.plate]"]
        for k, v in plate:
            if v is not None:
                lines.append(f"{k} = {_value(v if not isinstance(v, tuple) else [list(r) if isinstance(r, tuple) else r for r in v])}")
    for suffix, dh, links in (("", y.dh, y.links), ("2", y.dh2, y.links2)):
        for r in dh:
            lines += ["", f"[[system.dh{suffix}]]", f"d = {_value(r.d)}", f"a = {_value(r.a)}", f"alpha = {_value(r.alpha)}",
                      f"offset = {_value(r.offset)}"]
            if r.lower is not None and r.upper is not None:
                lines += [f"lower = {_value(r.lower)}", f"upper = {_value(r.upper)}"]
        for lk in links:
            lines += ["", f"[[system.links{suffix}]]", f"mass = {_value(lk.mass)}", f"com = {_value(list(lk.com))}",
                      f"inertia = {_value([list(r) for r in lk.inertia])}"]
    return [*lines, ""]


def _dump(s: Scenario) -> str:
    lines = ["[scenario]"]
    lines += [f"name = {_value(s.name)}", f"description = {_value(s.description)}"]
    lines += [f"system = {_value(s.system)}", f"gravity = {_value(s.gravity)}", ""]
    if not s.system_spec.is_default:
        lines += _dump_system(s.system_spec)
    lines.append("[trajectory]")
    t = s.trajectory
    lines += [f"kind = {_value(t.kind)}", f"start = {_value(list(t.start))}"]
    if t.end is not None:
        lines.append(f"end = {_value(list(t.end))}")
    if t.kind == "via":
        lines += [f"points = {_value([list(p) for p in t.points])}", f"times = {_value(list(t.times))}"]
    elif t.kind == "sampled":
        lines += [f"t = {_value(list(t.t))}", f"xi = {_value([list(r) for r in t.xi])}"]
    elif t.kind == "quintic":
        lines.append(f"duration = {_value(t.duration)}")
    elif t.kind == "callable":
        lines += [f"callable = {_value(t.callable)}", f"duration = {_value(t.duration)}", f"dt = {_value(t.dt)}"]
    lines += ["", "[initial]", f"error = {_value(list(s.initial_error))}", ""]
    lines += ["[simulation]", f"duration = {_value(s.duration)}", f"plant_step = {_value(s.plant_step)}"]
    lines += [f"control_period = {_value(s.control_period)}", f"log_period = {_value(s.log_period)}"]
    lines += [f"settling_tolerance = {_value(s.settling_tolerance)}"]
    if s.max_log_bytes is not None:
        lines.append(f"max_log_bytes = {_value(s.max_log_bytes)}")
    lines.append("")
    if s.disturbance == 0.0:
        lines += ["[disturbance]", 'kind = "none"', ""]
    else:
        lines += ["[disturbance]", 'kind = "paper"', f"amplitude = {_value(s.disturbance)}", ""]
    for term in s.disturbance_terms:
        lines += ["[[disturbance.terms]]", f"kind = {_value(term.kind)}"]
        lines += [f"{k} = {_value(v)}" for k, v in term.fields().items()]
        lines.append("")
    if s.measurement_noise != MeasurementNoiseSpec():
        # (a seed without deviations too: loads(s.to_toml()) == s)
        m = s.measurement_noise
        lines += ["[measurement_noise]", f"position = {_value(m.position)}", f"velocity = {_value(m.velocity)}"]
        lines += [f"seed = {_value(m.seed)}", ""]
    lines.append("[uncertainty]")
    for f in dataclasses.fields(Uncertainty):
        v = getattr(s.uncertainty, f.name)
        if v is not None:
            lines.append(f"{f.name} = {_value(v)}")
    for c in s.controllers:
        lines += ["", "[[controllers]]", f"kind = {_value(c.kind)}"]
        if c.label:
            lines.append(f"label = {_value(c.label)}")
        if c.expect != "completes":
            lines.append(f"expect = {_value(c.expect)}")
        if c.squeeze is not None:
            lines.append(f"squeeze = {_value(c.squeeze)}")
        if c.callable is not None:
            lines.append(f"callable = {_value(c.callable)}")
        lines.append("[controllers.gains]")
        lines += [f"{_key(k)} = {_value(v)}" for k, v in c.gains.items()]
    return "\n".join(lines) + "\n"


# --- running -----------------------------------------------------------------------


@dataclass(frozen=True)
class RunResult:
    """One controller's run of a scenario."""

    spec: ControllerSpec
    result: coopctl.SimResult
    #: s, wall time including set-up.
    wall_time: float
    #: The controller's resolved gains (``Controller.gains``; a Python controller's
    #: ``gains`` attribute if it has a dict there, else empty).
    gains: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return self.spec.name

    @property
    def as_expected(self) -> bool:
        """Whether the outcome is the one the scenario expects (see ``ControllerSpec.expect``)."""
        failed = self.result.outcome == "failed"
        return failed == (self.spec.expect == "fails")


@dataclass(frozen=True)
class ScenarioResult:
    scenario: Scenario
    runs: tuple[RunResult, ...]


def available_controllers() -> list[str]:
    """Controller kinds this build of coopctl has constructors for."""
    return [k for k in CONTROLLER_KINDS if hasattr(coopctl.Controller, k)]


@functools.lru_cache(maxsize=64)
def _spec_system(spec: SystemSpec) -> coopctl.DualArm:
    """The system of ``spec``, built once per spec (a ``DualArm`` is immutable, so runs,
    threads and the start checks share it; a batch's runs of one system no longer each
    build it under the GIL)."""
    return spec.build()


def _hold_problem(system: coopctl.DualArm, pose: Any) -> str | None:
    """Why a plant of ``system`` cannot start at rest at ``pose`` (the core's reason:
    out of reach, an orientation a 5-DOF arm cannot take, joint limits, a singular
    configuration, a non-finite pose), or None if it can."""
    try:
        coopctl.Plant(system, pose)
    except (coopctl.CoopctlError, ValueError) as exc:
        return str(exc)
    return None


def _start_problem(system: coopctl.DualArm, start: Pose, error: Pose | None) -> tuple[str, str] | None:
    """Why the plant's start pose (the path start plus the initial error) is not one the
    arms of ``system`` can hold, as (``"start"`` or ``"error"``: the key to blame, the
    reason), or None if they can: the reader's rule and the ``Scenario``'s, one home. The
    path's own start is checked first (the path starts there, whatever the error), then
    the plant's; both as the plant itself is built."""
    alone = _hold_problem(system, np.asarray(start, dtype=float))
    if alone is not None:
        return "start", f"the plate pose is not one the arms can hold: {alone}"
    if error is None or not any(error):
        return None
    with np.errstate(over="ignore"):  # an infinite sum is the core's to name
        pose = np.asarray(start, dtype=float) + np.asarray(error, dtype=float)
    problem = _hold_problem(system, pose)
    if problem is None:
        return None
    free = system.free_coordinates
    moved = [n for n, e in zip(("x", "y", "z", "roll", "pitch", "yaw"), error) if e != 0.0 and n not in free]
    why = (
        f"it moves {', '.join(moved)}, which this system's closed chain does not leave free "
        f"(free coordinates: {', '.join(free)}); "
        if moved
        else ""
    )
    return "error", f"the plant's start pose {[round(float(x), 6) for x in pose]} (start + error) cannot be held: {why}{problem}"


def _system_problem(spec: SystemSpec) -> tuple[str, str, str] | None:
    """Why the core refuses to build the system of ``spec``, as (section, key, reason) in
    the reader's terms, or None: the ``[system]`` reader's rule and the ``Scenario``'s."""
    try:
        _spec_system(spec)
    except (ValueError, TypeError, coopctl.CoopctlError) as exc:
        msg = str(exc)
        head, sep, rest = msg.partition(": ")
        key = _SYSTEM_KEYS.get(head)
        if key is not None and sep:
            return "system", key, rest
        # The arm's own tables: "<arm>: <field> of link <i>: <reason>" (i from 1).
        link = re.match(r"^[^:]+: (\w+) of link (\d+): (.*)$", msg, flags=re.S)
        if link is not None and "dh" in (spec.arm, spec.arm2):
            field, i, reason = link.groups()
            table = "links" if field in ("mass", "com", "inertia") else "dh"
            suffix = "2" if msg.startswith("dh2:") else ""
            return f"system.{table}{suffix} #{i}", field, reason
        # A pose the arms cannot take is a fact of the reference pose (or the preset's).
        return "system", "reference_pose", f"the system cannot be built there: {msg}"
    return None


def check_controllers(scenario: Scenario) -> None:
    """Raises ``ScenarioError`` if a controller kind has no constructor in this build."""
    have = available_controllers()
    for i, c in enumerate(scenario.controllers):
        if c.kind == PYTHON_KIND:
            continue
        if c.kind not in have:
            raise ScenarioError(
                f"scenario {scenario.name!r}: controllers #{i + 1} ({c.name!r}): controller kind {c.kind!r} "
                f"is not available in this build of coopctl (available: {', '.join(have)})"
            )
    # (Two labels naming the same files: refused by Scenario itself.)


def build_system(scenario: Scenario) -> coopctl.DualArm:
    """The plant's system of the scenario (its ``[system]`` table)."""
    if scenario.system != "paper":
        raise ScenarioError(f"scenario {scenario.name!r}: unknown system {scenario.system!r}")
    try:
        system = _spec_system(scenario.system_spec)
    except (ValueError, TypeError, coopctl.CoopctlError) as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: [system]: {exc}") from None
    return system if scenario.gravity == system.gravity else system.with_gravity(scenario.gravity)


#: Modules loaded from a scenario's directory (or the current one), by (directory,
#: top-level name), with their file's mtime: each directory's own copy under a private
#: name, so that two scenarios with a ``mylaw.py`` each run their own (one
#: ``sys.modules["mylaw"]`` ran the first one found for both); an edited file is loaded
#: again.
_DIRECTORY_MODULES: dict[tuple[str, str], tuple[Any, int | None]] = {}
#: One lock per (directory, name), taken only while that module loads (a global lock
#: held across a user's import deadlocked against a module that loads another as it
#: loads); _KEY_LOCKS_LOCK guards the table for an instant.
_KEY_LOCKS: dict[tuple[str, str], threading.RLock] = {}
_KEY_LOCKS_LOCK = threading.Lock()


def _module_file(module: Any) -> str | None:
    f = getattr(module, "__file__", None) or next(iter(getattr(module, "__path__", None) or []), None)
    return os.path.realpath(f) if isinstance(f, str) else None


def _module_home(module: Any) -> str | None:
    """The directory a module was imported from (a package's: the one holding it; a
    namespace package's ``__path__`` is its own directory)."""
    f = _module_file(module)
    if f is None:
        return None
    home = os.path.dirname(f)
    if getattr(module, "__path__", None) is not None and not os.path.isdir(f):
        return os.path.dirname(home)
    return home


def _mtime(path: str | None) -> int | None:
    try:
        return os.stat(path).st_mtime_ns if path else None
    except OSError:
        return None


def _library_prefixes() -> tuple[str, ...]:
    import site

    places = {sys.prefix, sys.base_prefix, sys.exec_prefix, sys.base_exec_prefix}
    try:
        places.update(site.getsitepackages())
        places.add(site.getusersitepackages())
    except AttributeError:  # a virtualenv's old site module
        pass
    return tuple(os.path.join(os.path.realpath(p), "") for p in places if p)


def _library_module(module: Any) -> bool:
    """A module of the standard library or an installed package (or a built-in one):
    not one of the user's files."""
    f = _module_file(module)
    return f is None or f.startswith(_library_prefixes())


def _imported_names(origin: str) -> set[str]:
    """The top-level module names a source file imports absolutely (in functions too;
    not under ``if TYPE_CHECKING:``, which never runs)."""
    import ast

    try:
        with open(origin, "rb") as fh:
            tree = ast.parse(fh.read(), origin)
    except (OSError, SyntaxError, ValueError):
        return set()  # its import says what is wrong with it
    skipped: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skipped.update(id(n) for b in node.body for n in ast.walk(b))
    imported = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            imported.update(a.name.partition(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            imported.add(node.module.partition(".")[0])
    return imported


def _sibling_conflict(where: str, top: str, origin: str) -> str | None:
    """Why a module about to load from ``where`` would run another file than the one
    beside it, or None: it imports a module that lies beside it, but the process
    already has a user module of that name from elsewhere (another scenario's directory,
    the current one), and Python keeps one module per name. Read from the file's own
    import statements (those inside functions too)."""
    for name in sorted(_imported_names(origin) - {top}):
        here = os.path.join(where, name)
        beside = here + ".py" if os.path.isfile(here + ".py") else here if os.path.isdir(here) else None
        if beside is None:
            continue
        other = sys.modules.get(name)
        if other is None or _library_module(other) or _module_home(other) == where:
            continue
        mine = os.path.realpath(beside if not os.path.isfile(os.path.join(here, "__init__.py")) else os.path.join(here, "__init__.py"))
        if _module_file(other) == mine:  # the same file, reached through a link
            continue
        return (
            f"{os.path.join(where, os.path.basename(origin))} imports {name!r}, which lies beside it, but this process "
            f"already has a module {name!r} from {_module_file(other)}: Python keeps one module per name, so it would "
            "run that one; rename one of the two (or run these scenarios in separate processes)"
        )
    return None


def _import_from_directory(directory: str, module_name: str) -> Any:
    """``module_name`` imported from ``directory`` alone, or None if it is not there. The
    top-level module or package is loaded under a private name (kept per directory, and
    loaded again when its file changes, from its source); its own imports of modules
    beside it see ``directory`` on ``sys.path`` while it loads, and one that the process
    already has from another file is refused rather than run in its place. A module the
    process already imported from that very directory under its name (a script beside
    the scenario did ``import mylaw``) is that module."""
    import hashlib
    import importlib.machinery
    import importlib.util

    top, _, rest = module_name.partition(".")
    where = os.path.realpath(directory)
    current = sys.modules.get(top)
    if current is not None and _module_home(current) == where:
        return importlib.import_module(module_name)
    with _KEY_LOCKS_LOCK:
        lock = _KEY_LOCKS.setdefault((where, top), threading.RLock())
    with lock:
        found = importlib.machinery.PathFinder.find_spec(top, [where])
        if found is None:
            return None
        cached = _DIRECTORY_MODULES.get((where, top))
        if found.origin is None:
            # A namespace package (a directory without __init__.py): nothing to run,
            # its submodules load through its path.
            if cached is None:
                private = f"_coopctl_scenario_{hashlib.sha1(where.encode()).hexdigest()[:12]}_{top}"
                spec = importlib.machinery.ModuleSpec(private, None, is_package=True)
                spec.submodule_search_locations = list(found.submodule_search_locations or [])
                sys.modules[private] = importlib.util.module_from_spec(spec)
                cached = _DIRECTORY_MODULES[(where, top)] = (sys.modules[private], None)
            return _submodule(cached[0], where, top, rest)
        if cached is not None and cached[1] == _mtime(found.origin):
            module = cached[0]
        else:
            problem = _sibling_conflict(where, top, found.origin) if found.origin.endswith(".py") else None
            if problem is not None:
                raise ImportError(problem, name=top, path=found.origin)
            private = f"_coopctl_scenario_{hashlib.sha1(where.encode()).hexdigest()[:12]}_{top}"
            spec = importlib.util.spec_from_file_location(private, found.origin, submodule_search_locations=found.submodule_search_locations)
            if spec is None or spec.loader is None:
                return None
            module = importlib.util.module_from_spec(spec)
            sys.modules[private] = module
            sys.path.insert(0, where)
            try:
                if found.origin.endswith(".py"):
                    # From the source itself: a cached .pyc of an edited file of the same
                    # size within the same second would run the old code. (Without this
                    # file's own __future__ imports: dont_inherit.)
                    with open(found.origin, "rb") as fh:
                        code = compile(fh.read(), found.origin, "exec", dont_inherit=True)
                    exec(code, module.__dict__)
                else:
                    spec.loader.exec_module(module)
                # Checked again after it ran: another thread's load, its directory on
                # sys.path at the same time, may have given it that directory's module.
                problem = _sibling_conflict(where, top, found.origin) if found.origin.endswith(".py") else None
                if problem is not None:
                    raise ImportError(problem, name=top, path=found.origin)
            except BaseException:
                sys.modules.pop(private, None)
                sys.path.remove(where)
                raise
            sys.path.remove(where)
            _DIRECTORY_MODULES[(where, top)] = (module, _mtime(found.origin))
        return _submodule(module, where, top, rest)


def _submodule(module: Any, where: str, top: str, rest: str) -> Any:
    """``module`` (a directory's, under its private name) or its submodule ``rest``,
    imported with the directory on sys.path while it loads, as its package had; a
    missing one is named as written, not by the private name."""
    if not rest:
        return module
    sys.path.insert(0, where)
    try:
        return importlib.import_module(f"{module.__name__}.{rest}")
    except ModuleNotFoundError as exc:
        if exc.name is None or not exc.name.startswith(module.__name__):
            raise
        real = top + exc.name[len(module.__name__) :]
        raise ModuleNotFoundError(f"No module named {real!r} (in {where})", name=real) from None
    finally:
        sys.path.remove(where)


def load_callable(target: str, directory: str | None = None) -> Any:
    """The object ``"module:attribute"`` names (dots in the attribute walk into it). The
    module is looked for in ``directory`` first (a scenario's: ``Scenario.directory``;
    the module beside a scenario is the one it means, whatever else is on ``sys.path``:
    the same file however coopctl is launched), then on ``sys.path``, then in the
    current directory; each directory's copy of the module named is its own (under a
    private name), so two scenarios with a same-named module beside each run each their
    own, and it is loaded again when its file changes. The modules it imports are
    Python's, one per name: one beside it that the process already has from another
    file is refused (``ImportError`` naming both) rather than run in its place. A
    ``target`` that is not such a string raises ``TypeError`` (not a str) or
    ``ValueError``."""
    try:
        _rule_target(target)
    except _Invalid as exc:
        msg = f"load_callable: target: {exc.reason}"
        raise (TypeError(msg) if exc.type_error else ValueError(msg)) from None
    module_name, _, attr = target.partition(":")
    top = module_name.split(".")[0]
    module = _import_from_directory(directory, module_name) if directory else None
    if module is None:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != top:
                raise
            module = _import_from_directory(os.getcwd(), module_name)
            if module is None:
                places = [*([directory] if directory else []), "sys.path", os.getcwd()]
                raise ModuleNotFoundError(
                    f"No module named {top!r} (looked in {', '.join(p if p == 'sys.path' else repr(os.path.abspath(p)) for p in places)})",
                    name=top,
                ) from None
    obj: Any = module
    walked = module_name
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            where = getattr(module, "__file__", None)
            raise AttributeError(f"{walked} has no attribute {part!r}" + (f" (the module loaded from {where})" if where else "")) from None
        walked += f".{part}" if walked != module_name else f":{part}"
    return obj


def build_python_controller(scenario: Scenario, spec: ControllerSpec, belief: coopctl.DualArm) -> Any:
    """The controller a ``kind = "python"`` entry names (see ``ControllerSpec.callable``)."""
    where = f"scenario {scenario.name!r}: controller {spec.name!r} (python)"
    assert spec.callable is not None
    try:
        obj = load_callable(spec.callable, scenario.directory)
    except (ImportError, AttributeError) as exc:
        raise ScenarioError(f"{where}: callable = {spec.callable!r} cannot be loaded: {exc}") from None
    except (Exception, SystemExit) as exc:  # the module raised as it was imported: its bug, named
        raise ScenarioError(f"{where}: callable = {spec.callable!r}: its module raised {type(exc).__name__} as it was imported: {exc}") from exc
    if isinstance(obj, type):
        try:
            obj = obj(belief, **dict(spec.gains))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{where}: {spec.callable}(system, **gains): {exc}") from None
        except Exception as exc:  # a bug in the class: still a controller that cannot be built
            raise ScenarioError(f"{where}: {spec.callable}(system, **gains) raised {type(exc).__name__}: {exc}") from None
    elif spec.gains:
        raise ScenarioError(f"{where}: gains are given but {spec.callable} is not a class to pass them to")
    if not callable(obj):
        raise ScenarioError(f"{where}: {spec.callable} is not callable as controller(t, measurement, reference)")
    return obj


def build_controller(scenario: Scenario, spec: ControllerSpec, system: coopctl.DualArm) -> Any:
    """``Controller.<kind>`` on the scenario's uncertain model of ``system`` (or the
    Python controller of a ``kind = "python"`` entry)."""
    u = scenario.uncertainty
    belief = coopctl.scaled_system(
        system,
        payload_mass=u.payload_mass,
        payload_inertia=u.payload_inertia,
        link_mass=u.link_mass,
        link_inertia=u.link_inertia,
    )
    if spec.kind == PYTHON_KIND:
        return build_python_controller(scenario, spec, belief)
    ctor: Callable[..., coopctl.Controller] | None = getattr(coopctl.Controller, spec.kind, None)
    if ctor is None:
        check_controllers(dataclasses.replace(scenario, controllers=(spec,)))
        raise AssertionError("unreachable")
    try:
        controller = ctor(belief, **dict(spec.gains))
        if spec.squeeze is not None:
            controller.set_squeeze(spec.squeeze)
        return controller
    except TypeError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: controller {spec.name!r} ({spec.kind}): gains: {exc}") from None
    except ValueError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: controller {spec.name!r} ({spec.kind}): {exc}") from None


def build_trajectory(scenario: Scenario, system: coopctl.DualArm) -> coopctl.Trajectory:
    t = scenario.trajectory
    if t.kind == "hold":
        return coopctl.Trajectory.hold(np.asarray(t.start)[system.free_indices])
    if t.kind == "via":
        return coopctl.Trajectory.via(np.asarray(t.points), np.asarray(t.times), system=system)
    if t.kind == "sampled":
        rows = np.asarray(t.xi)
        return coopctl.Trajectory.sampled(np.asarray(t.t), rows, system=system if rows.shape[1] == 6 else None)
    if t.kind == "callable":
        assert t.callable is not None
        where = f"scenario {scenario.name!r}: [trajectory] callable"
        try:
            f = load_callable(t.callable, scenario.directory)
        except (ImportError, AttributeError) as exc:
            raise ScenarioError(f"{where} = {t.callable!r} cannot be loaded: {exc}") from None
        except (Exception, SystemExit) as exc:  # the module raised as it was imported
            raise ScenarioError(f"{where} = {t.callable!r}: its module raised {type(exc).__name__} as it was imported: {exc}") from exc
        if not callable(f):
            raise ScenarioError(f"{where}: {t.callable} is not callable as f(t)")
        return coopctl.Trajectory.from_callable(f, t.duration, dt=t.dt)
    assert t.end is not None
    return coopctl.Trajectory.quintic(t.start, t.end, t.duration, system=system)


def path_pose(scenario: Scenario, system: coopctl.DualArm, trajectory: coopctl.Trajectory, t: float) -> np.ndarray:
    """The object pose (6,) on the scenario's path at time ``t`` (s): the free
    coordinates sampled from ``trajectory``, the dependent ones where the closed chain
    puts them there (``DualArm.object_model``; for a pair whose dependent coordinates stay
    still, the ``[trajectory] start``'s, as before)."""
    pose = np.asarray(scenario.trajectory.start, dtype=float).copy()
    xi, _, _ = trajectory.sample(t)
    pose[system.free_indices] = xi
    if not system.dependent_coordinates_move:
        return pose
    try:
        completed = np.asarray(system.object_model(xi, np.zeros(len(xi))).x0, dtype=float)
    except coopctl.CoopctlError:
        return pose  # off the reference's branch: the free coordinates are still right
    return completed


def _note_run(exc: BaseException, scenario: Scenario, spec: ControllerSpec) -> None:
    """Notes on ``exc`` which run of a batch it came from (the core's errors name only
    the argument); the exception and its type are kept."""
    exc.add_note(f"in scenario {scenario.name!r}, controller {spec.name!r}")


#: One lock per Python controller object that runs share (a module-level instance or
#: a bound method's instance a ``callable`` names, not a class each run instantiates),
#: by id, with a weak reference to the object where it takes one (an object of a
#: reloaded module is let go): runs of it on a thread pool take turns instead of
#: failing with BusyError.
_SHARED_CONTROLLERS: dict[int, tuple[Callable[[], Any], threading.Lock]] = {}
_SHARED_CONTROLLERS_LOCK = threading.Lock()


def _shared_controller_lock(controller: Any) -> threading.Lock | contextlib.nullcontext[None]:
    """The lock of the object ``simulate`` claims for a run of ``controller`` (the core's
    rule, ``pylaw::Claim``): a bound method's instance, any other callable object itself;
    a plain function carries no state and is not claimed, so its runs need no turns."""
    import types
    import weakref

    if isinstance(controller, types.MethodType):
        owner = controller.__self__
    elif isinstance(controller, (types.FunctionType, types.BuiltinFunctionType, types.BuiltinMethodType)):
        return contextlib.nullcontext()
    else:
        owner = controller
    key = id(owner)
    with _SHARED_CONTROLLERS_LOCK:
        entry = _SHARED_CONTROLLERS.get(key)
        if entry is None or entry[0]() is not owner:
            try:
                ref: Callable[[], Any] = weakref.ref(owner, lambda _: _SHARED_CONTROLLERS.pop(key, None))
            except TypeError:  # no weak references: kept
                ref = lambda: owner  # noqa: E731
            entry = _SHARED_CONTROLLERS[key] = (ref, threading.Lock())
    return entry[1]


def run_controller(scenario: Scenario, spec: ControllerSpec, cancel: Any = None) -> RunResult:
    """Simulates one controller of the scenario on a fresh plant; ``cancel`` (a
    ``threading.Event``) stops it early with outcome "interrupted". A Python controller
    (``kind = "python"``) that raises ends its run as "failed" at that sample, its
    ``error`` naming the exception, as a diverging law's does: one faulty controller does
    not take the batch, or ``coopctl run``'s other runs, with it. (``coopctl.simulate``
    itself re-raises it, with that run as ``exc.result``.) Runs of one Python controller
    object that a ``callable`` names (an instance or a bound method's instance; not a
    class, which each run instantiates, nor a plain function, which keeps no state) take
    turns, each from its ``reset()``; the wait is not counted in ``wall_time``."""
    t0 = time.perf_counter()
    try:
        system = build_system(scenario)
        controller = build_controller(scenario, spec, system)
        plant = coopctl.Plant(system, scenario.start_pose)
        shared = spec.kind == "python" and not isinstance(load_callable(spec.callable, scenario.directory), type)  # type: ignore[arg-type]
    except Exception as exc:
        _note_run(exc, scenario, spec)
        raise
    try:
        asked = time.perf_counter()
        with _shared_controller_lock(controller) if shared else contextlib.nullcontext():
            t0 += time.perf_counter() - asked  # the turn waited for is not this run's time
            result = _simulate_scenario(scenario, plant, controller, system, cancel)
    except KeyboardInterrupt as exc:
        # The run up to Ctrl-C, as a RunResult, for run_batch's exc.results.
        partial = getattr(exc, "result", None)
        if isinstance(partial, coopctl.SimResult):
            exc.run_result = RunResult(spec=spec, result=partial, wall_time=time.perf_counter() - t0, gains={})  # type: ignore[attr-defined]
        _note_run(exc, scenario, spec)
        raise
    except (Exception, SystemExit) as exc:  # sys.exit() in a controller fails its run, not the batch
        partial = getattr(exc, "result", None)
        if spec.kind != "python" or not isinstance(partial, coopctl.SimResult) or partial.outcome != "failed":
            _note_run(exc, scenario, spec)
            raise
        result = partial
    try:
        gains = getattr(controller, "gains", {})
    except Exception:  # a Python controller's own property: the run stands without them
        gains = {}
    return RunResult(
        spec=spec, result=result, wall_time=time.perf_counter() - t0, gains=dict(gains) if isinstance(gains, Mapping) else {}
    )


def _simulate_scenario(scenario: Scenario, plant: Any, controller: Any, system: coopctl.DualArm, cancel: Any) -> coopctl.SimResult:
    return coopctl.simulate(
        plant,
        controller,
        build_trajectory(scenario, system),
        duration=scenario.duration,
        plant_step=scenario.plant_step,
        control_period=scenario.control_period,
        log_period=scenario.log_period,
        disturbance=scenario.build_disturbance(),
        measurement_noise=scenario.build_measurement_noise(),
        settling_tolerance=scenario.settling_tolerance,
        max_log_bytes=scenario.max_log_bytes,
        cancel=cancel,
    )


def run_scenario(scenario: Scenario, executor: Executor | None = None, cancel: Any = None) -> ScenarioResult:
    """Runs every controller of the scenario (in ``executor`` if given; ``cancel`` as
    ``run_batch`` takes it)."""
    return run_batch([scenario], executor, cancel=cancel)[0]


def _batch_items(scenarios: Any) -> list[Scenario]:
    """``run_batch``'s ``scenarios`` as a list, every item a ``Scenario`` (else a
    ``TypeError`` naming ``scenarios[i]``)."""
    if isinstance(scenarios, (Scenario, str, bytes, os.PathLike, Mapping)) or not isinstance(scenarios, Iterable):
        raise TypeError(
            f"run_batch: scenarios: expected an iterable of Scenario (e.g. a list), got {type(scenarios).__name__} {scenarios!r}"
        )
    items = list(scenarios)
    for i, s in enumerate(items):
        if not isinstance(s, Scenario):
            hint = (
                "; a name or path is not read for you: use coopctl.Scenario.paper() or coopctl.scenario.load(path)"
                if isinstance(s, (str, os.PathLike))
                else ""
            )
            raise TypeError(f"run_batch: scenarios[{i}]: expected a Scenario, got {type(s).__name__} {s!r}{hint}")
    return items


def _check_executor(executor: Any) -> None:
    """``run_batch``'s ``executor``: ``None`` or an executor instance with ``submit``."""
    if executor is None:
        return
    if isinstance(executor, type):
        raise TypeError(
            f"run_batch: executor: expected None or an executor instance, got the class {executor.__name__} itself "
            f"(create one: {executor.__name__}(max_workers=...))"
        )
    if type(executor).__name__ == "Client" and callable(getattr(executor, "get_executor", None)):
        # A dask Client's own submit returns dask futures, which concurrent.futures
        # cannot wait on.
        raise TypeError("run_batch: executor: a dask Client is not an executor; pass client.get_executor() or use coopctl.batch.dask_map(batch, client)")
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(
            "run_batch: executor: expected None or a concurrent.futures.Executor (ThreadPoolExecutor, "
            f"ProcessPoolExecutor, a dask client.get_executor()) with submit(), got {type(executor).__name__} {executor!r}"
        )


class _EitherSet:
    """``cancel`` for the runs of a thread batch: set when the caller's ``cancel`` is or
    when ``run_batch`` stops the batch (Ctrl-C, an error, a raising progress callback)."""

    def __init__(self, theirs: Any, ours: threading.Event) -> None:
        self._theirs, self._ours = theirs, ours

    def is_set(self) -> bool:
        return self._ours.is_set() or (self._theirs is not None and bool(self._theirs.is_set()))


#: How often (s) ``_as_finished`` looks for futures cancelled without notice.
_CANCEL_POLL = 0.25


def _as_finished(futures: list[Future[RunResult]]) -> Iterator[Future[RunResult]]:
    """``as_completed`` that also yields the futures cancelled without notice: an
    executor's ``shutdown(cancel_futures=True)`` cancels its queued futures without waking
    their waiters, so ``as_completed`` and ``wait`` would wait for them forever. Every
    ``_CANCEL_POLL`` seconds the futures not yet yielded are looked at for cancelled ones."""
    pending = set(futures)
    while pending:
        try:
            for f in as_completed(pending, timeout=_CANCEL_POLL):
                pending.discard(f)
                yield f
        except TimeoutError:
            quiet = [f for f in futures if f in pending and f.cancelled()]  # in the order given
            pending.difference_update(quiet)
            yield from quiet


def run_batch(
    scenarios: Iterable[Scenario], executor: Executor | None = None, progress: Any = None, cancel: Any = None
) -> list[ScenarioResult]:
    """Runs every controller of every scenario, serially or on a ``concurrent.futures``
    executor (every run one ``submit``): threads (``simulate`` releases the GIL), a
    ``ProcessPoolExecutor`` (scenarios and results pickle) or a dask cluster's
    ``client.get_executor()`` (see ``coopctl.batch.dask_map``). Results come back in the
    order given. Controller kinds are checked first.

    ``progress=True`` shows a bar of finished runs on a terminal; a callable is called as
    ``progress(done, total)`` each time a run finishes, in the order they finish.

    ``cancel`` (an object with ``is_set()``, e.g. a ``threading.Event``; it must pickle
    for other processes, e.g. a ``multiprocessing.Manager().Event()``) is passed to every
    run as ``simulate``'s ``cancel``: once set, runs stop with outcome "interrupted" and
    the batch returns them. With a ``ThreadPoolExecutor``, Ctrl-C (KeyboardInterrupt in
    the calling thread) stops the runs in flight the same way within a chunk of plant
    steps.

    When the batch stops on an exception (a run's error, a raising progress callback,
    Ctrl-C), runs not yet started are cancelled; with threads the runs in flight are
    stopped (outcome "interrupted") and waited for, with other executors those not
    finished are left. The exception is re-raised with ``exc.results``: one entry per run,
    scenario by scenario in the order given, each scenario's controllers in order, the
    ``RunResult`` of each run that finished and ``None`` for the others. An executor shut
    down under the batch (``shutdown(cancel_futures=True)``, or any shutdown while the
    batch is still submitting) ends it with ``CancelledError`` naming the first run it
    cancelled or that could not be submitted."""
    from coopctl._progress import reporter

    items = _batch_items(scenarios)
    _check_executor(executor)
    if cancel is not None and not callable(getattr(cancel, "is_set", None)):
        raise TypeError(f"run_batch: cancel: expected None or an object with is_set() (a threading.Event), got {type(cancel).__name__} {cancel!r}")
    if cancel is not None and isinstance(executor, ProcessPoolExecutor):
        # (dask serialises its own way: its distributed.Event reaches its workers.)
        import pickle

        try:
            pickle.dumps(cancel)
        except Exception as exc:
            raise TypeError(
                f"run_batch: cancel: must pickle to reach runs in other processes ({type(cancel).__name__}: {exc}); "
                "use a multiprocessing.Manager().Event() (or a dask distributed.Event)"
            ) from None
    for s in items:
        check_controllers(s)
    jobs = [(s, c) for s in items for c in s.controllers]
    runs: list[RunResult | None] = [None] * len(jobs)
    report = reporter(progress, len(jobs), "runs")
    threads = isinstance(executor, ThreadPoolExecutor)
    stop = threading.Event()
    run_cancel = _EitherSet(cancel, stop) if threads else cancel

    def progressed(done: int) -> None:
        if report is None:
            return
        try:
            report(done, len(jobs))
        except BaseException as exc:
            exc.add_note("raised by the progress callback of run_batch")
            raise

    futures: list[Future[RunResult]] = []
    try:
        if executor is None:
            for k, (s, c) in enumerate(jobs):
                try:
                    runs[k] = run_controller(s, c, cancel)
                except KeyboardInterrupt as exc:
                    runs[k] = getattr(exc, "run_result", None)  # the interrupted run, kept
                    raise
                progressed(k + 1)
        else:
            def cancelled(submit_error: RuntimeError | None = None) -> CancelledError:
                # The first run that did not run: futures finish (and are cancelled) in
                # any order, and one submitted before a failed submit may be cancelled too.
                gone = [i for i, f in enumerate(futures) if f.cancelled()]
                if gone:
                    k, why = gone[0], "an executor shut down with cancel_futures=True cancels what it has not started"
                else:
                    k, why = len(futures), f"the executor was shut down before the batch could submit it: {submit_error}"
                s, c = jobs[k]
                return CancelledError(
                    f"run_batch: run {k + 1} of {len(jobs)} (scenario {s.name!r}, controller {c.name!r}) was cancelled by the executor before it ran ({why})"
                )

            for s, c in jobs:
                # Appended one by one: if the executor is shut down while the batch is
                # still submitting, the runs already submitted are stopped and kept below.
                try:
                    futures.append(executor.submit(run_controller, s, c, run_cancel))
                except RuntimeError as exc:
                    if "shutdown" not in str(exc):
                        raise
                    raise cancelled(exc) from None
            index = {f: k for k, f in enumerate(futures)}
            for done, f in enumerate(_as_finished(futures), start=1):
                k = index[f]
                if f.cancelled():
                    raise cancelled()
                runs[k] = f.result()
                progressed(done)
    except BaseException as exc:
        stop.set()
        for f in futures:
            f.cancel()
        if threads:
            try:
                for _ in _as_finished(futures):  # the runs in flight see ``stop`` within a chunk
                    pass
            except KeyboardInterrupt:
                pass  # a second Ctrl-C: stop waiting, and keep what has finished
        for k, f in enumerate(futures):
            if runs[k] is None and f.done() and not f.cancelled() and f.exception() is None:
                runs[k] = f.result()
        exc.results = runs  # type: ignore[attr-defined]
        raise
    finally:
        close = getattr(report, "close", None)
        if close is not None:
            close()
    out = []
    i = 0
    for s in items:
        n = len(s.controllers)
        out.append(ScenarioResult(scenario=s, runs=tuple(runs[i : i + n])))  # type: ignore[arg-type]
        i += n
    return out
