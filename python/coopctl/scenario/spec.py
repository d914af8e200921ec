"""The scenario's dataclasses (``Scenario`` and its parts), each checked where it is made
by the reader's rules, and the checks that need the system built."""

from __future__ import annotations

import dataclasses
import functools
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from typing import Any

import numpy as np

import coopctl
from coopctl._core import GRAVITY as _GRAVITY
from coopctl._core import SIM_DEFAULTS as _SIM_DEFAULTS
from coopctl.scenario.rules import (
    ARM_PRESETS, CONTROLLER_KINDS, DISTURBANCE_KINDS, EXPECTATIONS, JointValue, PYTHON_KIND,
    Pose, SYSTEMS, ScenarioError, TRAJECTORY_KINDS, _Invalid, _TRAJECTORY_DEFAULTS,
    _TRAJECTORY_KEYS, _check_fields, _controller_keys_problem, _file_key, _frozen,
    _joint_count_problem, _not_a_trajectory_key, _rule_byte_count, _rule_gains,
    _rule_gravity, _rule_inertia, _rule_instance, _rule_joint_values, _rule_label,
    _rule_nonnegative, _rule_number, _rule_numbers, _rule_pose, _rule_positive, _rule_rows,
    _rule_seed, _rule_squeeze, _rule_string, _rule_target, _rule_tuple_of, _step_problem,
)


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
        from coopctl.scenario.reader import loads  # the reader builds these classes

        return loads(text, source="paper.toml")

    @property
    def start_pose(self) -> np.ndarray:
        """Initial plant pose: the path start plus the initial error."""
        start: np.ndarray = np.asarray(self.trajectory.start, dtype=float) + np.asarray(self.initial_error, dtype=float)
        return start

    def to_toml(self) -> str:
        """The scenario as TOML that ``loads`` reads back to an equal scenario."""
        from coopctl.scenario.writer import _dump  # the writer reads these classes

        return _dump(self)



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
