"""The per-call methods read their array arguments on a fast path (an exact float64
ndarray, a flat list or tuple of floats and ints) and everything else on the general
numpy path: every form of the same numbers must give bit-identical results, every
rejected form the same exception, and every result must be a fresh array."""

from __future__ import annotations

import math
import re
import threading

import numpy as np
import pytest

import coopctl

Q = [0.5, -0.25, 0.75, 1.5, -2.0]  # exactly representable in float32 too
QD = [1.0, 0.5, -0.5, 0.25, 2.0]
QDD = [-1.0, 0.125, 3.0, -0.75, 0.5]


class Subclass(np.ndarray):
    """An ndarray subclass: not the fast path's exact type."""


def forms(values: list[float]) -> dict[str, object]:
    """The same numbers in every accepted form."""
    a = np.array(values)
    padded = np.zeros(2 * len(values))
    padded[::2] = a
    readonly = a.copy()
    readonly.flags.writeable = False
    raw = bytearray(8 * len(values) + 1)
    misaligned = np.frombuffer(raw, dtype=np.float64, offset=1, count=len(values))
    misaligned[:] = a
    return {
        "float64 array": a,
        "misaligned array": misaligned,
        "list": list(values),
        "tuple": tuple(values),
        "list of numpy float64": [np.float64(v) for v in values],
        "float32 array": a.astype(np.float32),
        "big-endian array": a.astype(">f8"),
        "strided view": padded[::2],
        "reversed view": a[::-1].copy()[::-1],
        "read-only array": readonly,
        "column of a 2-D array": np.ascontiguousarray(np.stack([a, a], axis=1))[:, 0],
        "ndarray subclass": a.view(Subclass),
    }


def integer_forms() -> dict[str, object]:
    ints = [1, -2, 0, 3, 2]
    return {"float64": np.array(ints, dtype=float), "int list": ints, "int tuple": tuple(ints),
            "int64 array": np.array(ints), "mixed list": [1, -2.0, 0, 3.0, 2]}


METHODS = {
    "fk": lambda arm, q, qd, qdd: arm.fk(q),
    "frames": lambda arm, q, qd, qdd: arm.frames(q),
    "jacobian": lambda arm, q, qd, qdd: arm.jacobian(q),
    "jacobian_dot_qd": lambda arm, q, qd, qdd: arm.jacobian_dot_qd(q, qd),
    "inverse_dynamics": lambda arm, q, qd, qdd: arm.inverse_dynamics(q, qd, qdd),
    "slotine_li": lambda arm, q, qd, qdd: arm.slotine_li(q, qd, qd, qdd),
    "mass_matrix": lambda arm, q, qd, qdd: arm.mass_matrix(q),
    "coriolis_matrix": lambda arm, q, qd, qdd: arm.coriolis_matrix(q, qd),
    "gravity": lambda arm, q, qd, qdd: arm.gravity(q),
    "forward_dynamics": lambda arm, q, qd, qdd: arm.forward_dynamics(q, qd, qdd),
    "regressor": lambda arm, q, qd, qdd: arm.regressor(q, qd, qd, qdd),
    "kinetic_energy": lambda arm, q, qd, qdd: arm.kinetic_energy(q, qd),
    "potential_energy": lambda arm, q, qd, qdd: arm.potential_energy(q),
}


@pytest.mark.parametrize("method", sorted(METHODS))
def test_every_form_of_the_same_numbers_gives_the_same_result(method: str) -> None:
    arm = coopctl.Arm.paper()
    call = METHODS[method]
    reference = np.asarray(call(arm, np.array(Q), np.array(QD), np.array(QDD)))
    fq, fqd, fqdd = forms(Q), forms(QD), forms(QDD)
    for name in fq:
        got = np.asarray(call(arm, fq[name], fqd[name], fqdd[name]))
        np.testing.assert_array_equal(got, reference, err_msg=name)
    ints = integer_forms()
    reference = np.asarray(call(arm, ints["float64"], ints["float64"], ints["float64"]))
    for name, v in ints.items():
        np.testing.assert_array_equal(np.asarray(call(arm, v, v, v)), reference, err_msg=name)


def test_the_matrices_come_out_row_major_as_computed() -> None:
    """A transposition in the output path would pass a symmetric M: check C and J."""
    arm = coopctl.Arm.paper()
    q, qd = np.array(Q), np.array(QD)
    c = arm.coriolis_matrix(q, qd)
    assert not np.allclose(c, c.T)
    # C qd is the velocity part of RNEA.
    tau_v = arm.inverse_dynamics(q, qd, np.zeros(5)) - arm.gravity(q)
    np.testing.assert_allclose(c @ qd, tau_v, atol=1e-12)
    # J qd is the tool twist: finite differences of the tool position.
    h = 1e-7
    p = lambda qq: arm.fk(qq)[:3, 3]  # noqa: E731
    np.testing.assert_allclose(arm.jacobian(q)[:3] @ qd, (p(q + h * qd) - p(q - h * qd)) / (2 * h), atol=1e-6)
    assert arm.jacobian(q).shape == (6, 5)
    assert arm.regressor(q, qd, qd, qd).shape == (5, 50)


def test_a_pose_in_any_memory_order_is_read_row_major() -> None:
    arm = coopctl.Arm.paper()
    t = arm.fk(Q)
    for form in (t, np.asfortranarray(t), t.T.copy().T, t.tolist()):
        np.testing.assert_array_equal(arm.with_base(form).base, t)


@pytest.mark.parametrize("method", ["fk", "inverse_dynamics", "mass_matrix", "coriolis_matrix", "jacobian"])
def test_results_are_fresh_arrays(method: str) -> None:
    arm = coopctl.Arm.paper()
    call = METHODS[method]
    first = call(arm, Q, QD, QDD)
    expected = first.copy()
    assert first.dtype == np.float64 and first.flags.c_contiguous and first.flags.writeable
    first[...] = 1e9
    second = call(arm, Q, QD, QDD)
    np.testing.assert_array_equal(second, expected)
    assert not np.shares_memory(first, second)


@pytest.mark.parametrize(
    "bad, error, fragment",
    [
        ([0.0, 0.0, math.nan, 0.0, 0.0], ValueError, "q[2]"),
        ((0.0, math.inf, 0.0, 0.0, 0.0), ValueError, "q[1]"),
        (np.array([0.0, 0.0, 0.0, 0.0, -math.inf]), ValueError, "q[4]"),
        (np.array([0.0, 0.0, 0.0, 1e101, 0.0]), ValueError, "entry 3"),
        ([0.0, 0.0, 0.0, 1e101, 0.0], ValueError, "entry 3"),
        ([0.0] * 4, ValueError, "shape (5,)"),
        (np.zeros(6), ValueError, "shape (5,)"),
        (np.zeros((5, 1)), ValueError, "shape (5,)"),
        ([True] * 5, TypeError, "q[0]: expected a real number, got a bool"),
        (np.array([True] * 5), TypeError, "booleans"),
        (np.zeros(5, dtype=complex), TypeError, "complex"),
        ([0.0, 0.0, 1j, 0.0, 0.0], TypeError, "complex"),
        (["0", "0", "0", "0", "0"], TypeError, "strings"),
        (np.ma.masked_array(np.zeros(5), mask=[0, 1, 0, 0, 0]), TypeError, "masked"),
        ([[0.0] * 5], ValueError, "shape (5,)"),
        (None, TypeError, "q"),
    ],
)
def test_bad_arguments_raise_as_before(bad: object, error: type, fragment: str) -> None:
    arm = coopctl.Arm.paper()
    for call in (lambda: arm.inverse_dynamics(bad, QD, QDD), lambda: arm.mass_matrix(bad), lambda: arm.fk(bad)):
        with pytest.raises(error) as info:
            call()
        text = str(info.value)
        assert text.startswith("q"), text
        assert fragment in text, text


def test_the_second_and_third_arguments_are_named() -> None:
    arm = coopctl.Arm.paper()
    with pytest.raises(ValueError, match=r"^qd\[0\]"):
        arm.inverse_dynamics(Q, [math.nan] + QD[1:], QDD)
    with pytest.raises(ValueError, match=r"^qdd\[4\]"):
        arm.inverse_dynamics(Q, QD, QDD[:4] + [math.inf])


def test_a_bool_inside_a_list_of_numbers_is_refused_where_it_sits() -> None:
    """np.asarray([0.5, True]) is a float array: numpy would read the bool as 1.0, which
    the README's rule (a bool where a number is meant is a TypeError) forbids."""
    arm = coopctl.Arm.paper()
    for bad, at in (([0.0, 0, 0, 0, True], "q[4]"), ((0.5, np.bool_(False), 0, 0, 0), "q[1]")):
        with pytest.raises(TypeError, match=rf"^{re.escape(at)}: expected a real number, got a bool"):
            arm.fk(bad)
    s = coopctl.DualArm.paper()
    with pytest.raises(TypeError, match=r"^pose\[1\]: expected a real number, got a bool"):
        coopctl.Plant(s, [0.12, False, 0.2, 0.15, 0, 0])
    with pytest.raises(TypeError, match=r"kp\[3\]: expected a real number, got a bool"):
        coopctl.Controller.pd(s, kp=[100.0, 100.0, 100.0, True])
    # nested: a row of a (k, 4) matrix of path points
    with pytest.raises(TypeError, match=r"^xi\[1\]\[2\]: expected a real number, got a bool"):
        coopctl.Trajectory.sampled([0.0, 1.0], [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, True, 0.0]])
    # and a number is still a number, of whatever real type
    np.testing.assert_array_equal(arm.fk([1, np.float32(-0.25), 0.75, np.int64(1), -2.0]), arm.fk([1.0, -0.25, 0.75, 1.0, -2.0]))


def test_integers_beyond_int64_take_the_general_path() -> None:
    arm = coopctl.Arm.paper()
    big = [2**63, 0, 0, 0, 0]
    np.testing.assert_array_equal(arm.fk(big), arm.fk(np.array(big, dtype=float)))


def test_plant_object_acceleration_reads_every_form() -> None:
    system = coopctl.DualArm.paper()
    plant = coopctl.Plant(system, [0.12, 0, 0.2, 0.15, 0, 0])
    tau = np.array([0.5, -1.0, 2.0, 0.25, -0.5])
    reference = plant.object_acceleration(tau, -tau)
    for t1, t2 in ((tau.tolist(), (-tau).tolist()), (tuple(tau), tuple(-tau)), (tau.astype(">f8"), -tau)):
        np.testing.assert_array_equal(plant.object_acceleration(t1, t2), reference)
    with pytest.raises(ValueError, match=r"^tau2\[1\]"):
        plant.object_acceleration(tau, [0.0, math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r"^tau1"):
        plant.object_acceleration(tau[:4], tau)


def test_threads_sharing_an_arm_get_their_own_results() -> None:
    arm = coopctl.Arm.paper()
    rng = np.random.default_rng(3)
    states = [rng.uniform(-2, 2, (3, 5)) for _ in range(8)]
    expected = [arm.inverse_dynamics(*s) for s in states]
    failures: list[str] = []

    def work(i: int) -> None:
        for _ in range(300):
            if not np.array_equal(arm.inverse_dynamics(*states[i]), expected[i]):
                failures.append(f"thread {i}")
                return

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(states))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert failures == []


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda a: coopctl.Disturbance.sinusoid(a, 1.0), "amplitude"),
        (lambda a: coopctl.Disturbance.step(a, 0.5), "amplitude"),
        (lambda a: coopctl.Trajectory.hold(a), "xi"),
    ],
    ids=["Disturbance.sinusoid", "Disturbance.step", "Trajectory.hold"],
)
@pytest.mark.parametrize("bad", [np.array([1 + 2j, 0, 0, 0]), [1 + 2j, 0.0, 0.0, 0.0], np.array(1 + 1j)], ids=["array", "list", "0-d"])
def test_complex_values_are_refused_without_being_cast_first(call, name: str, bad) -> None:
    """A complex argument is a TypeError naming it, and nothing casts it to real on the
    way (numpy's ComplexWarning: the imaginary parts were read and dropped)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(TypeError, match=f"^{name}: expected") as info:
            call(bad)
    # a complex array says so; a 0-d one given for a vector is refused as not a vector
    assert "complex" in str(info.value) or (np.ndim(bad) == 0 and "1-D" in str(info.value)), str(info.value)


def test_seeds_may_be_numpy_integers_and_nothing_else() -> None:
    """What ``rng.integers`` draws is a seed; a float, a bool or an array is not."""
    for seed in (np.int64(3), np.uint32(3), 3):
        assert coopctl.MeasurementNoise(1e-5, 1e-4, seed=seed) == coopctl.MeasurementNoise(1e-5, 1e-4, seed=3)
        assert coopctl.Disturbance.noise(0.1, 5.0, seed=seed) == coopctl.Disturbance.noise(0.1, 5.0, seed=3)
    for bad in (np.float64(3.0), 3.0, True, np.array([3])):
        with pytest.raises(TypeError, match="^seed: expected an integer seed"):
            coopctl.MeasurementNoise(1e-5, 1e-4, seed=bad)
    with pytest.raises(ValueError, match=r"^seed: must be an integer in \[0, 2\*\*64\)"):
        coopctl.Disturbance.noise(0.1, 5.0, seed=np.int64(-1))


def test_a_scenario_with_a_numpy_seed_writes_and_runs() -> None:
    import dataclasses

    from coopctl import scenario as scn

    s = dataclasses.replace(scn.Scenario.paper(), duration=0.02,
                            measurement_noise=scn.MeasurementNoiseSpec(position=1e-5, velocity=1e-4, seed=np.int64(5)))
    assert scn.loads(s.to_toml()).measurement_noise.seed == 5
    assert scn.run_batch([s])[0].runs[0].result.outcome == "completed"


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: coopctl.Link(mass=-1.6, com=[0, 0, 0], inertia=np.eye(3) * 0.01), r"^Link: mass: must be positive and finite, got -1.6"),
        (lambda: coopctl.Link(mass=1.0, com=[0, 0, 0], inertia=-np.eye(3) * 0.01), r"^Link: inertia: must be positive definite"),
        (lambda: coopctl.Link(mass=1.0, com=[0, 0, 0], inertia=np.diag([0.01, 0.01, 0.05])), r"^Link: inertia: .*triangle"),
        (lambda: coopctl.Link(mass=1.0, com=[0, 0, 0], inertia=[[0.01, 0.002, 0], [0, 0.01, 0], [0, 0, 0.01]]), r"^Link: inertia: must be symmetric"),
        (lambda: coopctl.DH(d=math.nan, a=0.1, alpha=0.0), r"^DH: d: must be finite, got NaN"),
        (lambda: coopctl.DH(d=0.0, a=0.1, alpha=0.0, offset=math.inf), r"^DH: offset: must be finite, got inf"),
    ],
)
def test_links_and_dh_rows_are_checked_where_they_are_made(make, message) -> None:
    # They were accepted, and only the Arm built from them refused them.
    with pytest.raises(ValueError, match=message):
        make()


def test_a_bool_array_among_number_rows_is_refused_where_it_sits() -> None:
    xi = np.array([0.12, 0.2, 0.15, 0.0])
    flags = np.array([1, 0, 0, 1], dtype=bool)
    with pytest.raises(TypeError, match=r"^points\[1\]: expected a real number, got a bool"):
        coopctl.Trajectory.via([xi, flags], [0.0, 1.0])
    with pytest.raises(TypeError, match=r"^inertia\[1\]: expected a real number, got a bool"):
        coopctl.Link(mass=1.0, com=[0, 0, 0], inertia=[np.r_[0.01, 0, 0], np.array([0, 1, 0], bool), np.r_[0, 0, 0.01]])


def test_the_last_raw_number_arguments_refuse_bools_and_name_themselves() -> None:
    """Measurement's t, compute_from's dt, DualArm.paper's plate_mass and Measurement's
    free indices took a bool as 1.0 (or an index 1), and a string with pyo3's
    "must be real number, not str", naming no argument."""
    s = coopctl.DualArm.paper()
    x0 = [0.12, 0, 0.2, 0.15, 0, 0]
    z5 = np.zeros(5)
    m = coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], z5, z5)
    ref = coopctl.Reference(np.asarray(x0)[s.free_indices], np.zeros(4), np.zeros(4))
    pd = coopctl.Controller.pd(s)
    for bad in (True, np.bool_(False), "x"):
        with pytest.raises(TypeError, match=r"^t: expected a real number"):
            coopctl.Measurement(bad, x0, np.zeros(6), s.home[0], s.home[1], z5, z5)
        with pytest.raises(TypeError, match=r"^dt: expected a real number"):
            pd.compute_from(m, ref, bad)
        with pytest.raises(TypeError, match=r"^plate_mass: expected a real number"):
            coopctl.DualArm.paper(plate_mass=bad)
    with pytest.raises(TypeError, match=r"^free\[0\]: expected an index into x0 \(0\.\.5\), got a bool"):
        coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], z5, z5, free=[True, 2])
    # numbers still are numbers
    assert coopctl.DualArm.paper(plate_mass=np.float32(0.5)).payload.mass == 0.5
    assert coopctl.Measurement(np.int64(2), x0, np.zeros(6), s.home[0], s.home[1], z5, z5).t == 2.0
    assert coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], z5, z5, free=[0, np.int64(2), 3, 4]).free_indices == [0, 2, 3, 4]


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda s, m, r: coopctl.DualArm.paper(payload=3), r"^payload: expected a coopctl.Payload, got int"),
        (lambda s, m, r: coopctl.DualArm(arms=("paper", "paper"), payload=None, grasps=s.grasps, home=s.home,
                                         reference_pose=s.reference_pose), r"^payload: expected a coopctl.Payload, got NoneType"),
        (lambda s, m, r: coopctl.Trajectory.via([[0.12, 0.2, 0.15, 0], [0.13, 0.2, 0.15, 0]], [0.0, 1.0], system=1),
         r"^system: expected a coopctl.DualArm, got int"),
        (lambda s, m, r: coopctl.Trajectory.sampled([0.0, 1.0], [[0.12, 0.2, 0.15, 0], [0.13, 0.2, 0.15, 0]], system="paper"),
         r"^system: expected a coopctl.DualArm, got str"),
        (lambda s, m, r: coopctl.Measurement.from_plant(None), r"^plant: expected a coopctl.Plant, got NoneType"),
        (lambda s, m, r: s.object_model_at(None), r"^measurement: expected a coopctl.Measurement, got NoneType"),
        (lambda s, m, r: coopctl.Controller.pd(s).compute_from(None, r, 1e-3), r"^measurement: expected a coopctl.Measurement, got NoneType"),
        (lambda s, m, r: coopctl.Controller.pd(s).compute_from(m, m, 1e-3), r"^reference: expected a coopctl.Reference, got Measurement"),
    ],
)
def test_an_argument_of_the_wrong_class_is_named(call, message) -> None:
    # pyo3's own message ("'int' object is not an instance of 'Payload'") named the
    # argument only in a note.
    s = coopctl.DualArm.paper()
    x0 = [0.12, 0, 0.2, 0.15, 0, 0]
    m = coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], np.zeros(5), np.zeros(5))
    r = coopctl.Reference(np.asarray(x0)[s.free_indices], np.zeros(4), np.zeros(4))
    with pytest.raises(TypeError, match=message):
        call(s, m, r)


def test_numeric_ik_refuses_a_damping_or_weight_it_cannot_use() -> None:
    # damping above the stall bound (1e6) skipped every step: "did not converge in 0
    # iterations"; orientation_weight = 1e200 overflowed its square into a "rank-deficient
    # Jacobian" that was full rank.
    arm = coopctl.Arm.puma560()
    q = np.array([0.1, -0.4, 0.3, 0.2, 0.5, -0.1])
    T = arm.fk(q)
    with pytest.raises(ValueError, match=r"^damping: must be at most 1e6 m\^2, got 1e10"):
        arm.ik_numeric(T, q + 0.05, damping=1e10, max_iterations=100)
    for w in (1e200, 1e-200):
        with pytest.raises(ValueError, match=r"^orientation_weight: must be from 1e-6 to 1e6 m/rad"):
            arm.ik_numeric(T, q + 0.05, orientation_weight=w)
    # the bounds themselves are usable
    for kw in ({"damping": 1e6, "max_iterations": 5000}, {"orientation_weight": 1e6}, {"orientation_weight": 1e-6}):
        sol = arm.ik_numeric(T, q + 0.05, tolerance=1e-9, **kw)
        np.testing.assert_allclose(arm.fk(sol)[:3, 3], T[:3, 3], atol=1e-9)


def test_a_path_of_no_coordinates_is_refused_where_it_is_made() -> None:
    # Trajectory.hold([]) and a from_callable returning zeros(0) were built and refused
    # only by the run they were given to.
    with pytest.raises(ValueError, match=r"^hold position: has 0 coordinates; a path moves a system's free coordinates, 1 to 6"):
        coopctl.Trajectory.hold([])
    with pytest.raises(ValueError, match=r"has 7 coordinates"):
        coopctl.Trajectory.quintic(np.zeros(7), np.ones(7), 1.0)
    with pytest.raises(ValueError, match=r"has 0 coordinates"):
        coopctl.Trajectory.from_callable(lambda t: np.zeros(0), 1.0)
    for make in (coopctl.Trajectory.sampled, lambda t, xi: coopctl.Trajectory.via(xi, t)):
        # (rows of no columns panicked: chunk size must be non-zero)
        with pytest.raises(ValueError, match=r"rows of no coordinates; a path moves a system's free coordinates"):
            make([0.0, 1.0], [[], []])
        with pytest.raises(ValueError, match=r"rows of no coordinates"):
            make([0.0, 1.0], np.zeros((2, 0)))
        # ragged rows, the first empty: not "rows of no coordinates"
        with pytest.raises((ValueError, TypeError)) as info:
            make([0.0, 1.0], [[], [0.0, 0.0, 0.0, 0.0]])
        assert "rows of no coordinates" not in str(info.value)


def test_from_callable_says_which_two_returns_it_takes_and_when_f_raised() -> None:
    with pytest.raises(ValueError, match=r"^f\(t\) at t = 0: expected xi, a \(k,\) array of the free coordinates, or a tuple \(xi, xi_dot, xi_ddot\)"):
        coopctl.Trajectory.from_callable(lambda t: (np.zeros(4), np.zeros(4)), 1.0)
    with pytest.raises(ValueError, match=r"^f\(t\) at t = 0: expected xi"):
        coopctl.Trajectory.from_callable(lambda t: np.zeros((2, 4)), 1.0)

    with pytest.raises(ZeroDivisionError) as info:
        coopctl.Trajectory.from_callable(lambda t: np.full(4, 1.0 / (0.5 - t)) if t != 0.5 else 1 / 0, 1.0)
    assert any("raised by f at t = 0.5 s" in n for n in info.value.__notes__)


def test_dh_angles_beyond_a_million_radians_are_refused() -> None:
    for field in ("alpha", "offset"):
        kw = {"d": 0.1, "a": 0.2, "alpha": 0.0, "offset": 0.0, field: 1e300}
        with pytest.raises(ValueError, match=rf"{field}.*1e300 rad is beyond 1e6 rad"):
            coopctl.DH(**kw)
    assert coopctl.DH(d=0.1, a=0.2, alpha=-3.0, offset=7.0).offset == 7.0


def test_a_static_or_python_laws_estimates_have_a_row_per_log_row() -> None:
    # (0, 0) for a static or Python law, against (rows, 0) for its diagnostics.
    s = coopctl.DualArm.paper()
    x0 = [0.12, 0, 0.2, 0.15, 0, 0]
    hold = coopctl.Trajectory.hold(np.asarray(x0)[s.free_indices])
    for law in (coopctl.Controller.pd(s), lambda t, m, r: (np.zeros(5), np.zeros(5))):
        r = coopctl.simulate(coopctl.Plant(s, x0), law, hold, duration=0.1)
        assert r.estimates.shape == (len(r), 0) == r.diagnostics.shape


def test_compute_from_refuses_a_measurement_of_other_free_coordinates() -> None:
    # It used its own model's free indices whatever the measurement said (object_model_at
    # refused the same measurement).
    s = coopctl.DualArm.paper()
    x0 = [0.12, 0, 0.2, 0.15, 0, 0]
    z5 = np.zeros(5)
    ref = coopctl.Reference(np.asarray(x0)[s.free_indices], np.zeros(4), np.zeros(4))
    pd = coopctl.Controller.pd(s)
    for free in ([0, 1, 2, 3], [0, 2, 3, 5]):
        m = coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], z5, z5, free=free)
        with pytest.raises(ValueError, match=r"^measurement: expected robot 1 with 5 joints and the free indices \[0, 2, 3, 4\]"):
            pd.compute_from(m, ref, 1e-3)
        with pytest.raises(ValueError, match=r"^measurement: "):
            s.object_model_at(m)
    m = coopctl.Measurement(0.0, x0, np.zeros(6), s.home[0], s.home[1], z5, z5, free=[0, 2, 3, 4])
    tau1, tau2 = pd.compute_from(m, ref, 1e-3)
    assert np.all(np.isfinite(tau1)) and np.all(np.isfinite(tau2))
