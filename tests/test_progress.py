"""Progress (issue 11): simulate and run_batch report to a callable between chunks, and
progress=True is quiet when stderr is not a terminal."""

import dataclasses
import sys
import types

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


GATED = """
import threading

import coopctl

released = threading.Event()
seen = []


class Gated:
    \"\"\"PD that, at its first sample, waits (up to 5 s) for the test to release it.\"\"\"

    def __init__(self, system):
        self.pd = coopctl.Controller.pd(system)

    def __call__(self, t, m, r):
        if not seen:
            seen.append(released.wait(5.0))
        return self.pd.compute_from(m, r, 1e-3)
"""


def gated_batch(tmp_path, name: str) -> tuple[list[scn.Scenario], object]:
    """[a run that waits to be released, a quick PD run] and the waiting run's module."""
    (tmp_path / f"{name}.py").write_text(GATED)
    p = dataclasses.replace(scn.Scenario.paper(), duration=0.05, directory=str(tmp_path))
    gated = dataclasses.replace(p, name="gated", controllers=(scn.ControllerSpec(kind="python", callable=f"{name}:Gated"),))
    quick = dataclasses.replace(p, name="quick", controllers=(scn.ControllerSpec(kind="pd"),))
    # What the run's own module holds (the directory's module, kept apart from sys.modules).
    module = types.SimpleNamespace(**{k: scn.load_callable(f"{name}:{k}", str(tmp_path)) for k in ("released", "seen")})
    return [gated, quick], module


def test_run_batch_progress_counts_runs_as_they_finish(tmp_path) -> None:
    """The quick second run is counted when it finishes, before the first (which waits
    for that count): not an in-order prefix of the batch. Results stay in input order."""
    from concurrent.futures import ThreadPoolExecutor

    batch, module = gated_batch(tmp_path, "gated_progress_law")
    ticks: list[tuple[int, int]] = []

    def progress(done: int, total: int) -> None:
        ticks.append((done, total))
        module.released.set()  # type: ignore[attr-defined]

    with ThreadPoolExecutor(2) as pool:
        results = scn.run_batch(batch, pool, progress=progress)
    assert module.seen == [True]  # type: ignore[attr-defined]  # released by the first count, not timed out
    assert ticks == [(1, 2), (2, 2)]
    assert [r.scenario.name for r in results] == ["gated", "quick"]
    assert [r.runs[0].label for r in results] == ["python", "pd"]


def test_a_progress_callback_raising_at_the_end_keeps_the_batch() -> None:
    """As simulate's exception carries exc.result, run_batch's carries exc.results: a
    callback that raises on its last call loses none of the finished runs."""
    base = dataclasses.replace(scn.Scenario.paper(), duration=0.02)
    n = 2 * len(base.controllers)

    def broken(done: int, total: int) -> None:
        if done == total:
            raise RuntimeError("my progress bar broke")

    with pytest.raises(RuntimeError, match="my progress bar broke") as info:
        scn.run_batch([base, base], progress=broken)
    results = info.value.results
    assert len(results) == n and all(isinstance(r, scn.RunResult) for r in results)
    assert [r.result.outcome for r in results] == ["completed"] * n
    assert "raised by the progress callback of run_batch" in info.value.__notes__


def test_the_progress_bar_is_closed_when_the_batch_raises(monkeypatch) -> None:
    from coopctl import _progress

    closed: list[bool] = []

    class Bar:
        def __call__(self, done: int, total: int) -> None:
            raise RuntimeError("tqdm broke")

        def close(self) -> None:
            closed.append(True)

    monkeypatch.setattr(_progress, "reporter", lambda progress, total, desc: Bar())
    with pytest.raises(RuntimeError, match="tqdm broke"):
        scn.run_batch([dataclasses.replace(scn.Scenario.paper(), duration=0.02)], progress=True)
    assert closed == [True]


BAD_RESET = """
import coopctl


class BadReset:
    def __init__(self, system):
        self.pd = coopctl.Controller.pd(system)

    def reset(self):
        raise RuntimeError("reset boom")

    def __call__(self, t, m, r):
        return self.pd.compute_from(m, r, 1e-3)
"""


def test_a_controller_whose_reset_raises_fails_its_run_and_the_batch_goes_on(tmp_path) -> None:
    (tmp_path / "bad_reset_law.py").write_text(BAD_RESET)
    p = dataclasses.replace(scn.Scenario.paper(), duration=0.05, directory=str(tmp_path))
    bad = dataclasses.replace(p, name="bad", controllers=(scn.ControllerSpec(kind="python", callable="bad_reset_law:BadReset"),))
    quick = dataclasses.replace(p, name="quick", controllers=(scn.ControllerSpec(kind="pd"),))
    results = scn.run_batch([bad, quick, bad])
    outcomes = [r.runs[0].result.outcome for r in results]
    assert outcomes == ["failed", "completed", "failed"]
    assert "reset() raised RuntimeError: reset boom" in results[0].runs[0].result.error


def test_a_serial_batch_interrupted_keeps_the_interrupted_run_in_exc_results() -> None:
    # exc.results held None for the run Ctrl-C stopped (its partial result was only on
    # exc.result, a bare SimResult), against the README's "interrupted ones included".
    import signal
    import threading

    p = dataclasses.replace(scn.Scenario.paper(), duration=3000.0, log_period=1.0, controllers=(scn.ControllerSpec(kind="pd"),))
    timer = threading.Timer(0.5, lambda: signal.pthread_kill(threading.main_thread().ident, signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt) as info:
            scn.run_batch([p, p])
    finally:
        timer.cancel()
    results = info.value.results
    assert len(results) == 2 and results[1] is None
    first = results[0]
    assert isinstance(first, scn.RunResult) and first.result.outcome == "interrupted"
    assert 0 < first.result.t[-1] < 3000.0
    assert any("in scenario 'paper', controller 'pd'" in n for n in info.value.__notes__)


def test_a_cancel_that_cannot_reach_other_processes_is_refused_naming_it() -> None:
    import threading
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(1) as pool:
        with pytest.raises(TypeError, match=r"^run_batch: cancel: must pickle to reach runs in other processes .*Manager\(\)\.Event\(\)"):
            scn.run_batch([scn.Scenario.paper()], pool, cancel=threading.Event())
