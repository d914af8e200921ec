"""Monte Carlo robustness study on a dask.distributed cluster: the hold-phase error of
every controller of the paper scenario under a random controller-model error.

Each sample draws factors on the controllers' model of the plant (payload mass 0.5-1.5x,
link masses 0.8-1.2x, inertias following the masses), as examples/monte_carlo.py does;
every (sample, controller) run is one dask task (`coopctl.batch.dask_map`), with a
progress bar of finished runs on a terminal. Writes `hold_error.png`: per controller the
distribution (empirical CDF) of the hold-phase RMS error, position (x, z) in um and
orientation (roll, pitch) in urad, and `hold_error.npz` with the numbers: per controller
the errors and each run's outcome, and each sample's drawn factors (`payload_mass`,
`link_mass`) and the `seed`. T must leave a hold phase after the path.

    pip install 'coopctl[dask]'
    python examples/monte_carlo_dask.py                    # 10,000 runs on a LocalCluster
    python examples/monte_carlo_dask.py --runs 300 --workers 2
    python examples/monte_carlo_dask.py --scheduler tcp://scheduler:8786   # a real cluster
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import runpy
import time
from pathlib import Path

import numpy as np

from coopctl import scenario as scn


# The argument types both examples take, from monte_carlo.py beside this file.
_SHARED = runpy.run_path(str(Path(__file__).with_name("monte_carlo.py")))
positive_duration, positive_int, seed_int = _SHARED["positive_duration"], _SHARED["positive_int"], _SHARED["seed_int"]


def sample_scenarios(base: scn.Scenario, samples: int, seed: int) -> list[scn.Scenario]:
    """`samples` copies of `base` with random controller-model uncertainty."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(samples):
        unc = scn.Uncertainty(payload_mass=float(rng.uniform(0.5, 1.5)), link_mass=float(rng.uniform(0.8, 1.2)))
        out.append(dataclasses.replace(base, name=f"{base.name}-mc{i}", uncertainty=unc))
    return out


def hold_errors(results: list[scn.ScenarioResult]) -> dict[str, np.ndarray]:
    """Per controller label: (samples, k) hold-phase RMS errors (NaN rows for failed runs)."""
    out: dict[str, list[np.ndarray]] = {}
    for r in results:
        for run in r.runs:
            e = np.asarray(run.result.metrics["hold_rms_error"], dtype=float)
            out.setdefault(run.label, []).append(e if run.result.outcome == "completed" else np.full_like(e, np.nan))
    return {k: np.array(v) for k, v in out.items()}


def outcomes(results: list[scn.ScenarioResult]) -> dict[str, np.ndarray]:
    """Per controller label: each sample's outcome ("completed", "failed", ...)."""
    out: dict[str, list[str]] = {}
    for r in results:
        for run in r.runs:
            out.setdefault(run.label, []).append(run.result.outcome)
    return {k: np.array(v) for k, v in out.items()}


def plot(errors: dict[str, np.ndarray], names: list[str], path: Path) -> Path:
    """Empirical CDF of the hold-phase RMS error per controller: position and orientation."""
    import matplotlib

    matplotlib.use("Agg")  # a script: no display needed
    import matplotlib.pyplot as plt

    pos = [i for i, n in enumerate(names) if n in ("x", "y", "z")]
    ori = [i for i, n in enumerate(names) if n not in ("x", "y", "z")]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for ax, cols, scale, unit, title in (
        (axes[0], pos, 1e6, "um", "position (" + ", ".join(names[i] for i in pos) + ")"),
        (axes[1], ori, 1e6, "urad", "orientation (" + ", ".join(names[i] for i in ori) + ")"),
    ):
        for label, e in errors.items():
            # A failed run's row is all NaN: it stays NaN and is counted as failed.
            v = np.sqrt(np.mean(e[:, cols] ** 2, axis=1)) * scale if len(e) else np.zeros(0)
            ok = np.sort(v[np.isfinite(v)])
            failed = len(v) - len(ok)
            if len(ok):
                ax.step(ok, np.arange(1, len(ok) + 1) / len(v), where="post", label=f"{label} ({failed} failed)")
            else:
                ax.plot([], [], label=f"{label} (all {failed} failed)")
        ax.set_xscale("log")
        ax.set_xlabel(f"hold-phase RMS error, {unit}")
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0, 1)
        ax.set_title(title)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    n = max((len(e) for e in errors.values()), default=0)
    fig.suptitle(f"Hold-phase error under a random controller model, {n} samples per controller")
    fig.savefig(path, dpi=150)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> dict[str, np.ndarray]:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=positive_int, default=10_000, help="total runs, all controllers together (>= 1, default 10000)")
    ap.add_argument("--workers", type=positive_int, default=2, help="LocalCluster worker processes (>= 1, default 2)")
    ap.add_argument("--scheduler", default=None, help="address of a running dask scheduler instead of a LocalCluster")
    ap.add_argument("--seed", type=seed_int, default=1)
    ap.add_argument("--duration", type=positive_duration, default=None, help="override T (s); the hold phase starts at 4 s")
    ap.add_argument("--scenario", default=None, help="a scenario file (default: the paper's)")
    ap.add_argument("--out", default="monte-carlo-out", help="output directory")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    from distributed import Client, LocalCluster

    from coopctl.batch import dask_map

    base = _SHARED["base_scenario"](ap, args)
    path_end = scn.build_trajectory(base, scn.build_system(base)).end_time
    if not base.duration > path_end:
        # Without a hold phase every run's hold error is NaN, which would read as failed.
        ap.error(f"--duration: T = {base.duration:g} s leaves no hold phase (the path ends at {path_end:g} s)")
    samples = math.ceil(args.runs / len(base.controllers))
    batch = sample_scenarios(base, samples, args.seed)
    start = time.perf_counter()
    if args.scheduler:
        with Client(args.scheduler) as client:
            results = dask_map(batch, client, progress=not args.quiet)
    else:
        with LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            with Client(cluster) as client:
                results = dask_map(batch, client, progress=not args.quiet)
    wall = time.perf_counter() - start
    errors = hold_errors(results)
    names = list(results[0].runs[0].result.free_coordinates) if results else []
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig = plot(errors, names, out / "hold_error.png")
    # Everything to relate an error to its sample: the outcomes and the drawn model factors.
    np.savez(
        out / "hold_error.npz",
        **{f"{k}/hold_rms_error": v for k, v in errors.items()},
        **{f"{k}/outcome": v for k, v in outcomes(results).items()},
        payload_mass=np.array([s.uncertainty.payload_mass for s in batch]),
        link_mass=np.array([s.uncertainty.link_mass for s in batch]),
        seed=np.array(args.seed),
        columns=np.array(names),
    )
    print(f"{samples} samples x {len(base.controllers)} controllers, T = {base.duration:g} s, {wall:.1f} s wall")
    done = outcomes(results)
    for label, e in errors.items():
        ok = done[label] == "completed"
        med = np.median(e[ok], axis=0) if ok.any() else np.full(e.shape[1], np.nan)
        print(f"  {label:>14}: {ok.sum()}/{len(e)} completed, median hold RMS " + ", ".join(
            f"{n} {m * 1e6:.3g}" for n, m in zip(names, med)) + " (um / urad)")
    print(f"wrote {fig}")
    return errors


if __name__ == "__main__":
    main()
