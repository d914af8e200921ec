"""Scenario files: the TOML round trip, validation errors that name the key, the
shipped paper scenario, and batches over threads giving the serial results."""

from __future__ import annotations

import dataclasses
import math
import re
import sys
import threading
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "examples" / "pd_quick.toml"


def short(s: scn.Scenario, duration: float = 0.3) -> scn.Scenario:
    return dataclasses.replace(s, duration=duration)


def test_the_shipped_paper_scenario_is_the_example_file() -> None:
    shipped = ROOT / "python" / "coopctl" / "scenarios" / "paper.toml"
    assert shipped.read_text() == (ROOT / "examples" / "paper.toml").read_text()
    p = scn.Scenario.paper()
    assert p == scn.load(ROOT / "examples" / "paper.toml")
    # The paper's numbers (section 5) and the stated choices.
    assert p.trajectory.start == (0.12, 0.0, 0.2, 0.15, 0.0, 0.0)
    assert p.trajectory.end == (0.15, 0.0, 0.1, 0.3, 0.1, 0.0)
    assert p.disturbance == 0.1
    assert p.control_period == 1e-3
    assert [c.kind for c in p.controllers] == ["adaptive", "adaptive_robust", "adaptive_robust", "adaptive_robust"]
    assert p.controllers[2].gains == {"preset": "sampled"}
    assert p.controllers[3].gains == {"preset": "discrete"}
    assert p.uncertainty.payload_mass == 0.8


@pytest.mark.parametrize("path", [ROOT / "examples" / "paper.toml", QUICK])
def test_toml_round_trip(path: Path) -> None:
    s = scn.load(path)
    assert scn.loads(s.to_toml()) == s
    odd = dataclasses.replace(
        s,
        name='quote " and \\ back',
        disturbance=0.0,
        trajectory=scn.TrajectorySpec(kind="hold", start=s.trajectory.start),
        uncertainty=scn.Uncertainty(payload_mass=1.5, payload_inertia=0.5, link_mass=1.1, link_inertia=2.0),
        controllers=(scn.ControllerSpec(kind="pd", label="a", gains={"kp": [1.0, 2.0, 3.0, 4.0], "gravity_compensation": False}),),
    )
    assert scn.loads(odd.to_toml()) == odd


BASE = """
[trajectory]
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
end = [0.15, 0.0, 0.1, 0.3, 0.1, 0.0]
[[controllers]]
kind = "pd"
"""


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (BASE + "[simulaton]\nduration = 1.0\n", "simulaton"),
        (BASE.replace("end =", "ends ="), "[trajectory] ends"),
        (BASE.replace("start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]\n", ""), "[trajectory] start"),
        (BASE.replace("0.12, 0.0, 0.2, 0.15, 0.0, 0.0", "0.12, 0.0, 0.2"), "[trajectory] start"),
        (BASE.replace("0.12, 0.0, 0.2", '0.12, "a", 0.2'), "[trajectory] start[1]"),
        (BASE + "[simulation]\nduration = -1.0\n", "[simulation] duration"),
        (BASE + "[simulation]\nplant_step = \"fast\"\n", "[simulation] plant_step"),
        (BASE + "[disturbance]\nkind = \"loud\"\n", "[disturbance] kind"),
        (BASE + "[disturbance]\namplitude = 0.2\n", "[disturbance] amplitude"),
        (BASE + "[scenario]\nsystem = \"puma\"\n", "[scenario] system"),
        (BASE + "[uncertainty]\npayload_mass = 0\n", "[uncertainty] payload_mass"),
        (BASE.replace('kind = "pd"', 'kind = "lqr"'), "[controllers #1] kind"),
        (BASE.replace('kind = "pd"', 'label = "x"'), "[controllers #1] kind"),
        (BASE + '[[controllers]]\nkind = "pd"\n', "[controllers #2] label"),
        (BASE + "[controllers.gains]\nkp = {a = 1}\n", "[controllers #1] gains.kp"),
        (BASE.split("[[controllers]]")[0], "controllers"),
        (BASE + "[trajectory\n", "not valid TOML"),
    ],
)
def test_validation_errors_name_the_key(text: str, where: str) -> None:
    with pytest.raises(scn.ScenarioError) as info:
        scn.loads(text, source="test.toml")
    msg = str(info.value)
    assert msg.startswith("test.toml: "), msg
    assert where in msg, msg
    assert isinstance(info.value, ValueError)


def test_missing_file_and_directory_are_scenario_errors(tmp_path: Path) -> None:
    with pytest.raises(scn.ScenarioError, match="does not exist"):
        scn.load(tmp_path / "nope.toml")
    with pytest.raises(scn.ScenarioError, match="not a file"):
        scn.load(tmp_path)


def test_a_kind_this_build_lacks_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    import coopctl.scenario.run

    monkeypatch.setattr(coopctl.scenario.run, "available_controllers", lambda: ["pd"])
    with pytest.raises(scn.ScenarioError, match="'adaptive_robust' is not available in this build"):
        scn.run_batch([dataclasses.replace(scn.Scenario.paper(), controllers=scn.Scenario.paper().controllers[1:])])
    assert "pd" in scn.available_controllers()


def test_bad_gains_name_the_controller() -> None:
    s = short(scn.load(QUICK))
    bad = dataclasses.replace(s, controllers=(scn.ControllerSpec(kind="pd", label="p", gains={"kq": 1.0}),))
    with pytest.raises(scn.ScenarioError, match="controller 'p' \\(pd\\): gains"):
        scn.run_scenario(bad)
    neg = dataclasses.replace(s, controllers=(scn.ControllerSpec(kind="pd", label="p", gains={"kp": -1.0}),))
    with pytest.raises(scn.ScenarioError, match="kp"):
        scn.run_scenario(neg)


def test_a_scenario_run_uses_its_uncertain_model_and_initial_error() -> None:
    s = short(scn.load(QUICK), 0.2)
    res = scn.run_scenario(s)
    assert [r.label for r in res.runs] == ["pd", "pd-no-gravity"]
    r = res.runs[0].result
    np.testing.assert_allclose(r.x0[0], s.start_pose, atol=1e-12)
    assert r.config["duration"] == 0.2 and r.config["disturbance_amplitude"] == 0.1
    # The same loop with the exact model differs: the uncertainty reached the controller.
    exact = scn.run_scenario(dataclasses.replace(s, uncertainty=scn.Uncertainty()))
    assert np.abs(exact.runs[0].result.tau - r.tau).max() > 1e-3


def test_run_batch_over_threads_equals_serial_runs() -> None:
    base = short(scn.load(QUICK), 0.25)
    batch = [dataclasses.replace(base, uncertainty=scn.Uncertainty(payload_mass=m), name=f"m{m}") for m in (0.6, 1.0, 1.4)]
    serial = scn.run_batch(batch)
    with ThreadPoolExecutor(max_workers=3) as ex:
        threaded = scn.run_batch(batch, ex)
    assert [s.scenario.name for s in threaded] == ["m0.6", "m1.0", "m1.4"]
    for a, b in zip(serial, threaded):
        assert len(a.runs) == len(b.runs) == 2
        for ra, rb in zip(a.runs, b.runs):
            assert ra.label == rb.label
            np.testing.assert_array_equal(ra.result.x0, rb.result.x0)
            np.testing.assert_array_equal(ra.result.tau_applied, rb.result.tau_applied)
    # Different payload beliefs give different torques (the batch really varied).
    assert np.abs(serial[0].runs[0].result.tau - serial[2].runs[0].result.tau).max() > 1e-3
    assert coopctl.run_batch is scn.run_batch


CALLABLE_PATH = """
[scenario]
name = "callable-path"
[trajectory]
kind = "callable"
start = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
callable = "_paths_for_tests:x_wave"
duration = 1.0
dt = 0.01
[simulation]
duration = 0.5
log_period = 0.01
[[controllers]]
kind = "pd"
"""


def test_a_callable_trajectory_from_toml_round_trips_and_follows_its_function() -> None:
    import math

    s = scn.loads(CALLABLE_PATH)
    assert s.trajectory.kind == "callable" and s.trajectory.callable == "_paths_for_tests:x_wave"
    assert scn.loads(s.to_toml()) == s
    r = scn.run_scenario(s).runs[0].result
    assert r.outcome == "completed"
    # Logged at the sampling times, the desired path is the function itself.
    expected_x = 0.12 + 0.01 * np.sin(r.t - r.t[0])
    np.testing.assert_allclose(r.xi_d[:, 0], expected_x, atol=1e-12)
    assert math.isclose(r.xi_d[-1, 1], 0.2)
    with pytest.raises(scn.ScenarioError, match=r"\[trajectory\] callable"):
        scn.loads(CALLABLE_PATH.replace('"_paths_for_tests:x_wave"', '"no_colon"'))
    with pytest.raises(scn.ScenarioError, match="duration"):
        scn.loads(CALLABLE_PATH.replace("duration = 1.0\n", "", 1))
    missing = scn.loads(CALLABLE_PATH.replace("x_wave", "nope"))
    with pytest.raises(scn.ScenarioError, match="cannot be loaded"):
        scn.run_scenario(missing)


def test_max_log_bytes_is_a_scenario_setting() -> None:
    """The limit the log-size error tells a user to raise can be raised from a scenario
    file (for coopctl run and run_batch), and it is the limit the runs get."""
    import dataclasses

    base = dataclasses.replace(scn.Scenario.paper(), duration=0.2, log_period=1e-3)
    small = dataclasses.replace(base, max_log_bytes=10_000)
    assert scn.loads(small.to_toml()).max_log_bytes == 10_000
    assert scn.loads(base.to_toml()).max_log_bytes is None
    with pytest.raises(ValueError, match=r"above max_log_bytes = 10000 B") as info:
        scn.run_controller(small, small.controllers[0])
    assert "in scenario 'paper', controller 'adaptive'" in info.value.__notes__[-1]
    assert scn.run_controller(base, base.controllers[0]).result.outcome == "completed"
    with pytest.raises(scn.ScenarioError, match=r"\[simulation\] max_log_bytes: must be a positive number of bytes"):
        scn.loads(base.to_toml().replace("[simulation]\n", "[simulation]\nmax_log_bytes = -3\n"))


def test_the_report_and_the_scene_describe_a_callable_or_via_path_as_it_is() -> None:
    """A callable path was reported as "hold at <start>" and drawn ending where it began;
    a path whose f(0) is not the [trajectory] start starts the run off by more than the
    initial error, and the report says by how much (f(0) = x 0.12; start x 0.13)."""
    import math

    import matplotlib

    matplotlib.use("Agg")
    from coopctl import cli, plots

    off = scn.loads(CALLABLE_PATH.replace("start = [0.12,", "start = [0.13,"))
    rows = dict(cli.parameter_rows(off))
    path = rows["desired path x0_d (m, rad)"]
    assert path.startswith("_paths_for_tests:x_wave(t), sampled every 0.01 s over 1 s: from [0.12, 0.2, 0.15, 0] to [")
    assert f"{0.12 + 0.01 * math.sin(1.0):g}" in path
    assert "the error at t = 0 is [0.01, 0, 0, 0] (x, z, roll, pitch)" in rows["initial error (m, rad)"]
    on = dict(cli.parameter_rows(scn.loads(CALLABLE_PATH)))
    assert "the error at t = 0" not in on["initial error (m, rad)"]  # the path starts at start
    res = scn.run_scenario(dataclasses.replace(scn.loads(CALLABLE_PATH), duration=0.02))
    end_title = plots.scene_figure(res).axes[1].get_title()
    assert f"x0 = [{0.12 + 0.01 * math.sin(1.0):.3g}, 0, 0.2, 0.15, 0, 0]" in end_title, end_title
    via = dataclasses.replace(
        scn.Scenario.paper(),
        trajectory=scn.TrajectorySpec(kind="via", start=(0.12, 0, 0.2, 0.15, 0, 0),
                                      points=((0.12, 0, 0.2, 0.15, 0, 0), (0.14, 0, 0.15, 0.2, 0.05, 0)), times=(0.0, 1.0)),
        duration=0.02,
    )
    res = scn.run_scenario(dataclasses.replace(via, controllers=via.controllers[:1]))
    assert "x0 = [0.14, 0, 0.15, 0.2, 0.05, 0]" in plots.scene_figure(res).axes[1].get_title()


def one_controller() -> scn.Scenario:
    """The paper scenario cut to one controller, short."""
    p = scn.Scenario.paper()
    return dataclasses.replace(p, duration=0.02, controllers=p.controllers[:1])


@pytest.mark.parametrize(
    ("changes", "exc", "match"),
    [
        ({"uncertainty": None}, TypeError, r"Scenario: uncertainty: must be an Uncertainty, got NoneType"),
        ({"initial_error": None}, TypeError, r"Scenario: initial_error: must be a list of 6 numbers"),
        ({"initial_error": (0.0, 0.0, 0.0, 0.0)}, ValueError, r"Scenario: initial_error: must be a list of 6 numbers"),
        ({"initial_error": (0.005,)}, ValueError, r"Scenario: initial_error: must be a list of 6 numbers"),
        ({"initial_error": (0.0, 0.0, float("nan"), 0.0, 0.0, 0.0)}, ValueError, r"initial_error\[2\]: must be a finite number"),
        ({"initial_error": (0.0, 0.0, "1", 0.0, 0.0, 0.0)}, TypeError, r"initial_error\[2\]: must be a finite number"),
        ({"duration": 0.0}, ValueError, r"Scenario: duration: must be positive"),
        ({"plant_step": "1e-3"}, TypeError, r"Scenario: plant_step: must be a number"),
        ({"gravity": -9.81}, ValueError, r"Scenario: gravity: is the magnitude of g"),
        ({"max_log_bytes": 0}, ValueError, r"Scenario: max_log_bytes: must be a positive number of bytes"),
        ({"controllers": (None,)}, TypeError, r"Scenario: controllers\[0\]: must be a ControllerSpec"),
        ({"trajectory": None}, TypeError, r"Scenario: trajectory: must be a TrajectorySpec"),
        ({"name": 3}, TypeError, r"Scenario: name: must be a string"),
    ],
)
def test_scenario_fields_set_in_python_are_checked_by_the_readers_rules(changes: dict, exc: type, match: str) -> None:
    with pytest.raises(exc, match=match):
        dataclasses.replace(one_controller(), **changes)


def test_scenario_fields_are_normalised_and_uncertainty_is_checked() -> None:
    s = dataclasses.replace(one_controller(), initial_error=np.array([0.001, 0, 0, 0, 0, 0]), duration=1, controllers=[scn.ControllerSpec(kind="pd")])
    assert s.initial_error == (0.001, 0.0, 0.0, 0.0, 0.0, 0.0) and type(s.initial_error[1]) is float
    assert s.duration == 1.0 and isinstance(s.controllers, tuple)
    assert scn.loads(s.to_toml()) == s
    with pytest.raises(ValueError, match=r"Uncertainty: payload_mass: must be positive, got -1.0"):
        scn.Uncertainty(payload_mass=-1)
    with pytest.raises(TypeError, match=r"Uncertainty: link_inertia: must be a number"):
        scn.Uncertainty(link_inertia="1")
    # The file reader's messages are unchanged: file, section and key.
    with pytest.raises(scn.ScenarioError, match=r"<string>: \[initial\] error\[1\]: must be a finite number"):
        scn.loads(s.to_toml().replace("error = [0.001, 0.0,", 'error = [0.001, "x",'))


@pytest.mark.parametrize("bad", ["paper", None, 1, {"name": "x"}, Path("examples/paper.toml")])
def test_run_batch_names_an_item_that_is_not_a_scenario(bad: object) -> None:
    with pytest.raises(TypeError, match=r"run_batch: scenarios\[1\]: expected a Scenario, got"):
        scn.run_batch([one_controller(), bad])  # type: ignore[list-item]


@pytest.mark.parametrize("bad", [one_controller(), "paper", {"a": 1}, 3])
def test_run_batch_wants_an_iterable_of_scenarios(bad: object) -> None:
    with pytest.raises(TypeError, match=r"run_batch: scenarios: expected an iterable of Scenario"):
        scn.run_batch(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [2, "threads", True, ThreadPoolExecutor, object()])
def test_run_batch_names_a_bad_executor(bad: object) -> None:
    with pytest.raises(TypeError, match=r"run_batch: executor: expected None or an?"):
        scn.run_batch([one_controller()], bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("changes", "exc"),
    [
        ({"controllers": (scn.ControllerSpec(kind="pd", gains={"nope": 1.0}),)}, scn.ScenarioError),  # the controller
    ],
)
def test_a_set_up_error_in_a_batch_names_its_scenario_and_controller(changes: dict, exc: type) -> None:
    """Errors building the system, the controller or the plant say which run of the
    batch they came from, as errors inside simulate do; the type is kept."""
    good = one_controller()
    bad = dataclasses.replace(good, name="bad7", **changes)
    with pytest.raises(exc) as info:
        scn.run_batch([good, bad])
    assert type(info.value) is exc
    assert f"in scenario 'bad7', controller '{bad.controllers[0].name}'" in info.value.__notes__


@pytest.mark.parametrize(
    ("changes", "field", "says"),
    [
        # The path starts where the arms reach; the initial error takes the plate out.
        ({"initial_error": (0.0, 0.0, 5.0, 0.0, 0.0, 0.0)}, "initial_error", "start + error"),
        # The path's own start is out of reach: that, not the error, is what to change.
        ({"trajectory": scn.TrajectorySpec(kind="hold", start=(3.0, 0.0, 0.2, 0.15, 0.0, 0.0))}, "trajectory.start", "not one the arms can hold"),
        ({"system_spec": scn.SystemSpec(plate_inertia=(-1.0, 1.0, 1.0))}, "system_spec.plate_inertia", "positive definite"),  # the core refuses the system
        # The path's start out of reach is blamed even where start + error is in reach.
        (
            {"trajectory": scn.TrajectorySpec(kind="hold", start=(0.12, 0.0, 0.5, 0.15, 0.0, 0.0)), "initial_error": (0.0, 0.0, -0.03, 0.0, 0.0, 0.0)},
            "trajectory.start",
            "out of reach",
        ),
        # The core's errors about the system itself, not only ValueError/TypeError.
        ({"system_spec": scn.SystemSpec(reference_pose=(5.0, 0.0, 0.2, 0.0, 0.0, 0.0))}, "system_spec.reference_pose", "out of reach"),
        # Beyond the core's magnitude bound: named, not a bare ValueError about "x0".
        ({"initial_error": (0.0, 0.0, 0.0, 1e300, 0.0, 0.0)}, "initial_error", "1e300"),
    ],
)
def test_a_scenario_made_in_python_is_refused_where_its_plant_could_not_be_built(changes: dict, field: str, says: str) -> None:
    """The reader's start check (and the core's system check) hold for a scenario made
    or changed in Python: refused where it is made, naming the field, not at its first
    run. The same pose read from a file is refused by the reader."""
    good = one_controller()
    with pytest.raises(scn.ScenarioError, match=rf"^Scenario: {re.escape(field)}: .*{re.escape(says)}"):
        dataclasses.replace(good, **changes)
    # The unreachable pose is the core's verdict, not a rule of the dataclass.
    if field in ("initial_error", "trajectory.start") and says == "out of reach":
        start = np.asarray(changes.get("trajectory", good.trajectory).start)
        pose = start if field == "trajectory.start" else start + np.asarray(changes.get("initial_error", good.initial_error))
        with pytest.raises(coopctl.UnreachableError):
            coopctl.Plant(coopctl.DualArm.paper(), pose)


def test_a_start_the_plant_refuses_as_singular_is_refused_where_the_scenario_is_made() -> None:
    """The start check builds the plant, as the run does: at the edge of the workspace
    the inverse kinematics succeeds but the plant refuses the singular configuration, so
    a check by DualArm.joints alone let the scenario through to fail at its first run.
    The edge is found by bisection on the plant itself."""
    good = one_controller()
    system = coopctl.DualArm.paper()
    inside, outside = 0.2, 0.6

    def solvable(z: float) -> bool:
        try:
            system.joints([0.12, 0.0, z, 0.15, 0.0, 0.0])
            return True
        except coopctl.CoopctlError:
            return False

    assert solvable(inside) and not solvable(outside)
    for _ in range(60):
        mid = 0.5 * (inside + outside)
        inside, outside = (mid, outside) if solvable(mid) else (inside, mid)
    singular = inside  # the last height the inverse kinematics reaches: the arm stretched out
    with pytest.raises(coopctl.SingularityError):
        coopctl.Plant(system, [0.12, 0.0, singular, 0.15, 0.0, 0.0])
    path = scn.TrajectorySpec(kind="hold", start=(0.12, 0.0, float(singular), 0.15, 0.0, 0.0))
    with pytest.raises(scn.ScenarioError, match=r"^Scenario: trajectory.start: .*singular"):
        dataclasses.replace(good, trajectory=path, initial_error=(0.0,) * 6)


def long_runs(n: int) -> list[scn.Scenario]:
    """n PD runs that would take many seconds each (few log rows)."""
    p = dataclasses.replace(one_controller(), duration=4000.0, log_period=1.0, controllers=(scn.ControllerSpec(kind="pd"),))
    return [dataclasses.replace(p, name=f"long{i}") for i in range(n)]


def test_run_batch_cancel_stops_the_runs_and_returns_them() -> None:
    import threading
    import time

    ev = threading.Event()
    ev.set()
    for executor in (None, ThreadPoolExecutor(2)):
        t0 = time.perf_counter()
        results = scn.run_batch(long_runs(3), executor, cancel=ev)
        assert time.perf_counter() - t0 < 10.0
        assert [r.runs[0].result.outcome for r in results] == ["interrupted"] * 3
        if executor is not None:
            executor.shutdown()
    with pytest.raises(TypeError, match=r"run_batch: cancel: expected None or an object with is_set\(\)"):
        scn.run_batch([one_controller()], cancel=True)


def test_ctrl_c_stops_a_thread_batch_promptly_and_keeps_its_runs() -> None:
    """KeyboardInterrupt in the calling thread stops the runs in flight (worker threads
    never see SIGINT) and the exception carries what was done: the interrupted runs in
    flight, None for those never started."""
    import os
    import signal
    import threading
    import time

    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    t0 = time.perf_counter()
    with ThreadPoolExecutor(2) as pool:
        timer.start()
        with pytest.raises(KeyboardInterrupt) as info:
            scn.run_batch(long_runs(4), pool)
    elapsed = time.perf_counter() - t0  # the pool's shutdown included: nothing left running
    timer.join()
    assert elapsed < 5.0, elapsed
    results = info.value.results
    assert len(results) == 4
    done = [r for r in results if r is not None]
    assert len(done) == 2 and all(r.result.outcome == "interrupted" and len(r.result) > 0 for r in done)
    assert results[2:] == [None, None]


def test_an_executor_shut_down_mid_batch_ends_the_batch_naming_the_cancelled_run() -> None:
    """shutdown(cancel_futures=True) from another thread cancels the queued runs without
    waking their waiters: as_completed waited for them forever (a hang). The batch ends
    with CancelledError naming the first cancelled run, and exc.results keeps the run in
    flight, finished, and None for the cancelled ones."""
    import threading
    from concurrent.futures import CancelledError

    class Cancel:
        """A cancel flag that also says when a run has asked it (a run is in flight)."""

        def __init__(self) -> None:
            self.asked = threading.Event()
            self.flag = threading.Event()

        def is_set(self) -> bool:
            self.asked.set()
            return self.flag.is_set()

        def set(self) -> None:
            self.flag.set()

    pool = ThreadPoolExecutor(1)
    cancel = Cancel()
    box: dict = {}

    def batch() -> None:
        try:
            box["results"] = scn.run_batch(long_runs(300), pool, cancel=cancel)
        except BaseException as exc:
            box["exc"] = exc

    worker = threading.Thread(target=batch, daemon=True)
    worker.start()
    # long_runs take 4000 s: the first is in flight, the other 299 queued (cancelled in
    # an order as_completed does not keep: the message names the first of them).
    assert cancel.asked.wait(20.0)
    pool.shutdown(wait=False, cancel_futures=True)
    worker.join(20.0)
    hung = worker.is_alive()
    cancel.set()  # let the run in flight end either way
    worker.join(20.0)
    assert not hung, "run_batch hung on runs its executor cancelled"
    exc = box["exc"]
    assert isinstance(exc, CancelledError)
    assert str(exc).startswith("run_batch: run 2 of 300 (scenario 'long1', controller 'pd') was cancelled by the executor before it ran"), str(exc)
    assert exc.results[1:] == [None] * 299
    assert exc.results[0] is not None and exc.results[0].result.outcome == "interrupted"


def test_an_executor_shut_down_while_the_batch_submits_ends_it_naming_the_run_not_submitted() -> None:
    """An executor shut down between two of the batch's submits: the next submit raises
    RuntimeError. The batch ends with CancelledError naming the first run it could not
    submit, and the run already in flight is stopped and kept in exc.results (before, the
    RuntimeError escaped with no results and the run in flight was left running)."""
    import threading
    from concurrent.futures import CancelledError

    asked = threading.Event()

    class Asked:
        """A cancel flag that says when a run has asked it (the run is in flight)."""

        def is_set(self) -> bool:
            asked.set()
            return False

    class ShutsDownAfterOne(ThreadPoolExecutor):
        submitted = 0

        def submit(self, *args, **kwargs):  # type: ignore[no-untyped-def, override]
            if self.submitted == 1:
                assert asked.wait(20.0)  # the first run is running, not queued
                self.shutdown(wait=False, cancel_futures=True)
            self.submitted += 1
            return super().submit(*args, **kwargs)

    pool = ShutsDownAfterOne(1)
    with pytest.raises(CancelledError) as info:
        scn.run_batch(long_runs(3), pool, cancel=Asked())
    msg = str(info.value)
    assert msg.startswith("run_batch: run 2 of 3 (scenario 'long1', controller 'pd') was cancelled by the executor before it ran"), msg
    assert "shut down before the batch could submit it" in msg, msg
    results = info.value.results  # type: ignore[attr-defined]
    assert results[1:] == [None, None]
    assert results[0] is not None and results[0].result.outcome == "interrupted"


def test_a_failing_run_keeps_the_finished_runs_of_the_batch() -> None:
    good = one_controller()
    # A controller the run cannot build (a gain PD does not have).
    bad = dataclasses.replace(good, name="bad", controllers=(scn.ControllerSpec(kind="pd", gains={"nope": 1.0}),))
    for executor in (None, ThreadPoolExecutor(1)):
        with pytest.raises(scn.ScenarioError, match="nope") as info:
            scn.run_batch([good, bad, good], executor)
        results = info.value.results
        assert len(results) == 3 and results[1] is None
        assert isinstance(results[0], scn.RunResult) and results[0].result.outcome == "completed"
        if executor is not None:
            executor.shutdown()


def test_two_scenarios_with_same_named_modules_each_run_their_own(tmp_path, monkeypatch) -> None:
    # One sys.modules["mylaw"] (and the directory left on sys.path) ran the first
    # directory's module for both: silently another scenario's controller.
    import dataclasses

    law = """
import coopctl


class Law:
    def __init__(self, system, who):
        self.who = who
        self.pd = coopctl.Controller.pd(system)
        self.gains = {{"who": who, "here": {here!r}}}

    def __call__(self, t, m, r):
        return self.pd.compute_from(m, r, 1e-3)
"""
    scenarios = []
    for here in ("A", "B"):
        d = tmp_path / here
        d.mkdir()
        (d / "samename_law_for_test.py").write_text(law.format(here=here))
        base = dataclasses.replace(scn.Scenario.paper(), duration=0.02, directory=str(d), name=f"s{here}")
        scenarios.append(dataclasses.replace(base, controllers=(scn.ControllerSpec(kind="python", callable="samename_law_for_test:Law", gains={"who": here}),)))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    path_before = list(sys.path)
    for order in (scenarios, scenarios[::-1]):
        for r in scn.run_batch(order):
            got = scn.load_callable("samename_law_for_test:Law", r.scenario.directory)
            assert got.__init__.__code__.co_filename.startswith(r.scenario.directory)
            assert r.runs[0].result.outcome == "completed"
        objs = [scn.load_callable("samename_law_for_test:Law", s.directory) for s in order]
        assert objs[0] is not objs[1]
        assert [o(coopctl.DualArm.paper(), "x").gains["here"] for o in objs] == [s.name[1] for s in order]
    assert sys.path == path_before and "samename_law_for_test" not in sys.modules  # kept under private names
    with pytest.raises(ModuleNotFoundError, match=r"No module named 'samename_law_for_test' \(looked in sys.path, '"):
        scn.load_callable("samename_law_for_test:Law", None)


def test_the_module_beside_a_scenario_wins_over_sys_path_and_the_current_directory(tmp_path, monkeypatch) -> None:
    """Which file a scenario ran depended on how coopctl was launched: `coopctl run`
    found the scenario's own module, `python -m coopctl run` (the current directory on
    sys.path) the one in the current directory; a module named like a standard one
    (code.py) lost to the standard library."""
    here, beside = tmp_path / "cwd", tmp_path / "cwd" / "scen"
    beside.mkdir(parents=True)
    for d in (here, beside):
        (d / "whichlaw_for_test.py").write_text(f"WHERE = {str(d)!r}\n")
    (beside / "code.py").write_text("WHERE = 'beside'\n")
    monkeypatch.chdir(here)
    monkeypatch.syspath_prepend(str(here))  # as python -m / -c / a script put it there
    assert scn.load_callable("whichlaw_for_test:WHERE", str(beside)) == str(beside)
    assert scn.load_callable("code:WHERE", str(beside)) == "beside"
    # Without a scenario directory: sys.path, then the current directory.
    assert scn.load_callable("whichlaw_for_test:WHERE", None) == str(here)
    import code as stdlib_code

    assert scn.load_callable("code:InteractiveConsole", None) is stdlib_code.InteractiveConsole
    # A missing attribute names the module and the file it was loaded from, not a private name.
    with pytest.raises(AttributeError, match=r"^whichlaw_for_test has no attribute 'law' \(the module loaded from .*scen/whichlaw_for_test\.py\)$"):
        scn.load_callable("whichlaw_for_test:law", str(beside))


def test_runs_of_one_plain_function_run_side_by_side(tmp_path) -> None:
    """A plain function keeps no state and simulate does not claim it: its runs must not
    take turns (a lock on it made a batch of slow Python laws serial and starved the
    other runs of the pool). Both runs meet at a barrier at their first sample: taking
    turns, the first would wait there alone and fail."""
    (tmp_path / "barrier_law_for_test.py").write_text(
        """
import threading
import numpy as np

MEET = threading.Barrier(2, timeout=20.0)


def law(t, m, r):
    if t == 0.0:
        MEET.wait()
    return np.zeros(5), np.zeros(5)
"""
    )
    specs = tuple(scn.ControllerSpec(kind="python", callable="barrier_law_for_test:law", label=f"run{i}") for i in range(2))
    s = dataclasses.replace(scn.Scenario.paper(), duration=0.05, controllers=specs, directory=str(tmp_path))
    with ThreadPoolExecutor(2) as pool:
        res = scn.run_batch([s], pool)[0]
    assert [r.result.outcome for r in res.runs] == ["completed", "completed"], [r.result.error for r in res.runs]


def test_a_law_whose_sibling_the_process_has_from_elsewhere_is_refused_naming_both(tmp_path) -> None:
    """A law importing a helper beside it: the second directory's law silently got the
    first directory's helper (Python keeps one module per name; only the top-level
    module is loaded under a private name per directory). Now that load is refused,
    naming both files, rather than run with another directory's code; a law whose
    helper is its own directory's, or not yet taken, loads."""
    for here in ("A", "B"):
        d = tmp_path / here
        d.mkdir()
        (d / "helper_sib_for_test.py").write_text(f"VALUE = {here!r}\n")
        (d / "law_sib_for_test.py").write_text(
            "import helper_sib_for_test\n\n\ndef f():\n    from helper_sib_for_test import VALUE\n    return VALUE\n"
        )
    try:
        f = scn.load_callable("law_sib_for_test:f", str(tmp_path / "A"))
        assert f() == "A"
        with pytest.raises(ImportError, match=r"B/law_sib_for_test\.py imports 'helper_sib_for_test', which lies beside it, but this process already has a module 'helper_sib_for_test' from .*A/helper_sib_for_test\.py"):
            scn.load_callable("law_sib_for_test:f", str(tmp_path / "B"))
        assert f() == "A"  # and a function importing its sibling at run time finds it
        # A second module of A using the same helper: its own directory's, loaded.
        (tmp_path / "A" / "law2_sib_for_test.py").write_text("import helper_sib_for_test\n\ndef f():\n    return helper_sib_for_test.VALUE\n")
        assert scn.load_callable("law2_sib_for_test:f", str(tmp_path / "A"))() == "A"
    finally:
        sys.modules.pop("helper_sib_for_test", None)


def test_a_module_named_like_the_standard_librarys_beside_a_scenario_leaves_it_alone(tmp_path) -> None:
    # The directory's names were set aside whoever's they were: a random.py or types.py
    # beside a scenario took the standard library's module out of sys.modules.
    import random
    import types

    for name in ("random", "types", "json"):
        (tmp_path / f"{name}.py").write_text("MINE = True\n")
    (tmp_path / "uses_random_for_test.py").write_text("import random\n\ndef f():\n    return random.random\n")
    before = {n: sys.modules[n] for n in ("random", "types", "json") if n in sys.modules}
    got = scn.load_callable("uses_random_for_test:f", str(tmp_path))()
    assert got is random.random  # an imported library module is the library's, as for a script
    assert {n: sys.modules.get(n) for n in before} == before and sys.modules["types"] is types


def test_a_directory_module_loads_as_python_would_load_it(tmp_path) -> None:
    """Cases a tester found in the loader: annotations came back as strings (the loader's
    own `from __future__ import annotations` was inherited); a namespace package or a
    symlinked file beside the law, imported by two of its laws, was refused as another
    directory's; a package's submodule could not import a module beside the package; an
    import under `if TYPE_CHECKING:`, which never runs, was refused."""
    import os

    d = tmp_path / "d"
    d.mkdir()
    (d / "annotated_for_test.py").write_text("def f(x: int) -> int:\n    return x\n")
    assert scn.load_callable("annotated_for_test:f", str(d)).__annotations__ == {"x": int, "return": int}
    (d / "nsshared_for_test").mkdir()
    (d / "nsshared_for_test" / "gains.py").write_text("K = 7\n")
    (tmp_path / "real_common_for_test.py").write_text("C = 8\n")
    os.symlink(tmp_path / "real_common_for_test.py", d / "linked_common_for_test.py")
    for i in (1, 2):
        (d / f"law{i}_ns_for_test.py").write_text(
            "from nsshared_for_test.gains import K\nimport linked_common_for_test\n\ndef f():\n    return K + linked_common_for_test.C\n"
        )
    try:
        assert scn.load_callable("law1_ns_for_test:f", str(d))() == 15
        assert scn.load_callable("law2_ns_for_test:f", str(d))() == 15
    finally:
        for name in ("nsshared_for_test", "nsshared_for_test.gains", "linked_common_for_test"):
            sys.modules.pop(name, None)
    pkg = d / "subpkg_for_test"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (d / "besidepkg_for_test.py").write_text("B = 9\n")
    (pkg / "laws.py").write_text("import besidepkg_for_test\n\ndef f():\n    return besidepkg_for_test.B\n")
    try:
        assert scn.load_callable("subpkg_for_test.laws:f", str(d))() == 9
    finally:
        sys.modules.pop("besidepkg_for_test", None)
    # A helper the process has from elsewhere, imported only for type checking: not refused.
    other = tmp_path / "other"
    other.mkdir()
    (other / "tchelper_for_test.py").write_text("X = 1\n")
    (d / "tchelper_for_test.py").write_text("X = 2\n")
    sys.path.insert(0, str(other))
    try:
        import tchelper_for_test  # noqa: F401

        (d / "typed_for_test.py").write_text(
            "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import tchelper_for_test\n\ndef f():\n    return 3\n"
        )
        assert scn.load_callable("typed_for_test:f", str(d))() == 3
        (d / "untyped_for_test.py").write_text("import tchelper_for_test\n")
        with pytest.raises(ImportError, match=r"imports 'tchelper_for_test', which lies beside it"):
            scn.load_callable("untyped_for_test:X", str(d))
    finally:
        sys.path.remove(str(other))
        sys.modules.pop("tchelper_for_test", None)


def test_a_module_that_loads_another_as_it_is_imported_does_not_hang(tmp_path) -> None:
    # The directory lock was held across the import: load_callable inside the module's
    # own import waited for itself forever.
    (tmp_path / "other_reent_for_test.py").write_text("X = 5\n")
    (tmp_path / "composer_reent_for_test.py").write_text(
        "import os\nfrom coopctl.scenario import load_callable\nX = load_callable('other_reent_for_test:X', os.path.dirname(__file__))\n"
    )
    box: dict = {}
    worker = threading.Thread(target=lambda: box.update(x=scn.load_callable("composer_reent_for_test:X", str(tmp_path))), daemon=True)
    worker.start()
    worker.join(20.0)
    assert not worker.is_alive(), "load_callable deadlocked"
    assert box["x"] == 5


def test_a_module_beside_a_scenario_is_loaded_once_and_again_when_edited(tmp_path, monkeypatch) -> None:
    """A script beside the scenario that imported the module saw its own copy run 0
    times while the scenario ran a second, private one; an edited file kept running its
    first version."""
    (tmp_path / "edited_for_test.py").write_text("WHO = 'first'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import edited_for_test  # the user's own import, from the same file

    try:
        edited_for_test.MARK = object()
        assert scn.load_callable("edited_for_test:MARK", str(tmp_path)) is edited_for_test.MARK
    finally:
        del sys.modules["edited_for_test"]
    other = tmp_path / "elsewhere"
    other.mkdir()
    (other / "edited2_for_test.py").write_text("WHO = 'first'\n")
    assert scn.load_callable("edited2_for_test:WHO", str(other)) == "first"
    import os

    for who in ("second", "thirdd"):  # the same size, within the same second: a .pyc would pass as fresh
        st = os.stat(other / "edited2_for_test.py")
        (other / "edited2_for_test.py").write_text(f"WHO = {who!r}\n")
        os.utime(other / "edited2_for_test.py", ns=(st.st_atime_ns, st.st_mtime_ns + 1))
        assert scn.load_callable("edited2_for_test:WHO", str(other)) == who


def test_a_module_that_raises_as_it_is_imported_is_a_scenario_error_naming_it(tmp_path) -> None:
    # A ZeroDivisionError (or sys.exit) at import escaped run_batch and coopctl run as a
    # raw traceback (only ImportError and AttributeError were named).
    (tmp_path / "raises_at_import_for_test.py").write_text("X = 1 / 0\n")
    (tmp_path / "exits_at_import_for_test.py").write_text("import sys\nsys.exit('bad config')\n")
    for module, raised in (("raises_at_import_for_test", "ZeroDivisionError"), ("exits_at_import_for_test", "SystemExit")):
        spec = scn.ControllerSpec(kind="python", callable=f"{module}:Law")
        s = dataclasses.replace(scn.Scenario.paper(), duration=0.02, controllers=(spec,), directory=str(tmp_path))
        with pytest.raises(scn.ScenarioError, match=rf"callable = '{module}:Law': its module raised {raised} as it was imported"):
            scn.run_batch([s])


def test_a_package_beside_a_scenario_loads_with_its_submodules(tmp_path) -> None:
    # A namespace package beside a scenario was "not found"; a missing submodule was named
    # by its private name. (A package loads under a private name: it imports itself
    # relatively, `from . import h`.)
    pkg = tmp_path / "pkg_self_for_test"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("H = 3\n")
    (pkg / "relimp.py").write_text("from . import H\n\ndef f():\n    return H\n")
    ns = tmp_path / "ns_for_test"
    ns.mkdir()
    (ns / "law.py").write_text("def f():\n    return 'ns'\n")
    assert scn.load_callable("pkg_self_for_test.relimp:f", str(tmp_path))() == 3
    assert scn.load_callable("ns_for_test.law:f", str(tmp_path))() == "ns"
    with pytest.raises(ModuleNotFoundError, match=r"No module named 'pkg_self_for_test\.nosuch'"):
        scn.load_callable("pkg_self_for_test.nosuch:f", str(tmp_path))


def test_runs_of_one_module_level_controller_take_turns_on_a_thread_pool(tmp_path) -> None:
    """Two controllers naming one module-level instance: on coopctl run's (or a batch's)
    threads the second failed with BusyError and took the whole scenario with it. Now
    they take turns, each from its reset(), and give the serial runs' logs."""
    (tmp_path / "inst_for_test.py").write_text(
        """
import numpy as np
import coopctl


class Law:
    def __init__(self):
        self.pd = coopctl.Controller.pd(coopctl.DualArm.paper())
        self.calls = 0

    def reset(self):
        self.calls = 0
        self.pd.reset()

    def __call__(self, t, m, r):
        self.calls += 1
        return self.pd.compute_from(m, r, 1e-3)


law = Law()
"""
    )
    specs = tuple(scn.ControllerSpec(kind="python", callable="inst_for_test:law", label=f"run{i}") for i in range(2))
    s = dataclasses.replace(scn.Scenario.paper(), duration=0.2, controllers=specs, directory=str(tmp_path))
    serial = scn.run_batch([s])[0]
    with ThreadPoolExecutor(2) as pool:
        for _ in range(3):
            pooled = scn.run_batch([s, s], pool)
            for res in pooled:
                for a, b in zip(res.runs, serial.runs):
                    assert a.result.outcome == "completed", a.result.error
                    np.testing.assert_array_equal(a.result.x0, b.result.x0)
                    np.testing.assert_array_equal(a.result.tau, b.result.tau)


@pytest.mark.parametrize(
    "make, error, message",
    [
        (lambda t: dataclasses.replace(t, kind="Quintic"), scn.ScenarioError, r"^TrajectorySpec: kind: must be one of quintic, hold, via, sampled, callable, got 'Quintic'"),
        (lambda t: dataclasses.replace(t, end=None), scn.ScenarioError, r"^TrajectorySpec: end: is required for a quintic trajectory"),
        (lambda t: dataclasses.replace(t, kind="sampled"), scn.ScenarioError, r"^TrajectorySpec: t: is required for a sampled trajectory"),
        (lambda t: dataclasses.replace(t, kind="callable"), scn.ScenarioError, r"^TrajectorySpec: callable: is required for a callable trajectory"),
        (lambda t: dataclasses.replace(t, start=None), TypeError, r"^TrajectorySpec: start: must be a list of 6 numbers"),
        (lambda t: dataclasses.replace(t, start=(0.1, 0, 0.2, 0, 0)), scn.ScenarioError, r"^TrajectorySpec: start: must be a list of 6 numbers"),
        (lambda t: dataclasses.replace(t, duration=10**400), scn.ScenarioError, r"^TrajectorySpec: duration: must be finite"),
    ],
)
def test_a_trajectory_spec_checks_its_kind_and_what_the_kind_needs(make, error, message) -> None:
    # An unknown kind silently ran a quintic; missing fields failed late (AssertionError,
    # IndexError, a NaN pose); a 401-digit duration was an OverflowError.
    with pytest.raises(error, match=message):
        make(scn.Scenario.paper().trajectory)


def test_a_controller_spec_checks_expect_and_a_python_kinds_callable() -> None:
    with pytest.raises(scn.ScenarioError, match=r"^ControllerSpec: expect: must be one of completes, fails, got 'bogus'"):
        scn.ControllerSpec(kind="pd", expect="bogus")
    with pytest.raises(scn.ScenarioError, match=r"^ControllerSpec: callable: is required for kind = 'python'"):
        scn.ControllerSpec(kind="python")
    with pytest.raises(TypeError, match=r"^ControllerSpec: callable: must be a string"):
        scn.ControllerSpec(kind="python", callable=len)
    with pytest.raises(scn.ScenarioError, match=r"gravity: must be finite"):
        dataclasses.replace(scn.Scenario.paper(), gravity=10**400)


def test_a_scenarios_gravity_is_bounded_where_it_is_made_by_the_cores_own_bound() -> None:
    # Scenario(gravity=2e6) was accepted and refused only by the core when a run built its
    # system. The bound the scenario applies is the one the core applies: the core takes
    # MAX_GRAVITY itself and refuses the next float up, and so does the scenario.
    bound = coopctl._core.MAX_GRAVITY
    coopctl.DualArm.paper().with_gravity(bound)
    with pytest.raises(ValueError):
        coopctl.DualArm.paper().with_gravity(math.nextafter(bound, math.inf))
    assert dataclasses.replace(scn.Scenario.paper(), gravity=bound).gravity == bound
    with pytest.raises(scn.ScenarioError, match=r"gravity: is the magnitude of g .* from 0 to 1e\+06, got 2000000.0"):
        dataclasses.replace(scn.Scenario.paper(), gravity=2e6)
    text = scn.Scenario.paper().to_toml().replace("gravity = 9.81", "gravity = 2e6", 1)
    assert "gravity = 2e6" in text
    with pytest.raises(scn.ScenarioError, match=r"\[scenario\] gravity"):
        scn.loads(text)


def test_a_huge_integer_in_a_scenario_file_is_a_one_line_error() -> None:
    text = scn.Scenario.paper().to_toml().replace("duration = 5.0", "duration = 1" + "0" * 400, 1)
    assert "duration = 1000" in text
    with pytest.raises(scn.ScenarioError, match=r"\[simulation\] duration"):
        scn.loads(text)


def test_to_toml_escapes_every_control_character_so_loads_reads_it_back() -> None:
    for name in ("a\rb", "nul\x00here", "del\x7f", 'tab\tquote"back\\slash\nline'):
        s = dataclasses.replace(scn.Scenario.paper(), name=name, description=name)
        back = scn.loads(s.to_toml())
        assert back.name == name and back.description == name
        assert back == s


def test_a_dask_client_itself_is_refused_with_what_to_pass() -> None:
    class Client:  # the shape of distributed.Client: submit and get_executor
        def submit(self, *a, **k): ...

        def get_executor(self): ...

    with pytest.raises(TypeError, match=r"a dask Client is not an executor; pass client\.get_executor\(\)"):
        scn.run_batch([scn.Scenario.paper()], Client())


def test_a_scenarios_directory_is_kept_absolute_and_must_be_a_path(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    s = scn.loads(scn.Scenario.paper().to_toml(), directory="B")
    assert s.directory == str(tmp_path / "B")  # not resolved against a later cwd
    with pytest.raises(TypeError, match=r"^Scenario: directory: must be a path"):
        dataclasses.replace(scn.Scenario.paper(), directory=5)


def test_a_scenario_made_in_python_keeps_the_readers_rules_across_fields() -> None:
    # Accepted, then written by to_toml into a file loads refused, or run and failed late.
    p = scn.Scenario.paper()
    for change, message in (
        (dict(controllers=()), r"^Scenario: controllers: at least one controller is required"),
        (dict(system="puma"), r"^Scenario: system: unknown system 'puma'"),
        (dict(duration=0.0007, plant_step=5e-4), r"^Scenario: duration: 0\.0007 s must be an integer multiple of plant_step = 0\.0005 s"),
        (dict(control_period=1e-4), r"^Scenario: control_period: the plant step [0-9.]+ s is longer than control_period = 0\.0001 s"),
    ):
        with pytest.raises(scn.ScenarioError, match=message):
            dataclasses.replace(p, **change)


def test_scenarios_hash_and_compare_with_numpy_gains() -> None:
    # hash() raised (the gains dict), and an array among the gains made == raise.
    p = scn.Scenario.paper()
    assert hash(p) == hash(scn.loads(p.to_toml()))
    a = scn.ControllerSpec(kind="pd", gains={"kp": np.array([100.0, 100.0, 100.0, 100.0]), "kd": np.float64(20.0)})
    b = scn.ControllerSpec(kind="pd", gains={"kp": [100.0, 100.0, 100.0, 100.0], "kd": 20.0})
    assert a == b and hash(a) == hash(b) and type(a.gains["kd"]) is float
    assert len({p, scn.loads(p.to_toml())}) == 1


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        # One of a pair was accepted, listed by describe() and dropped by kwargs(): the
        # run silently used the preset's grasps or home.
        ({"grasp1": (-0.10, 0, 0, 0, 0, 0)}, scn.ScenarioError, r"^SystemSpec: grasp2: give grasp1 and grasp2 together$"),
        ({"grasp2": (0.10, 0, 0, 0, 0, 0)}, scn.ScenarioError, r"^SystemSpec: grasp1: give grasp1 and grasp2 together$"),
        ({"home1": (0.0,) * 5}, scn.ScenarioError, r"^SystemSpec: home2: give home1 and home2 together$"),
        # Values the reader refuses ran ("completed" with NaN grasps, a 1 kg plate for True).
        ({"grasp1": (math.nan,) * 6, "grasp2": (0.1, 0, 0, 0, 0, 0)}, scn.ScenarioError, r"^SystemSpec: grasp1\[0\]: must be a finite number, got nan"),
        ({"home1": (0.0,) * 6, "home2": (0.0,) * 5}, scn.ScenarioError, r"^SystemSpec: home1: must be a list of 5 numbers"),
        ({"home1": (0.0,) * 5, "home2": (0.0, 0.0, "x", 0.0, 0.0)}, TypeError, r"^SystemSpec: home2\[2\]: must be a finite number, got 'x'"),
        ({"plate_mass": True}, TypeError, r"^SystemSpec: plate_mass: must be a number, got True"),
        ({"plate_mass": -1.0}, scn.ScenarioError, r"^SystemSpec: plate_mass: must be positive"),
        ({"plate_size": (0.4, 0.3)}, scn.ScenarioError, r"^SystemSpec: plate_size: must be a list of 3 numbers"),
        ({"plate_inertia": "big"}, TypeError, r"^SystemSpec: plate_inertia: must be 3 principal moments or a 3x3 matrix"),
        ({"reference_pose": 0.0}, TypeError, r"^SystemSpec: reference_pose: must be a list of 6 numbers"),
        ({"arm": "ur5"}, scn.ScenarioError, r"^SystemSpec: arm: unknown arm 'ur5' \(known: paper, puma560"),
        ({"arm2": 5}, TypeError, r"^SystemSpec: arm2: must be a string, got 5"),
        ({"arm": "dh"}, scn.ScenarioError, r"^SystemSpec: dh: an arm of your own needs \[\[system\.dh\]\] tables"),
        ({"dh": (scn.DhSpec(0.1, 0.0, 0.0),)}, scn.ScenarioError, r"^SystemSpec: arm: is 'paper' but \[\[system\.dh\]\] tables are given"),
        # to_toml raised AttributeError "'str' object has no attribute 'd'".
        ({"dh2": ("x",)}, TypeError, r"^SystemSpec: dh2\[0\]: must be a DhSpec, got str 'x'"),
        ({"links": [1.0]}, TypeError, r"^SystemSpec: links\[0\]: must be a LinkSpec, got float 1.0"),
    ],
)
def test_a_system_spec_made_in_python_keeps_the_readers_rules(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        scn.SystemSpec(**kwargs)


def test_the_reader_refuses_what_system_spec_refuses_with_the_same_words() -> None:
    text = scn.Scenario.paper().to_toml().replace("[trajectory]", "[system]\ngrasp1 = [-0.1, 0.0, 0.0, 0.0, 0.0, 0.0]\n\n[trajectory]", 1)
    with pytest.raises(scn.ScenarioError, match=r"\[system\] grasp2: give grasp1 and grasp2 together$"):
        scn.loads(text)


def test_a_system_spec_with_both_of_a_pair_passes_them_on() -> None:
    g1, g2 = (-0.12, 0.0, 0.0, 0.0, 0.0, 0.0), (0.12, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert scn.SystemSpec(grasp1=list(g1), grasp2=g2).kwargs()["grasps"] == (g1, g2)


def test_numpy_values_in_a_system_spec_are_stored_as_floats() -> None:
    # is_default (self == SystemSpec()) raised numpy's "truth value of an array is
    # ambiguous", so to_toml did, though the run worked.
    base2 = (0.52, 0.0, 0.0, 0.0, 0.0, math.pi)
    spec = scn.SystemSpec(base2=np.array(base2), home1=np.zeros(5), home2=np.zeros(5))
    assert spec.base2 == base2 and all(type(x) is float for x in spec.base2)
    assert spec.home1 == (0.0,) * 5 and not spec.is_default
    assert spec == scn.SystemSpec(base2=base2, home1=(0,) * 5, home2=(0,) * 5)
    assert hash(spec) == hash(scn.SystemSpec(base2=base2, home1=(0,) * 5, home2=(0,) * 5))
    s = dataclasses.replace(scn.Scenario.paper(), system_spec=scn.SystemSpec(base2=np.array(base2)))
    assert scn.loads(s.to_toml()).system_spec.base2 == base2


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        # AttributeError ('NoneType' object has no attribute 'lower').
        ({"kind": None}, TypeError, r"^ControllerSpec: kind: must be a string, got None$"),
        ({"kind": 3}, TypeError, r"^ControllerSpec: kind: must be a string, got 3$"),
        # Accepted and written by to_toml into a file loads refused.
        ({"kind": "pd", "callable": "m:f"}, scn.ScenarioError, r'^ControllerSpec: callable: is a key of kind = "python" only \(this entry is \'pd\'\)'),
        ({"kind": "pd", "label": ["a"]}, TypeError, r"^ControllerSpec: label: must be a string, got \['a'\]"),
        ({"kind": "pd", "label": (1.0,)}, TypeError, r"^ControllerSpec: label: must be a string, got \(1\.0,\)"),
        # AttributeError ('float' object has no attribute 'isalnum').
        ({"kind": "pd", "label": (0.0,) * 5}, TypeError, r"^ControllerSpec: label: must be a string"),
        ({"kind": "pd", "label": "--"}, scn.ScenarioError, r"^ControllerSpec: label: must name the run"),
        ({"kind": "pd", "squeeze": True}, TypeError, r"^ControllerSpec: squeeze: must be a finite number of N, got True"),
        ({"kind": "pd", "squeeze": math.inf}, scn.ScenarioError, r"^ControllerSpec: squeeze: must be a finite number of N, got inf"),
        ({"kind": "python", "callable": "m:f", "squeeze": 5.0}, scn.ScenarioError, r"^ControllerSpec: squeeze: applies to the built-in laws only"),
        ({"kind": "python", "callable": "law"}, scn.ScenarioError, r'^ControllerSpec: callable: must be "module:attribute"'),
        ({"kind": "pd", "expect": None}, TypeError, r"^ControllerSpec: expect: must be a string, got None"),
    ],
)
def test_a_controller_spec_made_in_python_keeps_the_readers_rules(kwargs: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        scn.ControllerSpec(**kwargs)


def test_the_reader_refuses_a_callable_on_a_built_in_law_as_controller_spec_does() -> None:
    pd = dataclasses.replace(scn.Scenario.paper(), controllers=(scn.ControllerSpec(kind="pd"),))
    text = pd.to_toml().replace('kind = "pd"\n', 'kind = "pd"\ncallable = "m:f"\n', 1)
    assert 'callable = "m:f"' in text
    with pytest.raises(scn.ScenarioError, match=r'\[controllers #\d\] callable: is a key of kind = "python" only'):
        scn.loads(text)
    ok = scn.ControllerSpec(kind="pd", label="slow pd", squeeze=np.float64(20.0))
    assert ok.squeeze == 20.0 and type(ok.squeeze) is float and ok.name == "slow pd"


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        # Accepted; fields() and to_toml then raised KeyError 'sine'.
        (lambda: scn.DisturbanceSpec(kind="sine"), scn.ScenarioError, r"^DisturbanceSpec: kind: unknown disturbance kind 'sine' \(known: paper, sinusoid, step, noise\)"),
        (lambda: scn.DisturbanceSpec(kind=None), TypeError, r"^DisturbanceSpec: kind: must be a string, got None"),
        (lambda: scn.DisturbanceSpec(kind="sinusoid", amplitude=1.0, frequency=-2.0), scn.ScenarioError, r"^DisturbanceSpec: frequency: must be >= 0 Hz"),
        (lambda: scn.DisturbanceSpec(kind="sinusoid", amplitude=[1.0, "x"], frequency=2.0), TypeError, r"^DisturbanceSpec: amplitude\[1\]: must be a finite number, got 'x'"),
        (lambda: scn.DisturbanceSpec(kind="step", amplitude=math.nan, at=1.0), scn.ScenarioError, r"^DisturbanceSpec: amplitude: must be finite"),
        (lambda: scn.DisturbanceSpec(kind="noise", std=-0.1, bandwidth=5.0), scn.ScenarioError, r"^DisturbanceSpec: std: must be >= 0 N m"),
        (lambda: scn.DisturbanceSpec(kind="noise", std=0.1, bandwidth=0.0), scn.ScenarioError, r"^DisturbanceSpec: bandwidth: must be positive"),
        (lambda: scn.DisturbanceSpec(kind="noise", std=0.1, bandwidth=5.0, seed=1.5), TypeError, r"^DisturbanceSpec: seed: must be an integer seed"),
        # A field of another kind: to_toml does not write it, so it did not come back.
        (lambda: scn.DisturbanceSpec(kind="step", amplitude=1.0, at=0.5, frequency=3.0), scn.ScenarioError, r"^DisturbanceSpec: frequency: is not a key of a step term \(its keys: amplitude, at\)"),
        (lambda: scn.MeasurementNoiseSpec(position=-1e-5), scn.ScenarioError, r"^MeasurementNoiseSpec: position: must be >= 0"),
        (lambda: scn.MeasurementNoiseSpec(velocity=math.nan), scn.ScenarioError, r"^MeasurementNoiseSpec: velocity: must be finite"),
        (lambda: scn.MeasurementNoiseSpec(position=np.zeros(3)), TypeError, r"^MeasurementNoiseSpec: position: must be a number"),
        (lambda: scn.MeasurementNoiseSpec(seed=2.0), TypeError, r"^MeasurementNoiseSpec: seed: must be an integer seed"),
        (lambda: scn.MeasurementNoiseSpec(seed=-1), scn.ScenarioError, r"^MeasurementNoiseSpec: seed: must be an integer seed"),
        # The paper system has 10 joint torques: 2 amplitudes fit neither 1 nor 10.
        (lambda: dataclasses.replace(scn.Scenario.paper(), disturbance_terms=(scn.DisturbanceSpec(kind="step", amplitude=(1.0, 2.0), at=1.0),)),
         scn.ScenarioError, r"^Scenario: disturbance_terms\[0\]\.amplitude: must be one number or 10 \(one per joint torque\), got 2 values"),
    ],
)
def test_disturbance_and_noise_specs_made_in_python_keep_the_readers_rules(make, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        make()


def test_a_paper_term_made_in_python_has_the_readers_default_amplitude() -> None:
    """DisturbanceSpec(kind="paper") had amplitude 0.0, no disturbance, where the same
    term read from TOML without an amplitude has 0.1: a term not given one now takes
    the kind's default (DISTURBANCE_KINDS, the reader's) and reads back equal."""
    read = scn.loads(scn.Scenario.paper().to_toml() + '\n[[disturbance.terms]]\nkind = "paper"\n').disturbance_terms
    made = scn.DisturbanceSpec(kind="paper")
    assert read == (made,) and made.amplitude == 0.1 == scn.DISTURBANCE_KINDS["paper"][1]["amplitude"]
    assert scn.DisturbanceSpec(kind="paper", amplitude=None) == made
    assert scn.DisturbanceSpec(kind="paper", amplitude=0.0).amplitude == 0.0  # an explicit 0 stays
    for term in (made, scn.DisturbanceSpec(kind="paper", amplitude=0.0), scn.DisturbanceSpec(kind="noise", std=0.1, bandwidth=5.0)):
        s = dataclasses.replace(scn.Scenario.paper(), disturbance_terms=(term,))
        assert scn.loads(s.to_toml()) == s, term
    # The kinds that need one (the reader requires it) say so instead of running 0.
    for kind in ("sinusoid", "step"):
        with pytest.raises(scn.ScenarioError, match=rf"^DisturbanceSpec: amplitude: is required for a {kind} term"):
            scn.DisturbanceSpec(kind=kind, frequency=1.0) if kind == "sinusoid" else scn.DisturbanceSpec(kind=kind, at=1.0)
    # Every key the reader requires is required here too (a sinusoid made without a
    # frequency ran at 0 Hz, a step without `at` stepped at t = 0, noise without a
    # bandwidth failed in the core), and a kind's optional keys take its defaults.
    for make, key in (
        (lambda: scn.DisturbanceSpec(kind="sinusoid", amplitude=1.0), "frequency"),
        (lambda: scn.DisturbanceSpec(kind="step", amplitude=1.0), "at"),
        (lambda: scn.DisturbanceSpec(kind="noise", std=0.1), "bandwidth"),
        (lambda: scn.DisturbanceSpec(kind="noise", bandwidth=5.0), "std"),
    ):
        with pytest.raises(scn.ScenarioError, match=rf"^DisturbanceSpec: {key}: is required for a"):
            make()
    sine = scn.DisturbanceSpec(kind="sinusoid", amplitude=1.0, frequency=2.0)
    assert sine.phase == 0.0 and scn.DisturbanceSpec(kind="noise", std=0.1, bandwidth=5.0).seed == 0
    # A kind change gives the new kind's fields and None for the old kind's.
    noise = dataclasses.replace(scn.DisturbanceSpec(kind="step", amplitude=1.0, at=0.0), kind="noise", amplitude=None, at=None, std=0.1, bandwidth=5.0)
    assert noise == scn.DisturbanceSpec(kind="noise", std=0.1, bandwidth=5.0) and noise.amplitude is None


def test_a_disturbance_term_with_numpy_values_writes_and_reads_back() -> None:
    term = scn.DisturbanceSpec(kind="step", amplitude=np.full(10, 0.5), at=np.float64(0.25))
    assert term.amplitude == (0.5,) * 10 and term.at == 0.25 and type(term.at) is float
    s = dataclasses.replace(scn.Scenario.paper(), disturbance_terms=(term,))
    assert scn.loads(s.to_toml()).disturbance_terms == (term,)


def test_a_trajectory_spec_stores_numpy_rows_as_floats_so_scenarios_compare() -> None:
    # A numpy array in points made Scenario == raise "operands could not be broadcast".
    start, end = (0.12, 0.0, 0.2, 0.15, 0.0, 0.0), (0.15, 0.0, 0.1, 0.3, 0.1, 0.0)
    a = scn.TrajectorySpec(kind="via", start=start, points=np.array([start, end]), times=np.array([0.0, 2.0]))
    b = scn.TrajectorySpec(kind="via", start=start, points=(start, end), times=(0, 2))
    assert a.points == (start, end) and a.times == (0.0, 2.0) and type(a.times[1]) is float
    assert a == b and hash(a) == hash(b)
    s = dataclasses.replace(scn.Scenario.paper(), trajectory=a)
    assert s == dataclasses.replace(scn.Scenario.paper(), trajectory=b) and scn.loads(s.to_toml()) == s
    c = scn.TrajectorySpec(kind="sampled", start=start, t=np.array([0.0, 1.0]), xi=np.array([[0.12, 0.2], [0.13, 0.2]]))
    assert c.xi == ((0.12, 0.2), (0.13, 0.2)) and c.t == (0.0, 1.0)


@pytest.mark.parametrize(
    ("changes", "error", "message"),
    [
        ({"kind": None}, TypeError, r"^TrajectorySpec: kind: must be a string, got None"),
        ({"kind": "via", "points": ((0.12, 0, 0.2, 0.15, 0, 0), (0.1, 0, 0.2)), "times": (0.0, 1.0)}, scn.ScenarioError,
         r"^TrajectorySpec: points\[1\]: must be a list of 6 numbers"),
        ({"kind": "via", "points": ((0.12, 0, 0.2, 0.15, 0, 0),) * 2, "times": (0.0, math.nan)}, scn.ScenarioError, r"^TrajectorySpec: times\[1\]: must be a finite number"),
        ({"kind": "via", "points": ((0.12, 0, 0.2, 0.15, 0, 0),) * 2, "times": (0.0,)}, scn.ScenarioError, r"^TrajectorySpec: times: must be a list of 2 numbers"),
        ({"kind": "sampled", "t": (0.0, 1.0), "xi": "ab"}, TypeError, r"^TrajectorySpec: xi: must be a list of rows"),
        ({"kind": "callable", "callable": "nocolon"}, scn.ScenarioError, r'^TrajectorySpec: callable: must be "module:attribute"'),
        # Keys of another kind: to_toml dropped them, or wrote an end loads refused.
        ({"points": np.zeros((2, 6))}, scn.ScenarioError, r"^TrajectorySpec: points: is not a key of a quintic trajectory \(its keys: kind, start, end, duration\)"),
        ({"kind": "hold"}, scn.ScenarioError, r"^TrajectorySpec: end: is not a key of a hold trajectory \(its keys: kind, start\)"),
    ],
)
def test_a_trajectory_spec_checks_its_rows_and_keys_by_the_readers_rules(changes: dict, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        dataclasses.replace(scn.Scenario.paper().trajectory, **changes)


def test_the_reader_refuses_an_end_on_a_hold_trajectory_as_trajectory_spec_does() -> None:
    text = scn.Scenario.paper().to_toml().replace('kind = "quintic"', 'kind = "hold"', 1).replace("duration = 4.0\n", "", 1)
    with pytest.raises(scn.ScenarioError, match=r"\[trajectory\] end: is not a key of a hold trajectory"):
        scn.loads(text)


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        # AttributeError ('NoneType' object has no attribute 'partition').
        (lambda: scn.load_callable(None), TypeError, r'^load_callable: target: must be a string "module:attribute", got NoneType None'),
        # "module 'math' has no attribute ''".
        (lambda: scn.load_callable("math"), ValueError, r'^load_callable: target: must be "module:attribute" \(a module and an attribute of it\), got \'math\''),
        (lambda: scn.load_callable(":pi"), ValueError, r'^load_callable: target: must be "module:attribute"'),
        (lambda: scn.loads(None), TypeError, r"^loads: text: must be the TOML text as a str, got NoneType$"),
        # "a bytes-like object is required, not 'str'" (backwards).
        (lambda: scn.loads(b"x = 1"), TypeError, r"^loads: text: must be the TOML text as a str, got bytes \(decode it first"),
        (lambda: scn.loads("", source=None), TypeError, r"^loads: source: must be a str"),
        (lambda: scn.load(None), TypeError, r"^load: path: must be a path \(str or os\.PathLike\), got NoneType None"),
    ],
)
def test_the_readers_entry_points_name_a_bad_argument(call, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        call()


def test_load_callable_still_finds_what_it_names() -> None:
    assert scn.load_callable("math:pi") == math.pi
    assert scn.load_callable("os.path:join.__name__") == "join"


_INERTIA = ((0.01, 0.0, 0.0), (0.0, 0.01, 0.0), (0.0, 0.0, 0.01))


@pytest.mark.parametrize(
    ("make", "error", "message"),
    [
        # Accepted, and written by to_toml into a file loads refused ("d: must be a number").
        (lambda: scn.DhSpec(d="x", a=0.0, alpha=0.0), TypeError, r"^DhSpec: d: must be a number, got 'x'"),
        (lambda: scn.DhSpec(d=0.1, a=math.inf, alpha=0.0), scn.ScenarioError, r"^DhSpec: a: must be finite"),
        # A lower limit alone was silently dropped (the arm ran without limits).
        (lambda: scn.DhSpec(d=0.1, a=0.0, alpha=0.0, lower=-1.0), scn.ScenarioError, r"^DhSpec: upper: give lower and upper together \(rad\)"),
        (lambda: scn.DhSpec(d=0.1, a=0.0, alpha=0.0, lower=1.0, upper=0.0), scn.ScenarioError, r"^DhSpec: upper: must be above lower = 1 rad, got 0"),
        (lambda: scn.LinkSpec(mass=True, com=(0, 0, 0), inertia=_INERTIA), TypeError, r"^LinkSpec: mass: must be a number, got True"),
        (lambda: scn.LinkSpec(mass=1.0, com=(0, 0), inertia=_INERTIA), scn.ScenarioError, r"^LinkSpec: com: must be a list of 3 numbers"),
        (lambda: scn.LinkSpec(mass=1.0, com=(0, 0, 0), inertia=((0.01, 0.0), (0.0, 0.01), (0.0, 0.0))), scn.ScenarioError, r"^LinkSpec: inertia\[0\]: must be a list of 3 numbers"),
        (lambda: scn.SystemSpec(arm="dh", dh=(scn.DhSpec(0.1, 0, 0, lower=-1.0, upper=1.0), scn.DhSpec(0.1, 0, 0)),
                                links=(scn.LinkSpec(1.0, (0, 0, 0), _INERTIA),) * 2), scn.ScenarioError, r"^SystemSpec: dh\[1\]: joint limits go on every row of the arm or on none"),
    ],
)
def test_dh_rows_and_links_made_in_python_keep_the_readers_rules(make, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        make()


def test_a_link_spec_stores_numpy_and_principal_moments_as_rows_of_floats() -> None:
    lk = scn.LinkSpec(mass=np.float64(1.5), com=np.array([0.0, 0.0, 0.1]), inertia=np.array([0.01, 0.02, 0.03]))
    assert lk.mass == 1.5 and lk.com == (0.0, 0.0, 0.1)
    assert lk.inertia == ((0.01, 0.0, 0.0), (0.0, 0.02, 0.0), (0.0, 0.0, 0.03))


def test_a_trajectory_spec_refuses_a_duration_or_dt_its_kind_does_not_take() -> None:
    # Accepted and dropped by to_toml: loads(s.to_toml()) != s (a quintic's dt, a hold's
    # duration are not keys of theirs).
    t = scn.Scenario.paper().trajectory
    with pytest.raises(scn.ScenarioError, match=r"^TrajectorySpec: dt: is not a key of a quintic trajectory"):
        dataclasses.replace(t, dt=0.5)
    with pytest.raises(scn.ScenarioError, match=r"^TrajectorySpec: duration: is not a key of a hold trajectory"):
        scn.TrajectorySpec(kind="hold", start=t.start, duration=2.0)
    # None for an unused row field is "not given", as () is, so it round-trips.
    held = scn.TrajectorySpec(kind="hold", start=t.start, points=None, xi=None)
    assert held.points == () and held.xi == ()
    s = dataclasses.replace(scn.Scenario.paper(), trajectory=held)
    assert scn.loads(s.to_toml()) == s


def test_a_trajectory_kind_change_needs_only_none_for_the_old_kinds_fields() -> None:
    """None is "not given" for duration and dt as for the row fields: a quintic over 2 s
    became a hold only with duration set back to the default 4.0 (None was a TypeError).
    None is the reader's default for a key left out, and the spec reads back equal."""
    t = scn.Scenario.paper().trajectory
    q = dataclasses.replace(t, duration=2.0)
    held = dataclasses.replace(q, kind="hold", end=None, duration=None)
    assert held == scn.TrajectorySpec(kind="hold", start=t.start) and held.duration == 4.0 and held.dt == 0.01
    s = dataclasses.replace(scn.Scenario.paper(), trajectory=held)
    assert scn.loads(s.to_toml()) == s
    assert scn.loads(s.to_toml()).trajectory == scn.TrajectorySpec(kind="hold", start=t.start, duration=None, dt=None)
    assert dataclasses.replace(q, duration=None).duration == 4.0 and dataclasses.replace(q, dt=None) == q
    # and back, with the new kind's fields only
    assert dataclasses.replace(held, kind="quintic", end=t.end) == dataclasses.replace(t, duration=4.0)
    c = scn.TrajectorySpec(kind="callable", start=t.start, callable="m:f", duration=2.0, dt=0.05)
    assert dataclasses.replace(c, kind="quintic", callable=None, end=t.end, dt=None) == dataclasses.replace(t, duration=2.0)
    # A callable trajectory's duration is required, as the reader requires it.
    with pytest.raises(scn.ScenarioError, match=r"^TrajectorySpec: duration: is required for a callable trajectory"):
        dataclasses.replace(q, kind="callable", end=None, callable="m:f", duration=None)
    assert scn.TrajectorySpec(kind="callable", start=t.start, callable="m:f", duration=2.0).dt == 0.01


@pytest.mark.parametrize(
    ("gains", "error", "message"),
    [
        # Written by to_toml into a file loads refused ("gains.kp: must be a number, ...").
        ({"kp": [1.0, "x"]}, TypeError, r"^ControllerSpec: gains\.kp: must be a number, a string, a bool or a list of numbers, got \[1\.0, 'x'\]"),
        # to_toml raised "cannot write None to TOML", naming no field.
        ({"kd": None}, TypeError, r"^ControllerSpec: gains\.kd: must be a number"),
        ({"kp": np.eye(2)}, TypeError, r"^ControllerSpec: gains\.kp: must be a number"),
        # Came back from the file as {"1": 2.0}, and the law refused a non-string keyword.
        ({1: 2.0}, TypeError, r"^ControllerSpec: gains: must be keyword arguments \(identifiers\), got the key 1"),
        ({"k p": 2.0}, scn.ScenarioError, r"^ControllerSpec: gains: must be keyword arguments \(identifiers\), got the key 'k p'"),
        ([("kp", 1.0)], TypeError, r"^ControllerSpec: gains: must be a table \(mapping\) of keyword arguments"),
    ],
)
def test_a_controller_specs_gains_are_what_a_scenario_file_can_hold(gains, error: type, message: str) -> None:
    with pytest.raises(error, match=message):
        scn.ControllerSpec(kind="pd", gains=gains)


def test_the_reader_refuses_a_gains_key_that_is_no_keyword() -> None:
    pd = dataclasses.replace(scn.Scenario.paper(), controllers=(scn.ControllerSpec(kind="pd", gains={"kp": 100.0}),))
    text = pd.to_toml().replace("kp = 100.0", '"k p" = 100.0', 1)
    assert '"k p" = 100.0' in text
    with pytest.raises(scn.ScenarioError, match=r"\[controllers #1\] gains: must be keyword arguments \(identifiers\), got the key 'k p'"):
        scn.loads(text)


def test_scenario_round_trips_and_hashes_past_the_edges_a_fuzz_found() -> None:
    """A 5e-324 plant step was an OverflowError naming nothing; a non-ASCII gains key
    was written bare into TOML loads refused; a noise seed without deviations came back
    0; equal gains 1 and 1.0 hashed apart; a tuple gain or numpy ints in a list, and 0-d
    arrays in a trajectory, failed naming no field."""
    base = scn.Scenario.paper()
    with pytest.raises(scn.ScenarioError, match=r"duration = 5 s is inf plant steps of 4\.94066e-324 s; give a plant step"):
        dataclasses.replace(base, plant_step=5e-324)
    with pytest.raises(scn.ScenarioError, match=r"is inf plant steps"):
        scn.loads(base.to_toml().replace("plant_step = 0.0005", "plant_step = 1e-320", 1))
    s = dataclasses.replace(base, controllers=(scn.ControllerSpec(kind="python", callable="m:f", gains={"kα": 1.0}),))
    assert scn.loads(s.to_toml()) == s
    s = dataclasses.replace(base, measurement_noise=scn.MeasurementNoiseSpec(seed=7))
    back = scn.loads(s.to_toml())
    assert back == s and hash(back) == hash(s) and back.measurement_noise.seed == 7
    a, b = scn.ControllerSpec(kind="pd", gains={"kp": 1}), scn.ControllerSpec(kind="pd", gains={"kp": 1.0})
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    a, b = scn.ControllerSpec(kind="pd", gains={"kp": [1, 2, 3, 4]}), scn.ControllerSpec(kind="pd", gains={"kp": [1.0, 2.0, 3.0, 4.0]})
    assert a == b and hash(a) == hash(b)
    for kp in ((100.0,) * 4, [np.int64(100)] * 4):
        c = scn.ControllerSpec(kind="pd", gains={"kp": kp})
        assert c.gains["kp"] == [100.0] * 4
        s = dataclasses.replace(base, controllers=(c,))
        assert scn.loads(s.to_toml()) == s
    start = (0.12, 0, 0.2, 0.15, 0, 0)
    with pytest.raises(TypeError, match=r"^TrajectorySpec: points: "):
        scn.TrajectorySpec(kind="via", start=start, points=np.array(2.0), times=[0, 1])
    with pytest.raises(scn.ScenarioError, match=r"^TrajectorySpec: t: "):
        scn.TrajectorySpec(kind="sampled", start=start, t=np.array(1.0), xi=[[0, 0, 0, 0]])


def test_the_run_defaults_and_gravity_have_one_home_the_core() -> None:
    """simulate's defaults, the Scenario's and the TOML reader's are SimConfig::default()
    and spatial::GRAVITY, as the core exports them; the signature help() shows and the
    stub (stubtest compares the two) say the same numbers."""
    import inspect

    d = coopctl._core.SIM_DEFAULTS
    with pytest.raises(TypeError):
        d["plant_step"] = 1.0  # type: ignore[index]  # read-only: one home, not a setting
    assert set(d) == {"duration", "plant_step", "control_period", "log_period", "max_joint_speed", "settling_tolerance", "max_log_bytes"}
    fields = {f.name: f.default for f in dataclasses.fields(scn.Scenario)}
    for key in ("duration", "plant_step", "control_period", "log_period", "settling_tolerance"):
        assert fields[key] == d[key], key
    assert fields["gravity"] == coopctl._core.GRAVITY == coopctl.DualArm.paper().gravity
    # A file that sets nothing reads back the same defaults.
    bare = scn.loads('[trajectory]\nkind = "hold"\nstart = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]\n[[controllers]]\nkind = "pd"\n')
    for key in ("duration", "plant_step", "control_period", "log_period", "settling_tolerance", "gravity"):
        assert getattr(bare, key) == fields[key], key
    # help(simulate)'s signature is a copy for readers: it must agree.
    shown = inspect.signature(coopctl.simulate).parameters
    for key in ("plant_step", "control_period", "log_period", "max_joint_speed", "settling_tolerance"):
        assert shown[key].default == d[key], key
    # What simulate applies when an argument is left out: the run of a hold path with
    # no plant_step given takes duration / plant_step steps.
    system = coopctl.DualArm.paper()
    x0 = [0.12, 0.0, 0.2, 0.15, 0.0, 0.0]
    path = coopctl.Trajectory.hold(np.asarray(x0)[system.free_indices])
    r = coopctl.simulate(coopctl.Plant(system, x0), coopctl.Controller.pd(system), path, duration=0.05)
    assert r.steps == round(0.05 / d["plant_step"])
    assert len(r) == round(0.05 / d["log_period"]) + 1


def test_runs_of_one_system_share_its_build_and_other_systems_get_their_own() -> None:
    """A DualArm is immutable, so the runs of a batch share the system of their spec
    (built once, not once per run under the GIL); another spec or gravity is another
    system."""
    s = one_controller()
    a = scn.build_system(s)
    assert scn.build_system(dataclasses.replace(s, name="other", duration=0.2)) is a
    heavy = scn.build_system(dataclasses.replace(s, system_spec=scn.SystemSpec(plate_mass=1.0)))
    assert heavy is not a and heavy.payload.mass == 1.0 and a.payload.mass == coopctl.DualArm.paper().payload.mass
    moon = scn.build_system(dataclasses.replace(s, gravity=1.62))
    assert moon.gravity == 1.62 and a.gravity == coopctl._core.GRAVITY
