"""The control benchmark (issue 7): its case files, ``coopctl bench-control``, and what
the discrete adaptive-robust law must do on every case."""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from coopctl import bench_control as bc
from coopctl import cli
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parent.parent
CASES = {p.stem: p for p in bc.case_files()}
ROSTER = ["pd", "computed-torque", "robust", "adaptive", "ar-paper", "ar-sampled", "ar-discrete"]


def only(s: scn.Scenario, *labels: str) -> scn.Scenario:
    return dataclasses.replace(s, controllers=tuple(c for c in s.controllers if c.name in labels))


def test_the_cases_cover_the_issue_and_share_one_roster() -> None:
    assert set(CASES) == {
        "paper", "exact", "paper-disturbance-0.1", "paper-disturbance-0.5", "paper-disturbance-1.0", "additive",
        "heavy-plate-4", "heavy-plate-10", "noise", "rate-500hz", "rate-1000hz", "rate-2000hz", "rate-5000hz",
    }
    for name, path in CASES.items():
        s = scn.load(path)
        assert [c.name for c in s.controllers] == ROSTER, name
        # examples/benchmark/ is the same directory in the source tree
        assert (ROOT / "examples" / "benchmark" / path.name).read_text() == path.read_text()
    assert scn.load(CASES["paper"]).duration == scn.Scenario.paper().duration
    rates = {n: scn.load(CASES[n]).control_period for n in CASES if n.startswith("rate-")}
    assert rates == {"rate-500hz": 2e-3, "rate-1000hz": 1e-3, "rate-2000hz": 5e-4, "rate-5000hz": 2e-4}
    assert scn.load(CASES["noise"]).measurement_noise.velocity > 0
    assert {d.kind for d in scn.load(CASES["additive"]).disturbance_terms} == {"sinusoid", "step"}


@pytest.fixture(scope="module")
def discrete_runs() -> dict[str, scn.ScenarioResult]:
    """The discrete law on every case at its full length (one thread each)."""
    from concurrent.futures import ThreadPoolExecutor

    scenarios = [only(scn.load(p), "ar-discrete") for p in CASES.values()]
    with ThreadPoolExecutor() as ex:
        return dict(zip(CASES, scn.run_batch(scenarios, ex)))


def test_discrete_completes_every_case_from_zero_bounds_under_its_gain_cap(discrete_runs) -> None:
    for name, res in discrete_runs.items():
        r = res.runs[0].result
        assert r.outcome == "completed", f"{name}: {r.error}"
        col = {n: i for i, n in enumerate(r.diagnostic_names)}
        dt = res.scenario.control_period
        # Row 0 holds the bounds its torques used: theta_hat(0) = 0.
        np.testing.assert_array_equal(r.estimates[0, :3], 0.0, err_msg=name)
        gain, limit = r.diagnostics[1:, col["accel_gain"]], r.diagnostics[1:, col["accel_gain_limit"]]
        # The derived cap kappa/dt (kappa = 1/2), a quarter of the sampled limit 2/dt.
        np.testing.assert_allclose(limit, 0.5 / dt, rtol=1e-12)
        assert np.all(gain <= limit * (1 + 1e-12)), f"{name}: gain {gain.max()} above {limit[0]}"
        assert gain.max() >= 0.99 * limit[0], f"{name}: the gain never reached its cap"


def test_discrete_tracks_asymptotically_in_the_exact_case(discrete_runs) -> None:
    r = discrete_runs["exact"].runs[0].result
    assert r.config["duration"] == 10.0
    assert np.all(np.abs(r.metrics["final_error"]) < 1e-6), r.metrics["final_error"]
    assert np.all(r.metrics["hold_max_error"] < 5e-3)


def test_the_printed_law_fails_at_1_khz_and_the_case_files_say_so() -> None:
    s = only(scn.load(CASES["paper"]), "ar-paper")
    res = scn.run_scenario(s)
    run = res.runs[0]
    assert run.result.outcome == "failed" and run.spec.expect == "fails" and run.as_expected
    assert 1.0 < run.result.failure_time < 5.0


@pytest.mark.parametrize("case", ["additive", "paper-disturbance-1.0"])
def test_discrete_beats_adaptive_in_the_hold_phase_under_disturbance(case: str) -> None:
    res = scn.run_scenario(only(scn.load(CASES[case]), "adaptive", "ar-discrete"))
    rows = {row.controller: row for row in bc.rows_of(case, res)}
    a, d = rows["adaptive"], rows["ar-discrete"]
    assert d.hold_rms_pos_um < a.hold_rms_pos_um and d.hold_rms_rot_urad < a.hold_rms_rot_urad, (a, d)
    # (Its cost per sample against adaptive's, promise 1, is a wall-time figure: measured
    # by bench-control's table and benches/, not asserted here, where a busy machine
    # decides it.)


def test_a_plate_ten_times_heavier_than_believed_leaves_the_discrete_laws_hold_as_exact(discrete_runs) -> None:
    # The law adapts a bound, not the payload: a 2.5 kg plate believed 0.25 kg moves its
    # hold error in position (x, z) and orientation (roll, pitch) by under 10 % of the
    # exact model's (each coordinate by under 30 %), where computed torque's grows by
    # over two orders of magnitude (README, promise 3).
    exact = discrete_runs["exact"].runs[0].result.metrics["hold_rms_error"]
    heavy = discrete_runs["heavy-plate-10"].runs[0].result.metrics["hold_rms_error"]
    np.testing.assert_allclose(heavy, exact, rtol=0.3)
    np.testing.assert_allclose([np.hypot(*heavy[:2]), np.hypot(*heavy[2:])], [np.hypot(*exact[:2]), np.hypot(*exact[2:])], rtol=0.1)
    ct = {}
    for case in ("exact", "heavy-plate-10"):
        ct[case] = scn.run_scenario(only(scn.load(CASES[case]), "computed-torque")).runs[0].result.metrics["hold_rms_error"]
    pair = {c: np.array([np.hypot(*v[:2]), np.hypot(*v[2:])]) for c, v in ct.items()}
    assert np.all(pair["heavy-plate-10"] > 100 * pair["exact"]), ct


def test_bench_control_writes_the_table_and_a_figure_per_case(tmp_path: Path, capsys) -> None:
    out = tmp_path / "bench"
    code = cli.main(["bench-control", "--cases", "exact,additive", "--controllers", "pd,ar-discrete",
                     "--duration", "0.5", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    with (out / "bench.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [(r["case"], r["controller"]) for r in rows] == [
        ("exact", "pd"), ("exact", "ar-discrete"), ("additive", "pd"), ("additive", "ar-discrete")]
    assert list(rows[0]) == [k for k, _ in bc.COLUMNS]
    assert all(r["outcome"] == "completed" for r in rows)
    # A 0.5 s run ends before the 4 s path does: no hold phase, reported as such.
    assert all(r["hold_rms_pos_um"] == "nan" for r in rows)
    assert float(rows[0]["control_sample_us"]) > 0
    md = (out / "bench.md").read_text()
    assert "| additive | ar-discrete | completed |" in md and md.count("\n| ") >= 5
    assert sorted(p.name for p in out.glob("*.png")) == ["additive.png", "exact.png"]
    assert "ar-discrete" in printed


def test_bench_control_names_what_it_does_not_know(capsys) -> None:
    assert cli.main(["bench-control", "--cases", "nope"]) == 2
    assert "--cases" in capsys.readouterr().err
    assert cli.main(["bench-control", "--cases", "exact", "--controllers", "lqr"]) == 2
    assert "lqr" in capsys.readouterr().err
