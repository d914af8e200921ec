"""Running a scenario: the system, controller, plant and path of each run, one run
(``run_controller``), a scenario (``run_scenario``) and a batch (``run_batch``)."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import (
    CancelledError, Executor, Future, ProcessPoolExecutor, ThreadPoolExecutor, as_completed,
)
from dataclasses import dataclass, field
from typing import Any

import numpy as np

import coopctl
from coopctl.scenario.rules import CONTROLLER_KINDS, PYTHON_KIND, ScenarioError
from coopctl.scenario.spec import ControllerSpec, Scenario, _spec_system
from coopctl.scenario.modules import load_callable


# --- running -----------------------------------------------------------------------


@dataclass(frozen=True)
class RunResult:
    """One controller's run of a scenario."""

    spec: ControllerSpec
    result: coopctl.SimResult
    #: s, wall time including set-up.
    wall_time: float
    #: The controller's resolved gains (``Controller.gains``; a Python controller's
    #: ``gains`` attribute if it has a dict there, else empty).
    gains: Mapping[str, Any] = field(default_factory=dict)

    @property
    def label(self) -> str:
        return self.spec.name

    @property
    def as_expected(self) -> bool:
        """Whether the outcome is the one the scenario expects (see ``ControllerSpec.expect``)."""
        failed = self.result.outcome == "failed"
        return failed == (self.spec.expect == "fails")


@dataclass(frozen=True)
class ScenarioResult:
    scenario: Scenario
    runs: tuple[RunResult, ...]


def available_controllers() -> list[str]:
    """Controller kinds this build of coopctl has constructors for."""
    return [k for k in CONTROLLER_KINDS if hasattr(coopctl.Controller, k)]


def check_controllers(scenario: Scenario) -> None:
    """Raises ``ScenarioError`` if a controller kind has no constructor in this build."""
    have = available_controllers()
    for i, c in enumerate(scenario.controllers):
        if c.kind == PYTHON_KIND:
            continue
        if c.kind not in have:
            raise ScenarioError(
                f"scenario {scenario.name!r}: controllers #{i + 1} ({c.name!r}): controller kind {c.kind!r} "
                f"is not available in this build of coopctl (available: {', '.join(have)})"
            )
    # (Two labels naming the same files: refused by Scenario itself.)


def build_system(scenario: Scenario) -> coopctl.DualArm:
    """The plant's system of the scenario (its ``[system]`` table)."""
    if scenario.system != "paper":
        raise ScenarioError(f"scenario {scenario.name!r}: unknown system {scenario.system!r}")
    try:
        system = _spec_system(scenario.system_spec)
    except (ValueError, TypeError, coopctl.CoopctlError) as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: [system]: {exc}") from None
    return system if scenario.gravity == system.gravity else system.with_gravity(scenario.gravity)


def build_python_controller(scenario: Scenario, spec: ControllerSpec, belief: coopctl.DualArm) -> Any:
    """The controller a ``kind = "python"`` entry names (see ``ControllerSpec.callable``)."""
    where = f"scenario {scenario.name!r}: controller {spec.name!r} (python)"
    assert spec.callable is not None
    try:
        obj = load_callable(spec.callable, scenario.directory)
    except (ImportError, AttributeError) as exc:
        raise ScenarioError(f"{where}: callable = {spec.callable!r} cannot be loaded: {exc}") from None
    except (Exception, SystemExit) as exc:  # the module raised as it was imported: its bug, named
        raise ScenarioError(f"{where}: callable = {spec.callable!r}: its module raised {type(exc).__name__} as it was imported: {exc}") from exc
    if isinstance(obj, type):
        try:
            obj = obj(belief, **dict(spec.gains))
        except (TypeError, ValueError) as exc:
            raise ScenarioError(f"{where}: {spec.callable}(system, **gains): {exc}") from None
        except Exception as exc:  # a bug in the class: still a controller that cannot be built
            raise ScenarioError(f"{where}: {spec.callable}(system, **gains) raised {type(exc).__name__}: {exc}") from None
    elif spec.gains:
        raise ScenarioError(f"{where}: gains are given but {spec.callable} is not a class to pass them to")
    if not callable(obj):
        raise ScenarioError(f"{where}: {spec.callable} is not callable as controller(t, measurement, reference)")
    return obj


def build_controller(scenario: Scenario, spec: ControllerSpec, system: coopctl.DualArm) -> Any:
    """``Controller.<kind>`` on the scenario's uncertain model of ``system`` (or the
    Python controller of a ``kind = "python"`` entry)."""
    u = scenario.uncertainty
    belief = coopctl.scaled_system(
        system,
        payload_mass=u.payload_mass,
        payload_inertia=u.payload_inertia,
        link_mass=u.link_mass,
        link_inertia=u.link_inertia,
    )
    if spec.kind == PYTHON_KIND:
        return build_python_controller(scenario, spec, belief)
    ctor: Callable[..., coopctl.Controller] | None = getattr(coopctl.Controller, spec.kind, None)
    if ctor is None:
        check_controllers(dataclasses.replace(scenario, controllers=(spec,)))
        raise AssertionError("unreachable")
    try:
        controller = ctor(belief, **dict(spec.gains))
        if spec.squeeze is not None:
            controller.set_squeeze(spec.squeeze)
        return controller
    except TypeError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: controller {spec.name!r} ({spec.kind}): gains: {exc}") from None
    except ValueError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: controller {spec.name!r} ({spec.kind}): {exc}") from None


def build_trajectory(scenario: Scenario, system: coopctl.DualArm) -> coopctl.Trajectory:
    t = scenario.trajectory
    if t.kind == "hold":
        return coopctl.Trajectory.hold(np.asarray(t.start)[system.free_indices])
    if t.kind == "via":
        return coopctl.Trajectory.via(np.asarray(t.points), np.asarray(t.times), system=system)
    if t.kind == "sampled":
        rows = np.asarray(t.xi)
        return coopctl.Trajectory.sampled(np.asarray(t.t), rows, system=system if rows.shape[1] == 6 else None)
    if t.kind == "callable":
        assert t.callable is not None
        where = f"scenario {scenario.name!r}: [trajectory] callable"
        try:
            f = load_callable(t.callable, scenario.directory)
        except (ImportError, AttributeError) as exc:
            raise ScenarioError(f"{where} = {t.callable!r} cannot be loaded: {exc}") from None
        except (Exception, SystemExit) as exc:  # the module raised as it was imported
            raise ScenarioError(f"{where} = {t.callable!r}: its module raised {type(exc).__name__} as it was imported: {exc}") from exc
        if not callable(f):
            raise ScenarioError(f"{where}: {t.callable} is not callable as f(t)")
        return coopctl.Trajectory.from_callable(f, t.duration, dt=t.dt)
    assert t.end is not None
    return coopctl.Trajectory.quintic(t.start, t.end, t.duration, system=system)


def path_pose(scenario: Scenario, system: coopctl.DualArm, trajectory: coopctl.Trajectory, t: float) -> np.ndarray:
    """The object pose (6,) on the scenario's path at time ``t`` (s): the free
    coordinates sampled from ``trajectory``, the dependent ones where the closed chain
    puts them there (``DualArm.object_model``; for a pair whose dependent coordinates stay
    still, the ``[trajectory] start``'s, as before)."""
    pose = np.asarray(scenario.trajectory.start, dtype=float).copy()
    xi, _, _ = trajectory.sample(t)
    pose[system.free_indices] = xi
    if not system.dependent_coordinates_move:
        return pose
    try:
        completed = np.asarray(system.object_model(xi, np.zeros(len(xi))).x0, dtype=float)
    except coopctl.CoopctlError:
        return pose  # off the reference's branch: the free coordinates are still right
    return completed


def _note_run(exc: BaseException, scenario: Scenario, spec: ControllerSpec) -> None:
    """Notes on ``exc`` which run of a batch it came from (the core's errors name only
    the argument); the exception and its type are kept."""
    exc.add_note(f"in scenario {scenario.name!r}, controller {spec.name!r}")


#: One lock per Python controller object that runs share (a module-level instance or
#: a bound method's instance a ``callable`` names, not a class each run instantiates),
#: by id, with a weak reference to the object where it takes one (an object of a
#: reloaded module is let go): runs of it on a thread pool take turns instead of
#: failing with BusyError.
_SHARED_CONTROLLERS: dict[int, tuple[Callable[[], Any], threading.Lock]] = {}
_SHARED_CONTROLLERS_LOCK = threading.Lock()


def _shared_controller_lock(controller: Any) -> threading.Lock | contextlib.nullcontext[None]:
    """The lock of the object ``simulate`` claims for a run of ``controller`` (the core's
    rule, ``pylaw::Claim``): a bound method's instance, any other callable object itself;
    a plain function carries no state and is not claimed, so its runs need no turns."""
    import types
    import weakref

    if isinstance(controller, types.MethodType):
        owner = controller.__self__
    elif isinstance(controller, (types.FunctionType, types.BuiltinFunctionType, types.BuiltinMethodType)):
        return contextlib.nullcontext()
    else:
        owner = controller
    key = id(owner)
    with _SHARED_CONTROLLERS_LOCK:
        entry = _SHARED_CONTROLLERS.get(key)
        if entry is None or entry[0]() is not owner:
            try:
                ref: Callable[[], Any] = weakref.ref(owner, lambda _: _SHARED_CONTROLLERS.pop(key, None))
            except TypeError:  # no weak references: kept
                ref = lambda: owner  # noqa: E731
            entry = _SHARED_CONTROLLERS[key] = (ref, threading.Lock())
    return entry[1]


def run_controller(scenario: Scenario, spec: ControllerSpec, cancel: Any = None) -> RunResult:
    """Simulates one controller of the scenario on a fresh plant; ``cancel`` (a
    ``threading.Event``) stops it early with outcome "interrupted". A Python controller
    (``kind = "python"``) that raises ends its run as "failed" at that sample, its
    ``error`` naming the exception, as a diverging law's does: one faulty controller does
    not take the batch, or ``coopctl run``'s other runs, with it. (``coopctl.simulate``
    itself re-raises it, with that run as ``exc.result``.) Runs of one Python controller
    object that a ``callable`` names (an instance or a bound method's instance; not a
    class, which each run instantiates, nor a plain function, which keeps no state) take
    turns, each from its ``reset()``; the wait is not counted in ``wall_time``."""
    t0 = time.perf_counter()
    try:
        system = build_system(scenario)
        controller = build_controller(scenario, spec, system)
        plant = coopctl.Plant(system, scenario.start_pose)
        shared = spec.kind == "python" and not isinstance(load_callable(spec.callable, scenario.directory), type)  # type: ignore[arg-type]
    except Exception as exc:
        _note_run(exc, scenario, spec)
        raise
    try:
        asked = time.perf_counter()
        with _shared_controller_lock(controller) if shared else contextlib.nullcontext():
            t0 += time.perf_counter() - asked  # the turn waited for is not this run's time
            result = _simulate_scenario(scenario, plant, controller, system, cancel)
    except KeyboardInterrupt as exc:
        # The run up to Ctrl-C, as a RunResult, for run_batch's exc.results.
        partial = getattr(exc, "result", None)
        if isinstance(partial, coopctl.SimResult):
            exc.run_result = RunResult(spec=spec, result=partial, wall_time=time.perf_counter() - t0, gains={})  # type: ignore[attr-defined]
        _note_run(exc, scenario, spec)
        raise
    except (Exception, SystemExit) as exc:  # sys.exit() in a controller fails its run, not the batch
        partial = getattr(exc, "result", None)
        if spec.kind != "python" or not isinstance(partial, coopctl.SimResult) or partial.outcome != "failed":
            _note_run(exc, scenario, spec)
            raise
        result = partial
    try:
        gains = getattr(controller, "gains", {})
    except Exception:  # a Python controller's own property: the run stands without them
        gains = {}
    return RunResult(
        spec=spec, result=result, wall_time=time.perf_counter() - t0, gains=dict(gains) if isinstance(gains, Mapping) else {}
    )


def _simulate_scenario(scenario: Scenario, plant: Any, controller: Any, system: coopctl.DualArm, cancel: Any) -> coopctl.SimResult:
    return coopctl.simulate(
        plant,
        controller,
        build_trajectory(scenario, system),
        duration=scenario.duration,
        plant_step=scenario.plant_step,
        control_period=scenario.control_period,
        log_period=scenario.log_period,
        disturbance=scenario.build_disturbance(),
        measurement_noise=scenario.build_measurement_noise(),
        settling_tolerance=scenario.settling_tolerance,
        max_log_bytes=scenario.max_log_bytes,
        cancel=cancel,
    )


def run_scenario(scenario: Scenario, executor: Executor | None = None, cancel: Any = None) -> ScenarioResult:
    """Runs every controller of the scenario (in ``executor`` if given; ``cancel`` as
    ``run_batch`` takes it)."""
    return run_batch([scenario], executor, cancel=cancel)[0]


def _batch_items(scenarios: Any) -> list[Scenario]:
    """``run_batch``'s ``scenarios`` as a list, every item a ``Scenario`` (else a
    ``TypeError`` naming ``scenarios[i]``)."""
    if isinstance(scenarios, (Scenario, str, bytes, os.PathLike, Mapping)) or not isinstance(scenarios, Iterable):
        raise TypeError(
            f"run_batch: scenarios: expected an iterable of Scenario (e.g. a list), got {type(scenarios).__name__} {scenarios!r}"
        )
    items = list(scenarios)
    for i, s in enumerate(items):
        if not isinstance(s, Scenario):
            hint = (
                "; a name or path is not read for you: use coopctl.Scenario.paper() or coopctl.scenario.load(path)"
                if isinstance(s, (str, os.PathLike))
                else ""
            )
            raise TypeError(f"run_batch: scenarios[{i}]: expected a Scenario, got {type(s).__name__} {s!r}{hint}")
    return items


def _check_executor(executor: Any) -> None:
    """``run_batch``'s ``executor``: ``None`` or an executor instance with ``submit``."""
    if executor is None:
        return
    if isinstance(executor, type):
        raise TypeError(
            f"run_batch: executor: expected None or an executor instance, got the class {executor.__name__} itself "
            f"(create one: {executor.__name__}(max_workers=...))"
        )
    if type(executor).__name__ == "Client" and callable(getattr(executor, "get_executor", None)):
        # A dask Client's own submit returns dask futures, which concurrent.futures
        # cannot wait on.
        raise TypeError("run_batch: executor: a dask Client is not an executor; pass client.get_executor() or use coopctl.batch.dask_map(batch, client)")
    if not callable(getattr(executor, "submit", None)):
        raise TypeError(
            "run_batch: executor: expected None or a concurrent.futures.Executor (ThreadPoolExecutor, "
            f"ProcessPoolExecutor, a dask client.get_executor()) with submit(), got {type(executor).__name__} {executor!r}"
        )


class _EitherSet:
    """``cancel`` for the runs of a thread batch: set when the caller's ``cancel`` is or
    when ``run_batch`` stops the batch (Ctrl-C, an error, a raising progress callback)."""

    def __init__(self, theirs: Any, ours: threading.Event) -> None:
        self._theirs, self._ours = theirs, ours

    def is_set(self) -> bool:
        return self._ours.is_set() or (self._theirs is not None and bool(self._theirs.is_set()))


#: How often (s) ``_as_finished`` looks for futures cancelled without notice.
_CANCEL_POLL = 0.25


def _as_finished(futures: list[Future[RunResult]]) -> Iterator[Future[RunResult]]:
    """``as_completed`` that also yields the futures cancelled without notice: an
    executor's ``shutdown(cancel_futures=True)`` cancels its queued futures without waking
    their waiters, so ``as_completed`` and ``wait`` would wait for them forever. Every
    ``_CANCEL_POLL`` seconds the futures not yet yielded are looked at for cancelled ones."""
    pending = set(futures)
    while pending:
        try:
            for f in as_completed(pending, timeout=_CANCEL_POLL):
                pending.discard(f)
                yield f
        except TimeoutError:
            quiet = [f for f in futures if f in pending and f.cancelled()]  # in the order given
            pending.difference_update(quiet)
            yield from quiet


def run_batch(
    scenarios: Iterable[Scenario], executor: Executor | None = None, progress: Any = None, cancel: Any = None
) -> list[ScenarioResult]:
    """Runs every controller of every scenario, serially or on a ``concurrent.futures``
    executor (every run one ``submit``): threads (``simulate`` releases the GIL), a
    ``ProcessPoolExecutor`` (scenarios and results pickle) or a dask cluster's
    ``client.get_executor()`` (see ``coopctl.batch.dask_map``). Results come back in the
    order given. Controller kinds are checked first.

    ``progress=True`` shows a bar of finished runs on a terminal; a callable is called as
    ``progress(done, total)`` each time a run finishes, in the order they finish.

    ``cancel`` (an object with ``is_set()``, e.g. a ``threading.Event``; it must pickle
    for other processes, e.g. a ``multiprocessing.Manager().Event()``) is passed to every
    run as ``simulate``'s ``cancel``: once set, runs stop with outcome "interrupted" and
    the batch returns them. With a ``ThreadPoolExecutor``, Ctrl-C (KeyboardInterrupt in
    the calling thread) stops the runs in flight the same way within a chunk of plant
    steps.

    When the batch stops on an exception (a run's error, a raising progress callback,
    Ctrl-C), runs not yet started are cancelled; with threads the runs in flight are
    stopped (outcome "interrupted") and waited for, with other executors those not
    finished are left. The exception is re-raised with ``exc.results``: one entry per run,
    scenario by scenario in the order given, each scenario's controllers in order, the
    ``RunResult`` of each run that finished and ``None`` for the others. An executor shut
    down under the batch (``shutdown(cancel_futures=True)``, or any shutdown while the
    batch is still submitting) ends it with ``CancelledError`` naming the first run it
    cancelled or that could not be submitted."""
    from coopctl._progress import reporter

    items = _batch_items(scenarios)
    _check_executor(executor)
    if cancel is not None and not callable(getattr(cancel, "is_set", None)):
        raise TypeError(f"run_batch: cancel: expected None or an object with is_set() (a threading.Event), got {type(cancel).__name__} {cancel!r}")
    if cancel is not None and isinstance(executor, ProcessPoolExecutor):
        # (dask serialises its own way: its distributed.Event reaches its workers.)
        import pickle

        try:
            pickle.dumps(cancel)
        except Exception as exc:
            raise TypeError(
                f"run_batch: cancel: must pickle to reach runs in other processes ({type(cancel).__name__}: {exc}); "
                "use a multiprocessing.Manager().Event() (or a dask distributed.Event)"
            ) from None
    for s in items:
        check_controllers(s)
    jobs = [(s, c) for s in items for c in s.controllers]
    runs: list[RunResult | None] = [None] * len(jobs)
    report = reporter(progress, len(jobs), "runs")
    threads = isinstance(executor, ThreadPoolExecutor)
    stop = threading.Event()
    run_cancel = _EitherSet(cancel, stop) if threads else cancel

    def progressed(done: int) -> None:
        if report is None:
            return
        try:
            report(done, len(jobs))
        except BaseException as exc:
            exc.add_note("raised by the progress callback of run_batch")
            raise

    futures: list[Future[RunResult]] = []
    try:
        if executor is None:
            for k, (s, c) in enumerate(jobs):
                try:
                    runs[k] = run_controller(s, c, cancel)
                except KeyboardInterrupt as exc:
                    runs[k] = getattr(exc, "run_result", None)  # the interrupted run, kept
                    raise
                progressed(k + 1)
        else:
            def cancelled(submit_error: RuntimeError | None = None) -> CancelledError:
                # The first run that did not run: futures finish (and are cancelled) in
                # any order, and one submitted before a failed submit may be cancelled too.
                gone = [i for i, f in enumerate(futures) if f.cancelled()]
                if gone:
                    k, why = gone[0], "an executor shut down with cancel_futures=True cancels what it has not started"
                else:
                    k, why = len(futures), f"the executor was shut down before the batch could submit it: {submit_error}"
                s, c = jobs[k]
                return CancelledError(
                    f"run_batch: run {k + 1} of {len(jobs)} (scenario {s.name!r}, controller {c.name!r}) was cancelled by the executor before it ran ({why})"
                )

            for s, c in jobs:
                # Appended one by one: if the executor is shut down while the batch is
                # still submitting, the runs already submitted are stopped and kept below.
                try:
                    futures.append(executor.submit(run_controller, s, c, run_cancel))
                except RuntimeError as exc:
                    if "shutdown" not in str(exc):
                        raise
                    raise cancelled(exc) from None
            index = {f: k for k, f in enumerate(futures)}
            for done, f in enumerate(_as_finished(futures), start=1):
                k = index[f]
                if f.cancelled():
                    raise cancelled()
                runs[k] = f.result()
                progressed(done)
    except BaseException as exc:
        stop.set()
        for f in futures:
            f.cancel()
        if threads:
            try:
                for _ in _as_finished(futures):  # the runs in flight see ``stop`` within a chunk
                    pass
            except KeyboardInterrupt:
                pass  # a second Ctrl-C: stop waiting, and keep what has finished
        for k, f in enumerate(futures):
            if runs[k] is None and f.done() and not f.cancelled() and f.exception() is None:
                runs[k] = f.result()
        exc.results = runs  # type: ignore[attr-defined]
        raise
    finally:
        close = getattr(report, "close", None)
        if close is not None:
            close()
    out = []
    i = 0
    for s in items:
        n = len(s.controllers)
        out.append(ScenarioResult(scenario=s, runs=tuple(runs[i : i + n])))  # type: ignore[arg-type]
        i += n
    return out
