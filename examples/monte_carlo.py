"""Monte Carlo robustness study: how the controllers of the paper scenario cope with a
controller model that is wrong by a random amount.

Each sample draws factors on the plant's inertial parameters for the controllers' model
(payload mass 0.5-1.5x, link masses 0.8-1.2x, inertias following the masses), runs
every controller of the paper scenario on it, and the summary gives, per controller, how
many runs completed, the median and 95th percentile of the RMS tracking error per
coordinate and of the peak torque. Runs are mapped over a thread pool: the simulation
releases the GIL, so the threads run on all cores.

    python examples/monte_carlo.py --samples 64 --workers 2
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import coopctl
from coopctl import scenario as scn


def positive_duration(text: str) -> float:
    """An argparse type: a finite duration > 0 in s."""
    try:
        t = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a duration in s, got {text!r}") from None
    if not (t > 0.0 and t < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a positive finite duration in s, got {text}")
    return t


def int_at_least(minimum: int, what: str):
    """An argparse type: an integer >= ``minimum`` (``what`` it counts, for the message)."""

    def parse(text: str) -> int:
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer >= {minimum} ({what}), got {text!r}") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"must be at least {minimum} ({what}), got {n}")
        return n

    return parse


#: A count of samples, runs or workers; a random seed (numpy's generators take no other).
positive_int = int_at_least(1, "a count")
seed_int = int_at_least(0, "a seed")


def base_scenario(ap: argparse.ArgumentParser, args: argparse.Namespace) -> scn.Scenario:
    """``--scenario`` (or the paper's) with ``--duration``; a missing file or a bad
    scenario is a usage error (exit 2), not a traceback."""
    try:
        base = scn.load(args.scenario) if args.scenario else scn.Scenario.paper()
        return dataclasses.replace(base, duration=args.duration) if args.duration is not None else base
    except (OSError, ValueError) as exc:
        ap.error(str(exc))


def sample_scenarios(base: scn.Scenario, samples: int, seed: int) -> list[scn.Scenario]:
    """`samples` copies of `base` with random controller-model uncertainty."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(samples):
        unc = scn.Uncertainty(
            payload_mass=float(rng.uniform(0.5, 1.5)),
            link_mass=float(rng.uniform(0.8, 1.2)),
        )
        out.append(dataclasses.replace(base, name=f"{base.name}-mc{i}", uncertainty=unc))
    return out


def summarise(results: list[scn.ScenarioResult]) -> dict[str, dict[str, object]]:
    """Per controller label: completed count, RMS error percentiles (k,), peak torque percentiles."""
    by_label: dict[str, list[scn.RunResult]] = {}
    for r in results:
        for run in r.runs:
            by_label.setdefault(run.label, []).append(run)
    summary: dict[str, dict[str, object]] = {}
    for label, runs in by_label.items():
        done = [r for r in runs if r.result.outcome == "completed"]
        rms = np.array([r.result.metrics["rms_error"] for r in done]) if done else np.zeros((0, 4))
        peak = np.array([np.max(r.result.metrics["peak_tau"]) for r in done]) if done else np.zeros(0)
        summary[label] = {
            "runs": len(runs),
            "completed": len(done),
            "rms_median": np.median(rms, axis=0) if len(done) else None,
            "rms_p95": np.percentile(rms, 95, axis=0) if len(done) else None,
            "peak_tau_median": float(np.median(peak)) if len(done) else None,
            "peak_tau_p95": float(np.percentile(peak, 95)) if len(done) else None,
        }
    return summary


def main(argv: list[str] | None = None) -> dict[str, dict[str, object]]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=positive_int, default=32, help="samples (>= 1, default 32)")
    ap.add_argument("--workers", type=positive_int, default=2, help="threads (>= 1, default 2)")
    ap.add_argument("--seed", type=seed_int, default=1)
    ap.add_argument("--duration", type=positive_duration, default=None, help="override T (s)")
    ap.add_argument("--scenario", default=None, help="a scenario file (default: the paper's)")
    args = ap.parse_args(argv)
    base = base_scenario(ap, args)
    batch = sample_scenarios(base, args.samples, args.seed)
    start = time.perf_counter()
    with ThreadPoolExecutor(max_workers=args.workers) as pool:
        results = scn.run_batch(batch, pool)
    wall = time.perf_counter() - start
    summary = summarise(results)
    names = coopctl.DualArm.paper().free_coordinates
    print(f"{args.samples} samples x {len(base.controllers)} controllers, T = {base.duration:g} s, {wall:.2f} s wall")
    for label, s in summary.items():
        print(f"{label}: {s['completed']}/{s['runs']} completed")
        if s["completed"]:
            med = ", ".join(f"{n} {1e3 * v:.3g}" for n, v in zip(names, s["rms_median"]))  # type: ignore[arg-type]
            p95 = ", ".join(f"{n} {1e3 * v:.3g}" for n, v in zip(names, s["rms_p95"]))  # type: ignore[arg-type]
            print(f"  RMS error median [mm | mrad]: {med}")
            print(f"  RMS error 95th   [mm | mrad]: {p95}")
            print(f"  peak torque median / 95th [N m]: {s['peak_tau_median']:.3g} / {s['peak_tau_p95']:.3g}")
    return summary


if __name__ == "__main__":
    main()
