"""Progress (issue 11): simulate and run_batch report to a callable between chunks, and
progress=True is quiet when stderr is not a terminal."""

import dataclasses

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn


def setup():
    system = coopctl.DualArm.paper()
    start = np.array([0.12, 0, 0.2, 0.15, 0, 0])
    path = coopctl.Trajectory.quintic(start, [0.15, 0, 0.1, 0.3, 0.1, 0], 1.0, system=system)
    return system, coopctl.Plant(system, start), path


def test_simulate_calls_back_between_chunks_up_to_the_duration() -> None:
    system, plant, path = setup()
    calls: list[tuple[float, float]] = []
    # 2.5 s at a 0.5 ms step: 5000 steps, more than one chunk of 4000.
    res = coopctl.simulate(plant, coopctl.Controller.pd(system), path, duration=2.5, plant_step=5e-4,
                           progress=lambda d, t: calls.append((d, t)))
    assert len(calls) >= 2
    assert all(t == 2.5 for _, t in calls)
    done = [d for d, _ in calls]
    assert done == sorted(done) and 0 < done[0] < 2.5
    assert done[-1] == pytest.approx(2.5, abs=1e-9)
    # A completed run's last call reaches the total exactly (3 s at 1 ms sums to
    # 2.9999999999997806 by the clock).
    last: list[tuple[float, float]] = []
    coopctl.simulate(coopctl.Plant(system, np.array([0.12, 0, 0.2, 0.15, 0, 0])), coopctl.Controller.pd(system), path,
                     duration=3.0, progress=lambda d, t: last.append((d, t)))
    assert last[-1] == (3.0, 3.0)
    quiet = coopctl.simulate(coopctl.Plant(system, np.array([0.12, 0, 0.2, 0.15, 0, 0])), coopctl.Controller.pd(system),
                             path, duration=2.5, plant_step=5e-4, progress=True)
    assert np.asarray(quiet.x0).tobytes() == np.asarray(res.x0).tobytes()


def test_simulate_progress_argument_is_checked() -> None:
    system, plant, path = setup()
    with pytest.raises(TypeError, match="progress"):
        coopctl.simulate(plant, coopctl.Controller.pd(system), path, duration=0.1, progress=3)


def test_a_raising_progress_callback_keeps_the_run_up_to_it() -> None:
    system, plant, path = setup()

    def stop(done: float, total: float) -> None:
        raise RuntimeError("my progress bar broke")

    for law in (coopctl.Controller.pd(system), lambda t, m, r: (np.zeros(5), np.zeros(5))):
        with pytest.raises(RuntimeError, match="my progress bar broke") as info:
            coopctl.simulate(coopctl.Plant(system, np.array([0.12, 0, 0.2, 0.15, 0, 0])), law, path, duration=5.0, progress=stop)
        r = info.value.result
        assert r.outcome == "interrupted" and r.steps == 1000 and len(r) > 0  # one chunk, then the call
        assert any("raised by the progress callback" in n for n in info.value.__notes__)


def test_run_batch_progress_counts_runs(capsys) -> None:
    base = dataclasses.replace(scn.Scenario.paper(), duration=0.05)
    ticks: list[tuple[int, int]] = []
    scn.run_batch([base, base], progress=lambda d, n: ticks.append((d, n)))
    n = 2 * len(base.controllers)
    assert ticks == [(i, n) for i in range(1, n + 1)]
    scn.run_batch([base], progress=True)  # not a TTY under pytest: nothing printed
    assert capsys.readouterr().err == ""
