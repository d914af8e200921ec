"""Batches on a dask.distributed cluster (the ``coopctl[dask]`` extra).

``dask_map(batch)`` runs ``coopctl.run_batch`` on the cluster of the current dask
client (or ``client``): every (scenario, controller) run is one task, results come back
pickled in the order given, equal bit for bit to a sequential run. The same code runs
on a laptop (``distributed.LocalCluster``) or a cluster (``Client("tcp://scheduler:8786")``,
dask-jobqueue, Kubernetes, ...): only the client changes. The workers need coopctl
installed (the same version: the serialised form is versioned).
"""

from __future__ import annotations

from typing import Any, Iterable

from coopctl.scenario import Scenario, ScenarioResult, run_batch


def dask_map(
    scenarios: Iterable[Scenario], client: Any = None, progress: Any = None, cancel: Any = None
) -> list[ScenarioResult]:
    """``run_batch(scenarios, client.get_executor(), progress, cancel)`` on a dask
    cluster: ``client`` defaults to the current one (``distributed.get_client()``);
    ``cancel`` must pickle to the workers (see ``run_batch``)."""
    try:
        import distributed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("coopctl.batch.dask_map needs dask.distributed (pip install 'coopctl[dask]')") from e
    if client is None:
        client = distributed.get_client()
    return run_batch(scenarios, client.get_executor(), progress=progress, cancel=cancel)
