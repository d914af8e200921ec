"""Figures (issue 11's figure items): no backend change at import, formats, titles that
name the run, units, labelled estimates and failure markers on every figure."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import matplotlib
import numpy as np
import pytest

from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parent.parent


def test_importing_plots_leaves_the_backend_alone() -> None:
    code = "import matplotlib; b = matplotlib.get_backend(); import coopctl.plots; print(b, matplotlib.get_backend())"
    env = dict(os.environ, MPLBACKEND="svg")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout.split()
    assert out == ["svg", "svg"]


@pytest.fixture(scope="module")
def plots():
    matplotlib.use("Agg")
    from coopctl import plots as p

    return p


@pytest.fixture(scope="module")
def paper_short() -> scn.ScenarioResult:
    """The paper scenario over 3 s: the printed law fails in it, the others complete."""
    return scn.run_scenario(dataclasses.replace(scn.Scenario.paper(), duration=3.0))


def _marks(fig, t: float) -> bool:
    """Whether every drawn axes of ``fig`` has a vertical line at ``t``."""
    axes = [ax for ax in fig.axes if ax.get_visible() and ax.lines]
    return bool(axes) and all(
        any(len(l.get_xdata()) == 2 and np.allclose(np.asarray(l.get_xdata(), float), t) for l in ax.lines) for ax in axes
    )


def test_every_figure_of_a_failed_run_carries_the_marker(plots, paper_short) -> None:
    failed = [r for r in paper_short.runs if r.result.outcome == "failed"]
    assert [r.label for r in failed] == ["adaptive-robust"]
    run = failed[0]
    t = run.result.failure_time
    figs = [plots.tracking_figure(run, c, "paper") for c in run.result.free_coordinates]
    figs += [plots.torque_figure(run), plots.estimates_figure(run), plots.diagnostics_figure(run)]
    figs += [plots.error_figure(paper_short.runs), plots.squeeze_figure(paper_short.runs)]
    figs += [plots.overlay_figure(paper_short.runs, c) for c in run.result.free_coordinates]
    for f in figs:
        assert _marks(f, t), f.texts or [ax.get_title() for ax in f.axes]
        matplotlib.pyplot.close(f)
    # A figure of several runs names the failed one in its legend (a note inside the
    # axes could sit under the legend).
    several = [plots.error_figure(paper_short.runs), plots.squeeze_figure(paper_short.runs)]
    several += [plots.overlay_figure(paper_short.runs, c) for c in run.result.free_coordinates]
    for f in several:
        (legend,) = f.legends
        entries = [e.get_text() for e in legend.get_texts()]
        assert f"adaptive-robust (failed at {t:.3g} s)" in entries, entries
        for ax in (a for a in f.axes if a.get_visible() and a.lines):
            assert not any("fail" in x.get_text() for x in ax.texts), [x.get_text() for x in ax.texts]
        matplotlib.pyplot.close(f)
    # and a completed run draws no marker
    ok = paper_short.runs[0]
    assert not _marks(plots.torque_figure(ok), 1.0)


def test_titles_name_the_paper_figure_only_where_it_is_one(plots, paper_short) -> None:
    titles = {}
    for run in paper_short.runs:
        f = plots.tracking_figure(run, "z", "paper")
        titles[run.label] = f.axes[0].get_title()
        matplotlib.pyplot.close(f)
    assert titles["adaptive"].startswith("Fig. 6 (paper)")
    assert titles["adaptive-robust"].startswith("Fig. 7 (paper)")
    assert "Fig." not in titles["adaptive-robust-sampled"] and "Fig." not in titles["adaptive-robust-discrete"]
    other = paper_short.runs[0]
    f = plots.tracking_figure(other, "z", "pd_quick")
    assert "Fig." not in f.axes[0].get_title() and "pd_quick" in f.axes[0].get_title()


def test_errors_in_mm_and_mrad_on_a_symmetric_log_axis(plots, paper_short) -> None:
    f = plots.error_figure(paper_short.runs)
    labels = [ax.get_ylabel() for ax in f.axes if ax.get_visible()]
    assert labels == ["x error [mm]", "z error [mm]", "roll error [mrad]", "pitch error [mrad]"]
    assert all(ax.get_yscale() == "symlog" for ax in f.axes if ax.get_visible())
    # the plotted line is the logged error times 1000
    run = paper_short.runs[0]
    line = f.axes[0].lines[0]
    np.testing.assert_allclose(line.get_ydata(), 1e3 * run.result.error_history[:, 0])


def test_the_error_axis_is_linear_only_below_every_runs_typical_error(plots, paper_short) -> None:
    # The discrete law holds its errors near 1e-4 mm: a fixed linear band of 1e-3 drew
    # it as a flat zero. Each panel's band must lie below every run's typical error
    # (median |e| over the second half), be a power of ten and lie in [1e-9, 1e-3].
    f = plots.error_figure(paper_short.runs)
    for j, ax in enumerate(a for a in f.axes if a.get_visible()):
        linthresh = ax.yaxis.get_transform().linthresh
        assert 1e-9 <= linthresh <= 1e-3
        assert np.isclose(np.log10(linthresh), round(np.log10(linthresh)))
        for run in paper_short.runs:
            e = 1e3 * np.abs(run.result.error_history[:, j])
            tail = e[len(e) // 2 :]
            assert linthresh <= max(np.median(tail), 1e-9), (run.label, j, linthresh)
        assert f"±{linthresh:.0e}" in ax.get_title()


def test_the_linear_band_note_overlaps_no_data(plots, paper_short) -> None:
    """The "linear within ±1e-05" note sat in each error panel's bottom-left corner,
    over the curves that start there (the z, roll and pitch errors start near their
    panels' bottom). It is written once per panel, outside the area of every axes, where
    no curve is drawn."""
    from matplotlib.text import Text

    fig = plots.error_figure(paper_short.runs)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    panels = [ax for ax in fig.axes if ax.get_visible()]
    notes = [t for t in fig.findobj(Text) if "linear within" in t.get_text() and t.get_visible()]
    assert len(notes) == len(panels), [t.get_text() for t in notes]
    for note in notes:
        box = note.get_window_extent(renderer)
        assert box.y0 >= 0 and box.x0 >= 0 and box.x1 <= fig.bbox.width and box.y1 <= fig.bbox.height
        for ax in panels:
            assert not box.overlaps(ax.get_window_extent(renderer)), (note.get_text(), ax.get_ylabel())
    plots.plt.close(fig)


def test_estimates_are_labelled(plots, paper_short) -> None:
    by = {r.label: r for r in paper_short.runs}
    names = plots.estimate_names(by["adaptive"], 110)
    assert names[0] == "robot1 link1 m" and names[49] == "robot1 link5 Izz"
    assert names[50] == "robot2 link1 m" and names[-1] == "plate Izz"
    assert plots.estimate_names(by["adaptive-robust"], 4) == ["theta_hat_0", "theta_hat_1", "theta_hat_2", "eps"]
    d = plots.estimate_names(by["adaptive-robust-discrete"], 8)
    assert d[4:] == ["beta_hat_x", "beta_hat_z", "beta_hat_roll", "beta_hat_pitch"]
    f = plots.estimates_figure(by["adaptive"])
    (box,) = f.legends  # below the axes (test_the_estimates_legend_hides_no_data)
    legend = [t.get_text() for t in box.get_texts()]
    assert len(legend) == plots.TOP_PARAMETERS and all(n in names for n in legend)


def test_torque_titles_give_the_log_rate_and_a_peak_the_logs_miss(plots, paper_short) -> None:
    """The figure draws the logged rows; where a law's torque peaks between them (the
    printed law chattering at 1 kHz, logged every 5 ms), the title gives the peak of
    the report's metrics, over every sample, beside the one drawn."""
    missed = 0
    for run in paper_short.runs:
        fig = plots.torque_figure(run)
        title = fig._suptitle.get_text()
        drawn = max(float(np.nanmax(np.abs(line.get_ydata()))) for ax in fig.axes for line in ax.lines if len(line.get_ydata()) > 2)
        assert drawn == pytest.approx(float(np.nanmax(np.abs(run.result.tau_applied))))
        assert f"logged every {1e3 * run.result.config['log_period']:.3g} ms" in title
        peak = float(np.max(run.result.metrics["peak_tau"]))
        if peak > 1.05 * drawn:
            missed += 1
            assert f"peak over every step {peak:.3g} N m" in title, title
        else:
            assert "every sample" not in title, title
        plots.plt.close(fig)
    assert missed >= 1  # the printed law's run: what the title is for


def test_formats(plots, paper_short, tmp_path: Path) -> None:
    short = scn.ScenarioResult(scenario=paper_short.scenario, runs=paper_short.runs[:1])
    paths = plots.write_figures(short, tmp_path, fmt="svg")
    assert paths and all(p.suffix == ".svg" and p.read_text().lstrip().startswith("<?xml") for p in paths)
    with pytest.raises(ValueError, match="fmt"):
        plots.write_figures(short, tmp_path, fmt="bmp")


def test_scene_draws_every_link_where_frames_puts_it(plots) -> None:
    import coopctl

    system = coopctl.DualArm.paper()
    x0 = np.array([0.13, 0.0, 0.15, 0.2, 0.05, 0.0])
    ax = plots.scene(system, x0=x0)
    q = system.joints(x0)
    links = [l for l in ax.lines if l.get_label().endswith("links")]
    assert len(links) == 2
    for arm, qi, line in zip(system.arms, q, links):
        expected = np.einsum("ij,njk->nik", arm.base, arm.frames(qi))[:, :3, 3]
        xs, ys, zs = line.get_data_3d()
        np.testing.assert_allclose(np.stack([xs, ys, zs], axis=1), expected, atol=1e-12)
    # The plate's centre is at x0 (its pose), and its long edge is the 0.16 m plate.
    plate = next(l for l in ax.lines if l.get_label() == "plate")
    corners = np.stack(plate.get_data_3d(), axis=1)[:4]
    np.testing.assert_allclose(corners.mean(axis=0), x0[:3], atol=1e-9)
    sides = sorted(np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1))
    np.testing.assert_allclose(sides, [0.10, 0.10, 0.16, 0.16], atol=1e-9)
    matplotlib.pyplot.close(ax.figure)


def test_an_animation_has_one_frame_per_requested_time_and_starts_at_the_scene(plots, tmp_path: Path) -> None:
    from PIL import Image

    import coopctl

    system = coopctl.DualArm.paper()
    x0 = [0.12, 0, 0.2, 0.15, 0, 0]
    path = coopctl.Trajectory.quintic(x0, [0.15, 0, 0.1, 0.3, 0.1, 0], 1.0, system=system)
    res = coopctl.simulate(coopctl.Plant(system, x0), coopctl.Controller.pd(system), path, duration=0.6, log_period=0.02)
    rows = plots.animation_rows(res, fps=5)
    # frames at 0, 0.2, 0.4, 0.6 s: the rows logged at those times
    assert rows == [0, 10, 20, 30]
    gif = plots.animate(res, tmp_path / "a.gif", fps=5, system=system, dpi=60)
    with Image.open(gif) as im:
        assert im.n_frames == len(rows)
        im.seek(0)
        first = np.asarray(im.convert("RGB"), dtype=float)
    # The first frame is the scene at t = 0, drawn the same way (GIF colours are a palette).
    fig = matplotlib.pyplot.figure(figsize=(6.4, 5.6))
    ax = fig.add_subplot(projection="3d")
    plots.scene(system, q=(res.q1[0], res.q2[0]), ax=ax)
    ax.set_title("t = 0.00 s", fontsize=10)
    fig.savefig(tmp_path / "s.png", dpi=60)
    matplotlib.pyplot.close(fig)
    with Image.open(tmp_path / "s.png") as im:
        ref = np.asarray(im.convert("RGB"), dtype=float)
    assert first.shape == ref.shape
    assert np.mean(np.abs(first - ref)) < 3.0, np.mean(np.abs(first - ref))
    # and a later frame differs from it (the arms moved)
    with Image.open(gif) as im:
        im.seek(len(rows) - 1)
        last = np.asarray(im.convert("RGB"), dtype=float)
    assert np.mean(np.abs(last - ref)) > np.mean(np.abs(first - ref))
    with pytest.raises(ValueError, match="fps"):
        plots.animation_rows(res, fps=0)
    with pytest.raises(ValueError, match="gif"):
        plots.animate(res, tmp_path / "a.avi", system=system)


def test_coopctl_run_animate_writes_one_animation_per_controller(tmp_path: Path) -> None:
    from coopctl import cli

    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.2)
    f = tmp_path / "s.toml"
    f.write_text(s.to_toml())
    out = tmp_path / "o"
    assert cli.main(["run", str(f), "--animate", "--out", str(out)]) == 0
    gifs = sorted(p.name for p in out.glob("animation_*.gif"))
    assert gifs == sorted(f"animation_{plots_slug(c.name)}.gif" for c in s.controllers)


def plots_slug(label: str) -> str:
    from coopctl import plots

    return plots._slug(label)


def drawn_figures(plots, result, tmp_path: Path, monkeypatch) -> dict:
    """Every figure ``write_figures`` draws for ``result``, by file name, kept open and
    unsaved."""
    figs = {}

    def keep(fig, path):
        figs[path.name] = fig
        return path

    monkeypatch.setattr(plots, "_save", keep)
    with matplotlib.rc_context({"figure.max_open_warning": 0}):  # some 34 figures, kept open
        plots.write_figures(result, tmp_path)
    return figs


@pytest.fixture()
def figures_of_a_run(plots, paper_short, tmp_path: Path, monkeypatch):
    """Every figure ``write_figures`` draws for ``paper_short``, by file name, unsaved."""
    figs = drawn_figures(plots, paper_short, tmp_path, monkeypatch)
    yield figs
    for f in figs.values():
        matplotlib.pyplot.close(f)


def test_each_controller_has_one_colour_in_every_figure_and_the_robots_none_of_them(plots, paper_short, figures_of_a_run) -> None:
    rgb = matplotlib.colors.to_rgb
    want = {run.label: rgb(plots.controller_color(k)) for k, run in enumerate(paper_short.runs)}
    assert len(set(want.values())) == len(want)
    coords = paper_short.runs[0].result.free_coordinates
    for run in paper_short.runs:
        for c in coords:
            ax = figures_of_a_run[f"track_{plots._slug(run.label)}_{c}.png"].axes[0]
            actual = [l for l in ax.lines if l.get_label().startswith("actual")]
            assert [rgb(l.get_color()) for l in actual] == [want[run.label]], (run.label, c)
    by_legend = {plots._legend_label(run): want[run.label] for run in paper_short.runs}
    several = [f"compare_{c}.png" for c in coords] + ["tracking_error.png", "squeeze.png"]
    for name in several:
        seen = set()
        for ax in figures_of_a_run[name].axes:
            for line in ax.lines:
                if line.get_label() in by_legend:
                    assert rgb(line.get_color()) == by_legend[line.get_label()], (name, line.get_label())
                    seen.add(line.get_label())
        assert seen == set(by_legend), name
    scene = figures_of_a_run["scene.png"]
    robots = [l for ax in scene.axes for l in ax.lines if l.get_label().endswith("links")]
    assert len(robots) == 4  # two robots in each of the two panels
    palette = {rgb(c) for c in plots.CONTROLLER_COLORS}
    assert not {rgb(l.get_color()) for l in robots} & palette
    assert len({(rgb(l.get_color()), l.get_linestyle()) for l in robots}) == 2


def _assert_one_legend_outside_every_axes(fig, name: str) -> None:  # type: ignore[no-untyped-def]
    """``fig`` has one legend, a figure legend within the figure, outside the area of
    every visible axes (ticks and labels included), and no axes has one of its own."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    assert not [ax for ax in fig.axes if ax.get_legend() is not None], name
    (legend,) = fig.legends
    box = legend.get_window_extent(renderer)
    assert box.y0 >= 0 and box.x0 >= 0 and box.x1 <= fig.bbox.width, name
    for ax in fig.axes:
        if ax.get_visible():
            assert not box.overlaps(ax.get_tightbbox(renderer)), (name, ax.get_title())


def test_legends_sit_outside_every_axes(plots, paper_short, figures_of_a_run) -> None:
    """No legend covers data: the tracking-error figure's legends sat in the middle of
    the x, z and roll panels (the sampled law's curve near 1e-1 mm hidden from 0.7 to
    2.5 s), and the diagnostics figures' four legends over their panels' curves. Each
    figure of several runs, and each tracking, torque and diagnostics figure, has one
    legend, outside the area of every axes (ticks and labels included)."""
    names = [
        n for n in figures_of_a_run
        if n.startswith(("track_", "compare_", "torques_", "diagnostics_")) or n in ("tracking_error.png", "squeeze.png")
    ]
    assert len(names) == 4 * 4 + 4 + 4 + 2 + 3
    for name in names:
        _assert_one_legend_outside_every_axes(figures_of_a_run[name], name)


def test_the_diagnostics_legend_names_every_series_once_each_in_its_own_colour(plots, paper_short) -> None:
    """The four panels' legends, now one below them: every series is named, and no two
    series share a colour and style (a blue in the legend was both eta_hat and
    ||sigma||)."""
    rgb = matplotlib.colors.to_rgb
    for run in paper_short.runs[1:]:
        fig = plots.diagnostics_figure(run)
        (legend,) = fig.legends
        drawn = [l for ax in fig.axes for l in ax.lines if not l.get_label().startswith("_")]
        assert [t.get_text() for t in legend.get_texts()] == [l.get_label() for l in drawn]
        assert len(drawn) == 8
        assert len({(rgb(l.get_color()), l.get_linestyle()) for l in drawn}) == len(drawn), run.label
        plots.plt.close(fig)


def test_the_benchmark_figure_legend_hides_no_error_curve(plots, paper_short, tmp_path: Path, monkeypatch) -> None:
    """bench-control's case figure kept its legend inside the orientation panel
    (loc="best", over some controller's curve): one legend below both panels, naming
    every controller."""
    figs = []

    def keep(fig, path):
        figs.append(fig)
        return path

    monkeypatch.setattr(plots, "_save", keep)
    plots.benchmark_case_figure("paper", paper_short, tmp_path / "paper.png")
    (fig,) = figs
    _assert_one_legend_outside_every_axes(fig, "paper.png")
    assert [t.get_text() for t in fig.legends[0].get_texts()] == [run.label for run in paper_short.runs]
    plots.plt.close(fig)


def test_every_figure_of_a_run_spans_the_scenarios_duration(plots, paper_short, figures_of_a_run) -> None:
    """Paired figures share a time axis: the printed law's (failed at 2.7 s of 3) ran
    only to its last row while the others ran to the end. Every time axis spans 0 to T,
    and a failed run's own figures shade the time after its stop."""
    T = paper_short.scenario.duration
    failed = next(r for r in paper_short.runs if r.result.outcome == "failed")
    t = failed.result.failure_time
    for name, fig in figures_of_a_run.items():
        if name.startswith("scene"):
            continue
        for ax in (a for a in fig.axes if a.get_visible() and a.axison and a.lines):
            assert ax.get_xlim() == pytest.approx((0.0, T)), (name, ax.get_title())
        if name.endswith(f"_{plots._slug(failed.label)}.png") or f"_{plots._slug(failed.label)}_" in name:
            for ax in (a for a in fig.axes if a.get_visible() and a.axison and a.lines):
                spans = [p for p in ax.patches if np.allclose(p.get_x(), t)]
                assert spans and spans[0].get_width() == pytest.approx(T - t), name


@pytest.mark.parametrize("duration", [3.0, 5.0])
def test_the_run_failed_words_stay_inside_the_axes(plots, duration) -> None:
    """The " run failed" label crossed the right spine when the failure came near the end
    of the axis (2.71 s of a 2.75 s axis); it now sits inside, after the stop or (near
    the end) before it."""
    s = dataclasses.replace(scn.Scenario.paper(), duration=duration)
    s = dataclasses.replace(s, controllers=tuple(c for c in s.controllers if c.name == "adaptive-robust"))
    (run,) = scn.run_scenario(s).runs
    assert run.result.outcome == "failed"
    figs = [plots.tracking_figure(run, c, "paper") for c in run.result.free_coordinates] + [plots.torque_figure(run)]
    for fig in figs:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        for ax in fig.axes:
            words = [x for x in ax.texts if "run failed" in x.get_text()]
            assert len(words) == 1
            box, frame = words[0].get_window_extent(renderer), ax.get_window_extent(renderer)
            assert frame.x0 <= box.x0 and box.x1 <= frame.x1, (box, frame)
        matplotlib.pyplot.close(fig)


def test_a_failed_runs_torque_axis_shows_its_start_up_whole(plots, paper_short) -> None:
    """The printed law's torques blow up before it fails; the axis was clipped at 1.5x the
    95th percentile (7.8 N m), which cut its normal start-up torque (29.3 N m, robot 1
    joint 3) off the top. The axis now holds every row before the blow-up, stays clipped
    below the divergence, and the title says so."""
    run = next(r for r in paper_short.runs if r.result.outcome == "failed")
    fig = plots.torque_figure(run)
    r = run.result
    before = np.abs(r.tau_applied[np.asarray(r.t) < 1.5])
    lo, hi = fig.axes[0].get_ylim()
    assert hi >= before.max() > 25.0 and lo <= -before.max()
    assert hi < np.nanmax(np.abs(r.tau_applied))
    assert f"axis clipped at {hi:.3g} N m" in fig._suptitle.get_text()
    plots.plt.close(fig)


def test_the_gain_panel_names_each_laws_gain_and_its_unit(plots, paper_short) -> None:
    """The discrete law logs accel_gain = k_D + k (K_D included) in 1/s; the printed law
    logs the scalar robust gain g, N s/m on x and z and N m s/rad on roll and pitch. The
    panel said "robust gain" and "N s/m (printed law) or 1/s (discrete)" for both."""
    by = {r.label: r for r in paper_short.runs}
    fig = plots.diagnostics_figure(by["adaptive-robust-discrete"])
    ax = fig.axes[0]
    assert "k_D + k" in ax.get_title() and ax.get_ylabel() == "k_D + k [1/s]"
    assert "N s/m" not in ax.get_ylabel()
    plots.plt.close(fig)
    for label in ("adaptive-robust", "adaptive-robust-sampled"):
        fig = plots.diagnostics_figure(by[label])
        ax = fig.axes[0]
        assert ax.get_title() == "robust gain g and its sampled limit"
        assert ax.get_ylabel() == "g [N s/m on x, z; N m s/rad on roll, pitch]"
        assert "1/s" not in ax.get_ylabel()
        plots.plt.close(fig)


def test_the_desired_path_is_drawn_above_the_controllers_curves(plots, paper_short, figures_of_a_run) -> None:
    """In the compare figures the dashed desired line lay under four coloured curves after
    about 0.5 s; it is drawn last in z-order in every tracking and compare figure."""
    names = [n for n in figures_of_a_run if n.startswith(("track_", "compare_"))]
    assert len(names) == 4 * 4 + 4
    for name in names:
        ax = figures_of_a_run[name].axes[0]
        (desired,) = [l for l in ax.lines if l.get_label() == "desired"]
        others = [l for l in ax.lines if l is not desired]
        assert desired.get_linestyle() == "--" and all(desired.get_zorder() > l.get_zorder() for l in others), name


def test_every_coordinate_has_a_title(plots) -> None:
    """The PUMA pair frees all six coordinates; its y and yaw figures had bare titles
    ("...: y") because TITLES had no entry for them."""
    assert set(plots.TITLES) == set(plots.UNITS) == set(plots.ERROR_UNITS)
    assert "along Y" in plots.TITLES["y"] and "yaw" in plots.TITLES["yaw"]


@pytest.fixture(scope="module")
def chained_failed_run() -> scn.RunResult:
    """A run whose plant clock starts at t0 = 1 s (``simulate`` called twice on one
    plant) and that fails 0.5 s into it, at 1.5 s on the plant's clock."""
    import coopctl

    system = coopctl.DualArm.paper()
    x0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])
    hold = coopctl.Trajectory.hold(x0[list(system.free_indices)])
    pd = coopctl.Controller.pd(system)
    plant = coopctl.Plant(system, x0)
    coopctl.simulate(plant, pd, hold, duration=1.0)
    kick = {"at": None}

    def law(t, m, r):  # type: ignore[no-untyped-def]
        tau1, tau2 = pd.compute_from(m, r, 1e-3)
        kick["at"] = t if kick["at"] is None else kick["at"]
        return (tau1 + 1e13, tau2) if t - kick["at"] >= 0.5 - 1e-9 else (tau1, tau2)

    r = coopctl.simulate(plant, law, hold, duration=1.0)
    assert r.outcome == "failed" and r.t0 == pytest.approx(1.0) and r.failure_time == pytest.approx(0.5, abs=0.02)
    return scn.RunResult(spec=scn.ControllerSpec(kind="pd", label="chained"), result=r, wall_time=0.0, gains={})


def test_a_chained_runs_figures_mark_its_failure_on_the_plant_clock(plots, chained_failed_run) -> None:
    """A run whose clock starts at t0 > 0 drew its failure line at failure_time (counted
    from the run's start), left of its axis, and shaded the whole axis as the time after
    the failure. The line, the shading, the words and the legends sit at t0 +
    failure_time, and the axis spans t0 .. t0 + duration."""
    run = chained_failed_run
    r = run.result
    stop = r.t0 + r.failure_time
    figs = [plots.tracking_figure(run, c) for c in r.free_coordinates] + [plots.torque_figure(run)]
    for fig in figs:
        assert _marks(fig, stop)
        for ax in (a for a in fig.axes if a.get_visible() and a.lines):
            assert ax.get_xlim() == pytest.approx((r.t0, r.t0 + r.config["duration"]))
            (span,) = ax.patches
            assert span.get_x() == pytest.approx(stop) and span.get_width() == pytest.approx(r.t0 + r.config["duration"] - stop)
            assert any(f"run failed at {stop:.3g} s" in x.get_text() for x in ax.texts)
        plots.plt.close(fig)
    for fig in (plots.error_figure((run,)), plots.squeeze_figure((run,)), plots.overlay_figure((run,), "z")):
        assert _marks(fig, stop)
        assert f"chained (failed at {stop:.3g} s)" in [e.get_text() for e in fig.legends[0].get_texts()]
        for ax in (a for a in fig.axes if a.get_visible() and a.lines):
            assert ax.get_xlim() == pytest.approx((r.t0, r.t0 + r.config["duration"]))
        plots.plt.close(fig)


def test_every_controller_of_a_large_run_has_its_own_colour_and_line_style(plots, tmp_path: Path, monkeypatch) -> None:
    """The 10th controller had the 1st's colour (9 colours, cycled): an 11-controller
    run's legend showed two blues. Past the 9 colours each cycle has its own dash
    pattern, the same in every figure; the robots' and the joints' colours stay none of
    the controllers'."""
    rgb = matplotlib.colors.to_rgb
    base = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    pd = base.controllers[0]
    s = dataclasses.replace(base, controllers=tuple(dataclasses.replace(pd, label=f"c{k}") for k in range(11)))
    result = scn.run_scenario(s)
    figs = drawn_figures(plots, result, tmp_path, monkeypatch)

    def key(line):  # type: ignore[no-untyped-def]
        return rgb(line.get_color()), line._unscaled_dash_pattern

    want = {}
    for k in range(11):
        ax = figs[f"track_c{k}_z.png"].axes[0]
        (actual,) = [l for l in ax.lines if l.get_label().startswith("actual")]
        want[f"c{k}"] = key(actual)
    assert len(set(want.values())) == 11, want
    for name in [f"compare_{c}.png" for c in result.runs[0].result.free_coordinates] + ["tracking_error.png", "squeeze.png"]:
        fig = figs[name]
        for ax in fig.axes:
            drawn = {l.get_label(): key(l) for l in ax.lines if l.get_label() in want}
            assert drawn in ({}, want), name
        legend = {t.get_text(): key(h) for t, h in zip(fig.legends[0].get_texts(), fig.legends[0].legend_handles) if t.get_text() in want}
        assert legend == want, name
    for f in figs.values():
        matplotlib.pyplot.close(f)
    # Any number of controllers: every (colour, style) differs, and none is a robot's
    # or a joint's colour.
    keys = [key(matplotlib.lines.Line2D([], [], **plots.controller_style(k))) for k in range(60)]
    assert len(set(keys)) == len(keys)
    assert keys[:11] == list(want.values())
    palette = {rgb(c) for c in plots.CONTROLLER_COLORS}
    assert not palette & {rgb(c) for c in plots.JOINT_COLORS}
    assert not palette & {rgb(st["color"]) for st in plots.ROBOT_STYLES}


def test_the_estimates_legend_hides_no_data(plots, paper_short) -> None:
    """The estimates figures' legends sat inside the axes, over the curves (the PUMA
    pair's beta_hat_yaw rise; the adaptive law's moving parameters): one legend per
    figure, naming every estimate drawn, in a band below every axes."""
    by = {r.label: r for r in paper_short.runs}
    for label, count in (("adaptive-robust-discrete", 8), ("adaptive-robust", 4), ("adaptive", plots.TOP_PARAMETERS)):
        fig = plots.estimates_figure(by[label])
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        assert not [ax for ax in fig.axes if ax.get_legend() is not None], label
        (legend,) = fig.legends
        assert len(legend.get_texts()) == count
        box = legend.get_window_extent(renderer)
        assert box.y0 >= 0 and box.x0 >= 0 and box.x1 <= fig.bbox.width, label
        for ax in fig.axes:
            assert not box.overlaps(ax.get_tightbbox(renderer)), (label, ax.get_title())
        plots.plt.close(fig)


def test_a_run_without_rows_keeps_the_comparison_figures_and_is_named_in_them(plots, tmp_path: Path, monkeypatch) -> None:
    """One run that failed at t = 0 (no logged rows: an adaptive law whose gains overflow
    its first update) dropped compare_*, tracking_error and squeeze for every controller,
    silently. They are drawn with the runs that have rows, and their legends name the
    run that has none."""
    base = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.05)
    boom = scn.ControllerSpec(kind="adaptive", label="boom", gains={"a": 1e160}, expect="fails")
    result = scn.run_scenario(dataclasses.replace(base, controllers=(boom, base.controllers[0])))
    empty, full = result.runs
    assert len(empty.result) == 0 and empty.result.outcome == "failed" and len(full.result) > 0
    figs = drawn_figures(plots, result, tmp_path, monkeypatch)
    coords = full.result.free_coordinates
    for name in [f"compare_{c}.png" for c in coords] + ["tracking_error.png", "squeeze.png"]:
        assert name in figs, sorted(figs)
        fig = figs[name]
        entries = [t.get_text() for t in fig.legends[0].get_texts()]
        assert "boom (failed at 0 s, no logged rows)" in entries and full.label in entries, (name, entries)
        for ax in (a for a in fig.axes if a.get_visible()):
            (line,) = [l for l in ax.lines if l.get_label() == full.label]
            assert len(line.get_xdata()) == len(full.result)
            assert ax.get_xlim() == pytest.approx((0.0, base.duration))
    desired = [l for l in figs["compare_z.png"].axes[0].lines if l.get_label() == "desired"]
    assert len(desired[0].get_xdata()) == len(full.result)  # the path of a run with rows
    for f in figs.values():
        matplotlib.pyplot.close(f)


def _labelled_ticks(ax) -> list[str]:  # type: ignore[no-untyped-def]
    """The y tick labels of ``ax`` in view, drawn."""
    ax.figure.canvas.draw()
    lo, hi = ax.get_ylim()
    return [t.get_text() for t, v in zip(ax.get_yticklabels(), ax.get_yticks()) if lo <= v <= hi and t.get_text()]


@pytest.mark.parametrize("controllers", [2, 1])
def test_an_error_panel_within_one_decade_has_readable_ticks(plots, controllers: int) -> None:
    """pd_quick's x error (3 -> 0.8 -> 1.6 mm) stays within a decade: its symlog panel had
    the single tick 10^0, and with one controller none. Every panel has at least three
    labelled ticks in view, and the panels that span decades keep their powers of ten."""
    s = scn.load(ROOT / "examples" / "pd_quick.toml")
    s = dataclasses.replace(s, controllers=s.controllers[:controllers])
    result = scn.run_scenario(s)
    fig = plots.error_figure(result.runs)
    panels = [ax for ax in fig.axes if ax.get_visible()]
    for ax in panels:
        labels = _labelled_ticks(ax)
        assert len(labels) >= 3, (ax.get_ylabel(), labels)
        assert ax.get_yscale() == "symlog"
    x = _labelled_ticks(panels[0])
    assert all("10^" not in t for t in x) and "1" in x, x
    roll = _labelled_ticks(panels[2])  # roll: 10 mrad down through zero to -1 mrad
    assert any("10^" in t for t in roll), roll
    plots.plt.close(fig)
