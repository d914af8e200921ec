"""The Monte Carlo example: samples, runs over a thread pool and summarises."""

import dataclasses
import runpy
from pathlib import Path

import numpy as np

from coopctl import scenario as scn

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "monte_carlo.py"


def test_monte_carlo_summary_matches_the_individual_runs() -> None:
    mc = runpy.run_path(str(EXAMPLE))
    base = dataclasses.replace(scn.Scenario.paper(), duration=0.3)
    batch = mc["sample_scenarios"](base, 3, 5)
    # Reproducible draws within the stated ranges.
    again = mc["sample_scenarios"](base, 3, 5)
    assert [s.uncertainty for s in batch] == [s.uncertainty for s in again]
    for s in batch:
        assert 0.5 <= s.uncertainty.payload_mass <= 1.5 and 0.8 <= s.uncertainty.link_mass <= 1.2
    summary = mc["main"](["--samples", "3", "--seed", "5", "--duration", "0.3", "--workers", "2"])
    assert set(summary) == {c.name for c in base.controllers}
    # The summary's medians are those of runs made one by one.
    label = base.controllers[0].name
    runs = [scn.run_controller(s, s.controllers[0]) for s in batch]
    rms = np.array([r.result.metrics["rms_error"] for r in runs if r.result.outcome == "completed"])
    assert summary[label]["completed"] == len(rms)
    np.testing.assert_allclose(summary[label]["rms_median"], np.median(rms, axis=0), rtol=1e-12)


DASK_EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "monte_carlo_dask.py"


def test_dask_monte_carlo_writes_the_hold_error_distribution(tmp_path) -> None:
    import pytest

    pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install coopctl[dask])")
    mc = runpy.run_path(str(DASK_EXAMPLE))
    errors = mc["main"](["--runs", "6", "--duration", "4.2", "--workers", "2", "--out", str(tmp_path), "--quiet"])
    base = scn.Scenario.paper()
    assert set(errors) == {c.name for c in base.controllers}
    assert (tmp_path / "hold_error.png").stat().st_size > 10_000
    saved = np.load(tmp_path / "hold_error.npz")
    label = base.controllers[0].name
    assert saved[f"{label}/outcome"].shape == (2,) and saved["payload_mass"].shape == (2,)
    np.testing.assert_array_equal(np.isnan(saved[f"{label}/hold_rms_error"]).all(axis=1), saved[f"{label}/outcome"] != "completed")
    # A T without a hold phase is refused, not reported as every run failing.
    with pytest.raises(SystemExit):
        mc["main"](["--runs", "2", "--duration", "1", "--out", str(tmp_path / "short"), "--quiet"])
    # Equal to the same sample run here, one by one.
    s = mc["sample_scenarios"](dataclasses.replace(base, duration=4.2), 2, 1)[1]
    run = scn.run_controller(s, s.controllers[-1])
    e = errors[s.controllers[-1].name][1]
    if run.result.outcome == "completed":
        assert e.tobytes() == np.asarray(run.result.metrics["hold_rms_error"]).tobytes()
    else:
        assert np.isnan(e).all()


def test_the_examples_refuse_counts_below_one_with_a_usage_error(capsys) -> None:
    """--samples/--runs/--workers below 1 are argparse errors (exit 2, naming the
    option), not a report of "-3 samples", an empty figure or a traceback."""
    import pytest

    for example, args in (
        (EXAMPLE, ["--samples", "-3"]),
        (EXAMPLE, ["--samples", "0"]),
        (EXAMPLE, ["--workers", "0"]),
        (DASK_EXAMPLE, ["--runs", "-8"]),
        (DASK_EXAMPLE, ["--runs", "0"]),
        (DASK_EXAMPLE, ["--workers", "0"]),
    ):
        mc = runpy.run_path(str(example))
        with pytest.raises(SystemExit) as exc:
            mc["main"]([*args, "--duration", "0.1"])
        assert exc.value.code == 2, (example.name, args)
        err = capsys.readouterr().err
        assert f"argument {args[0]}" in err and "at least 1" in err, err


def test_the_examples_refuse_bad_durations_seeds_and_scenarios_with_a_usage_error(capsys, tmp_path) -> None:
    """--duration nan / -1, --seed -1 and a missing --scenario file ended in tracebacks."""
    import pytest

    for example in (EXAMPLE, DASK_EXAMPLE):
        mc = runpy.run_path(str(example))
        for args, says in (
            (["--duration", "nan"], "argument --duration"),
            (["--duration", "-1"], "argument --duration"),
            (["--seed", "-1"], "argument --seed"),
            (["--scenario", str(tmp_path / "missing.toml"), "--duration", "0.1"], "missing.toml"),
        ):
            with pytest.raises(SystemExit) as exc:
                mc["main"](args)
            assert exc.value.code == 2, (example.name, args)
            err = capsys.readouterr().err
            assert says in err, err
