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
