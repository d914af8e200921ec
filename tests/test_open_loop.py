"""Controllers written in Python in `simulate`, `Controller.compute_from`, `reset`,
`gains`, the path check before a run, and the joint logs / named columns of SimResult
(issue 8)."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
import pytest

import coopctl

START = [0.12, 0, 0.2, 0.15, 0, 0]
END = [0.15, 0, 0.1, 0.3, 0.1, 0]
DT = 1e-3


@pytest.fixture(scope="module")
def system() -> coopctl.DualArm:
    return coopctl.DualArm.paper()


def run(system: coopctl.DualArm, controller: Any, duration: float = 0.4, **kw: Any) -> coopctl.SimResult:
    path = coopctl.Trajectory.quintic(START, END, 1.0, system=system)
    start = [0.125, 0, 0.195, 0.16, 0.01, 0]  # off the path: the laws have work to do
    kw.setdefault("log_period", DT)
    kw.setdefault("disturbance", "paper")
    return coopctl.simulate(coopctl.Plant(system, start), controller, path, duration=duration, **kw)


def test_a_python_pd_reproduces_controller_pd_through_simulate(system: coopctl.DualArm) -> None:
    builtin = coopctl.Controller.pd(system)
    g = builtin.gains
    kp, kd = g["kp"], g["kd"]

    # The PD law written out in numpy on the helpers a Python law has: the object model
    # at the measurement, and its minimum-norm distribution.
    def pd(t: float, m: coopctl.Measurement, r: coopctl.Reference) -> tuple[np.ndarray, np.ndarray]:
        om = system.object_model_at(m)
        e, e_dot = m.xi - r.xi_d, m.xi_dot - r.xi_d_dot
        tau = om.distribute(-kp * e - kd * e_dot + om.g_bar)
        return tau[:5], tau[5:]

    a = run(system, builtin)
    b = run(system, pd)
    assert a.outcome == b.outcome == "completed"
    assert b.controller == "python"
    np.testing.assert_allclose(b.x0, a.x0, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.tau, a.tau, rtol=0, atol=1e-12 * np.abs(a.tau).max())
    np.testing.assert_allclose(b.metrics["rms_error"], a.metrics["rms_error"], rtol=1e-10)
    # The torques moved the plate: the comparison is not of two idle runs.
    assert np.abs(a.x0[-1] - a.x0[0]).max() > 1e-3


LAWS: dict[str, Callable[[coopctl.DualArm], coopctl.Controller]] = {
    "pd": lambda s: coopctl.Controller.pd(s),
    "computed_torque": lambda s: coopctl.Controller.computed_torque(s),
    "robust": lambda s: coopctl.Controller.robust(s),
    "adaptive": lambda s: coopctl.Controller.adaptive(s),
    "ar_paper": lambda s: coopctl.Controller.adaptive_robust(s),
    "ar_sampled": lambda s: coopctl.Controller.adaptive_robust(s, preset="sampled"),
    "ar_discrete": lambda s: coopctl.Controller.adaptive_robust(s, preset="discrete"),
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_a_callable_wrapping_compute_from_reproduces_every_builtin_law_bit_for_bit(system: coopctl.DualArm, law: str) -> None:
    noise = coopctl.MeasurementNoise(position=1e-6, velocity=1e-5, seed=5)
    builtin = LAWS[law](system)
    a = run(system, builtin, measurement_noise=noise)
    inner = LAWS[law](system)
    b = run(system, lambda t, m, r: inner.compute_from(m, r, DT), measurement_noise=noise)
    assert a.outcome == b.outcome
    for field in ("x0", "tau", "tau_applied", "q1", "q2", "qd1", "qd2", "squeeze"):
        np.testing.assert_array_equal(getattr(b, field), getattr(a, field), err_msg=field)
    np.testing.assert_array_equal(inner.estimates, builtin.estimates)
    assert a.metrics["samples"] == b.metrics["samples"] == 401


def test_the_callable_sees_the_noisy_measurement_and_the_reference(system: coopctl.DualArm) -> None:
    seen: list[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = []
    zero = (np.zeros(5), np.zeros(5))

    def spy(t: float, m: coopctl.Measurement, r: coopctl.Reference) -> tuple[np.ndarray, np.ndarray]:
        seen.append((t, m.x0, m.q1, r.xi_d))
        return zero

    noise = coopctl.MeasurementNoise(position=1e-3, seed=1)
    res = run(system, spy, duration=0.01, measurement_noise=noise, disturbance=None)
    assert len(seen) == 10 and res.metrics["samples"] == 11  # every control sample, plus the end
    t, x0, q1, xi_d = seen[0]
    assert t == 0.0
    off = x0 - res.x0[0]
    assert 1e-5 < np.abs(off).max() < 1e-2  # noisy, about 1 mm
    assert np.abs(q1 - res.q1[0]).max() > 1e-5
    np.testing.assert_allclose(xi_d, res.xi_d[0], atol=0)
    # Control period 2 ms: every other plant step (zero-order hold in between).
    seen.clear()
    run(system, spy, duration=0.01, plant_step=1e-3, control_period=2e-3, log_period=1e-3, disturbance=None)
    assert [s[0] for s in seen] == pytest.approx([0.0, 0.002, 0.004, 0.006, 0.008])


def test_a_python_controller_exception_propagates_and_bad_returns_name_the_value(system: coopctl.DualArm) -> None:
    def broken(t: float, m: Any, r: Any) -> Any:
        raise KeyError("my bug")

    with pytest.raises(KeyError, match="my bug"):
        run(system, broken, duration=0.05)
    with pytest.raises(ValueError, match="controller return value"):
        run(system, lambda t, m, r: (np.zeros(5), np.zeros(4)), duration=0.05)
    with pytest.raises(TypeError, match="controller"):
        run(system, 3.0, duration=0.05)
    # One flat array of all ten torques is accepted too; a non-finite torque fails the run.
    ok = run(system, lambda t, m, r: np.zeros(10), duration=0.02)
    assert ok.outcome == "completed"
    bad = run(system, lambda t, m, r: np.full(10, np.nan), duration=0.02)
    assert bad.outcome == "failed" and "non-finite" in (bad.error or "")
    # A masked array's mask would be ignored: refused, as it is as an argument.
    masked = np.ma.masked_array(np.zeros(5), mask=[1, 0, 0, 0, 0])
    with pytest.raises(TypeError, match=r"controller return value tau1: a masked array is not accepted"):
        run(system, lambda t, m, r: (masked, np.zeros(5)), duration=0.02)


def test_two_runs_with_one_adaptive_controller_give_identical_logs(system: coopctl.DualArm) -> None:
    for make in (LAWS["adaptive"], LAWS["ar_discrete"]):
        c = make(system)
        first = run(system, c)
        after_first = c.estimates.copy()
        second = run(system, c)
        for field in ("x0", "tau", "estimates", "diagnostics"):
            np.testing.assert_array_equal(second.__getattribute__(field), first.__getattribute__(field), err_msg=field)
        # Without the reset the second run starts where the first ended, and differs.
        third = run(system, c, reset=False)
        np.testing.assert_array_equal(third.estimates[0][: after_first.size] * 0, 0)
        assert np.abs(third.estimates[0] - first.estimates[0]).max() > 0
        assert np.abs(third.tau - first.tau).max() > 1e-9
        c.reset()
        np.testing.assert_array_equal(c.estimates, make(system).estimates)


def test_simulate_resets_a_python_controller_with_a_reset_method(system: coopctl.DualArm) -> None:
    class Counting:
        def __init__(self) -> None:
            self.calls, self.resets = 0, 0

        def reset(self) -> None:
            self.resets += 1
            self.calls = 0

        def __call__(self, t: float, m: Any, r: Any) -> np.ndarray:
            self.calls += 1
            return np.zeros(10)

    c = Counting()
    run(system, c, duration=0.01)
    run(system, c, duration=0.01, reset=False)
    assert (c.resets, c.calls) == (1, 20)


def test_a_reset_that_is_not_a_method_is_named_and_a_raising_one_propagates(system: coopctl.DualArm) -> None:
    class NotCallable:
        reset = 3

        def __call__(self, t: float, m: Any, r: Any) -> np.ndarray:
            return np.zeros(10)

    with pytest.raises(TypeError, match=r"controller\.reset: expected a method .* got int"):
        run(system, NotCallable(), duration=0.01)
    # reset=False does not read it.
    assert run(system, NotCallable(), duration=0.01, reset=False).outcome == "completed"

    class BrokenProperty:
        @property
        def reset(self) -> Any:
            raise KeyError("my property")

        def __call__(self, t: float, m: Any, r: Any) -> np.ndarray:
            return np.zeros(10)

    with pytest.raises(KeyError, match="my property"):
        run(system, BrokenProperty(), duration=0.01)


def test_measurement_noise_changes_an_adaptive_laws_torques_and_its_seed_reproduces_them(system: coopctl.DualArm) -> None:
    def noisy(seed: int | None) -> coopctl.SimResult:
        noise = None if seed is None else coopctl.MeasurementNoise(position=1e-5, velocity=1e-4, seed=seed)
        return run(system, coopctl.Controller.adaptive(system), duration=0.2, measurement_noise=noise)

    clean, a, b, c = noisy(None), noisy(1), noisy(1), noisy(2)
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    assert np.abs(a.tau - clean.tau).max() > 1e-3
    assert np.abs(a.tau - c.tau).max() > 1e-3
    assert np.abs(a.estimates[-1] - clean.estimates[-1]).max() > 0


def test_a_raising_controller_is_re_raised_with_the_run_up_to_it(system: coopctl.DualArm) -> None:
    def late_bug(t: float, m: Any, r: Any) -> Any:
        if t >= 0.03:
            raise RuntimeError("my bug")
        return np.zeros(5), np.zeros(5)

    with pytest.raises(RuntimeError, match="my bug") as info:
        run(system, late_bug, duration=0.1)
    partial = info.value.result
    assert partial.outcome == "failed" and partial.failure_time == pytest.approx(0.03)
    assert "RuntimeError: my bug" in partial.error
    assert len(partial) > 0 and partial.t[-1] < 0.03 + 1e-12 and np.all(np.isfinite(partial.x0))
    assert any("t = 0.030000 s" in n for n in info.value.__notes__)
    # A wrong return is the same: the run up to it, and when.
    with pytest.raises(ValueError, match="controller return value") as info:
        run(system, lambda t, m, r: (np.zeros(5), np.zeros(4 if t > 0.02 else 5)), duration=0.05)
    assert info.value.result.failure_time == pytest.approx(0.021)


def test_an_absurd_torque_fails_the_run_where_it_is_commanded(system: coopctl.DualArm) -> None:
    """1e300 N m is finite, but no actuator gives it: the run fails at that sample, naming
    the joint, not steps later as a mass matrix or a projection that breaks."""
    def absurd(t: float, m: Any, r: Any) -> Any:
        tau = np.zeros(10)
        if t >= 0.01:
            tau[3] = 1e300
        return tau

    bad = run(system, absurd, duration=0.05)
    assert bad.outcome == "failed" and bad.failure_time == pytest.approx(0.01)
    assert "tau[3] = 1e300 N m, beyond 1e12 N m" in bad.error, bad.error
    assert run(system, lambda t, m, r: np.full(10, 1.0), duration=0.02).outcome == "completed"


class _Reentrant:
    """A stateful controller that, at its first sample, tries a second run on itself
    (as another thread would meanwhile): that run must be refused before it resets."""

    def __init__(self, system: coopctl.DualArm, target: Any = None) -> None:
        self.system, self.calls, self.second = system, 0, None
        self.target = target

    def reset(self) -> None:
        self.calls = 0

    def __call__(self, t: float, m: Any, r: Any) -> Any:
        self.calls += 1
        if self.second is None:
            try:
                self.second = run(self.system, self.target or self, duration=0.01).outcome
            except coopctl.BusyError as exc:
                self.second = f"busy: {exc}"
        return np.zeros(5), np.zeros(5)

    def method(self, t: float, m: Any, r: Any) -> Any:
        return self(t, m, r)


def test_a_stateful_python_controller_runs_one_simulation_at_a_time(system: coopctl.DualArm) -> None:
    law = _Reentrant(system)
    assert run(system, law, duration=0.05).outcome == "completed"
    assert law.second.startswith("busy: controller (a Python controller object")
    assert law.calls == 50  # the refused run did not reset() it mid-run
    bound = _Reentrant(system)
    bound.target = bound.method  # another bound method of the same instance
    assert run(system, bound.method, duration=0.02).outcome == "completed"
    assert bound.second.startswith("busy:")
    # The claim ends with the run: the object runs again, here and after a failed run.
    assert run(system, law, duration=0.02).outcome == "completed" and law.calls == 20

    # A plain function is not claimed (its state, if any, is its own).
    seen: list[str] = []

    def plain(t: float, m: Any, r: Any) -> Any:
        if not seen:
            seen.append("started")
            seen.append(run(system, plain, duration=0.01).outcome)
        return np.zeros(5), np.zeros(5)

    assert run(system, plain, duration=0.02).outcome == "completed" and seen == ["started", "completed"]


def test_gains_read_back_the_numbers_the_law_uses(system: coopctl.DualArm) -> None:
    pd = coopctl.Controller.pd(system)
    kp = pd.gains["kp"]
    # Defaults: 10 rad/s critically damped on the model's M_bar diagonal at its reference pose.
    xi = system.reference_pose[system.free_indices]
    m_diag = np.diag(system.object_model(xi, np.zeros(4)).m_bar)
    np.testing.assert_allclose(kp, 100 * m_diag, rtol=1e-12)
    np.testing.assert_allclose(pd.gains["kd"], 20 * m_diag, rtol=1e-12)
    # A number passed is the number used, and reads back as it was given.
    mine = coopctl.Controller.pd(system, kp=kp, kd=pd.gains["kd"])
    a, b = run(system, pd, duration=0.1), run(system, mine, duration=0.1)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert coopctl.Controller.pd(system, kp=100.0).gains["kp"].tolist() == [100.0] * 4
    assert "kp=[" in repr(pd)
    d = coopctl.Controller.adaptive_robust(system, preset="discrete").gains
    assert (d["kd"], d["kappa"], d["eps0"]) == (20.0, 0.5, 1e-3)
    assert set(coopctl.Controller.adaptive_robust(system, preset="sampled").gains) >= {"theta_max", "eps_min"}
    assert coopctl.Controller.adaptive(system).gains["gamma"].shape == (110,)


REBUILDS = [
    ("pd", {"gravity_compensation": False}),
    ("computed_torque", {"kp": 50.0}),
    ("robust", {"term": "high_gain"}),
    ("robust", {"weighting": "scalar"}),
    ("adaptive", {"gamma": 5.0}),
    ("adaptive_robust", {"preset": "sampled"}),
    ("adaptive_robust", {"weighting": "inertia", "gravity_feedforward": True}),
    ("adaptive_robust", {"modification": "sigma", "sigma_mod": 0.5}),
    ("adaptive_robust", {"preset": "discrete", "bias": False}),
    ("adaptive_robust", {"preset": "discrete", "kappa": 0.25}),
]


@pytest.mark.parametrize(("kind", "options"), REBUILDS, ids=[f"{k}-{'-'.join(o)}" for k, o in REBUILDS])
def test_gains_are_everything_needed_to_build_the_same_law(system: coopctl.DualArm, kind: str, options: dict[str, Any]) -> None:
    """``Controller.<kind>(system, **law.gains)`` is the same law: the numbers and the
    choices of form (term, weighting, preset, flags) all read back. Each case differs
    from its kind's default, so a choice left out of ``gains`` changes the run."""
    law = getattr(coopctl.Controller, kind)(system, **options)
    again = getattr(coopctl.Controller, kind)(system, **law.gains)
    default = getattr(coopctl.Controller, kind)(system)
    a, b, c = (run(system, x, duration=0.1) for x in (law, again, default))
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.estimates, b.estimates)
    assert np.abs(a.tau - c.tau).max() > 0
    for key, value in options.items():
        if key == "preset" and value != "discrete":
            continue  # the printed law's presets are only its numbers and choices
        assert np.all(law.gains[key] == value), (key, law.gains[key])


def test_the_squeeze_setting_reads_back_apart_from_the_gains(system: coopctl.DualArm) -> None:
    law = coopctl.Controller.robust(system)
    assert law.squeeze is None and "squeeze" not in repr(law)
    law.set_squeeze(3.0)
    assert law.squeeze == 3.0 and "squeeze=3" in repr(law)
    again = coopctl.Controller.robust(system, **law.gains)
    assert again.squeeze is None
    again.set_squeeze(law.squeeze)
    a, b = run(system, law, duration=0.1), run(system, again, duration=0.1)
    np.testing.assert_array_equal(a.tau, b.tau)
    # It is a setting that changes the torques (not only a label), and survives a pickle.
    assert np.abs(a.tau - run(system, coopctl.Controller.robust(system), duration=0.1).tau).max() > 1e-6
    import pickle

    assert pickle.loads(pickle.dumps(law)).squeeze == 3.0
    law.set_squeeze(None)
    assert law.squeeze is None
    assert coopctl.Controller.pd(system).squeeze is None


def test_a_path_out_of_reach_mid_way_raises_before_any_step(system: coopctl.DualArm) -> None:
    plant = coopctl.Plant(system, START)
    far = coopctl.Trajectory.quintic(START, [0.9, 0, 0.2, 0.15, 0, 0], 4.0, system=system)
    with pytest.raises(coopctl.UnreachableError, match=r"robot1 at t = 2\.\d+ s of the path \(x0 = \[0\.6"):
        coopctl.simulate(plant, coopctl.Controller.pd(system), far, duration=5.0)
    assert plant.state["t"] == 0.0  # not one step was taken
    with pytest.raises(coopctl.UnreachableError, match="of the path"):
        coopctl.simulate(plant, lambda t, m, r: np.zeros(10), far, duration=5.0)
    # Only the part of the path the run reaches is checked.
    assert coopctl.simulate(plant, coopctl.Controller.pd(system), far, duration=0.5).outcome == "completed"


def test_a_singular_pose_mid_path_raises_before_any_step(system: coopctl.DualArm) -> None:
    # The boundary of robot 1's reach along x (its elbow straight): found by bisection on
    # the inverse kinematics, independent of the check.
    lo, hi = 0.3, 0.9
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        try:
            system.joints([mid, 0, 0.2, 0.15, 0, 0])
            lo = mid
        except coopctl.UnreachableError:
            hi = mid
    edge = [lo, 0, 0.2, 0.15, 0, 0]
    q1, _ = system.joints(edge)
    assert abs(np.sin(q1[2])) < 1e-4  # the elbow is straight there: J loses rank
    path = coopctl.Trajectory.quintic(START, edge, 2.0, system=system)
    plant = coopctl.Plant(system, START)
    with pytest.raises(coopctl.SingularityError, match=r"robot1 at t = .* of the path"):
        coopctl.simulate(plant, coopctl.Controller.pd(system), path, duration=3.0)
    assert plant.state["t"] == 0.0


def test_joint_logs_named_columns_dict_and_a_continuing_clock(system: coopctl.DualArm) -> None:
    plant = coopctl.Plant(system, START)
    hold = coopctl.Trajectory.hold(np.array(START)[system.free_indices])
    pd = coopctl.Controller.pd(system)
    a = coopctl.simulate(plant, pd, hold, duration=0.2)
    b = coopctl.simulate(plant, pd, hold, duration=0.2)
    assert a.t0 == 0.0 and b.t0 == pytest.approx(0.2)
    assert b.t[0] == pytest.approx(a.t[-1]) and b.t[-1] == pytest.approx(0.4)
    # The joint logs are the plant's joints: the chain closes on them.
    q1, q2 = system.joints(a.x0[-1], seeds=(a.q1[-1], a.q2[-1]))
    np.testing.assert_allclose(a.q1[-1], q1, atol=1e-9)
    np.testing.assert_allclose(a.q2[-1], q2, atol=1e-9)
    np.testing.assert_allclose(b.q1[0], plant_state_q(a)[:5], atol=0)
    assert a.columns("tau")[7] == "robot2 joint 3"
    assert a.columns("xi") == ["x", "z", "roll", "pitch"]
    assert a.columns("t") == []
    with pytest.raises(ValueError, match="field"):
        a.columns("nope")
    d = a.to_dict()
    assert {len(v) for v in d.values()} == {len(a)}
    np.testing.assert_array_equal(d["tau[robot2 joint 3]"], a.tau[:, 7])
    np.testing.assert_array_equal(d["qd1[robot1 joint 2]"], a.qd1[:, 1])
    pandas = pytest.importorskip("pandas")
    df = a.to_dataframe()
    assert isinstance(df, pandas.DataFrame) and df.shape[0] == len(a)


LOG_ARRAYS = ("t", "x0", "x0_dot", "xi", "xi_d", "error_history", "q1", "q2", "qd1", "qd2", "tau", "tau_applied",
              "tau_bar", "estimates", "diagnostics", "squeeze", "violation", "kinetic", "potential")


def test_log_arrays_are_built_once_and_read_only(system: coopctl.DualArm) -> None:
    path = coopctl.Trajectory.quintic(START, [0.13, 0, 0.19, 0.2, 0.05, 0], 0.3, system=system)
    r = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.adaptive_robust(system), path, duration=0.3)
    for name in LOG_ARRAYS:
        a = getattr(r, name)
        # One array per result: a loop over rows does not copy the log at each access.
        assert getattr(r, name) is a, name
        assert not a.flags.writeable, name
        if a.size:
            with pytest.raises(ValueError, match="read-only"):
                a[0] = 0.0
    # The derived logs agree with the ones they are derived from (a second reading of the
    # same rows), and a writable copy is one .copy() away.
    np.testing.assert_array_equal(r.xi, r.x0[:, r.free_indices])
    np.testing.assert_array_equal(r.error_history, r.xi - r.xi_d)
    c = r.x0.copy()
    c[0] = 0.0
    assert r.x0[0, 0] != 0.0
    # to_dict's columns are copies, writable, and leave the result alone.
    d = r.to_dict()
    d["x0[z]"][:] = -1.0
    assert np.all(r.x0[:, 2] > 0)
    # the 1-D logs too (they were the result's own read-only arrays)
    for field in ("t", "squeeze", "violation", "kinetic", "potential"):
        assert d[field] is not getattr(r, field), field
        d[field][0] = 1e9
        assert getattr(r, field)[0] != 1e9, field
    # An unpickled result builds its own arrays, equal to the original's.
    import pickle

    r2 = pickle.loads(pickle.dumps(r))
    for name in LOG_ARRAYS:
        np.testing.assert_array_equal(getattr(r2, name), getattr(r, name))
        assert getattr(r2, name) is not getattr(r, name)


def plant_state_q(r: coopctl.SimResult) -> np.ndarray:
    return np.concatenate([r.q1[-1], r.q2[-1]])


PY_CONTROLLER = '''
import numpy as np
import coopctl

class WrappedPd:
    """A Python controller built from the scenario's (uncertain) controller model."""

    def __init__(self, system, scale=1.0):
        self.inner = coopctl.Controller.pd(system)
        self.gains = {"scale": scale}

    def __call__(self, t, m, r):
        tau1, tau2 = self.inner.compute_from(m, r, 1e-3)
        return self.gains["scale"] * tau1, self.gains["scale"] * tau2
'''


def test_a_toml_scenario_runs_a_python_controller_and_reports_its_gains(tmp_path: Any, monkeypatch: Any) -> None:
    from coopctl import cli
    from coopctl import scenario as scn

    (tmp_path / "my_laws.py").write_text(PY_CONTROLLER)
    monkeypatch.syspath_prepend(str(tmp_path))
    paper = scn.Scenario.paper()
    text = paper.to_toml().split("[[controllers]]")[0] + (
        '[[controllers]]\nkind = "pd"\n\n'
        '[[controllers]]\nkind = "python"\nlabel = "mine"\ncallable = "my_laws:WrappedPd"\n'
        "[controllers.gains]\nscale = 1.0\n"
    )
    s = scn.loads(text)
    s = scn.Scenario(**{**s.__dict__, "duration": 0.3})
    assert s.controllers[1].callable == "my_laws:WrappedPd"
    assert scn.loads(s.to_toml()) == s
    res = scn.run_scenario(s)
    builtin, mine = res.runs
    np.testing.assert_array_equal(mine.result.tau, builtin.result.tau)
    assert mine.gains == {"scale": 1.0} and set(builtin.gains) == {"kp", "kd", "gravity_compensation"}
    report = cli.write_report(res, tmp_path, [])
    text = report.read_text()
    assert "## Controller gains" in text and "| pd | kp | [" in text and "| mine | scale | 1 |" in text
    npz = np.load(cli.write_npz(res, tmp_path))
    np.testing.assert_array_equal(npz["mine/q1"], mine.result.q1)
    assert list(npz["pd/columns/tau"])[5] == "robot2 joint 1"
    np.testing.assert_array_equal(npz["pd/gains/kp"], builtin.gains["kp"])
    for bad, key in (
        ('kind = "python"\n', "callable"),
        ('kind = "python"\ncallable = "nosuchmodule_xyz:f"\n', "cannot be loaded"),
        ('kind = "pd"\ncallable = "my_laws:WrappedPd"\n', "callable"),
    ):
        with pytest.raises(scn.ScenarioError, match=key):
            broken = scn.loads(paper.to_toml().split("[[controllers]]")[0] + "[[controllers]]\n" + bad)
            scn.run_scenario(scn.Scenario(**{**broken.__dict__, "duration": 0.01}))


def test_via_points_are_passed_at_their_times_with_continuous_velocity_and_acceleration(system: coopctl.DualArm) -> None:
    mid1, mid2 = [0.14, 0, 0.18, 0.2, 0.05, 0], [0.16, 0, 0.12, 0.25, 0.12, 0]
    times = [0.0, 1.0, 2.5, 4.0]
    path = coopctl.Trajectory.via([START, mid1, mid2, END], times, system=system)
    free = system.free_indices
    for p, t in zip([START, mid1, mid2, END], times):
        np.testing.assert_allclose(path.sample(t)[0], np.asarray(p)[free], rtol=0, atol=1e-12)
    # At rest at both ends.
    for t in (0.0, 4.0):
        _, v, a = path.sample(t)
        assert np.abs(v).max() < 1e-12 and np.abs(a).max() < 1e-10
    # Continuous through the via-points: one-sided limits agree (the jumps of a
    # piecewise path would show at order 1 here, continuity at order eps).
    eps = 1e-7
    for t in times[1:-1]:
        _, v_l, a_l = path.sample(t - eps)
        _, v_r, a_r = path.sample(t + eps)
        assert np.abs(v_l - v_r).max() < 1e-6 and np.abs(a_l - a_r).max() < 1e-5
    # The rates are the derivatives of the position (central differences).
    h = 1e-5
    for t in (0.4, 1.0, 1.7, 2.5, 3.9):
        (xp, vp, _), (xm, vm, _) = path.sample(t + h), path.sample(t - h)
        _, v, a = path.sample(t)
        np.testing.assert_allclose((xp - xm) / (2 * h), v, atol=1e-8)
        np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-6)
    assert path.end_time == 4.0
    # Two points are the quintic.
    two = coopctl.Trajectory.via([START, END], [0.0, 4.0], system=system)
    q = coopctl.Trajectory.quintic(START, END, 4.0, system=system)
    for t in (0.3, 2.0, 3.1):
        for x, y in zip(two.sample(t), q.sample(t)):
            np.testing.assert_allclose(x, y, atol=1e-12)
    # And a run tracks it (the path check passes, the law follows the via-points).
    res = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.computed_torque(system), path, duration=4.5)
    assert res.outcome == "completed" and np.abs(res.metrics["max_error"]).max() < 1e-3
    with pytest.raises(coopctl.InfeasibleError, match="yaw"):
        coopctl.Trajectory.via([START, [0.15, 0, 0.1, 0.3, 0.1, 0.2]], [0, 1], system=system)
    with pytest.raises(ValueError, match="times"):
        coopctl.Trajectory.via([START, END], [1.0, 1.0], system=system)


def test_a_via_point_out_of_reach_raises_before_any_step(system: coopctl.DualArm) -> None:
    path = coopctl.Trajectory.via([START, [0.7, 0, 0.2, 0.15, 0, 0], START], [0, 2, 4], system=system)
    plant = coopctl.Plant(system, START)
    with pytest.raises(coopctl.UnreachableError, match="of the path"):
        coopctl.simulate(plant, coopctl.Controller.pd(system), path, duration=4.0)
    assert plant.state["t"] == 0.0


def test_sampled_and_callable_paths_interpolate_their_samples(system: coopctl.DualArm) -> None:
    free = system.free_indices
    a, b = np.asarray(START)[free], np.asarray(END)[free]

    def f(t: float) -> np.ndarray:
        return a + (b - a) * np.sin(0.5 * np.pi * min(t, 2.0) / 2.0) ** 2

    def f3(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        w = 0.25 * np.pi
        s, c = np.sin(w * t), np.cos(w * t)
        return a + (b - a) * s * s, (b - a) * 2 * w * s * c, (b - a) * 2 * w * w * (c * c - s * s)

    t = np.linspace(0.0, 2.0, 41)
    sampled = coopctl.Trajectory.sampled(t, np.array([f(x) for x in t]))
    for x in t[::7]:
        np.testing.assert_allclose(sampled.sample(x)[0], f(x), atol=1e-13)
    np.testing.assert_allclose(sampled.sample(1.03)[0], f(1.03), atol=1e-6)  # a spline, between samples
    hermite = coopctl.Trajectory.from_callable(f3, 2.0, dt=0.05)
    for x in (0.0, 0.35, 1.0, 1.52, 2.0):
        want = f3(x)
        got = hermite.sample(x)
        tol = [1e-9, 1e-7, 1e-4]
        for g, w_, tl in zip(got, want, tol):
            np.testing.assert_allclose(g, w_, atol=tl)
    positions_only = coopctl.Trajectory.from_callable(f, 2.0, dt=0.05)
    np.testing.assert_allclose(positions_only.sample(0.75)[0], f(0.75), atol=1e-13)
    res = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), hermite, duration=2.5)
    assert res.outcome == "completed" and res.metrics["hold_start"] == 2.0
    _, v_after, a_after = hermite.sample(2.01)  # at rest after the end
    assert not v_after.any() and not a_after.any()


def test_a_second_run_goes_on_along_the_path_as_the_readme_says(system: coopctl.DualArm) -> None:
    """Each run follows its trajectory from t = 0; the README's recipe (the rest of the
    path from the first run's end) continues a 1 s run split at 0.4 s as one run."""
    path = coopctl.Trajectory.quintic(START, END, 1.0, system=system)
    plant, law = coopctl.Plant(system, START), coopctl.Controller.pd(system)
    first = coopctl.simulate(plant, law, path, duration=0.4)
    rest = coopctl.Trajectory.from_callable(lambda t: path.sample(t + 0.4), 0.6)
    second = coopctl.simulate(plant, law, rest, duration=0.6, reset=False)
    whole = coopctl.simulate(coopctl.Plant(system, START), coopctl.Controller.pd(system), path, duration=1.0)
    assert first.outcome == second.outcome == "completed" and second.t0 == pytest.approx(0.4)
    np.testing.assert_allclose(second.xi_d[0], whole.xi_d[40], atol=1e-12)
    np.testing.assert_allclose(second.x0[-1], whole.x0[-1], atol=1e-9)


class _RaisesAt:
    """A PD law through compute_from that raises at t >= t_fail (or in reset)."""

    def __init__(self, system, t_fail=0.02, in_reset=False):
        self.pd = coopctl.Controller.pd(system)
        self.t_fail, self.in_reset = t_fail, in_reset

    def reset(self):
        if self.in_reset:
            raise RuntimeError("reset boom")

    def __call__(self, t, m, r):
        if t >= self.t_fail:
            raise RuntimeError("sample boom")
        return self.pd.compute_from(m, r, 1e-3)


def test_a_python_controller_failing_is_a_controller_error_not_a_divergence() -> None:
    # raise_if_failed of such a run raised DivergenceError, which the README keeps for
    # runs that went non-finite: a Monte Carlo counting divergences counted law bugs.
    s = coopctl.DualArm.paper()
    x0 = np.array(s.reference_pose)
    hold = coopctl.Trajectory.hold(x0[s.free_indices])
    with pytest.raises(RuntimeError, match="sample boom") as info:
        coopctl.simulate(coopctl.Plant(s, x0), _RaisesAt(s), hold, duration=0.1)
    r = info.value.result
    assert r.outcome == "failed" and abs(r.failure_time - 0.02) < 1e-12
    with pytest.raises(coopctl.ControllerError, match=r"^the controller failed at t = 0\.020000 s \(step 20\): the Python controller raised RuntimeError: sample boom"):
        r.raise_if_failed()
    assert not issubclass(coopctl.ControllerError, coopctl.DivergenceError)
    assert issubclass(coopctl.ControllerError, coopctl.CoopctlError)
    # and a pickled result keeps the kind
    import pickle

    with pytest.raises(coopctl.ControllerError):
        pickle.loads(pickle.dumps(r)).raise_if_failed()


def test_a_reset_that_raises_fails_its_run_with_the_result_attached() -> None:
    # reset() raised before any result existed: no exc.result, and a batch or
    # `coopctl run` lost every other run with it.
    s = coopctl.DualArm.paper()
    x0 = np.array(s.reference_pose)
    hold = coopctl.Trajectory.hold(x0[s.free_indices])
    with pytest.raises(RuntimeError, match="reset boom") as info:
        coopctl.simulate(coopctl.Plant(s, x0), _RaisesAt(s, in_reset=True), hold, duration=0.1)
    r = info.value.result
    assert r.outcome == "failed" and r.failure_time == 0.0 and r.steps == 0
    assert "reset() raised RuntimeError: reset boom" in r.error
    with pytest.raises(coopctl.ControllerError):
        r.raise_if_failed()
    # reset=False does not call it, and the run completes
    ok = coopctl.simulate(coopctl.Plant(s, x0), _RaisesAt(s, t_fail=1.0, in_reset=True), hold, duration=0.1, reset=False)
    assert ok.outcome == "completed"


def test_ctrl_c_inside_reset_interrupts_the_run_rather_than_failing_it() -> None:
    class Interrupted(_RaisesAt):
        def reset(self):
            raise KeyboardInterrupt

    s = coopctl.DualArm.paper()
    x0 = np.array(s.reference_pose)
    with pytest.raises(KeyboardInterrupt) as info:
        coopctl.simulate(coopctl.Plant(s, x0), Interrupted(s), coopctl.Trajectory.hold(x0[s.free_indices]), duration=0.1)
    assert info.value.result.outcome == "interrupted" and info.value.result.steps == 0
