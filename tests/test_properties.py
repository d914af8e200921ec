"""Property-based tests (hypothesis) over the whole public API (issue 9).

Every public function and method (tests/api_inventory.py) is called with any of its
arguments replaced by adversarial values; it must return finite results or raise a
documented exception (a ``coopctl.CoopctlError``, or a ``ValueError``/``TypeError``
whose message names the argument), never a ``PanicException``, never a signal. A few
properties with independent truths follow (the row count of a run, the log budget, the
ends of a trajectory). Bounded: a few hundred examples in all, seconds of run time."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import coopctl
from api_inventory import ALLOWED, X0, Call, inventory, weird_values

INVENTORY = {c.name: c for c in inventory()}

DTYPES = st.sampled_from(["float64", "float32", "int64", "uint8", "bool", "complex128", "<U2", "timedelta64[s]"])


def adversarial() -> st.SearchStrategy[object]:
    return st.one_of(
        st.floats(allow_nan=True, allow_infinity=True),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.booleans(),
        st.complex_numbers(),
        st.text(max_size=4),
        st.none(),
        hnp.arrays(dtype=DTYPES, shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=7)),
        st.integers(min_value=0, max_value=2**32).map(lambda seed: weird_values(np.random.default_rng(seed))),
    )


def check(call: Call, replace: dict[int | str, object]) -> None:
    try:
        out = call.invoke(replace)
    except ALLOWED as e:
        msg = str(e)
        assert msg, f"{call.name}: {type(e).__name__} without a message"
        if isinstance(e, TypeError) and len(replace) == 1:
            # A type error names the argument it is about.
            (slot,) = replace
            name = call.slot_name(slot)
            # pyo3's own checks of bool and sequence-of-class arguments name it in the
            # exception note ("while processing 'nearest'"), which tracebacks and the
            # CLI's one-line errors show.
            text = " ".join([msg, *getattr(e, "__notes__", [])])
            assert name in text or not name[0].isalpha(), f"{call.name}({name}=...): {msg}"
        return
    except BaseException as e:  # noqa: BLE001 - this is what the test is about
        pytest.fail(f"{call.name} with {replace!r:.200}: undocumented {type(e).__module__}.{type(e).__name__}: {e}")
    for part in out if isinstance(out, tuple) else (out,):
        if isinstance(part, np.ndarray) and part.dtype.kind == "f":
            assert np.all(np.isfinite(part)), f"{call.name} with {replace!r:.200} returned non-finite values"


@pytest.mark.parametrize("name", sorted(INVENTORY))
@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_every_public_call_returns_finite_results_or_a_documented_error(name: str, data: st.DataObject) -> None:
    call = INVENTORY[name]
    slots = call.slots()
    if not slots:
        return
    chosen = data.draw(st.lists(st.sampled_from(slots), min_size=1, max_size=min(2, len(slots)), unique=True))
    check(call, {s: data.draw(adversarial()) for s in chosen})


@settings(max_examples=25, deadline=None)
@given(
    steps=st.integers(min_value=1, max_value=60),
    log_every=st.integers(min_value=1, max_value=12),
    control_every=st.sampled_from([1, 2, 5]),
)
def test_a_run_logs_every_log_period_and_at_its_end(steps: int, log_every: int, control_every: int) -> None:
    s = coopctl.DualArm.paper()
    h = 1e-3
    hold = coopctl.Trajectory.hold(X0[s.free_indices])
    r = coopctl.simulate(
        coopctl.Plant(s, X0), coopctl.Controller.pd(s), hold,
        duration=steps * h, plant_step=h, control_period=control_every * h, log_period=log_every * h,
    )
    assert r.outcome == "completed" and r.steps == steps
    expected = [i * h for i in range(0, steps, log_every)] + [steps * h]
    np.testing.assert_allclose(r.t, expected, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(budget=st.integers(min_value=0, max_value=40_000), rows=st.integers(min_value=1, max_value=50))
@example(budget=1040, rows=1)  # exactly the two rows of a one-step run
@example(budget=1039, rows=1)
def test_the_log_budget_admits_exactly_the_runs_that_fit(budget: int, rows: int) -> None:
    s = coopctl.DualArm.paper()
    hold = coopctl.Trajectory.hold(X0[s.free_indices])
    ctl = coopctl.Controller.pd(s)
    # Row size from the logged widths, independently of the core's budget formula:
    # t, the 4 scalar series, x0, x0_dot, q, qd, xi_d, tau, tau_applied, tau_bar, estimates,
    # diagnostics.
    width = 1 + 4 + 6 + 6 + 10 + 10 + 4 + 10 + 10 + 4 + len(ctl.estimates) + len(ctl.diagnostics)
    reserved = rows + 1  # a row every log period from step 0, and the closing row: what is logged
    fits = reserved * width * 8 <= budget
    try:
        r = coopctl.simulate(coopctl.Plant(s, X0), ctl, hold, duration=rows * 1e-3, log_period=1e-3, max_log_bytes=budget)
    except ValueError as e:
        assert not fits and "max_log_bytes" in str(e)
    else:
        assert fits and len(r) == rows + 1


@settings(max_examples=40, deadline=None)
@given(
    a=hnp.arrays("float64", 4, elements=st.floats(-1, 1)),
    b=hnp.arrays("float64", 4, elements=st.floats(-1, 1)),
    duration=st.floats(1e-3, 100),
    t=st.floats(-10, 200),
)
def test_a_quintic_rests_at_its_ends_and_stays_between_them(a: np.ndarray, b: np.ndarray, duration: float, t: float) -> None:
    tr = coopctl.Trajectory.quintic(a, b, duration)
    x, xd, xdd = tr.sample(t)
    if t <= 0:
        np.testing.assert_allclose(x, a, atol=1e-12)
    elif t >= duration:
        np.testing.assert_allclose(x, b, atol=1e-12)
    if t <= 0 or t >= duration:
        np.testing.assert_allclose(xd, 0, atol=1e-12)
        np.testing.assert_allclose(xdd, 0, atol=1e-12)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    assert np.all(x >= lo - 1e-12) and np.all(x <= hi + 1e-12)


@settings(max_examples=30, deadline=None)
@given(value=st.one_of(st.floats(allow_nan=False, allow_infinity=False, min_value=-1e4, max_value=1e4), st.integers(-10**4, 10**4)))
def test_every_real_scalar_form_of_a_gain_gives_the_same_torques(value: float) -> None:
    # A Python int, a float, numpy scalars and a 0-d array of one value are one gain:
    # the same torques, or the same error.
    s = coopctl.DualArm.paper()
    plant = coopctl.Plant(s, X0 + [0.001, 0, 0.001, 0, 0, 0])
    xi, z = X0[s.free_indices], np.zeros(4)
    outs = []
    for f in (value, float(value), np.float64(value), np.float32(value) if abs(value) < 1e4 else float(value), np.array(float(value))):
        try:
            tau = coopctl.Controller.pd(s, kp=f).compute(plant, xi, z, z, 1e-3)
            outs.append(tuple(np.concatenate(tau).round(9)))
        except ValueError as e:
            outs.append(str(e))
    if float(np.float32(value)) == float(value):
        assert len(set(outs)) == 1, outs
    else:
        assert len(set(outs[:3] + outs[4:])) == 1, outs


def test_the_fuzz_script_runs_and_finds_no_death_or_undocumented_error() -> None:
    # A short run of scripts/fuzz.py (its 10^5-call run is not in CI; figures in the README).
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "fuzz.py"
    res = subprocess.run([sys.executable, str(script), "--calls", "400", "--seed", "3"], capture_output=True, text=True,
                         timeout=300, check=False)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "deaths by signal: 0" in res.stdout and "undocumented exceptions: 0" in res.stdout
    assert "400 calls" in res.stdout
