"""No Rust panic reaches Python: every public call, fed bad or extreme input, either
returns or raises one of the documented exception types (never pyo3's PanicException,
which derives from BaseException, and never a silent NaN)."""

import itertools

import numpy as np
import pytest

import coopctl

ALLOWED = (ValueError, TypeError, coopctl.CoopctlError)

BAD_VECTORS = [
    [],
    [0.0],
    np.zeros(4),
    np.zeros(7),
    np.zeros((5, 1)),
    np.full(5, np.nan),
    np.full(5, np.inf),
    np.full(5, 1e300),
    np.full(5, -1e300),
    np.full(5, 1e100),
    "abcde",
    None,
    [[0.0] * 5],
    np.zeros(5, dtype=complex),
]


def call(f, *args, **kwargs):
    """Calls f; a result must be finite, an exception must be a documented one."""
    try:
        out = f(*args, **kwargs)
    except ALLOWED:
        return None
    except BaseException as e:  # noqa: BLE001 - this is what the test is about
        pytest.fail(f"{f.__name__}{args!r:.80}: undocumented {type(e).__name__}: {e}")
    for part in out if isinstance(out, tuple) else (out,):
        if isinstance(part, np.ndarray):
            assert np.all(np.isfinite(part)), f"{f.__name__} returned non-finite values"
    return out


@pytest.fixture(scope="module")
def arm():
    return coopctl.Arm.paper()


def test_arm_methods_never_panic(arm):
    ok = np.zeros(5)
    one_arg = [arm.fk, arm.frames, arm.jacobian, arm.mass_matrix, arm.gravity, arm.potential_energy]
    two_arg = [arm.jacobian_dot_qd, arm.coriolis_matrix, arm.kinetic_energy]
    three_arg = [arm.inverse_dynamics, arm.forward_dynamics]
    for bad in BAD_VECTORS:
        for f in one_arg:
            call(f, bad)
        for f in two_arg:
            call(f, bad, ok)
            call(f, ok, bad)
        for f in three_arg:
            for args in itertools.permutations([bad, ok, ok]):
                call(f, *args)
        call(arm.regressor, bad, ok, ok, ok)
        call(arm.with_parameters, bad)


def test_extreme_but_finite_states_give_finite_results_or_errors(arm):
    for scale in (1e3, 1e8, 1e15, 1e100):
        q = np.full(5, scale)
        call(arm.fk, q)
        call(arm.inverse_dynamics, q, q, q)
        call(arm.forward_dynamics, q, q, q)


def test_ik_never_panics(arm):
    targets = [np.eye(4), np.zeros((4, 4)), np.full((4, 4), np.nan), np.eye(3), np.eye(4) * 2.0]
    far = np.eye(4)
    far[:3, 3] = [1e9, 0, 0]
    targets.append(far)
    for t in targets:
        call(arm.ik, t)
        call(arm.ik, t, nearest=True)
        call(arm.ik_numeric, t, np.zeros(5))
    call(arm.ik_numeric, np.eye(4), np.full(5, np.nan))


def test_closed_chain_calls_never_panic():
    system = coopctl.DualArm.paper()
    for bad in BAD_VECTORS + [np.full(6, np.nan), np.full(6, 1e6)]:
        call(system.joints, bad)
        call(system.object_model, bad, np.zeros(4))
        call(coopctl.Plant, system, bad)
    plant = coopctl.Plant(system, [0.12, 0, 0.2, 0.15, 0, 0])
    for bad in BAD_VECTORS:
        call(plant.step, bad, np.zeros(5), 1e-3)
        call(plant.object_acceleration, np.zeros(5), bad)
    for dt in (0.0, -1.0, np.nan, np.inf):
        call(plant.step, np.zeros(5), np.zeros(5), dt)
    # Torques far beyond anything physical: the run may stop with a DivergenceError,
    # never with a panic, and the state stays finite.
    big = np.full(5, 1e12)
    for _ in range(5):
        call(plant.step, big, -big, 1e-3)
    s = plant.state
    assert all(np.all(np.isfinite(v)) for v in s.values())


def test_values_beyond_the_working_range_are_refused_with_the_reason(arm):
    with pytest.raises(ValueError, match=r"qd: entry 0 is 1e300.*overflow"):
        arm.kinetic_energy(np.zeros(5), [1e300, 0, 0, 0, 0])


def test_complex_input_is_a_type_error_not_a_silent_cast(arm):
    with pytest.raises(TypeError, match="q: expected real numbers"):
        arm.fk(np.zeros(5, dtype=complex))
    with pytest.raises(TypeError):
        arm.fk([1j, 0, 0, 0, 0])
