"""Writing a scenario as TOML that ``loads`` reads back to an equal one."""

from __future__ import annotations

import dataclasses
import re
from typing import Any

import numpy as np

from coopctl.scenario.rules import ScenarioError
from coopctl.scenario.spec import (
    MeasurementNoiseSpec, Scenario, SystemSpec, Uncertainty, _SYSTEM_POSES,
)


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
