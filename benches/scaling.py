"""How the closed loop's cost grows (issue 10): time per plant step against the control
rate and against the log rate, a run's log memory against its length, and
``run_batch``'s wall time against the number of runs and of threads.

    python benches/scaling.py            # after `pip install .`; about two minutes

Each case runs the paper path with PD (the cheapest law, so the plant and the loop
dominate) under the paper disturbance, a few rounds interleaved, and the median is
printed. Wall-time figures swing with the machine; compare rows within one run.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import coopctl

ROUNDS = 3


def one(system, path, *, duration, plant_step, control_period, log_period):
    plant = coopctl.Plant(system, [0.12, 0, 0.2, 0.15, 0, 0])
    law = coopctl.Controller.pd(system)
    t0 = time.perf_counter()
    r = coopctl.simulate(plant, law, path, duration=duration, plant_step=plant_step,
                         control_period=control_period, log_period=log_period, disturbance="paper")
    wall = time.perf_counter() - t0
    assert r.outcome == "completed", r.error
    rows = len(r)
    # Every logged array (the joints included), as Python receives it.
    mem = sum(getattr(r, f).nbytes for f in ("t", "x0", "x0_dot", "xi", "xi_d", "error_history", "q1", "q2", "qd1", "qd2",
                                             "tau", "tau_applied", "tau_bar", "estimates", "diagnostics", "squeeze",
                                             "violation", "kinetic", "potential"))
    return wall, r.steps, rows, mem


def table(title, cases, system, path):
    print(f"\n{title}\n")
    print("| case | plant steps/s | µs per plant step | real-time factor | log rows | log memory |")
    print("|---|---|---|---|---|---|")
    walls = {name: [] for name, _ in cases}
    info = {}
    for _ in range(ROUNDS):
        for name, kw in cases:
            wall, steps, rows, mem = one(system, path, **kw)
            walls[name].append(wall)
            info[name] = (steps, rows, mem, kw["duration"])
    for name, _ in cases:
        w = statistics.median(walls[name])
        steps, rows, mem, duration = info[name]
        print(f"| {name} | {steps / w:,.0f} | {1e6 * w / steps:.2f} | {duration / w:.0f}x | {rows} | {mem / 1e6:.2f} MB |")


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    s = 0
    for i in range(n):
        s += i
    return time.perf_counter() - t0


def machine_ceiling(rounds: int = ROUNDS) -> float:
    """What the machine itself gives two at once: a pure-Python loop in one process
    against the same loop in two processes side by side (a virtual machine's two cores
    may share a physical one), median of the rounds."""
    from concurrent.futures import ProcessPoolExecutor

    ratios = []
    with ProcessPoolExecutor(2) as ex:
        list(ex.map(_spin, [10_000, 10_000]))  # start both workers
        for _ in range(rounds):
            alone = ex.submit(_spin, 5_000_000).result()
            both = list(ex.map(_spin, [5_000_000, 5_000_000]))
            ratios.append(2 * alone / max(both))
    return statistics.median(ratios)


def _spin_for(seconds: float) -> int:
    """The count for which ``_spin`` takes about ``seconds`` here."""
    n = 100_000
    return max(1, round(n * seconds / min(_spin(n) for _ in range(3))))


def pool_ceiling(pool, n: int, count: int, rounds: int) -> float:
    """What the pool itself gives n tasks of a pure-Python loop (``_spin(count)``, set to
    one run's length) against the same n serially: the dispatch, the wake-ups and the
    results of ``n`` tasks on this machine's cores, with no coopctl in them."""
    ratios = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            _spin(count)
        serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        list(pool.map(_spin, [count] * n))
        ratios.append(serial / (time.perf_counter() - t0))
    return statistics.median(ratios)


def _timed_run(scenario, spec):
    """``run_controller`` with its own wall time (what one run costs where it ran)."""
    from coopctl.scenario import run_controller

    t0 = time.perf_counter()
    run_controller(scenario, spec)
    return time.perf_counter() - t0


def sharing(scenario, pool, rounds: int) -> float:
    """A run's own time alone against the same run's own time while another runs beside it
    on the pool (median over the rounds): how much two simulations slow each other down on
    the machine's shared caches and memory. ``run_batch`` on two workers cannot beat
    ``2 / sharing``."""
    spec = scenario.controllers[0]
    ratios = []
    for _ in range(rounds):
        alone = pool.submit(_timed_run, scenario, spec).result()
        both = list(pool.map(_timed_run, [scenario] * 2, [spec] * 2))
        ratios.append(statistics.mean(both) / alone)
    return statistics.median(ratios)


def batch_table(rounds: int = 2 * ROUNDS) -> None:
    """``run_batch`` of n one-controller runs (PD on the paper path, paper disturbance,
    plant step 0.5 ms): serial, on a thread pool (``simulate`` releases the GIL) and on a
    process pool, for runs of 2 s and of the paper scenario's 5 s, so the speed-up over the
    cores, the time per run against n and what a run's fixed costs (dispatch, results,
    load imbalance over few runs) take of short runs show."""
    import dataclasses
    import os
    from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor

    from coopctl.scenario import ControllerSpec

    base = coopctl.Scenario.paper()
    cores = os.cpu_count() or 1
    print(f"\nrun_batch: n runs (PD), serial, on ThreadPoolExecutor({cores}) and on ProcessPoolExecutor({cores}) ({cores} cores)")
    print(f"(the machine's own ceiling for two at once, two processes of a pure-Python loop: {machine_ceiling(rounds):.2f}x)")
    with ProcessPoolExecutor(cores) as px, ThreadPoolExecutor(cores) as tx:
        for duration in (2.0, base.duration):
            scenario = dataclasses.replace(base, controllers=(ControllerSpec(kind="pd"),), duration=duration)
            coopctl.run_batch([scenario] * cores, px)  # start the workers
            coopctl.run_batch([scenario] * cores, tx)
            slow = sharing(scenario, tx, rounds)
            print(f"\nruns of {duration:g} s; one run beside another takes {slow:.3f}x its time alone "
                  f"(threads), so {cores} workers can give at most {cores / slow:.2f}x\n")
            print(f"| runs | serial s | {cores} threads s | speed-up | {cores} processes s | speed-up | the process pool's own ceiling | s per run (threads) |")
            print("|---|---|---|---|---|---|---|---|")
            count = _spin_for(_timed_run(scenario, scenario.controllers[0]))
            for n in (2, 4, 8):
                batch = [scenario] * n
                serial, pooled, procs = [], [], []
                for _ in range(rounds):
                    t0 = time.perf_counter()
                    coopctl.run_batch(batch)
                    serial.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    coopctl.run_batch(batch, tx)
                    pooled.append(time.perf_counter() - t0)
                    t0 = time.perf_counter()
                    coopctl.run_batch(batch, px)
                    procs.append(time.perf_counter() - t0)
                s, p, q = statistics.median(serial), statistics.median(pooled), statistics.median(procs)
                ceiling = pool_ceiling(px, n, count, rounds)
                print(f"| {n} | {s:.3f} | {p:.3f} | {s / p:.2f}x | {q:.3f} | {s / q:.2f}x | {ceiling:.2f}x | {p / n:.3f} |")
    print("\nProcesses share no GIL: where they are no faster than threads, no lock is in the way;")
    print("the sharing factor above is what the machine takes, and the process pool's own ceiling")
    print("(n tasks of a pure-Python loop as long as one run, on the same pool) what the pool takes.")


def main() -> None:
    system = coopctl.DualArm.paper()
    path = coopctl.Trajectory.quintic([0.12, 0, 0.2, 0.15, 0, 0], [0.15, 0, 0.1, 0.3, 0.1, 0], 4.0, system=system)
    rates = []
    for hz in (500, 1000, 2000, 5000, 10000):
        dt = 1.0 / hz
        rates.append((f"{hz} Hz control, plant step = period", dict(duration=2.0, plant_step=dt, control_period=dt, log_period=0.01)))
    table("Against the control rate (plant step equal to the control period, logs at 100 Hz)", rates, system, path)
    logs = []
    for hz in (10, 100, 1000):
        logs.append((f"logs at {hz} Hz", dict(duration=2.0, plant_step=1e-3, control_period=1e-3, log_period=1.0 / hz)))
    table("Against the log rate (1 kHz control, 1 ms plant step)", logs, system, path)
    lengths = [(f"T = {t:g} s", dict(duration=t, plant_step=1e-3, control_period=1e-3, log_period=0.01)) for t in (1.0, 4.0, 16.0)]
    table("Against the run length (linear: time and memory per simulated second constant)", lengths, system, path)
    batch_table()


if __name__ == "__main__":
    np.seterr(all="raise")
    main()
