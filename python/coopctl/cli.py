"""The ``coopctl`` command line.

``coopctl bench-control [--out DIR] [--cases NAMES] [--controllers LABELS] [--duration T]``
runs the control benchmark (``coopctl.bench_control``).

``coopctl init [FILE]`` writes a commented scenario template (that ``coopctl run FILE``
runs); ``coopctl show [NAME]`` prints a shipped scenario (``paper``, ``template`` or a
benchmark case).

``coopctl run [SCENARIO.toml] [--out DIR] [--force] [--no-plots] [--duration T]`` runs a scenario
(the paper's by default: ``Scenario.paper()``), the controllers on a pool of threads, one
per core and at most one per controller (the simulation releases the GIL), and writes into ``DIR`` (``coopctl-out/`` by default):
the figures (PNG), ``report.md`` (the scenario's parameters and a metrics table per
controller) and ``results.npz`` (every log, keys ``<label>/<field>``, including the
controller's ``<label>/diagnostics`` and ``<label>/diagnostic_names``, and how the run
ended: ``<label>/outcome``, ``<label>/error`` ("" if none) and ``<label>/failure_time``
(s, NaN if none)). It prints the
metrics table. A run that fails (a diverging controller) is reported, not hidden: its
partial logs are written and plotted and the table says where it failed. The exit status
is 1 when a run's outcome is not the one its scenario expects (a controller entry may say
``expect = "fails"``, as the paper scenario does for the law as printed), else 0.

``--out`` is checked before the run: a non-empty directory is refused unless ``--force``
(which replaces the files an earlier run wrote, never others). Everything is written into a
temporary sibling directory (``.OUT.tmp-PID-xxxxxxxx``) and renamed into place; the
staging directories of OUT that a killed run left (their PID no longer alive) are
removed by the next run into the same place. Ctrl-C stops the runs within half a
second, writes the partial results (outcome ``interrupted``) and exits with status 130;
during the figures it drops them and writes the rest; during the last writes it lets
them finish (status 130 either way).

Errors a user can cause (bad scenario file, a controller kind this build does not have,
a pose out of reach, ...) print one line ``coopctl: error: ...`` and exit with status 2,
the argparse convention.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import re
import secrets
import shutil
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed, wait
from importlib import metadata
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import coopctl
from coopctl import scenario as scn
from coopctl._progress import reporter

EXIT_USAGE = 2
EXIT_RUN_FAILED = 1
EXIT_INTERRUPTED = 130
DEFAULT_OUT = "coopctl-out"
DEFAULT_BENCH_OUT = "coopctl-bench"


def _version() -> str:
    try:
        return metadata.version("coopctl")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="coopctl",
        description="Two cooperating 5-DOF robot arms carrying one rigid plate.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    run = sub.add_parser(
        "run",
        help="run a scenario (the paper's by default)",
        description="Run a scenario (the paper's by default, or a TOML scenario file): "
        "write figures, report.md and results.npz, print the metrics.",
    )
    run.add_argument(
        "scenario",
        nargs="?",
        default=None,
        metavar="SCENARIO",
        help="path of a TOML scenario file (default: the paper scenario)",
    )
    run.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output directory (default: {DEFAULT_OUT}/)")
    run.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    run.add_argument("--format", default="png", choices=("png", "pdf", "svg"), help="file format of the figures (default: png)")
    run.add_argument("--animate", action="store_true", help="with the figures, also write animation_<label>.gif of each run (arms and plate, 20 frames/s)")
    run.add_argument("--quiet", action="store_true", help="no progress bar (there is none when stderr is not a terminal)")
    run.add_argument(
        "--force",
        action="store_true",
        help="write into a non-empty output directory, replacing the files an earlier run wrote there",
    )
    run.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="T",
        help="override the scenario's total time T in s (a quick look at its start; T is also the T of "
        "the paper disturbance sin(pi t/T)); a run the scenario expects to fail that completes the "
        "shortened run is reported as inconclusive, not as a failure",
    )
    init = sub.add_parser(
        "init",
        help="write a commented scenario template",
        description="Write a commented scenario file (every section, with the units and the choices) "
        "that `coopctl run FILE` runs as it is.",
    )
    init.add_argument("file", nargs="?", default="scenario.toml", metavar="FILE", help="where to write it (default: scenario.toml)")
    init.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    show = sub.add_parser(
        "show",
        help="print a shipped scenario (paper, or a benchmark case)",
        description="Print a scenario file shipped with coopctl: `paper` (the paper scenario), `template` "
        "(what `coopctl init` writes) or a case of the control benchmark (e.g. `exact`, `additive`).",
    )
    show.add_argument("name", nargs="?", default="paper", metavar="NAME", help="paper (default), template or a benchmark case")
    bench = sub.add_parser(
        "bench-control",
        help="run every controller on every case of the control benchmark",
        description="The control benchmark (README, 'Does the adaptive-robust law keep its promises?'): "
        "every controller of the roster on every case file of coopctl/scenarios/benchmark/ "
        "(examples/benchmark/ in the source tree); writes bench.md, bench.csv and one figure per case, "
        "and prints the table. Outcomes are reported, not judged: the exit status is 0 unless a case "
        "cannot be run at all.",
    )
    bench.add_argument("--out", default=DEFAULT_BENCH_OUT, metavar="DIR", help=f"output directory (default: {DEFAULT_BENCH_OUT}/)")
    bench.add_argument(
        "--cases",
        default=None,
        metavar="NAMES",
        help="comma-separated case names (file stems, e.g. exact,additive) or paths of case files (default: all)",
    )
    bench.add_argument("--controllers", default=None, metavar="LABELS", help="comma-separated controller labels of the roster (default: all)")
    bench.add_argument("--duration", type=float, default=None, metavar="T", help="override every case's total time T in s")
    bench.add_argument("--no-plots", action="store_true", help="do not draw the figures")
    bench.add_argument("--format", default="png", choices=("png", "pdf", "svg"), help="file format of the figures (default: png)")
    return parser


# --- report ------------------------------------------------------------------------


def _num(v: Any, fmt: str = "{:.4g}") -> str:
    """A number of the metrics table: "n/a" where there is none (NaN: no hold phase, not
    settled), as ``coopctl bench-control``'s table writes it (this one wrote "nan")."""
    x = float(v)
    return "n/a" if math.isnan(x) else fmt.format(x)


def settling_times(r: coopctl.SimResult) -> np.ndarray:
    """The settling times coopctl reports (s, per free coordinate): the core's
    ``metrics["settling_time"]`` for a completed run, NaN (not settled) for every
    coordinate of a run that stopped before its end. The core's metric is the first time
    from which the error stays in the band until the last sample, so a run that failed
    while a coordinate was still in it (the printed law's x: 2.172 s in a run that
    diverged at 2.66 s) read as settled."""
    st = np.asarray(r.metrics["settling_time"], dtype=float)
    return st if r.outcome == "completed" else np.full_like(st, np.nan)


#: Metrics the core gives as 0 for a run with no plant step (a run that failed at
#: t = 0): peaks, the largest violation and the mean control time over no samples.
NO_STEP_METRICS = ("peak_tau", "peak_squeeze", "max_violation", "control_time")


def reported_metrics(r: coopctl.SimResult) -> dict[str, Any]:
    """The metrics coopctl reports, in the table and in results.npz: the core's
    ``metrics``, with NaN (none) for the peak torques, the peak squeeze, the largest
    constraint violation and the control time of a run with no plant step (failed at
    t = 0), where the core says 0: the table read "peak torque 0", "peak |squeeze| 0",
    "max constraint violation 0.00e+00" for a run that never moved."""
    m = dict(r.metrics)
    if r.steps == 0:
        for k in NO_STEP_METRICS:
            if k in m:
                m[k] = np.full(np.shape(m[k]), np.nan) if np.ndim(m[k]) else float("nan")
    return m


def _vec(v: Any, fmt: str = "{:g}") -> str:
    return "[" + ", ".join(fmt.format(float(x)) for x in np.asarray(v).ravel()) + "]"


def parameter_rows(s: scn.Scenario) -> list[tuple[str, str]]:
    """The scenario's choices (DESIGN.md §3.6) as (parameter, value) rows."""
    t = s.trajectory
    u = s.uncertainty
    if t.kind == "quintic":
        path = f"quintic (minimum jerk) from {_vec(t.start)} to {_vec(t.end)} over {t.duration:g} s"
    elif t.kind == "via":
        path = f"minimum jerk through {len(t.points)} via-points {', '.join(_vec(p) for p in t.points)} at t = {_vec(t.times)} s"
    elif t.kind == "sampled":
        path = f"cubic spline through {len(t.t)} samples from t = {t.t[0]:g} s to {t.t[-1]:g} s"
    elif t.kind == "callable":
        path = f"{t.callable}(t), sampled every {t.dt:g} s over {t.duration:g} s"
    else:
        path = f"hold at {_vec(t.start)}"
    system = scn.build_system(s)
    trajectory = scn.build_trajectory(s, system)
    free, names = system.free_indices, ", ".join(system.free_coordinates)
    first, last = trajectory.sample(0.0)[0], trajectory.sample(trajectory.end_time)[0]
    if t.kind in ("via", "sampled", "callable"):
        path += f": from {_vec(first)} to {_vec(last)} ({names})"
    # The initial error is counted from [trajectory] start; a path that does not pass
    # through it at t = 0 (a callable's f(0), say) starts the run further off.
    off = np.asarray(s.start_pose)[free] - first
    initial = f"{_vec(s.initial_error)}: the plant starts at {_vec(s.start_pose)}, at rest"
    if np.max(np.abs(off - np.asarray(s.initial_error)[free])) > 1e-12:
        initial += f"; the path is at {_vec(first)} at t = 0, so the error at t = 0 is {_vec(off)} ({names})"
    d = s.build_disturbance()
    dist = "none" if d is None else repr(d)
    if s.disturbance != 0.0:
        dist += f": applied torque (1 + {s.disturbance:g} sin(pi t / T)) tau"
        if s.disturbance_terms:
            dist += " plus the additive terms"
    m = s.measurement_noise
    noise = (
        "none"
        if m.is_none
        else f"white Gaussian, std {m.position:g} (m, rad) on positions and {m.velocity:g} (m/s, rad/s) "
        f"on velocities, seed {m.seed}"
    )
    pi = u.payload_inertia if u.payload_inertia is not None else u.payload_mass
    li = u.link_inertia if u.link_inertia is not None else u.link_mass
    rows = [
        ("scenario", f"{s.name}: {s.description}" if s.description else s.name),
        (
            "system",
            (f"{s.system} (two RRRRR arms, 0.25 kg plate)" if s.system_spec.is_default else s.system_spec.describe())
            + f", gravity {s.gravity:g} m/s^2",
        ),
        ("total time T", f"{s.duration:g} s"),
        ("desired path x0_d (m, rad)", path),
        ("initial error (m, rad)", initial),
        ("control rate", f"{1.0 / s.control_period:g} Hz (period {s.control_period:g} s, zero-order hold)"),
        ("plant step", f"{s.plant_step:g} s (RK4 with projection onto the grasps)"),
        ("log period", f"{s.log_period:g} s"),
        ("disturbance", dist),
        ("measurement noise", noise),
        ("settling tolerance", f"{s.settling_tolerance:g} (m, rad)"),
        (
            "controller model (uncertainty)",
            f"payload mass x{u.payload_mass:g}, payload inertia x{pi:g}, link masses x{u.link_mass:g}, "
            f"link inertias x{li:g} of the plant's",
        ),
    ]
    for c in s.controllers:
        gains = ", ".join(f"{k} = {v!r}" for k, v in c.gains.items()) or "the defaults (resolved below)"
        what = f"Python controller {c.callable}" if c.kind == scn.PYTHON_KIND else f"Controller.{c.kind}"
        rows.append((f"controller {c.name}", f"{what}: {gains}"))
    return rows


def metrics_table(result: scn.ScenarioResult, shortened: bool = False) -> list[str]:
    """The metrics per controller as Markdown table lines (``shortened``: the runs were
    cut short by ``--duration``, so an expected failure that has not come yet is
    inconclusive, as the command's last lines say)."""
    runs = result.runs
    if not runs:
        return []
    names = runs[0].result.free_coordinates
    units = [
        "mm" if n in ("x", "y", "z") else "mrad" for n in names
    ]
    head = ["metric"] + [r.label for r in runs]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]

    def row(label: str, cells: list[str]) -> None:
        lines.append("| " + " | ".join([label, *cells]) + " |")

    row("outcome", [_outcome_text(r.result) for r in runs])
    row("expected", [r.spec.expect + ("" if r.as_expected else " (inconclusive: cut short by --duration)" if _inconclusive(r, shortened)
                                      else " (NOT as expected)") for r in runs])
    for key, title in (("rms_error", "RMS error"), ("max_error", "max error"), ("final_error", "final error")):
        for j, (n, u) in enumerate(zip(names, units)):
            row(f"{title} {n} [{u}]", [_num(1e3 * r.result.metrics[key][j]) for r in runs])
    row("hold phase from [s]", [_num(r.result.metrics["hold_start"]) for r in runs])
    for j, (n, u) in enumerate(zip(names, units)):
        row(f"hold RMS error {n} [{u}]", [_num(1e3 * r.result.metrics["hold_rms_error"][j]) for r in runs])
    for j, n in enumerate(names):
        row(f"settling time {n} [s]", [_num(settling_times(r.result)[j]) for r in runs])
    row("torque variation, largest joint [N m/s]", [_num(np.max(r.result.metrics["torque_variation"])) for r in runs])
    row("torque chatter, largest joint [N m/s]", [_num(np.max(r.result.metrics["torque_chatter"])) for r in runs])
    reported = [reported_metrics(r.result) for r in runs]  # none for a run without a step
    row("peak torque, largest joint [N m]", [_num(np.max(m["peak_tau"])) for m in reported])
    row("peak torque per joint [N m]", ["n/a" if np.all(np.isnan(m["peak_tau"])) else _vec(m["peak_tau"], "{:.3g}") for m in reported])
    row("peak |squeeze| [N]", [_num(m["peak_squeeze"]) for m in reported])
    row("max constraint violation [m, rad]", [_num(m["max_violation"], "{:.2e}") for m in reported])
    row("simulated time [s]", [f"{r.result.steps * r.result.config['plant_step']:.4g}" for r in runs])
    row("run time [s]", [f"{r.wall_time:.3f}" for r in runs])
    return lines


def write_report(result: scn.ScenarioResult, out: Path, figures: Sequence[Path], shortened: bool = False) -> Path:
    s = result.scenario
    lines = [f"# coopctl run: {s.name}", "", f"coopctl {_version()}.", "", "## Scenario", ""]
    lines += ["| parameter | value |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in parameter_rows(s)]
    lines += ["", "## Metrics", "", "Errors are xi - xi_d at every control sample; the squeeze and the",
              "constraint violation over the logged rows.", ""]
    lines += metrics_table(result, shortened)
    lines += ["", "## Controller gains", "",
              "The numbers and choices each law used (`Controller.gains`), in the units its keyword of that name",
              "takes: `Controller.<kind>(system, **gains)` builds the same law.", ""]
    lines += ["| controller | gain | value |", "|---|---|---|"]
    for run in result.runs:
        if not run.gains:
            lines.append(f"| {run.label} | (none reported) | |")
        for k, v in run.gains.items():
            lines.append(f"| {run.label} | {k} | {_gain_text(v)} |")
    if figures:
        lines += ["", "## Figures", ""]
        lines += [f"![{p.stem}]({p.name})" for p in figures]
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _outcome_text(r: coopctl.SimResult) -> str:
    """The outcome cell: "completed", "interrupted at t = ... s", or "failed at t = ... s:"
    and what failed (an interruption's error only repeats its time)."""
    if r.error is None or r.failure_time is None:
        return r.outcome
    head = f"{r.outcome} at t = {r.failure_time:.4f} s"
    return head if r.outcome == "interrupted" else f"{head}: {r.error}"


def _gain_text(v: Any) -> str:
    """A gain as the report shows it: numbers to 6 digits, a choice or a flag as it is."""
    if isinstance(v, (str, bool, np.bool_)):
        return str(v)
    try:
        return _vec(v, "{:.6g}") if np.ndim(v) else f"{float(v):.6g}"
    except (TypeError, ValueError):
        # A Python controller's gains may hold anything (None, a dict, an object): the
        # report shows it as Python does rather than lose every run's files.
        return repr(v)


def write_npz(result: scn.ScenarioResult, out: Path) -> Path:
    arrays: dict[str, Any] = {}
    for run in result.runs:
        r = run.result
        for name in ("t", "x0", "x0_dot", "xi", "xi_d", "error_history", "q1", "q2", "qd1", "qd2", "tau",
                     "tau_applied", "tau_bar", "estimates", "diagnostics", "squeeze", "violation", "kinetic",
                     "potential"):
            arrays[f"{run.label}/{name}"] = getattr(r, name)
            columns = r.columns(name)
            if columns and name != "diagnostics":
                arrays[f"{run.label}/columns/{name}"] = np.asarray(columns, dtype=str)
        arrays[f"{run.label}/t0"] = np.asarray(r.t0)
        # How the run ended, beside its logs: "completed", "failed" or "interrupted", the
        # error ("" for none) and the failure time (s, NaN for none).
        arrays[f"{run.label}/outcome"] = np.asarray(r.outcome, dtype=str)
        arrays[f"{run.label}/error"] = np.asarray(r.error or "", dtype=str)
        arrays[f"{run.label}/failure_time"] = np.asarray(np.nan if r.failure_time is None else float(r.failure_time))
        for k, v in run.gains.items():
            try:
                a = np.asarray(v)
            except ValueError:  # ragged
                a = np.asarray(None)
            # Not numbers or text (a Python controller's None, dict, object): its repr, so
            # that np.load needs no pickle.
            arrays[f"{run.label}/gains/{k}"] = a if a.dtype != object else np.asarray(repr(v), dtype=str)
        arrays[f"{run.label}/diagnostic_names"] = np.asarray(r.diagnostic_names, dtype=str)
        for k, v in reported_metrics(r).items():  # NaN, not 0, for the peaks of a run without a step
            arrays[f"{run.label}/metrics/{k}"] = np.asarray(v)
        arrays[f"{run.label}/metrics/settling_time"] = settling_times(r)  # a run that stopped has not settled
    path = out / "results.npz"
    np.savez(path, **arrays)
    return path


# --- run ---------------------------------------------------------------------------


def _load(args: argparse.Namespace) -> tuple[scn.Scenario, bool]:
    """The scenario to run, and whether ``--duration`` shortened it."""
    s = scn.Scenario.paper() if args.scenario is None else scn.load(args.scenario)
    shortened = False
    if args.duration is not None:
        if not (np.isfinite(args.duration) and args.duration > 0):
            raise ValueError(f"--duration: must be a positive time in s, got {args.duration}")
        shortened = args.duration < s.duration
        s = dataclasses.replace(s, duration=args.duration)
    return s, shortened


def _inconclusive(run: scn.RunResult, shortened: bool) -> bool:
    """A run the scenario expects to fail that completed a run cut short by --duration:
    it may well fail later, so the outcome says nothing against the expectation."""
    return shortened and run.spec.expect == "fails" and run.result.outcome == "completed"


def run_scenario(s: scn.Scenario, progress: bool = False) -> scn.ScenarioResult:
    """Runs every controller of ``s`` on a pool of min(number of controllers, CPU
    count) threads (a bar of finished runs on a terminal with ``progress``). Ctrl-C (KeyboardInterrupt in the main thread) stops
    every run within a chunk of plant steps; the partial runs come back with outcome
    "interrupted"."""
    scn.check_controllers(s)
    workers = max(1, min(len(s.controllers), os.cpu_count() or 1))
    cancel = threading.Event()
    interrupted = False
    with ThreadPoolExecutor(max_workers=workers) as ex:
        futures = [ex.submit(scn.run_controller, s, c, cancel) for c in s.controllers]
        bar = reporter(progress, len(futures), s.name)
        try:
            if bar is None:
                wait(futures)
            else:
                for done, _ in enumerate(as_completed(futures), start=1):
                    bar(done, len(futures))
        except KeyboardInterrupt:
            interrupted = True
            cancel.set()
            wait(futures)
        finally:
            close = getattr(bar, "close", None)
            if close is not None:
                close()
        runs = tuple(f.result() for f in futures)
    if interrupted and not any(r.result.outcome == "interrupted" for r in runs):
        # Every run had just ended: the interrupt still ends the command.
        raise KeyboardInterrupt
    return scn.ScenarioResult(scenario=s, runs=runs)


#: Files ``coopctl run`` writes, the only ones ``--force`` replaces; the marker says a
#: directory is a coopctl output.
MARKER = ".coopctl-run"


def _own_file(p: Path) -> bool:
    return p.name in (MARKER, "report.md", "results.npz") or p.suffix in (".png", ".pdf", ".svg", ".gif")


def check_out(out_dir: Path, force: bool) -> None:
    """Refuses an output path before the run: a file, an unwritable parent, or a
    non-empty directory without ``--force`` (or, with it, one holding files coopctl
    did not write)."""
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"--out: {str(out_dir)!r} exists and is not a directory")
    if out_dir.is_dir():
        entries = list(out_dir.iterdir())
        if entries and not force:
            raise ValueError(
                f"--out: {str(out_dir)!r} is not empty; use --force to replace an earlier run's files, or another --out"
            )
        foreign = [p.name for p in entries if not _own_file(p)]
        if foreign:
            raise ValueError(
                f"--out: {str(out_dir)!r} holds files coopctl run did not write ({', '.join(sorted(foreign)[:5])}); "
                "refusing to mix outputs into it even with --force"
            )
    parent = out_dir.absolute().parent
    if not parent.is_dir():
        parent.mkdir(parents=True, exist_ok=True)
    if not os.access(parent, os.W_OK):
        raise ValueError(f"--out: cannot write into {str(parent)!r}")


def publish(staging: Path, out_dir: Path) -> None:
    """Moves the finished output from ``staging`` to ``out_dir``: a rename when
    ``out_dir`` is absent or empty, else (``--force``) the earlier run's files are
    removed and the new ones renamed in, each file atomically."""
    if out_dir.is_dir() and not out_dir.is_symlink() and not any(out_dir.iterdir()):
        try:
            out_dir.rmdir()
        except OSError:
            pass  # the current directory ("."), a mount point: fill it instead
    if not out_dir.exists() and not out_dir.is_symlink():
        os.replace(staging, out_dir)
        return
    for p in out_dir.iterdir():
        if _own_file(p):
            p.unlink()
    for p in staging.iterdir():
        os.replace(p, out_dir / p.name)
    staging.rmdir()


def _staging_dir(out_dir: Path) -> Path:
    """A new hidden sibling of ``out_dir`` to write into. Made by ``mkdir``, which honours
    the umask, unlike ``tempfile.mkdtemp`` (always 0700): the renamed output is readable
    by whoever the user's other files are."""
    parent = out_dir.absolute().parent
    name = out_dir.absolute().name  # "." has none of its own
    for _ in range(100):
        path = parent / f".{name}.tmp-{os.getpid()}-{secrets.token_hex(4)}"
        try:
            path.mkdir()
        except FileExistsError:
            continue
        except OSError as exc:  # name the directory the user gave, not the hidden sibling
            raise OSError(f"--out {str(out_dir)!r}: cannot write in {str(parent)!r}: {exc.strerror or exc}") from None
        return path
    raise OSError(f"--out: could not create a staging directory in {str(parent)!r}")


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this machine (one of another user counts)."""
    if pid <= 0:
        return True  # not a PID coopctl wrote: leave its directory alone
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True
    return True


def remove_stale_staging(out_dir: Path) -> list[Path]:
    """Removes the staging directories of ``out_dir`` that a killed ``coopctl run`` left
    (``.<OUT>.tmp-<PID>-<8 hex digits>`` beside it, see ``_staging_dir``) whose process is
    no longer alive; returns them. Only directories of exactly that name are touched (no
    symlinks, nothing of another name or another OUT, none of a live process)."""
    parent = out_dir.absolute().parent
    pattern = re.compile(rf"\.{re.escape(out_dir.absolute().name)}\.tmp-([0-9]+)-[0-9a-f]{{8}}")
    removed = []
    try:
        entries = list(parent.iterdir())
    except OSError:
        return []
    for p in entries:
        m = pattern.fullmatch(p.name)
        if m is None or p.is_symlink() or not p.is_dir() or _pid_alive(int(m.group(1))):
            continue
        shutil.rmtree(p, ignore_errors=True)
        if not p.exists():
            removed.append(p)
    return removed


def _run(args: argparse.Namespace, out: TextIO) -> int:
    s, shortened = _load(args)
    out_dir = Path(args.out)
    check_out(out_dir, args.force)
    for p in remove_stale_staging(out_dir):
        print(f"coopctl: removed {str(p)!r}, the staging directory of an earlier run that was killed", file=sys.stderr)
    # Everything is written into a hidden sibling directory, then renamed into place:
    # a failure or a kill mid-write never leaves a partial or mixed output.
    staging = _staging_dir(out_dir)
    try:
        # A bar only on a terminal (run_scenario(s) keeps its one-argument form otherwise).
        result = run_scenario(s, progress=True) if not args.quiet and sys.stderr.isatty() else run_scenario(s)
        runs_interrupted = any(r.result.outcome == "interrupted" for r in result.runs)
        figures: list[Path] = []
        drawing_interrupted = False
        # Interrupted runs: the logs and the report are written at once; the figures
        # (seconds of matplotlib) are skipped so that Ctrl-C ends the command fast.
        if not args.no_plots and not runs_interrupted:
            try:
                figures = _draw(args, result, staging, out_dir)
            except KeyboardInterrupt:
                # Ctrl-C while drawing: no figures (a half-drawn set, and perhaps a
                # half-written file, would not match the report), the rest as usual.
                drawing_interrupted = True
                figures = []
                for p in staging.iterdir():
                    p.unlink()
        with _interrupts_deferred() as deferred:
            # A Ctrl-C now waits for the (short) write: never a partial directory.
            write_report(result, staging, figures, shortened)
            write_npz(result, staging)
            (staging / MARKER).write_text(f"coopctl {_version()}\n", encoding="utf-8")
            publish(staging, out_dir)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)
    report, npz = out_dir / "report.md", out_dir / "results.npz"
    print(f"coopctl {_version()}: scenario {s.name!r}, T = {s.duration:g} s", file=out)
    print("\n".join(metrics_table(result, shortened)), file=out)
    animations = sum(p.suffix == ".gif" for p in figures)
    drawn = f"{len(figures)} figures" + (f" ({animations} of them animations)" if animations else "")
    print(f"wrote {report}, {npz} and {drawn} to {out_dir}/", file=out)
    if runs_interrupted:
        print("coopctl: interrupted: wrote the partial results (outcome 'interrupted'; figures skipped)", file=sys.stderr)
        return EXIT_INTERRUPTED
    if drawing_interrupted:
        print("coopctl: interrupted while drawing: wrote the complete results and the report, no figures", file=sys.stderr)
        return EXIT_INTERRUPTED
    if deferred.hit:
        print("coopctl: interrupted while writing: finished writing the results first", file=sys.stderr)
        return EXIT_INTERRUPTED
    for r in result.runs:
        if _inconclusive(r, shortened):
            print(f"{r.label}: inconclusive: completed the run shortened to T = {s.duration:g} s; "
                  "the scenario expects it to fail (later)", file=out)
        elif r.spec.expect == "fails":
            note = "failed, as the scenario expects" if r.as_expected else "completed, but the scenario expects it to fail"
            print(f"{r.label}: {note}", file=out)
    return 0 if all(r.as_expected or _inconclusive(r, shortened) for r in result.runs) else EXIT_RUN_FAILED


def _draw(args: argparse.Namespace, result: scn.ScenarioResult, staging: Path, out_dir: Path) -> list[Path]:
    """Writes the figures (and, with ``--animate``, one animation per run) into
    ``staging``; returns every file written, as paths in ``out_dir``."""
    _use_file_backend()
    from coopctl import plots  # matplotlib only when drawing

    written = list(plots.write_figures(result, staging, fmt=args.format))
    if args.animate:
        system = scn.build_system(result.scenario)
        for run in result.runs:
            if len(run.result) > 0:
                written.append(plots.animate(run, staging / f"animation_{plots._slug(run.label)}.gif", fps=20, system=system))
    return [out_dir / Path(p).name for p in written]


class _Deferred:
    """Whether a Ctrl-C arrived while it was deferred (``_interrupts_deferred``)."""

    hit = False


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[_Deferred]:
    """Holds back SIGINT for the block (recorded in ``.hit``, the default handler
    restored after): the output's last writes and renames finish once begun. Outside
    the main thread, where Python cannot take signals, it does nothing."""
    state = _Deferred()
    if threading.current_thread() is not threading.main_thread():
        yield state
        return

    def note(signum: int, frame: object) -> None:
        state.hit = True

    previous = signal.signal(signal.SIGINT, note)
    try:
        yield state
    finally:
        signal.signal(signal.SIGINT, previous)


def _use_file_backend() -> None:
    """The command line draws into files only: matplotlib's Agg backend, chosen here and
    not at import of ``coopctl.plots`` (a library user keeps their own backend)."""
    import matplotlib

    matplotlib.use("Agg")


def _bench(args: argparse.Namespace, out: TextIO) -> int:
    from coopctl import bench_control

    known = {p.stem: p for p in bench_control.case_files()}
    cases: list[Path] | None = None
    if args.cases is not None:
        cases = []
        for name in (c.strip() for c in args.cases.split(",") if c.strip()):
            if name in known:
                cases.append(known[name])
            elif Path(name).is_file():
                cases.append(Path(name))
            else:
                raise ValueError(f"--cases: no case {name!r} (known: {', '.join(known)}) and no such file")
        if not cases:
            raise ValueError(f"--cases: names no case (known: {', '.join(known)}); leave it out for all")
        if len(set(cases)) != len(cases):
            raise ValueError(f"--cases: names a case twice ({args.cases!r}); each row of the table is one case")
    if args.duration is not None and not (np.isfinite(args.duration) and args.duration > 0):
        raise ValueError(f"--duration: must be a positive time in s, got {args.duration}")
    controllers = None if args.controllers is None else [c.strip() for c in args.controllers.split(",") if c.strip()]
    if controllers is not None and not controllers:
        raise ValueError("--controllers: names no controller; leave it out for the whole roster")
    results = bench_control.run(cases, duration=args.duration, controllers=controllers)
    if not args.no_plots:
        _use_file_backend()
    rows, figures = bench_control.write(results, Path(args.out), plots=not args.no_plots, fmt=args.format)
    print("\n".join(bench_control.markdown(rows)), file=out)
    print(f"wrote {Path(args.out) / 'bench.md'}, bench.csv and {len(figures)} figures to {args.out}/", file=out)
    return 0


def shipped_scenarios() -> dict[str, Path]:
    """Scenario files shipped with the package, by name: paper, template and the
    benchmark cases (``bench_control.case_files``)."""
    from importlib import resources

    from coopctl import bench_control

    root = resources.files("coopctl") / "scenarios"
    out = {"paper": Path(str(root / "paper.toml")), "template": Path(str(root / "template.toml"))}
    for p in bench_control.case_files():
        out.setdefault(p.stem, p)
    return out


def _init(args: argparse.Namespace, out: TextIO) -> int:
    path = Path(args.file)
    if path.exists() and not args.force:
        raise ValueError(f"init: {path} exists (--force overwrites it)")
    try:
        path.write_text(shipped_scenarios()["template"].read_text(encoding="utf-8"), encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"init: cannot write {path}: {exc.strerror or exc}") from None
    print(f"wrote {path}; run it with: coopctl run {path}", file=out)
    return 0


def _show(args: argparse.Namespace, out: TextIO) -> int:
    known = shipped_scenarios()
    if args.name not in known:
        raise ValueError(f"show: no shipped scenario {args.name!r} (known: {', '.join(known)})")
    out.write(known[args.name].read_text(encoding="utf-8"))
    return 0


def _one_line(exc: BaseException) -> str:
    notes = getattr(exc, "__notes__", [])
    text = " ".join([str(exc), *(f"({n})" for n in notes)])
    return " ".join(text.split())


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``coopctl`` and ``python -m coopctl``; returns the exit status."""
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_USAGE
    try:
        if args.command == "bench-control":
            return _bench(args, sys.stdout)
        if args.command == "init":
            return _init(args, sys.stdout)
        if args.command == "show":
            return _show(args, sys.stdout)
        return _run(args, sys.stdout)
    except (coopctl.CoopctlError, ValueError, TypeError, OSError) as exc:
        print(f"coopctl: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("coopctl: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BaseException as exc:
        # pyo3's PanicException (a BaseException): the core catches panics as
        # coopctl.InternalError, so this is a last resort that still reports one line.
        if type(exc).__name__ != "PanicException":
            raise
        print(f"coopctl: internal error (a bug in coopctl, please report it): {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
