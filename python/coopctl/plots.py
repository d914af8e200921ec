"""Figures of a scenario run (matplotlib; PNG at 150 dpi, or PDF/SVG).

``write_figures(result, out_dir, fmt="png")`` draws the paper's Figs. 4-11 (x, z, roll
and pitch of the plate against time, desired and actual, one figure per coordinate per
controller; titled with the paper's figure number only for the paper scenario's own
adaptive and printed adaptive-robust runs) and, beyond the paper, one figure per
coordinate overlaying every controller, the tracking errors of all controllers (mm and
mrad on a symmetric-log axis, so the hold phase shows beside the start), each
controller's joint torques, the squeeze force, the labelled adaptive estimates and (laws
that report them) the per-sample diagnostics. Every figure of a failed run marks the
failure.

Importing this module leaves matplotlib's backend alone (the command line chooses Agg).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from coopctl import CoopctlError
from coopctl.scenario import RunResult, ScenarioResult

#: Formats ``write_figures`` writes.
FORMATS = ("png", "pdf", "svg")
#: Errors are drawn in these units (the tables' too): (name, factor from SI).
ERROR_UNITS = {"x": ("mm", 1e3), "y": ("mm", 1e3), "z": ("mm", 1e3), "roll": ("mrad", 1e3), "pitch": ("mrad", 1e3), "yaw": ("mrad", 1e3)}
#: Names of the ten inertial parameters of a body, in the order of ``parameters()``.
PARAMETER_NAMES = ("m", "m cx", "m cy", "m cz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")

DPI = 150
UNITS = {"x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad"}
TITLES = {
    "x": "position of the plate's centre along X",
    "y": "position of the plate's centre along Y",
    "z": "position of the plate's centre along Z",
    "roll": "orientation of the plate about X (roll)",
    "pitch": "orientation of the plate about Y (pitch)",
    "yaw": "orientation of the plate about Z (yaw)",
}
#: Each controller's colour in every figure of a run, by its position in the scenario's
#: controller list (``controller_color``): matplotlib's tab10 without its gray, which
#: stays for the scene's robots (black and gray, solid and dashed).
CONTROLLER_COLORS = (
    "tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan",
)
#: The line style of each cycle through ``CONTROLLER_COLORS``: the 10th controller is
#: the 1st's blue, dashed, the 19th dotted, and so on (``controller_style``). The desired
#: path is black dashes and the robots are black and gray, never a controller's colour.
CONTROLLER_LINESTYLES: tuple[Any, ...] = (
    "-", (0, (5, 2)), (0, (1, 1.5)), (0, (5, 2, 1, 2)), (0, (5, 2, 1, 2, 1, 2)), (0, (9, 2)), (0, (9, 2, 1, 2)), (0, (2, 3)),
)
#: The scene's robots: neutral colours and their own line styles, never a controller's.
ROBOT_STYLES = ({"color": "black", "linestyle": "-"}, {"color": "0.5", "linestyle": "--"})
#: The joints of a torque figure (one run's): Dark2, whose colours are none of the
#: controllers'.
JOINT_COLORS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666")
#: The desired path: black dashes drawn above every controller's curve (zorder 3; the
#: lines' default is 2), with a thin white edge, so that it shows where the controllers'
#: curves lie on it (four of them hid it after about 0.5 s in the compare figures).
DESIRED_STYLE: dict[str, Any] = {
    "color": "black",
    "linewidth": 1.2,
    "zorder": 3,
    "path_effects": [patheffects.withStroke(linewidth=2.4, foreground="white", alpha=0.7)],
}
# The paper's figure numbers: (coordinate, controller kind) -> figure.
PAPER_FIGURES = {
    ("x", "adaptive"): 4,
    ("x", "adaptive_robust"): 5,
    ("z", "adaptive"): 6,
    ("z", "adaptive_robust"): 7,
    ("roll", "adaptive"): 8,
    ("roll", "adaptive_robust"): 9,
    ("pitch", "adaptive"): 10,
    ("pitch", "adaptive_robust"): 11,
}


def controller_color(index: int) -> str:
    """The colour of the controller at ``index`` of the scenario's controller list, the
    same in every figure of the run (tracking, comparison, errors, squeeze, benchmark).
    It repeats every ``len(CONTROLLER_COLORS)`` controllers; ``controller_style`` (colour
    and line style) tells every controller apart."""
    return CONTROLLER_COLORS[index % len(CONTROLLER_COLORS)]


def controller_linestyle(index: int) -> Any:
    """The line style of the controller at ``index``: solid for the first
    ``len(CONTROLLER_COLORS)``, then one dash pattern per further cycle through the
    colours (``CONTROLLER_LINESTYLES``, then longer dashes, one length per cycle), so
    that no two controllers of a run share colour and style."""
    cycle = index // len(CONTROLLER_COLORS)
    if cycle < len(CONTROLLER_LINESTYLES):
        return CONTROLLER_LINESTYLES[cycle]
    return (0, (float(2 + cycle), 2.0) + (1.0, 2.0) * (cycle % 3))


def controller_style(index: int) -> dict[str, Any]:
    """The colour and line style of the controller at ``index`` (``controller_color``,
    ``controller_linestyle``), as keywords of ``Axes.plot``: the same in every figure."""
    return {"color": controller_color(index), "linestyle": controller_linestyle(index)}


def _slug(label: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in label).strip("-").lower() or "run"


def _time_axis(ax: Axes, runs: Sequence[RunResult]) -> None:
    """The time axis of a figure of ``runs``: from their start on the plant's clock
    (``t0``, ``_start_time``; a chained run's is where the one before it stopped; a
    result without ``t0`` starts at its first logged time) over the scenario's whole
    duration (``config["duration"]``, the same for every run of it), so
    that a failed run's figures span the same time as its completed neighbours' (the
    printed law's Figs. 5/7/9/11 stopped at 2.66 s while Figs. 4/6/8/10 ran to 5 s). A
    result without a duration keeps its logs' span."""
    starts, ends = [], []
    for run in runs:
        r = run.result
        t = np.asarray(r.t, dtype=float)
        start = _start_time(r) if (t.size == 0 or getattr(r, "t0", None) is not None) else float(t[0])
        duration = (getattr(r, "config", None) or {}).get("duration")
        if duration:
            starts.append(start)
            ends.append(start + float(duration))
        elif t.size:
            starts.append(start)
            ends.append(float(t[-1]))
    if starts and max(ends) > min(starts):
        ax.set_xlim(min(starts), max(ends))


def _start_time(r: Any) -> float:
    """Where a run starts on the plant's clock, the clock of ``r.t``: ``r.t0`` (a chained
    run, ``simulate`` called again on one plant, starts where the last one stopped), 0
    for a result without one."""
    return float(getattr(r, "t0", 0.0) or 0.0)


def _failure_at(r: Any) -> float | None:
    """Where a failed run stopped on its time axis (the plant's clock of ``r.t``), or
    None: ``failure_time`` is counted from the run's start, so a chained run's failure is
    ``t0 + failure_time`` (drawn at ``failure_time`` alone, it fell before the axis and
    the whole axis was shaded as the time after it)."""
    if r.outcome != "failed" or r.failure_time is None:
        return None
    return _start_time(r) + float(r.failure_time)


def _failure_note(ax: Axes, run: RunResult, color: str = "red", label: bool = True) -> None:
    """A dotted line where a failed run stopped. On a figure of one run (``label``) this
    also sets the time axis (``_time_axis``), shades the time after the failure, where
    the run has no data, and writes "run failed" in that empty stretch (or, when it is
    too short, just left of the line), inside the axes. A figure of several runs says
    which one failed in its legend instead (``_legend_label``) and sets its time axis
    itself: text in the axes could sit over another run's data."""
    r = run.result
    if label:
        _time_axis(ax, (run,))
    t = _failure_at(r)
    if t is not None:
        ax.axvline(t, color=color, linestyle=":", linewidth=1.0)
        if label:
            lo, hi = ax.get_xlim()
            if hi > t:
                ax.axvspan(t, hi, color="0.93", zorder=0, linewidth=0)
            after = hi - t > 0.2 * (hi - lo)  # room for the words after the stop
            words = f"run failed at {t:.3g} s"
            ax.text(t, 0.02, f" {words}" if after else f"{words} ", color=color, ha="left" if after else "right",
                    transform=ax.get_xaxis_transform(), fontsize=8, clip_on=True)


def _legend_below(fig: Figure, ax: Axes | Sequence[Axes], *, ncol: int, fontsize: float = 8) -> Any:
    """One legend for the whole figure (the entries of ``ax``, or of each axes of a
    sequence in turn, a label once), in a band below every axes, where it hides no
    data: a legend inside the axes covered curves (the sampled law's error near 1e-1 mm
    behind it from 0.7 to 2.5 s). Lays the figure out with the band kept free and
    returns the legend."""
    handles, labels = [], []
    for a in ([ax] if isinstance(ax, Axes) else ax):
        for h, label in zip(*a.get_legend_handles_labels()):
            if label not in labels:
                handles.append(h)
                labels.append(label)
    rows = -(-len(labels) // ncol)
    band = (0.08 + rows * 1.6 * fontsize / 72) / fig.get_figheight()  # a row: 1.6 font heights, in inches
    fig.tight_layout(rect=(0, band, 1, 1))
    # Handles long enough to show the dash patterns of the controllers past the 9th.
    return fig.legend(handles, labels, loc="lower center", bbox_to_anchor=(0.5, 0.0), ncol=ncol, fontsize=fontsize, frameon=False,
                      handlelength=3.0)


def _legend_label(run: RunResult) -> str:
    """A run's name in a legend of several runs, with where it failed if it did, and
    "no logged rows" for a run that has none (failed at its start): its entry is the
    only sign of it in the figure."""
    r = run.result
    t = _failure_at(r)
    notes = [f"failed at {t:.3g} s"] if t is not None else []
    if len(r) == 0:
        notes.append("no logged rows")
    return f"{run.label} ({', '.join(notes)})" if notes else run.label


def _with_rows(runs: Sequence[RunResult]) -> RunResult:
    """The first of ``runs`` that has logged rows (the figures of several runs take the
    desired path and the coordinates from it)."""
    return next((run for run in runs if len(run.result) > 0), runs[0])


def paper_figure_number(run: RunResult, scenario_name: str, coordinate: str) -> int | None:
    """The paper's figure number of this plot, or None: only the paper scenario's adaptive
    run and its adaptive-robust law as printed (no other preset) are the paper's figures."""
    if scenario_name != "paper":
        return None
    if run.spec.kind == "adaptive_robust" and run.spec.gains.get("preset", "paper") != "paper":
        return None
    return PAPER_FIGURES.get((coordinate, run.spec.kind))


def tracking_figure(
    run: RunResult, coordinate: str, scenario_name: str = "", *, color: str | None = None, linestyle: Any = None
) -> Figure:
    """Desired and actual value of one free coordinate against time (Figs. 4-11). The
    actual curve is drawn in ``color`` and ``linestyle``, the controller's
    (``controller_style`` of its position in the scenario's list; ``write_figures``
    passes them), by default the first controller's."""
    r = run.result
    j = r.free_coordinates.index(coordinate)
    fig, ax = plt.subplots(figsize=(6.4, 4.3))
    ax.plot(r.t, r.xi_d[:, j], "--", label="desired", **DESIRED_STYLE)
    ax.plot(r.t, r.xi[:, j], color=color or controller_color(0), linestyle=linestyle or controller_linestyle(0), linewidth=1.4,
            label=f"actual ({run.label})")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"{coordinate} [{UNITS[coordinate]}]")
    fig_no = paper_figure_number(run, scenario_name, coordinate)
    prefix = f"Fig. {fig_no} (paper): " if fig_no else (f"{scenario_name}, " if scenario_name else "")
    ax.set_title(f"{prefix}{run.label}: {TITLES.get(coordinate, coordinate)}", fontsize=10)
    ax.grid(True, alpha=0.3)
    _failure_note(ax, run)
    _legend_below(fig, ax, ncol=2, fontsize=9)
    return fig


def overlay_figure(runs: tuple[RunResult, ...], coordinate: str, scenario_name: str = "") -> Figure:
    """One free coordinate of every controller over the desired path (a run without
    logged rows is named in the legend only)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.8))
    first = _with_rows(runs).result
    j = first.free_coordinates.index(coordinate)
    ax.plot(first.t, first.xi_d[:, j], "--", label="desired", **DESIRED_STYLE)
    for k, run in enumerate(runs):
        color = controller_color(k)
        ax.plot(run.result.t, run.result.xi[:, j], **controller_style(k), linewidth=1.1, label=_legend_label(run))
        _failure_note(ax, run, color=color, label=False)
    _time_axis(ax, runs)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(f"{coordinate} [{UNITS[coordinate]}]")
    title = f"{scenario_name}: " if scenario_name else ""
    ax.set_title(f"{title}{TITLES.get(coordinate, coordinate)}, every controller", fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend_below(fig, ax, ncol=3)
    return fig


def _linthresh(errors: list[np.ndarray]) -> float:
    """The linear band of a symmetric-log error axis: the power of ten at or below the
    smallest run's typical error over the second half of its logs, within [1e-9, 1e-3]
    (display units). A fixed 1e-3 drew a law that holds its error at 1e-4 mm as a flat
    zero, the very result the figure is there to show."""
    typical = []
    for e in errors:
        tail = np.abs(e[len(e) // 2 :])
        tail = tail[np.isfinite(tail) & (tail > 0)]
        if tail.size:
            typical.append(float(np.median(tail)))
    if not typical:
        return 1e-3
    return float(10.0 ** np.clip(np.floor(np.log10(min(typical))), -9, -3))


def _readable_symlog_ticks(ax: Axes, least: int = 3) -> None:
    """Readable y ticks on a symmetric-log panel whose data stay within about a decade:
    its decade ticks leave one label in view (pd_quick's x error, 3 -> 0.8 -> 1.6 mm,
    had only 10^0) or none (one run between two powers of ten). Such a panel gets
    "nice" plain numbers instead (1, 1.5, 2, ...), at least ``least`` of them; a panel
    spanning decades keeps its powers of ten."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, MaxNLocator, NullLocator

    lo, hi = ax.get_ylim()
    if not (np.isfinite(lo) and np.isfinite(hi)) or hi <= lo:
        return
    if sum(lo <= t <= hi for t in ax.get_yticks()) >= least:
        return
    ticks = [t for t in MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]).tick_values(lo, hi) if lo <= t <= hi]
    if len(ticks) < 2:
        return
    ax.yaxis.set_major_locator(FixedLocator(ticks))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.3g}"))
    ax.yaxis.set_minor_locator(NullLocator())


def error_figure(runs: tuple[RunResult, ...], scenario_name: str = "") -> Figure:
    """Tracking error xi - xi_d of every controller, one panel per free coordinate, in mm
    and mrad on a symmetric-log axis. Each panel is linear only within a band below the
    smallest run's typical error (at most 1 um or 1 urad, at least 1e-9 of them), which
    the panel's title gives. A run without logged rows is named in the legend only."""
    names = _with_rows(runs).result.free_coordinates
    cols = 2
    rows = (len(names) + 1) // 2
    fig, axes = plt.subplots(rows, cols, figsize=(10, 3.0 * rows + 0.5), squeeze=False)
    for j, name in enumerate(names):
        ax = axes[j // cols][j % cols]
        unit, scale = ERROR_UNITS[name]
        errors = [scale * run.result.error_history[:, j] for run in runs]
        for k, (run, e) in enumerate(zip(runs, errors)):
            color = controller_color(k)
            ax.plot(run.result.t, e, label=_legend_label(run), linewidth=1.2, **controller_style(k))
            _failure_note(ax, run, color=color, label=False)
        _time_axis(ax, runs)
        linthresh = _linthresh(errors)
        ax.set_yscale("symlog", linthresh=linthresh)
        _readable_symlog_ticks(ax)
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(f"{name} error [{unit}]")
        # The linear band in the panel's title, above the axes: in their bottom-left
        # corner it sat over the curves that start there (z, roll and pitch errors).
        ax.set_title(f"{name} error (symmetric log, linear within ±{linthresh:.0e} {unit})", fontsize=8, color="0.3")
        ax.grid(True, alpha=0.3)
    for j in range(len(names), rows * cols):
        axes[j // cols][j % cols].set_visible(False)
    title = f"{scenario_name}: " if scenario_name else ""
    fig.suptitle(f"{title}tracking error xi - xi_d (symmetric log)")
    _legend_below(fig, axes[0][0], ncol=min(len(runs), 4))
    return fig


def _pre_failure_limit(t: np.ndarray, tau: np.ndarray) -> float | None:
    """The torque axis of a failed run: 1.1 times the largest |torque| logged before the
    failure's blow-up, the final stretch of rows whose largest |torque| stays above twice
    the run's median one (a 95th percentile cut the normal start-up torques, 29.3 N m on
    the printed law's robot 1 joint 3, off the top). None without finite rows."""
    a = np.where(np.isfinite(tau), np.abs(tau), np.nan)
    ok = ~np.all(np.isnan(a), axis=1)
    if not ok.any():
        return None
    peak = np.full(len(a), np.inf)
    peak[ok] = np.nanmax(a[ok], axis=1)
    normal = np.flatnonzero(peak <= 2.0 * float(np.median(peak[ok])))
    top = 1.1 * float(np.max(peak[: normal[-1] + 1][ok[: normal[-1] + 1]]))
    return top if top > 0 else None


def torque_figure(run: RunResult) -> Figure:
    """Joint torques applied to each robot (with the disturbance), at the logged rows.
    The title says how often they were logged and, where it is larger than the logs
    show (a law chattering between log rows), the peak over every plant step that
    the report's metrics give."""
    r = run.result
    tau = r.tau_applied
    n1 = sum(c.startswith("robot1 ") for c in r.columns("tau"))  # the arms may differ
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.3), sharey=True)
    for i, (ax, cols) in enumerate(zip(axes, (range(n1), range(n1, tau.shape[1]))), start=1):
        for c in cols:
            joint = c - (i - 1) * n1
            ax.plot(r.t, tau[:, c], label=f"joint {joint + 1}", linewidth=1.1, color=JOINT_COLORS[joint % len(JOINT_COLORS)])
        ax.set_title(f"robot {i}", fontsize=10)
        ax.set_xlabel("time t [s]")
        ax.grid(True, alpha=0.3)
        _failure_note(ax, run)
    axes[0].set_ylabel("applied torque [N m]")
    notes = []
    log_period = r.config.get("log_period")
    if log_period:
        notes.append(f"logged every {1e3 * log_period:.3g} ms")
    finite = np.abs(tau[np.isfinite(tau)])
    peak_logs = float(finite.max()) if finite.size else 0.0
    clipped = False
    top = _pre_failure_limit(r.t, tau) if r.outcome == "failed" else None
    if top is not None and peak_logs > 1.5 * top:
        # A diverging run's last rows would flatten everything before them: the axis
        # shows the rows before the blow-up whole (the start-up transient too).
        axes[0].set_ylim(-top, top)
        notes.append(f"axis clipped at {top:.3g} N m")
        clipped = True
    peak_samples = float(np.max(r.metrics["peak_tau"])) if len(r.metrics.get("peak_tau", ())) else 0.0
    style: dict[str, Any] = {}
    if peak_samples > 1.05 * peak_logs:
        notes.append(f"peak over every step {peak_samples:.3g} N m, {peak_logs:.3g} in these rows")
        style["fontsize"] = 10
    elif clipped:
        notes.append(f"peak {peak_logs:.3g} N m")
    fig.suptitle(f"{run.label}: joint torques ({'; '.join(notes)})" if notes else f"{run.label}: joint torques", **style)
    most = max(axes, key=lambda a: len(a.get_legend_handles_labels()[1]))  # the arms may differ
    _legend_below(fig, most, ncol=max(1, len(most.get_legend_handles_labels()[1])))
    return fig


def squeeze_figure(runs: tuple[RunResult, ...]) -> Figure:
    """Squeeze force along the grasp line (positive: the arms press the plate)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    for k, run in enumerate(runs):
        color = controller_color(k)
        ax.plot(run.result.t, run.result.squeeze, label=_legend_label(run), linewidth=1.2, **controller_style(k))
        _failure_note(ax, run, color=color, label=False)
    _time_axis(ax, runs)
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("squeeze force [N]")
    ax.set_title("internal (squeeze) force on the plate", fontsize=10)
    ax.grid(True, alpha=0.3)
    _legend_below(fig, ax, ncol=2)
    return fig


def estimate_names(run: RunResult, count: int) -> list[str]:
    """Names of a run's estimates: the adaptive-robust laws' ``theta_hat_0..2``, ``eps``
    and (preset "discrete") ``beta_hat_<coordinate>``; the adaptive law's parameters as
    ``robot1 link2 m cx`` (ten per body, ``parameters()`` order); else ``estimate i``."""
    coords = run.result.free_coordinates
    if run.spec.kind == "adaptive_robust":
        names = ["theta_hat_0", "theta_hat_1", "theta_hat_2", "eps"] + [f"beta_hat_{c}" for c in coords]
        if count <= len(names):
            return names[:count]
    n1, n2 = (run.result.q1.shape[1], run.result.q2.shape[1]) if len(run.result) else (0, 0)
    if run.spec.kind == "adaptive" and count == 10 * (n1 + n2 + 1):
        bodies = [f"robot1 link{i + 1}" for i in range(n1)] + [f"robot2 link{i + 1}" for i in range(n2)] + ["plate"]
        return [f"{body} {p}" for body in bodies for p in PARAMETER_NAMES]
    return [f"estimate {i}" for i in range(count)]


#: Named parameters of the adaptive law drawn beside the norm (those that move most).
TOP_PARAMETERS = 6


def estimates_figure(run: RunResult) -> Figure:
    """The adaptive estimates against time, labelled. The adaptive law's 110 parameters
    are summarised: the norm of their change from the start and the few that move most."""
    r = run.result
    est = r.estimates
    names = estimate_names(run, est.shape[1])
    if est.shape[1] > 12:
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.0))
        change = est - est[0]
        axes[0].plot(r.t, np.linalg.norm(change, axis=1), linewidth=1.2)
        axes[0].set_ylabel("||rho_hat(t) - rho_hat(0)|| [SI, mixed]")
        axes[0].set_title("parameter change from the model's values", fontsize=10)
        top = np.argsort(-np.abs(change[-1]))[:TOP_PARAMETERS]
        for c in top:
            axes[1].plot(r.t, change[:, c], linewidth=1.0, label=names[c])
        axes[1].set_ylabel("rho_hat_i(t) - rho_hat_i(0) [SI]")
        axes[1].set_title(f"the {len(top)} parameters that move most", fontsize=10)
    else:
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        axes = np.array([ax])
        for c in range(est.shape[1]):
            ax.plot(r.t, est[:, c], linewidth=1.0, label=names[c])
        ax.set_ylabel("estimate [SI units of each]")
    for ax in np.ravel(axes):
        ax.set_xlabel("time t [s]")
        ax.grid(True, alpha=0.3)
        _failure_note(ax, run)
    fig.suptitle(f"{run.label}: adaptive estimates ({est.shape[1]})", fontsize=10)
    # The legend below the axes, where it hides no estimate (inside, it covered
    # beta_hat_yaw's rise on the PUMA pair, and the moving parameters' dip).
    named = axes[1] if est.shape[1] > 12 else axes[0]
    _legend_below(fig, named, ncol=max(1, min(3 if est.shape[1] > 12 else 4, len(named.get_legend_handles_labels()[1]))), fontsize=7)
    return fig


#: Most diagnostics drawn per figure (one panel each).
MAX_DIAGNOSTIC_PANELS = 24


def _panel_diagnostics_figure(run: RunResult) -> Figure:
    """The controller's diagnostics against time, one panel per named series (their
    scales differ: gains, sigma, the Lyapunov function)."""
    r = run.result
    diag, names = r.diagnostics, r.diagnostic_names
    n = min(diag.shape[1], MAX_DIAGNOSTIC_PANELS)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.2 * rows), squeeze=False, sharex=True)
    for c in range(rows * cols):
        ax = axes[c // cols][c % cols]
        if c >= n:
            ax.axis("off")
            continue
        ax.plot(r.t, diag[:, c], linewidth=1.0)
        _failure_note(ax, run)
        ax.set_title(names[c] if c < len(names) else f"diagnostic {c}", fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]", fontsize=8)
    shown = "" if n == diag.shape[1] else f", first {n} of {diag.shape[1]}"
    fig.suptitle(f"{run.label}: controller diagnostics{shown}", fontsize=10)
    fig.tight_layout()
    return fig


def diagnostics_figure(run: RunResult) -> Figure:
    """The controller's diagnostics; for the adaptive-robust laws, their internals per sample (``SimResult.diagnostics``): the robust
    gain against its sampled limit, the bound estimate ``eta_hat``, ``||sigma||``,
    ``||u0||`` and the measurable parts of the Lyapunov function of eq. (59)."""
    r = run.result
    names = list(r.diagnostic_names)
    if "eta_hat" not in names:
        return _panel_diagnostics_figure(run)
    d = r.diagnostics
    col = {n: i for i, n in enumerate(names)}
    gain = "accel_gain" if "accel_gain" in col else "robust_gain"
    sig = [col[n] for n in names if n.startswith("sigma_")]
    u0 = [col[n] for n in names if n.startswith("u0_")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 6.5))
    ax = axes[0][0]
    if gain == "accel_gain":
        # The discrete law logs lambda = k_D + k, K_D included, in acceleration units.
        what, limit = "acceleration gain k_D + k", "cap kappa / dt"
        ax.set_ylabel("k_D + k [1/s]")
        ax.set_title("acceleration gain k_D + k (with K_D) and its cap", fontsize=10)
    else:
        # The printed law's scalar gain g multiplies each coordinate's sigma: N s/m on a
        # position, N m s/rad on an angle; its limit is the most fragile coordinate's
        # (roll on the paper pair, a rotation).
        what, limit = "robust gain g (eq. 50)", "limit min_j (2 M_jj / dt - K_D,jj) / w_j"
        coords = list(getattr(r, "free_coordinates", ()))
        pos = [c for c in coords if c in ("x", "y", "z")]
        rot = [c for c in coords if c not in ("x", "y", "z")]
        units = [f"{u} on {', '.join(cs)}" for u, cs in (("N s/m", pos), ("N m s/rad", rot)) if cs]
        ax.set_ylabel("g [" + ("; ".join(units) if units else "N s/m or N m s/rad") + "]", fontsize=8)
        ax.set_title("robust gain g and its sampled limit", fontsize=10)
    # One legend below the panels for all of them: each series has its own colour
    # (Dark2, none of the controllers'; the limit red), since inside the panels the
    # legends covered data (the gain panel's over the gain's rise, the Lyapunov
    # panel's over V_eps).
    c = iter(JOINT_COLORS)
    ax.semilogy(r.t, d[:, col[gain]], label=f"{gain}: {what}", linewidth=1.2, color=next(c))
    ax.semilogy(r.t, d[:, col[gain + "_limit"]], "--", color="red", label=f"{gain}_limit: {limit}", linewidth=1.0)
    ax = axes[0][1]
    ax.plot(r.t, d[:, col["eta_hat"]], label="eta_hat", linewidth=1.2, color=next(c))
    ax.plot(r.t, d[:, col["eps"]], label="eps", linewidth=1.0, color=next(c))
    ax.set_title("bound estimate eta_hat = S theta_hat, and eps", fontsize=10)
    ax = axes[1][0]
    ax.semilogy(r.t, np.linalg.norm(d[:, sig], axis=1), label="||sigma||", linewidth=1.2, color=next(c))
    ax.semilogy(r.t, np.linalg.norm(d[:, u0], axis=1), label="||u0||", linewidth=1.0, color=next(c))
    ax.set_title("filtered error and robust force", fontsize=10)
    ax = axes[1][1]
    ax.semilogy(r.t, d[:, col["V_sigma"]], label="V_sigma = 1/2 sigma^T M_hat sigma", linewidth=1.2, color=next(c))
    ax.semilogy(r.t, np.maximum(d[:, col["V_eps"]], 1e-300), label="V_eps = eps / k_eps", linewidth=1.0, color=next(c))
    ax.set_title("Lyapunov function (59), parts without the true bound", fontsize=10)
    for ax in axes.ravel():
        ax.set_xlabel("time t [s]")
        ax.grid(True, alpha=0.3)
        _failure_note(ax, run)
    fig.suptitle(f"{run.label}: adaptive-robust internals")
    _legend_below(fig, list(axes.ravel()), ncol=2)  # a column of two panels each
    return fig


def benchmark_case_figure(case: str, result: ScenarioResult, path: Path) -> Path:
    """One figure of a benchmark case: the norms of the position and orientation errors
    of every controller on a log axis (the hold phase, where the result is, spans orders
    below the start), with the end of the path marked."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2), sharex=True)
    for k, run in enumerate(result.runs):
        r = run.result
        if len(r) == 0:
            continue
        names = r.free_coordinates
        pos = [j for j, n in enumerate(names) if n in ("x", "y", "z")]
        rot = [j for j, n in enumerate(names) if n not in ("x", "y", "z")]
        e = r.error_history
        for ax, idx, scale in ((axes[0], pos, 1e3), (axes[1], rot, 1e3)):
            ax.semilogy(r.t, np.maximum(scale * np.linalg.norm(e[:, idx], axis=1), 1e-9), label=run.label, linewidth=1.1, **controller_style(k))
    hold = result.scenario.trajectory.duration
    for ax, unit in ((axes[0], "position error |(x, z)| [mm]"), (axes[1], "orientation error |(roll, pitch)| [mrad]")):
        _time_axis(ax, result.runs)
        ax.axvline(hold, color="gray", linestyle=":", linewidth=1.0)
        ax.set_xlabel("time t [s]")
        ax.set_ylabel(unit)
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"benchmark case {case}: {result.scenario.description}", fontsize=10)
    # Below the panels, where it hides no error curve (inside, "best" still sat over
    # some controller's hold-phase error).
    _legend_below(fig, axes[1], ncol=max(1, min(len(axes[1].get_legend_handles_labels()[1]), 4)))
    return _save(fig, path)


def _inertia_box(payload) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[no-untyped-def]
    """Drawing only: the edge lengths and axes of the uniform box with the payload's mass
    and inertia about its centre (the cuboid plate's own dimensions), the way physics
    viewers draw an inertia box: ``a_k^2 = 6 (tr I - 2 I_k) / m`` on the principal axes."""
    moments, axes = np.linalg.eigh(np.asarray(payload.inertia, dtype=float))
    edges = np.sqrt(np.maximum(6.0 * (moments.sum() - 2.0 * moments) / payload.mass, 0.0))
    return edges, axes


def scene(system, x0=None, q=None, ax=None):  # type: ignore[no-untyped-def]
    """A 3-D drawing of both arms and the plate in the world frame: links as lines
    through the DH frame origins (``arm.base @ arm.frames(q)``), joints as dots, bases as
    squares (robot 1 black and solid, robot 2 gray and dashed: no controller's colour),
    each tool frame as three short axes (x red, y green, z blue) and the plate as
    its inertia box. ``q = (q1, q2)`` draws those joints; else ``x0`` (default: the
    system's reference pose) is solved for them with ``system.joints``. Returns the axes.
    """
    if q is None:
        pose = system.reference_pose if x0 is None else np.asarray(x0, dtype=float)
        q = system.joints(pose)
    if ax is None:
        fig = plt.figure(figsize=(7.0, 6.0))
        ax = fig.add_subplot(projection="3d")
    tools = []
    for i, (arm, qi) in enumerate(zip(system.arms, q)):
        frames = np.einsum("ij,njk->nik", arm.base, arm.frames(np.asarray(qi, dtype=float)))
        pts = frames[:, :3, 3]
        style = ROBOT_STYLES[i % len(ROBOT_STYLES)]
        ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], linewidth=2.5, label=f"robot {i + 1} links", **style)
        ax.plot(pts[:-1, 0], pts[:-1, 1], pts[:-1, 2], "o", color=style["color"], markersize=5)
        ax.plot([pts[0, 0]], [pts[0, 1]], [pts[0, 2]], "s", color="black", markersize=8)
        tool = frames[-1]
        for k, c in enumerate(("red", "green", "blue")):
            end = tool[:3, 3] + 0.04 * tool[:3, k]
            ax.plot([tool[0, 3], end[0]], [tool[1, 3], end[1]], [tool[2, 3], end[2]], color=c, linewidth=1.2)
        tools.append(tool)
    # The plate frame from robot 1's tool: tool = object @ grasp (grasps are tool frames
    # in the object frame), so object = tool @ grasp^-1.
    obj = tools[0] @ np.linalg.inv(np.asarray(system.grasps[0], dtype=float))
    edges, axes_o = _inertia_box(system.payload)
    centre = obj[:3, :3] @ np.asarray(system.payload.com, dtype=float) + obj[:3, 3]
    r = obj[:3, :3] @ axes_o
    order = np.argsort(-edges)  # the two longest edges span the plate's face
    u, v = r[:, order[0]] * edges[order[0]] / 2, r[:, order[1]] * edges[order[1]] / 2
    corners = np.array([centre + u + v, centre - u + v, centre - u - v, centre + u - v, centre + u + v])
    ax.plot(corners[:, 0], corners[:, 1], corners[:, 2], color="darkgoldenrod", linewidth=2.0, label="plate")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title("the two arms and the plate (world frame)", fontsize=10)
    ax.legend(fontsize=8, loc="upper left")
    try:
        ax.set_box_aspect((1, 1, 1))
        lim = np.array([ax.get_xlim3d(), ax.get_ylim3d(), ax.get_zlim3d()])
        mid, half = lim.mean(axis=1), (lim[:, 1] - lim[:, 0]).max() / 2
        ax.set_xlim3d(mid[0] - half, mid[0] + half)
        ax.set_ylim3d(mid[1] - half, mid[1] + half)
        ax.set_zlim3d(mid[2] - half, mid[2] + half)
    except AttributeError:  # matplotlib without box aspects
        pass
    return ax


def scene_figure(result: ScenarioResult) -> Figure:
    """The arms and the plate at the scenario's start pose (path start plus the initial
    error) and at the path's end pose, side by side."""
    from coopctl.scenario import build_system, build_trajectory, path_pose

    s = result.scenario
    system = build_system(s)
    if s.trajectory.end is not None:
        end = s.trajectory.end
    else:  # via, sampled, callable: where the path is at its end time (hold: the start)
        path = build_trajectory(s, system)
        end = path_pose(s, system, path, path.end_time)
    fig = plt.figure(figsize=(12, 5.5))
    for k, (pose, what) in enumerate(((s.start_pose, "start"), (np.asarray(end, dtype=float), "end of the path"))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        scene(system, x0=pose, ax=ax)
        ax.set_title(f"{s.name}: {what}, x0 = [" + ", ".join(f"{v:.3g}" for v in pose) + "]", fontsize=9)
    fig.tight_layout()
    return fig


def animation_rows(result, fps: float) -> list[int]:  # type: ignore[no-untyped-def]
    """The logged rows an animation at ``fps`` frames per second shows: for each frame
    time ``k / fps`` from 0 to the last logged time, the last row logged at or before it.
    (Times are the run's own, from its first row.)"""
    if not (np.isfinite(fps) and fps > 0):
        raise ValueError(f"fps: must be a positive number of frames per second, got {fps}")
    t = np.asarray(result.t, dtype=float)
    if t.size == 0:
        raise ValueError("result: has no logged rows to animate")
    rel = t - t[0]
    frames = int(np.floor(rel[-1] * fps + 1e-9)) + 1
    times = np.arange(frames) / fps
    return [int(i) for i in np.searchsorted(rel, times + 1e-9, side="right") - 1]


def animate(result, path, fps: float = 30, *, system=None, dpi: int = 100) -> Path:  # type: ignore[no-untyped-def]
    """Writes an animation of the arms and the plate from a run's joint logs
    (``result.q1``, ``result.q2``; a ``SimResult``, or a ``RunResult`` of a scenario) to
    ``path``: GIF through Pillow, or MP4 when the name ends in ``.mp4`` and ffmpeg is
    installed. One frame per ``1 / fps`` s of the run (``animation_rows``), each drawn by
    ``scene``. ``system`` is the run's system (default: a RunResult's scenario's, else
    the paper pair). Returns the path. A GIF keeps each frame's duration in hundredths of
    a second, so an ``fps`` that does not divide 100 plays a little off (15 frames/s is
    stored as 60 or 70 ms a frame); 10, 20, 25 or 50 are exact."""
    from matplotlib import animation

    from coopctl.scenario import RunResult

    title = ""
    if isinstance(result, RunResult):
        title = result.label
        result = result.result
    if system is None:
        import coopctl

        system = coopctl.DualArm.paper()
    path = Path(path)
    if path.suffix == ".mp4":
        if not animation.FFMpegWriter.isAvailable():
            raise ValueError(f"path: {path.name}: MP4 needs ffmpeg, which is not installed here; write a .gif")
        writer = animation.FFMpegWriter(fps=fps)
    elif path.suffix == ".gif":
        writer = animation.PillowWriter(fps=fps)
    else:
        raise ValueError(f"path: {path.name}: expected a .gif or .mp4 file name")
    rows = animation_rows(result, fps)
    q1, q2, t = np.asarray(result.q1), np.asarray(result.q2), np.asarray(result.t)
    fig = plt.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")

    def draw(k: int) -> None:
        ax.cla()
        row = rows[k]
        scene(system, q=(q1[row], q2[row]), ax=ax)
        ax.set_title(f"{title + ': ' if title else ''}t = {t[row] - t[0]:.2f} s", fontsize=10)

    anim = animation.FuncAnimation(fig, draw, frames=len(rows), interval=1000.0 / fps)
    anim.save(str(path), writer=writer, dpi=dpi)
    plt.close(fig)
    return path


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def write_figures(result: ScenarioResult, out_dir: str | Path, fmt: str = "png") -> list[Path]:
    """Writes every figure of the run into ``out_dir`` as ``fmt`` (png, pdf or svg);
    returns the paths."""
    if fmt not in FORMATS:
        raise ValueError(f"fmt: expected one of {', '.join(FORMATS)}, got {fmt!r}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    runs = result.runs
    name = result.scenario.name
    try:
        paths.append(_save(scene_figure(result), out / f"scene.{fmt}"))
    except (CoopctlError, ValueError) as exc:
        # A pose the arms cannot be drawn at must not cost the runs' other figures.
        import sys

        plt.close("all")
        print(f"coopctl: the scene figure is not drawn: {exc}", file=sys.stderr)
    for k, run in enumerate(runs):
        slug = _slug(run.label)
        for coord in run.result.free_coordinates:
            paths.append(_save(tracking_figure(run, coord, name, **controller_style(k)), out / f"track_{slug}_{coord}.{fmt}"))
        paths.append(_save(torque_figure(run), out / f"torques_{slug}.{fmt}"))
        if run.result.estimates.shape[1] > 0 and len(run.result) > 0:
            paths.append(_save(estimates_figure(run), out / f"estimates_{slug}.{fmt}"))
        if run.result.diagnostics.shape[1] > 0 and len(run.result) > 0:
            paths.append(_save(diagnostics_figure(run), out / f"diagnostics_{slug}.{fmt}"))
    # The comparisons are drawn when any run has rows; a run without (failed at its
    # start) says so in their legends (one such run dropped them for every controller).
    if any(len(r.result) > 0 for r in runs):
        for coord in runs[0].result.free_coordinates:
            paths.append(_save(overlay_figure(runs, coord, name), out / f"compare_{coord}.{fmt}"))
        paths.append(_save(error_figure(runs, name), out / f"tracking_error.{fmt}"))
        paths.append(_save(squeeze_figure(runs), out / f"squeeze.{fmt}"))
    return paths


__all__ = [
    "benchmark_case_figure",
    "controller_color",
    "controller_linestyle",
    "controller_style",
    "diagnostics_figure",
    "error_figure",
    "estimate_names",
    "estimates_figure",
    "overlay_figure",
    "animate",
    "animation_rows",
    "paper_figure_number",
    "scene",
    "scene_figure",
    "squeeze_figure",
    "torque_figure",
    "tracking_figure",
    "write_figures",
]
