"""Batches in other processes (issue 11): results pickle, so a ProcessPoolExecutor and a
dask.distributed LocalCluster (processes=True) give the same batch as a sequential run,
bit for bit."""

import dataclasses
import multiprocessing
import pickle
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from coopctl import scenario as scn


def small_batch() -> list[scn.Scenario]:
    base = dataclasses.replace(scn.Scenario.paper(), duration=0.2)
    out = []
    for i, (pm, lm) in enumerate([(0.7, 0.9), (1.3, 1.1)]):
        unc = scn.Uncertainty(payload_mass=pm, link_mass=lm)
        out.append(dataclasses.replace(base, name=f"b{i}", uncertainty=unc))
    return out


def assert_batches_equal(a: list[scn.ScenarioResult], b: list[scn.ScenarioResult]) -> None:
    assert len(a) == len(b)
    for ra, rb in zip(a, b):
        assert ra.scenario == rb.scenario
        assert [r.label for r in ra.runs] == [r.label for r in rb.runs]
        for x, y in zip(ra.runs, rb.runs):
            assert x.result.outcome == y.result.outcome
            for f in ("t", "x0", "q1", "q2", "qd1", "qd2", "tau", "estimates"):
                assert np.asarray(getattr(x.result, f)).tobytes() == np.asarray(getattr(y.result, f)).tobytes(), f
            assert x.result.metrics["hold_rms_error"].tobytes() == y.result.metrics["hold_rms_error"].tobytes()
            assert x.gains.keys() == y.gains.keys()


@pytest.fixture(scope="module")
def sequential() -> list[scn.ScenarioResult]:
    return scn.run_batch(small_batch())


def test_results_pickle(sequential) -> None:
    assert_batches_equal(pickle.loads(pickle.dumps(sequential)), sequential)


def test_process_pool_equals_sequential(sequential) -> None:
    ctx = multiprocessing.get_context("spawn")  # a fresh interpreter: nothing inherited
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        got = scn.run_batch(small_batch(), pool)
    assert_batches_equal(got, sequential)


def test_dask_local_cluster_equals_sequential(sequential) -> None:
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed (pip install coopctl[dask])")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with distributed.Client(cluster, timeout="60s") as client:
            got = scn.run_batch(small_batch(), client.get_executor())
            from coopctl.batch import dask_map

            ticks: list[tuple[int, int]] = []
            mapped = dask_map(small_batch(), client, progress=lambda d, n: ticks.append((d, n)))
    n = sum(len(s.controllers) for s in small_batch())
    assert ticks == [(i, n) for i in range(1, n + 1)]
    assert_batches_equal(got, sequential)
    assert_batches_equal(mapped, sequential)


SIDE_BY_SIDE = """
[scenario]
name = "side-by-side"
[trajectory]
kind = "callable"
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
callable = "{module}:wave"
duration = 1.0
[simulation]
duration = 0.05
[[controllers]]
kind = "python"
label = "mine"
callable = "{module}:Law"
[controllers.gains]
kp = 50.0
"""

SIDE_BY_SIDE_MODULE = """
import math

import coopctl


def wave(t):
    return [0.12 + 0.01 * math.sin(t), 0.2, 0.15, 0.0]


class Law:
    def __init__(self, system, kp=50.0):
        self.pd = coopctl.Controller.pd(system, kp=kp)
        self.gains = {"kp": kp}

    def __call__(self, t, m, r):
        return self.pd.compute_from(m, r, 1e-3)
"""


def test_a_scenarios_own_directory_is_searched_in_spawned_workers(tmp_path, monkeypatch) -> None:
    """The controller and trajectory modules beside the scenario file are found in
    spawn workers too (the directory travels with the pickled scenario), from another
    working directory."""
    import uuid

    module = f"side_law_{uuid.uuid4().hex[:8]}"  # not imported by anything before
    where = tmp_path / "sc"
    where.mkdir()
    (where / f"{module}.py").write_text(SIDE_BY_SIDE_MODULE)
    (where / "sc.toml").write_text(SIDE_BY_SIDE.format(module=module))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = scn.load(where / "sc.toml")
    assert s.directory == str(where.absolute())
    assert pickle.loads(pickle.dumps(s)).directory == s.directory
    # TOML does not carry it; loads takes it; equality ignores it.
    assert scn.loads(s.to_toml()).directory is None and scn.loads(s.to_toml()) == s
    assert scn.loads(s.to_toml(), directory=where).directory == str(where)
    assert str(where) not in __import__("sys").path
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(2, mp_context=ctx) as pool:
        got = scn.run_batch([s, dataclasses.replace(s, name="again")], pool)
    assert [r.runs[0].result.outcome for r in got] == ["completed", "completed"]
    assert got[0].runs[0].gains == {"kp": 50.0}
    # Without the directory the module is not found (a named set-up error).
    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
        with pytest.raises(scn.ScenarioError, match=f"No module named '{module}'"):
            scn.run_batch([dataclasses.replace(s, directory=None)], pool)
