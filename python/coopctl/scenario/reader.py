"""Reading a scenario: ``load`` (a TOML file) and ``loads`` (its text), every key checked
and named in the errors."""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, NoReturn

from coopctl._core import GRAVITY as _GRAVITY
from coopctl._core import SIM_DEFAULTS as _SIM_DEFAULTS
from coopctl.scenario.rules import (
    ARM_PRESETS, CONTROLLER_KINDS, DISTURBANCE_KINDS, EXPECTATIONS, PYTHON_KIND, Pose,
    SYSTEMS, ScenarioError, TRAJECTORY_KINDS, _Invalid, _TRAJECTORY_KEYS,
    _controller_keys_problem, _file_key, _joint_count_problem, _not_a_trajectory_key,
    _rule_byte_count, _rule_gains, _rule_gravity, _rule_inertia, _rule_label,
    _rule_nonnegative, _rule_number, _rule_numbers, _rule_pose, _rule_positive, _rule_rows,
    _rule_seed, _rule_squeeze, _rule_string, _rule_target, _step_problem,
)
from coopctl.scenario.spec import (
    ControllerSpec, DhSpec, DisturbanceSpec, LinkSpec, MeasurementNoiseSpec, Scenario,
    SystemSpec, TrajectorySpec, Uncertainty, _DISTURBANCE_RULES, _LIMITED_ROWS,
    _SYSTEM_POSES, _arm_tables_problem, _limited_rows_problem, _limits_problem,
    _pair_problem, _rule_arm, _rule_disturbance_kind, _spec_system, _start_problem,
    _system_problem,
)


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
