"""Pickling and copying (issue 11): every model and result type survives
pickle.dumps/loads and copy.copy/deepcopy through its serialised form, and a round trip
gives bit-identical simulations (the adaptive state included)."""

import copy
import pickle

import numpy as np
import pytest

import coopctl

LOGS = ["t", "x0", "x0_dot", "xi_d", "q1", "q2", "qd1", "qd2", "tau", "tau_applied", "tau_bar",
        "estimates", "diagnostics", "squeeze", "violation", "kinetic", "potential"]


def same_bits(a, b) -> bool:
    if isinstance(a, (str, bool)) or isinstance(b, (str, bool)):  # a choice or a flag of a law
        return type(a) is type(b) and a == b
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def assert_same_results(a: coopctl.SimResult, b: coopctl.SimResult) -> None:
    for f in LOGS:
        assert same_bits(getattr(a, f), getattr(b, f)), f
    assert a.outcome == b.outcome and a.error == b.error and a.failure_time == b.failure_time
    ma, mb = a.metrics, b.metrics
    for k in ma:
        if k != "control_time":  # a wall-time measurement
            assert same_bits(ma[k], mb[k]), k


def rt(obj):
    return pickle.loads(pickle.dumps(obj))


@pytest.fixture(scope="module")
def system():
    return coopctl.DualArm.paper()


@pytest.fixture(scope="module")
def start(system):
    return np.array([0.12, 0, 0.2, 0.15, 0, 0])


def plant_at(system, start):
    return coopctl.Plant(system, start + np.array([0.005, 0, 0, 0.02, 0, 0]))


def traj(system, start):
    return coopctl.Trajectory.quintic(start, [0.15, 0, 0.1, 0.3, 0.1, 0], 0.4, system=system)


def test_models_round_trip_with_every_field(system) -> None:
    arm = coopctl.Arm.paper().with_base(np.diag([1.0, -1, -1, 1]))
    for a in (arm, rt(arm), copy.deepcopy(arm)):
        assert same_bits(a.base, arm.base) and a.name == arm.name and a.limits == arm.limits
        assert same_bits(a.mass_matrix(np.full(5, 0.3)), arm.mass_matrix(np.full(5, 0.3)))
    dh = rt(arm.dh[2])
    assert (dh.d, dh.a, dh.alpha, dh.offset) == (arm.dh[2].d, arm.dh[2].a, arm.dh[2].alpha, arm.dh[2].offset)
    link = rt(arm.links[1])
    assert link.mass == arm.links[1].mass and same_bits(link.inertia, arm.links[1].inertia)
    p = coopctl.Payload.cuboid(0.2, 0.1, 0.01, 0.7)
    assert same_bits(rt(p).mass_matrix(np.full(6, 0.1)), p.mass_matrix(np.full(6, 0.1)))
    light = coopctl.scaled_system(system, payload_mass=0.8, link_mass=0.9).with_gravity(3.0)
    back = rt(light)
    assert back.gravity == 3.0 and back.free_coordinates == light.free_coordinates
    assert same_bits(back.parameters(), light.parameters())
    assert same_bits(back.reference_pose, light.reference_pose)
    for d in (coopctl.Disturbance.paper(0.3) + coopctl.Disturbance.step([0.1] * 10, at=0.2)
              + coopctl.Disturbance.noise(0.5, 20.0, seed=7) + coopctl.Disturbance.sinusoid(1.0, 2.0, phase=0.5),
              coopctl.Disturbance.none()):
        assert rt(d) == d and copy.copy(d) == d
    n = coopctl.MeasurementNoise(1e-5, 1e-3, seed=3)
    assert rt(n) == n


def test_trajectories_sample_identically(system, start) -> None:
    t = np.linspace(0, 1, 7)
    paths = [
        traj(system, start),
        coopctl.Trajectory.hold([0.1, 0.2, 0.0, 0.1]),
        coopctl.Trajectory.via([[0, 0, 0, 0], [0.01, 0.02, 0.1, 0], [0.0, 0.01, 0.0, 0.2]], [0, 0.5, 1.0]),
        coopctl.Trajectory.sampled(t, np.c_[t, t**2, np.sin(t), np.cos(t)]),
        coopctl.Trajectory.from_callable(lambda s: (np.full(4, s), np.ones(4), np.zeros(4)), 1.0, dt=0.1),
    ]
    for p in paths:
        q = rt(p)
        assert repr(q) == repr(p) and q.end_time == p.end_time
        for s in (-0.1, 0.0, 0.13, 0.5, 0.77, 2.0):
            for a, b in zip(p.sample(s), q.sample(s)):
                assert same_bits(a, b)


CONTROLLERS = [
    ("pd", lambda s: coopctl.Controller.pd(s)),
    ("computed_torque", lambda s: coopctl.Controller.computed_torque(s)),
    ("robust", lambda s: coopctl.Controller.robust(s)),
    ("adaptive", lambda s: coopctl.Controller.adaptive(s)),
    ("ar-sampled", lambda s: coopctl.Controller.adaptive_robust(s, preset="sampled")),
    ("ar-discrete", lambda s: coopctl.Controller.adaptive_robust(s, preset="discrete")),
]


@pytest.mark.parametrize("name,make", CONTROLLERS, ids=[c[0] for c in CONTROLLERS])
def test_a_run_continues_bit_for_bit_after_pickling_plant_and_controller(system, start, name, make) -> None:
    belief = coopctl.scaled_system(system, payload_mass=0.8, link_mass=0.9)
    ctrl = make(belief)
    if name == "robust":
        ctrl.set_squeeze(2.0)
    plant = plant_at(system, start)
    path = traj(system, start)
    dist = coopctl.Disturbance.paper(0.1) + coopctl.Disturbance.noise(0.2, 50.0, seed=4)
    noise = coopctl.MeasurementNoise(1e-6, 1e-5, seed=2)
    kw = dict(duration=0.15, disturbance=dist, measurement_noise=noise)
    first = coopctl.simulate(plant, ctrl, path, **kw)
    # Checkpoint mid-way, in two ways, then continue the original and the copies alike.
    p_pickled, c_pickled = rt(plant), rt(ctrl)
    p_copy, c_copy = plant.copy(), ctrl.copy()
    assert same_bits(c_pickled.estimates, ctrl.estimates) and same_bits(c_pickled.tau_bar, ctrl.tau_bar)
    assert c_pickled.gains.keys() == ctrl.gains.keys()
    for k in ctrl.gains:
        assert same_bits(c_pickled.gains[k], ctrl.gains[k])
    assert p_pickled.t == plant.t
    rest = dict(kw, reset=False)
    a = coopctl.simulate(plant, ctrl, path, **rest)
    b = coopctl.simulate(p_pickled, c_pickled, path, **rest)
    c = coopctl.simulate(p_copy, c_copy, path, **rest)
    assert_same_results(a, b)
    assert_same_results(a, c)
    if name in ("adaptive", "ar-sampled", "ar-discrete"):
        # The state carried over is not the fresh one: a reset run differs.
        fresh = rt(c_pickled)
        fresh.reset()
        assert not same_bits(fresh.estimates, first.estimates[-1])
        d = coopctl.simulate(plant_at(system, start).copy(), rt(ctrl), path, **rest)
        assert not same_bits(d.x0, a.x0)
    # The result itself round-trips, every log and metric.
    assert_same_results(rt(a), a)
    assert rt(a).controller == a.controller and rt(a).config == a.config


def test_a_failed_result_keeps_its_failure(system, start) -> None:
    plant = plant_at(system, start)
    res = coopctl.simulate(plant, coopctl.Controller.adaptive_robust(system, preset="paper"), traj(system, start),
                           duration=3.2)
    assert res.outcome == "failed"
    back = rt(res)
    assert_same_results(back, res)
    assert back.failure_step == res.failure_step
    with pytest.raises(coopctl.DivergenceError, match="simulation stopped"):
        back.raise_if_failed()


def test_plant_copy_is_independent(system, start) -> None:
    p = plant_at(system, start)
    q = p.copy()
    p.step(np.full(5, 1.0), np.full(5, -1.0), 1e-3)
    assert p.t == 1e-3 and q.t == 0.0
    q.step(np.full(5, 1.0), np.full(5, -1.0), 1e-3)
    assert all(same_bits(p.state[k], q.state[k]) for k in p.state)
    assert same_bits(copy.deepcopy(p).state["q1"], p.state["q1"])


def test_measurement_and_reference_pickle(system, start) -> None:
    m = coopctl.Measurement.from_plant(plant_at(system, start))
    r = coopctl.Reference([0.1, 0.2, 0.3, 0.4], np.zeros(4), np.ones(4))
    for a, b in ((m, rt(m)), (r, rt(r))):
        for attr in [x for x in dir(a) if not x.startswith("_")]:
            va = getattr(a, attr)
            if not callable(va):
                assert same_bits(va, getattr(b, attr)) if isinstance(va, np.ndarray) else va == getattr(b, attr)


def test_corrupt_state_is_a_value_error() -> None:
    good = pickle.dumps(coopctl.DualArm.paper())
    restore = coopctl._core._restore
    data = coopctl.DualArm.paper().__reduce__()[1][0]
    for bad in (b"", b"junk", data[:-1], data + b"\0", b"coopctl" + data[7:20]):
        with pytest.raises(ValueError, match="state"):
            restore(bad)
    assert pickle.loads(good).free_coordinates == ["x", "z", "roll", "pitch"]


def test_a_stream_whose_numbers_were_corrupted_is_refused_not_a_nan_model() -> None:
    """Every 8-byte window of a DualArm's and a Plant's stream set to NaN in turn: each
    such stream is refused (a ValueError naming the state), or restores a model whose
    plant builds and steps to finite numbers or refuses with an error of its own. A NaN DH value used to restore, give
    NaN kinematics and hang Plant() in an SVD."""
    import struct
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent(
        """
        import math, struct, numpy as np, coopctl
        restore = coopctl._core._restore
        x0 = [0.12, 0, 0.2, 0.15, 0, 0]
        nan = struct.pack("<d", math.nan)
        for obj in (coopctl.DualArm.paper(), coopctl.Plant(coopctl.DualArm.paper(), x0)):
            data = obj.__reduce__()[1][0]
            refused = kept = 0
            for at in range(0, len(data) - 7):
                if not math.isfinite(struct.unpack("<d", data[at:at + 8])[0]) or struct.unpack("<d", data[at:at + 8])[0] == 0.0:
                    continue
                bad = data[:at] + nan + data[at + 8:]
                try:
                    o = restore(bad)
                except ValueError:
                    refused += 1
                    continue
                # Garbage that is finite (a NaN written across two numbers) may still make
                # a model a plant refuses: an error of its own, never a hang or a NaN.
                try:
                    plant = o if isinstance(o, coopctl.Plant) else coopctl.Plant(o, x0)
                    plant.step(np.zeros(5), np.zeros(5), 1e-3)
                except (ValueError, coopctl.CoopctlError):
                    continue
                assert all(np.all(np.isfinite(v)) for v in plant.state.values() if isinstance(v, np.ndarray)), at
                kept += 1
            print(type(obj).__name__, refused, kept)
        """
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    for line in res.stdout.splitlines():
        name, refused, kept = line.split()
        assert int(refused) > 100, line  # the DH rows, links, poses, gravity of each arm
