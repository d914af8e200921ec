"""Issue 9: no abort, no panic, no deadlock, no silent wrong result, nothing lost.

Each reproducer of the issue is a regression test here; the truths they are checked
against are independent of the core (sizes computed by hand, the exception tree, wall
clocks, the files on disk, numpy's own reading of the results)."""

from __future__ import annotations

import dataclasses
import datetime
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import coopctl
from coopctl import scenario as scn

ROOT = Path(__file__).resolve().parents[1]
X0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])


@pytest.fixture(scope="module")
def system() -> coopctl.DualArm:
    return coopctl.DualArm.paper()


@pytest.fixture(scope="module")
def hold(system: coopctl.DualArm) -> coopctl.Trajectory:
    return coopctl.Trajectory.hold(X0[system.free_indices])


# --- exceptions ----------------------------------------------------------------------


def test_exception_tree() -> None:
    assert issubclass(coopctl.InternalError, coopctl.CoopctlError)
    assert issubclass(coopctl.BusyError, coopctl.CoopctlError)
    assert issubclass(coopctl.CoopctlError, Exception)
    assert issubclass(coopctl.ScenarioError, coopctl.CoopctlError)
    assert issubclass(coopctl.ScenarioError, ValueError)
    # A bad scenario file is caught by both.
    for base in (coopctl.CoopctlError, ValueError):
        with pytest.raises(base):
            scn.loads("[scenario]\nname = 1\n")


# --- sizes: no abort, no panic -------------------------------------------------------


def _logs_bytes_per_row(k: int, n: int, estimates: int, diagnostics: int) -> int:
    # t, x0, x0_dot, xi_d, tau, tau_applied, tau_bar, estimates, diagnostics, 4 scalars.
    return 8 * (1 + 6 + 6 + n + n + k + n + n + k + estimates + diagnostics + 4)


@pytest.mark.parametrize("duration", [1e7, 1e300, 1e6])
def test_huge_durations_are_refused_before_allocating(system, hold, duration) -> None:
    with pytest.raises(ValueError, match=r"duration|log_period") as e:
        coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=duration)
    assert "cap" in str(e.value) or "max_log_bytes" in str(e.value)


def test_a_plant_step_refuses_an_absurd_torque_and_fails_a_runaway(system) -> None:
    # Plant.step had neither simulate's torque bound nor a check on where the step ended:
    # 1e12 N m left the plant 1.4 m off its grasps, with joint rates of 1e37 and no error.
    p = coopctl.Plant(system, X0)
    before = p.state
    with pytest.raises(ValueError, match=r"^tau: joint torque 6 \(robot 1's joints first\) is -2e12 N m, beyond 1e12 N m"):
        p.step(np.zeros(5), [0, -2e12, 0, 0, 0], 1e-3)
    for tau in (1e12, 1e8):
        with pytest.raises(coopctl.DivergenceError, match=r"rad/s|projection"):
            p.step(np.full(5, tau), np.zeros(5), 1e-3)
        # the plant keeps its state
        assert p.t == 0.0
        np.testing.assert_array_equal(p.state["q1"], before["q1"])
        np.testing.assert_array_equal(p.state["qd2"], before["qd2"])
    # A large torque that does not run away is integrated and projected as ever: both
    # grasps held to 1e-12 m and 1e-9 m/s at joint rates of 1e4 rad/s.
    p.step(np.full(5, 1e6), np.zeros(5), 1e-3)
    assert np.abs(p.state["qd1"]).max() > 1e4
    pos, vel = p.constraint_violation()
    assert pos < 1e-12 and vel < 1e-9


def test_the_log_budget_says_how_much_and_the_period_that_fits(system, hold) -> None:
    # The adaptive law for 3e4 s logged at 1 kHz: 26+ GB (issue 9).
    c = coopctl.Controller.adaptive(system)
    rows = int(round(3e4 / 1e-3)) + 2
    need = rows * _logs_bytes_per_row(4, 10, len(c.estimates), len(c.diagnostics))
    assert need > 2**34
    with pytest.raises(ValueError, match="log_period") as e:
        coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=3e4, log_period=1e-3)
    msg = str(e.value)
    assert f"{need / 1e10:.3f}e10 bytes" in msg and "decimate" in msg and "max_log_bytes" in msg
    # The stated period fits a small budget, a finer one does not.
    budget = 200_000
    with pytest.raises(ValueError) as e:
        coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, log_period=1e-3, max_log_bytes=budget)
    period = float(str(e.value).split("log_period >= ")[1].split(" ")[0])
    period = np.ceil(period / 1e-3 - 1e-9) * 1e-3
    r = coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, log_period=period, max_log_bytes=budget)
    assert r.outcome == "completed" and r.config["max_log_bytes"] == budget
    with pytest.raises(ValueError):
        coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, log_period=period - 1e-3, max_log_bytes=budget)
    # A budget below the two rows every run logs has no period that fits: it says so,
    # where it once suggested log_period >= 1 s, itself refused.
    row = _logs_bytes_per_row(4, 10, len(c.estimates), len(c.diagnostics))
    with pytest.raises(ValueError, match=rf"^max_log_bytes: .*no log_period fits: the two rows every run logs \(its start and its end\) need {2 * row} B; raise max_log_bytes"):
        coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, max_log_bytes=2 * row - 1)
    # and at exactly two rows the suggested period is the whole run, which fits
    with pytest.raises(ValueError, match=r"log_period >= 1e0 s \(1000 plant steps\)"):
        coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, max_log_bytes=2 * row)
    r = coopctl.simulate(coopctl.Plant(system, X0), c, hold, duration=1.0, log_period=1.0, max_log_bytes=2 * row)
    assert len(r.t) == 2 and r.outcome == "completed"


def test_a_tiny_plant_step_is_refused_at_once(system, hold) -> None:
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=r"cap of 4294967296 steps"):
        coopctl.simulate(
            coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold,
            duration=1.0, plant_step=1e-300, control_period=1e-300, log_period=1e-300,
        )
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("samples", [2**62, 100_000_000, 3689348814741910324, 100_001])
def test_base_parameter_samples_are_bounded(samples: int) -> None:
    with pytest.raises(ValueError, match="samples") as e:
        coopctl.Arm.paper().base_parameters(samples=samples)
    # Never a wrapped row count (3689348814741910324 * 5 wraps to 4 in 64 bits).
    assert "4 regressor rows" not in str(e.value)


@pytest.mark.parametrize("samples", [-1, 2**64, 1.5, True, "60"])
def test_base_parameter_samples_must_be_an_integer(samples: object) -> None:
    with pytest.raises((ValueError, TypeError), match="samples"):
        coopctl.Arm.paper().base_parameters(samples=samples)


def test_a_huge_integer_in_toml_is_a_clean_error() -> None:
    text = (ROOT / "examples" / "pd_quick.toml").read_text().replace("duration = 1.0", "duration = 100000000000000000000", 1)
    s = scn.loads(text)
    with pytest.raises(ValueError, match="duration"):
        scn.run_scenario(s)


# --- threads ---------------------------------------------------------------------------


def _wait_busy(plant: coopctl.Plant, timeout: float = 20.0) -> None:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < timeout:
        try:
            plant.t
        except coopctl.BusyError:
            return
        time.sleep(0.005)
    raise AssertionError("the simulation never started")


def test_a_run_cancelled_before_it_starts_takes_no_step(system, hold) -> None:
    """A batch's queued run after Ctrl-C: its cancel is set before it begins, so it
    stops at its start (built-in and Python controllers alike), not a chunk later."""
    cancel = threading.Event()
    cancel.set()
    for law in (coopctl.Controller.pd(system), lambda t, m, r: (np.zeros(5), np.zeros(5))):
        r = coopctl.simulate(coopctl.Plant(system, X0), law, hold, duration=10.0, cancel=cancel)
        assert r.outcome == "interrupted" and r.steps == 0 and r.failure_time == 0.0


def test_cancel_stops_a_python_controllers_run_at_the_next_sample(system, hold) -> None:
    """The Python path looked at cancel only every 1000 plant steps: with a callable of
    10 ms a sample, 10 s after the flag was set (and Ctrl-C in `coopctl run`, whose
    worker threads see only cancel, as late). Now it looks every 10 ms of wall time
    (a flag in another process costs a round trip a look): a sample that sets the flag
    and takes 15 ms is the last."""
    import time

    cancel = threading.Event()
    calls = []

    def law(t, m, r):
        calls.append(t)
        if len(calls) == 50:
            cancel.set()
            time.sleep(0.015)
        return np.zeros(5), np.zeros(5)

    for control_period in (1e-3, 5e-3):
        calls.clear()
        cancel.clear()
        r = coopctl.simulate(coopctl.Plant(system, X0), law, hold, duration=100.0, plant_step=1e-3,
                             control_period=control_period, cancel=cancel)
        assert r.outcome == "interrupted"
        assert len(calls) == 50, len(calls)
        assert r.steps == 50 * round(control_period / 1e-3)


def test_a_busy_controller_or_plant_raises_busy_error_at_once(system, hold) -> None:
    plant, ctl = coopctl.Plant(system, X0), coopctl.Controller.adaptive(system)
    cancel = threading.Event()
    out: list[coopctl.SimResult] = []
    th = threading.Thread(target=lambda: out.append(coopctl.simulate(plant, ctl, hold, duration=100.0, cancel=cancel)))
    th.start()
    try:
        _wait_busy(plant)
        xi, xd, xdd = hold.sample(0.0)
        busy_calls = [
            lambda: ctl.estimates,
            lambda: ctl.diagnostics,
            lambda: ctl.tau_bar,
            lambda: ctl.diagnostic_names,
            lambda: ctl.set_squeeze(None),
            lambda: ctl.compute(coopctl.Plant(system, X0), xi, xd, xdd, 1e-3),
            lambda: coopctl.Controller.pd(system).compute(plant, xi, xd, xdd, 1e-3),
            lambda: plant.run(np.zeros(5), np.zeros(5), 1e-3, 1),
            lambda: plant.step(np.zeros(5), np.zeros(5), 1e-3),
            lambda: plant.state,
            lambda: plant.energy(),
            lambda: coopctl.simulate(coopctl.Plant(system, X0), ctl, hold, duration=0.01),
            lambda: coopctl.simulate(plant, coopctl.Controller.pd(system), hold, duration=0.01),
        ]
        for call in busy_calls:
            t0 = time.perf_counter()
            with pytest.raises(coopctl.BusyError, match="in use by another"):
                call()
            assert time.perf_counter() - t0 < 0.5
        # The name is not behind the lock.
        assert ctl.name == "adaptive" and repr(ctl) == "Controller(adaptive)"
    finally:
        cancel.set()
        th.join(timeout=10)
    assert not th.is_alive()
    r = out[0]
    # Cancelled while the busy calls ran: during the path check or a chunk (a cancel
    # seen before the first step runs none).
    assert r.outcome == "interrupted" and r.steps < 100_000
    assert r.failure_time == pytest.approx(r.steps * 1e-3)
    assert np.all(np.isfinite(r.x0))
    # Free again afterwards.
    assert ctl.estimates.shape == (110,) and plant.t == pytest.approx(r.steps * 1e-3)


def test_eight_threads_on_shared_objects_finish_within_a_time_limit(system, hold) -> None:
    plant = coopctl.Plant(system, X0)
    ctl = coopctl.Controller.adaptive_robust(system, preset="discrete")
    xi, xd, xdd = hold.sample(0.0)
    z = np.zeros(5)
    calls = [
        lambda: coopctl.simulate(plant, ctl, hold, duration=0.05),
        lambda: ctl.compute(plant, xi, xd, xdd, 1e-3),
        lambda: ctl.name,
        lambda: ctl.estimates,
        lambda: ctl.diagnostics,
        lambda: ctl.tau_bar,
        lambda: plant.t,
        lambda: plant.state,
        lambda: plant.energy(),
        lambda: plant.constraint_violation(),
        lambda: plant.run(z, z, 1e-4, 20),
        lambda: plant.grasp_wrenches(),
        lambda: plant.internal_wrench(),
    ]
    counts = {"ok": 0, "busy": 0}
    errors: list[BaseException] = []
    lock = threading.Lock()
    stop = time.perf_counter() + 3.0

    def worker(seed: int) -> None:
        rng = np.random.default_rng(seed)
        while time.perf_counter() < stop:
            call = calls[rng.integers(len(calls))]
            try:
                call()
                key = "ok"
            except coopctl.BusyError:
                key = "busy"
            except (coopctl.CoopctlError, ValueError) as e:  # e.g. a diverged plant state
                key = "ok"
                del e
            except BaseException as e:  # noqa: BLE001 - anything else fails the test
                with lock:
                    errors.append(e)
                return
            with lock:
                counts[key] += 1

    threads = [threading.Thread(target=worker, args=(i,), daemon=True) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=60.0)
    assert not any(t.is_alive() for t in threads), "deadlock: a thread did not finish"
    assert not errors, errors
    assert counts["ok"] > 50 and counts["busy"] > 0, counts


# --- silent wrong results ---------------------------------------------------------------


@pytest.mark.parametrize("kwargs", [{"eta": 1e155}, {"eps": 1e-310}, {"eta": 1e200, "eps": 1.0}])
def test_an_overflowing_robust_gain_is_refused_naming_it(system, kwargs) -> None:
    with pytest.raises(ValueError, match=r"eta\^2/eps.*overflow"):
        coopctl.Controller.robust(system, **kwargs)


def test_a_large_but_finite_robust_gain_still_acts(system, hold) -> None:
    # Independent truth: the robust term changes the torques when eta > 0.
    plant_a, plant_b = coopctl.Plant(system, X0 + [0.001, 0, 0, 0, 0, 0]), coopctl.Plant(system, X0 + [0.001, 0, 0, 0, 0, 0])
    r0 = coopctl.simulate(plant_a, coopctl.Controller.robust(system, eta=0.0), hold, duration=0.01)
    r1 = coopctl.simulate(plant_b, coopctl.Controller.robust(system, eta=1e50), hold, duration=0.01)
    assert not np.array_equal(r0.tau, r1.tau)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"sigma_mod": 1.0, "theta_max": [1.0, 2.0, 3.0]},
        {"modification": "sigma", "sigma_mod": 1.0, "theta_max": [np.nan] * 3},
        {"modification": "projection", "theta_max": [1.0, 2.0, 3.0], "sigma_mod": np.inf},
        {"modification": "none", "sigma_mod": 1.0},
        {"modification": "none", "theta_max": [1.0, 2.0, 3.0]},
    ],
)
def test_conflicting_bound_modifications_are_refused(system, kwargs) -> None:
    with pytest.raises(ValueError, match="sigma_mod|theta_max"):
        coopctl.Controller.adaptive_robust(system, **kwargs)


NON_REAL = [
    (1 + 2j, "complex"),
    (np.complex128(1 + 2j), "complex"),
    ("3", "str"),
    (True, "bool"),
    (np.bool_(True), "bool"),
    (np.timedelta64(3, "s"), "timedelta"),
    (np.datetime64("2020-01-01"), "datetime"),
    (datetime.timedelta(seconds=1), "timedelta"),
    (None, "NoneType"),
]


@pytest.mark.parametrize("value,what", NON_REAL)
def test_non_real_scalars_are_type_errors_naming_the_argument(system, hold, value, what) -> None:
    with pytest.raises(TypeError, match=r"^kp: "):
        coopctl.Controller.pd(system, kp=value) if value is not None else coopctl.Controller.pd(system, kp=[value] * 4)
    with pytest.raises(TypeError, match=r"^eta: "):
        coopctl.Controller.robust(system, eta=value if value is not None else "x")
    with pytest.raises(TypeError, match=r"^duration: "):
        coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=value)
    with pytest.raises(TypeError, match=r"^g: "):
        system.with_gravity(value)


@pytest.mark.parametrize(
    "value",
    [
        np.array(["1", "2", "3", "4"]),
        np.array([1, 2, 3, 4], dtype="timedelta64[s]"),
        np.array([True, False, True, True]),
        np.array([1j, 0, 0, 0]),
        [1.0, None, 2.0, 3.0],
        np.ma.masked_array([1.0, 2.0, 3.0, 4.0], mask=[1, 0, 0, 0]),
    ],
)
def test_non_real_arrays_are_type_errors_naming_the_argument(system, value) -> None:
    with pytest.raises(TypeError, match=r"^kp: "):
        coopctl.Controller.pd(system, kp=value)


def test_numpy_reals_are_accepted_as_numbers(system) -> None:
    a = coopctl.Controller.pd(system, kp=np.float32(50.0), kd=np.int64(10))
    b = coopctl.Controller.pd(system, kp=50.0, kd=10.0)
    plant = coopctl.Plant(system, X0 + [0.001, 0, 0, 0, 0, 0])
    xi = X0[system.free_indices]
    z = np.zeros(4)
    ta, tb = a.compute(plant, xi, z, z, 1e-3), b.compute(plant, xi, z, z, 1e-3)
    assert np.array_equal(ta[0], tb[0]) and np.array_equal(ta[1], tb[1])


def test_pyo3_conversion_errors_name_the_argument(system) -> None:
    plant = coopctl.Plant(system, X0)
    with pytest.raises(ValueError, match=r"^steps: .*-1"):
        plant.run(np.zeros(5), np.zeros(5), 1e-3, -1)
    with pytest.raises(TypeError, match=r"^dt: "):
        plant.step(np.zeros(5), np.zeros(5), None)
    with pytest.raises(TypeError, match=r"^t: "):
        coopctl.Trajectory.hold([0.0] * 4).sample("0")


@pytest.mark.parametrize("g", [1e308, -1e308, 1e7, -9.81, -1e-300])
def test_absurd_gravity_is_refused_naming_it(system, g) -> None:
    # Negative: a signed z-component where the magnitude belongs, an upward world.
    with pytest.raises(ValueError, match="gravity"):
        system.with_gravity(g)


def test_a_negative_gravity_in_a_scenario_is_refused_at_load() -> None:
    from coopctl import scenario as scn

    text = scn.Scenario.paper().to_toml().replace("gravity = 9.81", "gravity = -9.81", 1)
    assert "gravity = -9.81" in text
    with pytest.raises(scn.ScenarioError, match=r"\[scenario\] gravity: is the magnitude of g along world -z"):
        scn.loads(text)
    assert scn.loads(text.replace("gravity = -9.81", "gravity = 0.0")).gravity == 0.0


def test_absurd_masses_are_refused_naming_the_field() -> None:
    arm = coopctl.Arm.paper()
    links = list(arm.links)
    with pytest.raises(ValueError, match=r"^Link: mass: 1e300 kg is above 1e30 kg"):
        coopctl.Link(mass=1e300, com=links[2].com, inertia=links[2].inertia)
    with pytest.raises(ValueError, match="mass"):
        coopctl.Payload(mass=1e300, com=[0, 0, 0], inertia=np.eye(3))
    # The largest accepted values stay finite through the dynamics.
    big = list(arm.links)
    big[2] = coopctl.Link(mass=1e29, com=links[2].com, inertia=links[2].inertia * 1e29)
    heavy = coopctl.Arm(dh=arm.dh, links=big)
    assert np.all(np.isfinite(heavy.mass_matrix(np.full(5, 0.3))))
    assert np.all(np.isfinite(heavy.gravity(np.full(5, 0.3))))


def test_a_diverging_run_keeps_its_finite_rows_with_a_divergence_error(system, hold) -> None:
    # Gains far beyond the sampled limit: the state runs away within a few steps.
    ctl = coopctl.Controller.pd(system, kp=1e9, kd=1e6)
    r = coopctl.simulate(coopctl.Plant(system, X0 + [0.002, 0, 0, 0, 0, 0]), ctl, hold, duration=1.0, log_period=1e-3)
    assert r.outcome == "failed"
    assert len(r) >= 1 and all(np.all(np.isfinite(a)) for a in (r.x0, r.tau, r.kinetic))
    with pytest.raises(coopctl.DivergenceError):
        r.raise_if_failed()
    assert f"t = {r.failure_time:.6f} s" in r.error


def test_labels_that_name_the_same_files_are_refused() -> None:
    text = (ROOT / "examples" / "pd_quick.toml").read_text()
    s = scn.loads(text)
    a, b = s.controllers[0], s.controllers[1]
    # Refused where the scenario is made (as the reader refuses it), before any run.
    with pytest.raises(coopctl.ScenarioError, match=r"^Scenario: controllers\[1\]: label 'pd' is used twice"):
        dataclasses.replace(s, controllers=(dataclasses.replace(a, label="PD"), dataclasses.replace(b, label="pd")))
    ok = dataclasses.replace(s, controllers=(dataclasses.replace(a, label="PD"), dataclasses.replace(b, label="other")))
    with pytest.raises(coopctl.ScenarioError, match="label"):
        scn.loads(ok.to_toml().replace('label = "other"', 'label = "pd"'))


# --- interrupts ----------------------------------------------------------------------------


def _python(code: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=timeout, check=False)


def test_ctrl_c_in_simulate_raises_with_the_partial_result_attached() -> None:
    res = _python(
        """
        import os, signal, threading, time
        import numpy as np, coopctl
        s = coopctl.DualArm.paper(); x0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])
        hold = coopctl.Trajectory.hold(x0[s.free_indices])
        fired = []
        def fire():
            fired.append(time.perf_counter()); os.kill(os.getpid(), signal.SIGINT)
        threading.Timer(1.0, fire).start()
        try:
            coopctl.simulate(coopctl.Plant(s, x0), coopctl.Controller.adaptive(s), hold, duration=1000.0)
            print("NOT INTERRUPTED")
        except KeyboardInterrupt as e:
            lag = time.perf_counter() - fired[0]
            r = e.result
            print(r.outcome, len(r), r.steps, bool(np.all(np.isfinite(r.x0))), f"{lag:.3f}")
        """
    )
    assert res.returncode == 0, res.stderr
    outcome, rows, steps, finite, lag = res.stdout.split()
    assert outcome == "interrupted" and int(rows) > 0 and 0 < int(steps) < 1_000_000 and finite == "True"
    assert float(lag) < 0.5


def test_ctrl_c_and_cancel_stop_a_long_path_check_before_any_step() -> None:
    """The path check of a long path is millions of IK solves (seconds); it used to run
    to its end (or to its error) before Ctrl-C or cancel were looked at. The path here
    leaves the workspace only at t = 9e4 s, so a check run to the end raises
    UnreachableError instead of stopping."""
    res = _python(
        """
        import os, signal, threading, time
        import numpy as np, coopctl
        s = coopctl.DualArm.paper(); x0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])
        def f(t):  # far out of reach after 9e4 s
            return [0.12 + (0.8 if t > 9e4 else 0.0), 0.2, 0.15, 0.0]
        far = coopctl.Trajectory.from_callable(f, 1e5, dt=1000.0)
        kw = dict(duration=1e5, plant_step=1.0, control_period=1.0, log_period=1000.0)
        for law in (coopctl.Controller.pd(s), lambda t, m, r: np.zeros(10)):
            ev = threading.Event(); ev.set()
            plant = coopctl.Plant(s, x0)
            r = coopctl.simulate(plant, law, far, cancel=ev, **kw)
            print(r.outcome, r.steps, plant.state["t"])
            class Broken:
                def is_set(self):
                    raise KeyError("my flag")
            try:
                coopctl.simulate(coopctl.Plant(s, x0), law, far, cancel=Broken(), **kw)
                print("NOT RAISED")
            except KeyError as e:
                print("raised", e.result.outcome, e.result.steps)
            fired = []
            def fire():
                fired.append(time.perf_counter()); os.kill(os.getpid(), signal.SIGINT)
            threading.Timer(0.3, fire).start()
            try:
                coopctl.simulate(coopctl.Plant(s, x0), law, far, **kw)
                print("NOT INTERRUPTED")
            except KeyboardInterrupt as e:
                print("interrupted", e.result.outcome, e.result.steps, f"{time.perf_counter() - fired[0]:.3f}")
        """,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert len(lines) == 6, res.stdout
    for i in (0, 3):
        assert lines[i] == "interrupted 0 0.0", lines[i]
        assert lines[i + 1] == "raised interrupted 0", lines[i + 1]
        word, outcome, steps, lag = lines[i + 2].split()
        assert (word, outcome, steps) == ("interrupted", "interrupted", "0") and float(lag) < 0.5, lines[i + 2]


def test_ctrl_c_inside_a_python_controller_interrupts_with_the_partial_result() -> None:
    res = _python(
        """
        import os, signal, threading, time
        import numpy as np, coopctl
        s = coopctl.DualArm.paper(); x0 = np.array([0.12, 0, 0.2, 0.15, 0, 0])
        hold = coopctl.Trajectory.hold(x0[s.free_indices])
        def slow(t, m, r):
            time.sleep(0.002)  # the signal arrives while Python code of the law runs
            return np.zeros(5), np.zeros(5)
        threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
        try:
            coopctl.simulate(coopctl.Plant(s, x0), slow, hold, duration=1000.0)
            print("NOT INTERRUPTED")
        except KeyboardInterrupt as e:
            r = e.result
            print(r.outcome, len(r), r.steps, bool(np.all(np.isfinite(r.x0))))
        """
    )
    assert res.returncode == 0, res.stderr
    outcome, rows, steps, finite = res.stdout.split()
    assert outcome == "interrupted" and int(rows) > 0 and 0 < int(steps) < 1_000_000 and finite == "True"


def _coopctl_run_until(tmp_path: Path, duration: str, ready: Callable[[], bool], timeout: float) -> subprocess.Popen[str]:
    """``coopctl run --duration D --out tmp_path/out`` started, once ``ready()`` holds
    (polled while it runs; a loaded machine may take a while to import)."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "coopctl", "run", "--duration", duration, "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    deadline = time.perf_counter() + timeout
    while not ready():
        assert proc.poll() is None and time.perf_counter() < deadline, proc.communicate()
        time.sleep(0.01)
    return proc


def test_ctrl_c_in_coopctl_run_writes_the_partial_results_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # The staging directory appears just before the runs start; then let them run a moment.
    proc = _coopctl_run_until(tmp_path, "300", lambda: any(p.name.startswith(".out.tmp") for p in tmp_path.iterdir()), 60)
    time.sleep(1.5)
    assert proc.poll() is None, proc.communicate()
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=30)
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert elapsed < 2.0, elapsed  # stop within 0.5 s, then write the logs and the report
    assert not list(out.glob("*.png"))  # figures skipped when interrupted
    data = np.load(out / "results.npz")
    labels = {k.split("/")[0] for k in data.files}
    assert len(labels) == 4
    ran = 0
    for label in labels:
        t = data[f"{label}/t"]
        assert len(data[f"{label}/x0"]) == len(t) and (len(t) == 0 or t[-1] < 300)
        ran += len(t) > 0
    # The runs on the pool's threads were under way; one still queued may not have begun.
    assert ran >= min(len(labels), os.cpu_count() or 1)
    report = (out / "report.md").read_text()
    assert "interrupted" in report
    outcome_row = next(line for line in stdout.splitlines() if line.startswith("| outcome |"))
    for cell in outcome_row.split("|")[2:-1]:
        assert cell.count("interrupted") <= 1, cell  # the time once, not its error repeating it
    assert not any(p.name.startswith(".out.tmp") for p in tmp_path.iterdir())


def test_ctrl_c_while_coopctl_run_draws_writes_the_results_without_figures(tmp_path: Path) -> None:
    out = tmp_path / "out"
    # The runs take a fraction of a second; the first figure in the staging directory
    # says the drawing (tens of figures, seconds) has begun.
    drawing = lambda: any(p.suffix == ".png" for d in tmp_path.glob(".out.tmp*") for p in d.iterdir())  # noqa: E731
    proc = _coopctl_run_until(tmp_path, "0.3", drawing, 120)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "while drawing" in stderr, stderr
    assert (out / ".coopctl-run").is_file()
    assert not [p.name for p in out.iterdir() if p.suffix in (".png", ".gif")]
    data = np.load(out / "results.npz")
    labels = {k.split("/")[0] for k in data.files}
    assert len(labels) == 4
    report = (out / "report.md").read_text()
    assert ".png" not in report  # the report lists no figure it does not have
    assert not any(p.name.startswith(".out.tmp") for p in tmp_path.iterdir())


# --- output of coopctl run --------------------------------------------------------------------


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "coopctl", "run", *args], capture_output=True, text=True, timeout=300, check=False)


def _quick(tmp_path: Path) -> Path:
    s = dataclasses.replace(scn.load(ROOT / "examples" / "pd_quick.toml"), duration=0.2)
    p = tmp_path / "quick.toml"
    p.write_text(s.to_toml())
    return p


def test_a_non_empty_out_is_refused_before_the_run_unless_forced(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.md").write_text("old")
    (out / "track_old_x.png").write_bytes(b"stale")
    t0 = time.perf_counter()
    # A 10^4 s run: refused in far less time than it would take.
    res = _run(str(_quick(tmp_path)), "--duration", "10000", "--no-plots", "--out", str(out))
    assert res.returncode == 2 and "--force" in res.stderr
    assert time.perf_counter() - t0 < 20
    assert (out / "report.md").read_text() == "old"
    res = _run(str(_quick(tmp_path)), "--no-plots", "--force", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert not (out / "track_old_x.png").exists()
    assert (out / "report.md").read_text() != "old"
    assert np.load(out / "results.npz").files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "quick.toml"]


def test_force_never_removes_files_coopctl_did_not_write(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "thesis.tex").write_text("precious")
    res = _run(str(_quick(tmp_path)), "--no-plots", "--force", "--out", str(out))
    assert res.returncode == 2 and "thesis.tex" in res.stderr
    assert (out / "thesis.tex").read_text() == "precious"


def test_an_out_that_is_a_file_is_refused(tmp_path: Path) -> None:
    f = tmp_path / "f"
    f.write_text("x")
    res = _run(str(_quick(tmp_path)), "--no-plots", "--out", str(f))
    assert res.returncode == 2 and "not a directory" in res.stderr
    assert f.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root can write anywhere")
def test_an_unwritable_out_is_refused_before_the_run(tmp_path: Path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        res = _run(str(_quick(tmp_path)), "--duration", "10000", "--no-plots", "--out", str(ro / "out"))
        assert res.returncode == 2 and "cannot write" in res.stderr
    finally:
        ro.chmod(0o700)


def test_a_failed_write_leaves_no_partial_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from coopctl import cli

    def broken(result: object, out: Path) -> Path:
        (out / "results.npz").write_bytes(b"trunc")
        raise OSError("disk full")

    monkeypatch.setattr(cli, "write_npz", broken)
    out = tmp_path / "out"
    assert cli.main(["run", str(_quick(tmp_path)), "--no-plots", "--out", str(out)]) == 2
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["quick.toml"]


def test_a_rust_panic_reaches_python_as_internal_error() -> None:
    # The edge's guard turns a genuine Rust panic (an index out of bounds) into a
    # CoopctlError, which `except Exception` and the CLI catch.
    with pytest.raises(coopctl.InternalError, match="internal error in _test_panic.*index out of bounds.*bug"):
        coopctl._core._test_panic()
    try:
        coopctl._core._test_panic()
    except Exception as e:  # noqa: BLE001 - the point: an ordinary Exception
        assert isinstance(e, coopctl.CoopctlError)


def test_compute_on_a_plant_another_thread_runs_is_busy_not_a_panic(system, hold) -> None:
    # Issue 9: Controller.compute(plant, ...) while plant.run ran elsewhere panicked
    # ("Already borrowed").
    plant = coopctl.Plant(system.with_gravity(0.0), X0)  # at rest without torques
    z = np.zeros(5)
    th = threading.Thread(target=lambda: plant.run(z, z, 1e-4, 40_000))
    th.start()
    try:
        _wait_busy(plant)
        xi, xd, xdd = hold.sample(0.0)
        with pytest.raises(coopctl.BusyError):
            coopctl.Controller.pd(system).compute(plant, xi, xd, xdd, 1e-3)
    finally:
        th.join(timeout=60)
    assert not th.is_alive() and plant.t == pytest.approx(4.0)


def test_a_budget_above_the_machine_is_an_error_not_an_abort(system, hold) -> None:
    # max_log_bytes lifted to 2^63: the reservation itself fails, and says so, instead of
    # aborting the interpreter (4e9 rows of 8-byte times alone are 32 GB).
    with pytest.raises(ValueError, match="could not reserve"):
        coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold,
                         duration=4e6, log_period=1e-3, max_log_bytes=2**63)


def test_plant_run_steps_are_capped(system) -> None:
    with pytest.raises(ValueError, match="steps: .*cap"):
        coopctl.Plant(system, X0).run(np.zeros(5), np.zeros(5), 1e-3, 2**40)


def test_flag_string_and_object_list_arguments_name_themselves() -> None:
    """Bools, string options and lists of coopctl objects: a wrong type says which
    argument in the message itself (not only in a note), and numbers are not flags."""
    arm = coopctl.Arm.paper()
    system = coopctl.DualArm.paper()
    T = arm.fk(np.zeros(5))
    cases = [
        (lambda: arm.ik(T, nearest=1.0), "nearest"),
        (lambda: arm.ik(T, nearest="yes"), "nearest"),
        (lambda: arm.slotine_li(np.zeros(5), np.zeros(5), np.zeros(5), np.zeros(5), gravity=0), "gravity"),
        (lambda: coopctl.Controller.robust(system, term=3), "term"),
        (lambda: coopctl.Controller.robust(system, weighting=1.0), "weighting"),
        (lambda: coopctl.Controller.adaptive_robust(system, preset=2), "preset"),
        (lambda: coopctl.Controller.adaptive_robust(system, modification=b"sigma"), "modification"),
        (lambda: coopctl.Controller.adaptive_robust(system, gravity_feedforward=1), "gravity_feedforward"),
        (lambda: coopctl.Controller.adaptive_robust(system, preset="discrete", bias="no"), "bias"),
        (lambda: coopctl.Controller.pd(system, gravity_compensation=None.__class__), "gravity_compensation"),
        (lambda: coopctl.Controller.from_name(system, 5), "name"),
        (lambda: coopctl.Arm(dh=arm.dh, links=arm.links, name=7), "name"),
        (lambda: coopctl.Arm(dh=[arm.dh[0], 3.0], links=arm.links), "dh[1]"),
        (lambda: coopctl.Arm(dh=arm.dh, links="links"), "links"),
        (lambda: coopctl.Arm(dh=arm.dh, links=arm.links, limits=[(-1, 1)] * 4 + [(0, "x")]), "limits[4]"),
        (lambda: coopctl.Arm(dh=arm.dh, links=arm.links, limits=[(-1, 1, 2)] * 5), "limits[0]"),
    ]
    for call, what in cases:
        with pytest.raises(TypeError) as info:
            call()
        assert str(info.value).startswith(what), (what, str(info.value))
    # the right types still work, numpy bools included
    arm.ik(T, nearest=np.bool_(True))
    coopctl.Controller.robust(system, term="high_gain", weighting="scalar")
    coopctl.Controller.adaptive_robust(system, preset="discrete", bias=False)
    coopctl.Controller.pd(system, gravity_compensation=False)
    assert coopctl.Arm(dh=arm.dh, links=arm.links, limits=[(-1, 1)] * 5, name="mine").limits == [(-1.0, 1.0)] * 5


def test_from_callable_refuses_a_grid_it_cannot_hold_and_names_its_arguments() -> None:
    """duration / dt of 1e10 samples made the process abort on the allocation."""
    f = lambda t: np.zeros(4)  # noqa: E731
    for duration, dt in ((10.0, 1e-9), (1e10, 1.0), (1e300, 1e-300)):
        with pytest.raises(ValueError, match=r"^dt: duration / dt = .* samples .* raise dt"):
            coopctl.Trajectory.from_callable(f, duration, dt=dt)
    with pytest.raises(TypeError, match=r"^duration: "):
        coopctl.Trajectory.from_callable(f, "1.0")
    with pytest.raises(TypeError, match=r"^duration: .*bool"):
        coopctl.Trajectory.from_callable(f, True)
    with pytest.raises(TypeError, match=r"^dt: "):
        coopctl.Trajectory.from_callable(f, 1.0, dt="0.1")
    # The default dt is 0.01 s: 101 samples over 1 s, each f(t) called once.
    calls = []
    coopctl.Trajectory.from_callable(lambda t: calls.append(t) or np.zeros(4), 1.0)
    assert len(calls) == 101 and calls[-1] == 1.0


def test_reads_of_one_object_model_from_two_threads_are_never_busy(system) -> None:
    """The regressor's (k, 110) array was built under the object model's lock; numpy may
    release the GIL allocating it, and every read from another thread meanwhile raised
    BusyError. No lock is held across a GIL release now."""
    import threading

    om = system.object_model(X0[system.free_indices], np.zeros(4))
    ones = np.ones(4)
    expected = om.m_bar.copy()
    errors: list[BaseException] = []
    stop = threading.Event()

    def regressors() -> None:
        try:
            while not stop.is_set():
                om.regressor(system, ones, ones)
        except BaseException as e:  # noqa: BLE001 - reported below
            errors.append(e)

    t = threading.Thread(target=regressors)
    t.start()
    try:
        for _ in range(3000):
            np.testing.assert_array_equal(om.m_bar, expected)
            om.squeeze_directions()
    finally:
        stop.set()
        t.join()
    assert not errors, errors[0]


def test_a_quintic_too_short_for_floating_point_is_refused_not_nan() -> None:
    xi = np.array([0.12, 0.2, 0.15, 0.0])
    for duration in (1e-300, 1e-200):
        with pytest.raises(ValueError, match=r"trajectory duration: .* too short for a move of 1\.000e-2"):
            coopctl.Trajectory.quintic(xi, xi + 0.01, duration)
    # Short but representable: every sample finite; a hold of any length is fine.
    for duration in (1e-90, 1e-3):
        path = coopctl.Trajectory.quintic(xi, xi + 0.01, duration)
        assert all(np.all(np.isfinite(v)) for v in path.sample(duration / 3))
    assert np.all(np.isfinite(coopctl.Trajectory.quintic(xi, xi, 1e-300).sample(0.0)[2]))


@pytest.mark.filterwarnings("ignore:the matrix subclass:PendingDeprecationWarning")
def test_messages_blame_the_argument_that_gave_the_value(system, hold) -> None:
    with pytest.raises(ValueError, match=r"^plate_mass: .*1e40 kg is above"):
        coopctl.DualArm.paper(plate_mass=1e40)
    pts = np.array([[0.12, 0.2, 0.15, 0.0], [0.13, 0.19, 0.2, 0.05], [0.14, 0.15, 0.2, 0.1]])
    # An np.matrix's rows are 2-D themselves: the width is numpy's, the path the array's.
    a, b = coopctl.Trajectory.via(np.asmatrix(pts), [0, 1, 2]), coopctl.Trajectory.via(pts, [0, 1, 2])
    assert all(np.array_equal(x, y) for x, y in zip(a.sample(0.7), b.sample(0.7)))
    with pytest.raises(ValueError, match=r"^via times: expected at least 2"):
        coopctl.Trajectory.via(np.zeros((0, 4)), [])
    with pytest.raises(ValueError, match=r"^points: expected a 2-D array of 4 rows, got shape \[4\]"):
        coopctl.Trajectory.via(np.zeros(4), [0, 1, 2, 3])
    # numpy's bools are flags like Python's, for progress as for reset.
    r = coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=0.01,
                         progress=np.bool_(False), reset=np.bool_(True))
    assert r.outcome == "completed"


def test_a_disturbance_beyond_the_torque_bound_fails_the_run_naming_it(system, hold) -> None:
    """An amplitude of 1e300 used to fail as 'the mass matrix is not positive definite'."""
    r = coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=1.0, disturbance=1e300)
    assert r.outcome == "failed"
    assert "the disturbance made the applied torque tau[" in r.error and "beyond 1e12 N m" in r.error
    assert len(r) >= 1 and np.all(np.isfinite(r.x0))  # what ran before it is kept


def test_absurd_numbers_print_in_scientific_notation_in_messages_and_reprs(system, hold) -> None:
    assert repr(coopctl.DH(d=0.1, a=1e-300, alpha=5e-324, offset=1e5)) == "DH(d=0.1, a=1e-300, alpha=5e-324, offset=100000)"
    # and a length the dynamics overflow on is refused where the row is made
    with pytest.raises(ValueError, match=r"^DH: d: 1e300 m is beyond 1e6 m"):
        coopctl.DH(d=1e300, a=0.1, alpha=0)
    with pytest.raises(ValueError) as info:
        coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=5e-324)
    assert "duration = 5e-324 s" in str(info.value) and len(str(info.value)) < 120


def test_rough_edges_of_the_hostile_trial(system, hold, tmp_path) -> None:
    import threading

    from coopctl import cli
    from coopctl import scenario as scn

    # A run with no error sample reports NaN errors, not a perfect 0.
    ev = threading.Event()
    ev.set()
    r = coopctl.simulate(coopctl.Plant(system, X0), coopctl.Controller.pd(system), hold, duration=1.0, cancel=ev)
    assert r.metrics["samples"] == 0
    for key in ("rms_error", "max_error", "final_error"):
        assert np.all(np.isnan(r.metrics[key])), key
    # sum() of disturbances starts from 0.
    d1, d2 = coopctl.Disturbance.paper(), coopctl.Disturbance.step(1.0, 0.5)
    assert sum([d1, d2]) == d1 + d2 and len(sum([d1, d2])) == 2
    with pytest.raises(TypeError, match=r"x \+ Disturbance"):
        1 + d1  # noqa: B018
    # An empty label is refused (it silently became the kind).
    text = scn.Scenario.paper().to_toml().replace('label = "adaptive"', 'label = ""', 1)
    assert 'label = ""' in text
    with pytest.raises(scn.ScenarioError, match=r"label: must name the run"):
        scn.loads(text)
    # A Measurement's free coordinates are distinct indices into x0.
    z5 = np.zeros(5)
    for free, match in (([0, 0, 2, 3], "given twice"), ([], "at least one"), ([-1, 2], "index -1")):
        with pytest.raises(ValueError, match=rf"^free: .*{match}"):
            coopctl.Measurement(0.0, X0, np.zeros(6), z5, z5, z5, z5, free=free)
    # A log field that is not a str is named.
    with pytest.raises(TypeError, match=r"^field: expected the name of a log"):
        r.columns(None)
    # init and --out name what the user gave.
    rc = cli.main(["init", str(tmp_path / "missing" / "x.toml")])
    assert rc == 2
