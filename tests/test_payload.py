"""coopctl.Payload: the rigid payload's dynamics in object-pose coordinates.

Every check compares against a formulation written here in numpy from scratch (world-frame
Newton-Euler about the centre of mass, Euler-Lagrange by finite differences, the box
formula, a composite body, energy conservation), never against numbers from the code.
"""

import numpy as np
import pytest

import coopctl

G = 9.81


def rot(rpy: np.ndarray) -> np.ndarray:
    """Rz(yaw) Ry(pitch) Rx(roll), from the elementary rotations."""
    r, p, y = rpy
    rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return rz @ ry @ rx


def omega(x: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """World angular velocity: yaw rate about z, pitch rate about Rz y, roll rate about Rz Ry x."""
    _, p, y = x[3:]
    ez = np.array([0.0, 0.0, 1.0])
    ey = np.array([-np.sin(y), np.cos(y), 0.0])
    ex = np.array([np.cos(y) * np.cos(p), np.sin(y) * np.cos(p), -np.sin(p)])
    return xd[3] * ex + xd[4] * ey + xd[5] * ez


def e_matrix(x: np.ndarray) -> np.ndarray:
    return np.column_stack([omega(x, np.r_[0, 0, 0, np.eye(3)[k]]) for k in range(3)])


def random_payload(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, an offset centre of mass and a full inertia (box moments, rotated)."""
    a, b, c = rng.uniform(0.05, 0.3), rng.uniform(0.05, 0.3), rng.uniform(0.01, 0.1)
    m = rng.uniform(0.1, 2.0)
    d = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    q = rot(rng.uniform(-3, 3, 3))
    i = q @ d @ q.T
    return m, rng.uniform(-0.1, 0.1, 3), 0.5 * (i + i.T)


def random_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x = np.r_[rng.uniform(-0.5, 0.5, 3), rng.uniform(-3, 3), rng.uniform(-1.2, 1.2), rng.uniform(-3, 3)]
    return x, rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)


def newton_euler_world(m, c, i_c, x, xd, xdd) -> np.ndarray:
    r = rot(x[3:])
    w = omega(x, xd)
    h = 1e-6
    alpha = (omega(x + h * xd + 0.5 * h * h * xdd, xd + h * xdd) - omega(x - h * xd + 0.5 * h * h * xdd, xd - h * xdd)) / (2 * h)
    rc = r @ c
    a_c = xdd[:3] + np.cross(alpha, rc) + np.cross(w, np.cross(w, rc))
    force = m * (a_c - np.array([0.0, 0.0, -G]))
    i_w = r @ i_c @ r.T
    n_c = i_w @ alpha + np.cross(w, i_w @ w)
    n_o = n_c + np.cross(rc, force)
    return np.r_[force, e_matrix(x).T @ n_o]


def kinetic_world(m, c, i_c, x, xd) -> float:
    r = rot(x[3:])
    w = omega(x, xd)
    v_c = xd[:3] + np.cross(w, r @ c)
    return 0.5 * m * v_c @ v_c + 0.5 * w @ (r @ i_c @ r.T) @ w


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20260613)


def test_angular_velocity_helper_matches_rotation_rate():
    # Guards the test's own omega(): vee(Rdot R^T) by central differences.
    x = np.array([0.1, 0.2, 0.3, 0.4, -0.7, 1.9])
    xd = np.array([0.0, 0.0, 0.0, 0.3, -1.1, 0.8])
    h = 1e-6
    rdot = (rot(x[3:] + h * xd[3:]) - rot(x[3:] - h * xd[3:])) / (2 * h)
    s = rdot @ rot(x[3:]).T
    np.testing.assert_allclose([s[2, 1], s[0, 2], s[1, 0]], omega(x, xd), atol=1e-9)


def test_mass_matrix_spd_and_energies(rng):
    for _ in range(20):
        m, c, i_c = random_payload(rng)
        p = coopctl.Payload(mass=m, com=c, inertia=i_c)
        x, xd, _ = random_state(rng)
        h = p.mass_matrix(x)
        assert h.shape == (6, 6)
        np.testing.assert_allclose(h, h.T, atol=1e-14 * np.abs(h).max())
        assert np.linalg.eigvalsh(h).min() > 0
        t = kinetic_world(m, c, i_c, x, xd)
        assert abs(0.5 * xd @ h @ xd - t) < 1e-12 * (1 + t)
        assert abs(p.kinetic_energy(x, xd) - t) < 1e-12 * (1 + t)
        u = m * G * (x[2] + (rot(x[3:]) @ c)[2])
        assert abs(p.potential_energy(x) - u) < 1e-12 * (1 + abs(u))


def test_hdot_minus_2b_is_skew(rng):
    for _ in range(20):
        m, c, i_c = random_payload(rng)
        p = coopctl.Payload(mass=m, com=c, inertia=i_c)
        x, xd, _ = random_state(rng)
        h = 1e-6
        hdot = (p.mass_matrix(x + h * xd) - p.mass_matrix(x - h * xd)) / (2 * h)
        n = hdot - 2 * p.coriolis_matrix(x, xd)
        assert np.abs(n + n.T).max() < 1e-7 * (np.abs(hdot).max() + 1e-3)


def test_inverse_dynamics_equals_world_newton_euler(rng):
    for _ in range(20):
        m, c, i_c = random_payload(rng)
        p = coopctl.Payload(mass=m, com=c, inertia=i_c)
        x, xd, xdd = random_state(rng)
        q = p.inverse_dynamics(x, xd, xdd)
        ne = newton_euler_world(m, c, i_c, x, xd, xdd)
        assert np.linalg.norm(q - ne) < 1e-8 * (1 + np.linalg.norm(ne))
        mat = p.mass_matrix(x) @ xdd + p.coriolis_matrix(x, xd) @ xd + p.gravity(x)
        np.testing.assert_allclose(mat, q, rtol=1e-11, atol=1e-11)
        g0 = newton_euler_world(m, c, i_c, x, np.zeros(6), np.zeros(6))
        np.testing.assert_allclose(p.gravity(x), g0, rtol=1e-11, atol=1e-11)


def test_inverse_dynamics_equals_euler_lagrange(rng):
    for _ in range(10):
        m, c, i_c = random_payload(rng)
        p = coopctl.Payload(mass=m, com=c, inertia=i_c)
        x, xd, xdd = random_state(rng)

        def momentum(x, xd):
            # T is quadratic in xd: a unit central difference is exact.
            return np.array([(p.kinetic_energy(x, xd + e) - p.kinetic_energy(x, xd - e)) / 2 for e in np.eye(6)])

        ht = 1e-5
        dp_dt = (momentum(x + ht * xd + 0.5 * ht * ht * xdd, xd + ht * xdd) - momentum(x - ht * xd + 0.5 * ht * ht * xdd, xd - ht * xdd)) / (2 * ht)
        hq = 1e-6

        def lagrangian(x):
            return p.kinetic_energy(x, xd) - p.potential_energy(x)

        dl_dq = np.array([(lagrangian(x + hq * e) - lagrangian(x - hq * e)) / (2 * hq) for e in np.eye(6)])
        el = dp_dt - dl_dq
        q = p.inverse_dynamics(x, xd, xdd)
        assert np.linalg.norm(q - el) < 1e-6 * (1 + np.linalg.norm(el))


def test_regressor_and_linearity_in_the_parameters(rng):
    for _ in range(20):
        (m1, c1, i1), (m2, c2, i2) = random_payload(rng), random_payload(rng)
        p1 = coopctl.Payload(mass=m1, com=c1, inertia=i1)
        p2 = coopctl.Payload(mass=m2, com=c2, inertia=i2)
        x, xd, _ = random_state(rng)
        xd_r, xdd_r = rng.uniform(-2, 2, 6), rng.uniform(-5, 5, 6)
        y = p1.regressor(x, xd, xd_r, xdd_r)
        assert y.shape == (6, 10)
        s1 = p1.slotine_li(x, xd, xd_r, xdd_r)
        assert np.linalg.norm(y @ p1.parameters() - s1) < 1e-10 * (1 + np.linalg.norm(s1))
        # With xd_r = xd the Slotine-Li form is the inverse dynamics.
        np.testing.assert_allclose(p1.regressor(x, xd, xd, xdd_r) @ p1.parameters(), p1.inverse_dynamics(x, xd, xdd_r), rtol=1e-10, atol=1e-10)
        # Parameters from first principles: [m, m c, I about the origin].
        i_o = i1 + m1 * (c1 @ c1 * np.eye(3) - np.outer(c1, c1))
        expect = np.r_[m1, m1 * c1, i_o[0, 0], i_o[0, 1], i_o[0, 2], i_o[1, 1], i_o[1, 2], i_o[2, 2]]
        np.testing.assert_allclose(p1.parameters(), expect, rtol=1e-12, atol=1e-15)
        # The composite of both bodies (parallel axes about the joint centre of mass)
        # carries the sum of the two forces, and its parameters are the sum.
        m = m1 + m2
        c = (m1 * c1 + m2 * c2) / m

        def shift(mk, ck, ik):
            d = ck - c
            return ik + mk * (d @ d * np.eye(3) - np.outer(d, d))

        both = coopctl.Payload(mass=m, com=c, inertia=shift(m1, c1, i1) + shift(m2, c2, i2))
        np.testing.assert_allclose(both.parameters(), p1.parameters() + p2.parameters(), rtol=1e-12, atol=1e-14)
        s12 = both.slotine_li(x, xd, xd_r, xdd_r)
        s2 = p2.slotine_li(x, xd, xd_r, xdd_r)
        assert np.linalg.norm(s12 - s1 - s2) < 1e-12 * (1 + np.linalg.norm(s12))


def test_free_flight_conserves_energy_to_rk4_order():
    inertia = np.array([[6e-4, 4e-5, -2e-5], [4e-5, 3e-4, 3e-5], [-2e-5, 3e-5, 8e-4]])
    p = coopctl.Payload(mass=0.25, com=[0.03, -0.02, 0.01], inertia=inertia)

    def f(s):
        x, xd = s[:6], s[6:]
        xdd = np.linalg.solve(p.mass_matrix(x), -p.coriolis_matrix(x, xd) @ xd - p.gravity(x))
        return np.r_[xd, xdd]

    def energy(s):
        return p.kinetic_energy(s[:6], s[6:]) + p.potential_energy(s[:6])

    def run(dt):
        s = np.r_[0.1, 0.0, 0.3, 0.1, -0.2, 0.3, 0.2, -0.1, 1.5, 0.5, -0.4, 8.0]
        e0, drift, pitch = energy(s), 0.0, 0.0
        for _ in range(round(1.0 / dt)):
            k1 = f(s)
            k2 = f(s + dt / 2 * k1)
            k3 = f(s + dt / 2 * k2)
            k4 = f(s + dt * k3)
            s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            drift = max(drift, abs(energy(s) - e0))
            pitch = max(pitch, abs(s[4]))
        return drift, pitch

    d1, pitch = run(0.01)
    d2, _ = run(0.005)
    assert pitch < 1.2  # stayed away from the RPY singularity
    assert d1 > 1e-12
    assert 10 < d1 / d2 < 26, (d1, d2)


def test_cuboid_is_the_box_formula():
    a, b, c, m = 0.4, 0.2, 0.1, 3.0
    p = coopctl.Payload.cuboid(a, b, c, m)
    np.testing.assert_allclose(p.inertia, m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]), rtol=1e-14)
    np.testing.assert_array_equal(p.com, np.zeros(3))
    assert p.mass == m
    plate = coopctl.Payload.paper()
    assert plate.mass == 0.25
    np.testing.assert_allclose(plate.inertia, coopctl.Payload.cuboid(0.16, 0.10, 0.005, 0.25).inertia, rtol=1e-14)
    # Gravity on a plate centred at its origin: only the vertical force m g (eq. 25).
    np.testing.assert_allclose(plate.gravity([0.2, 0.0, 0.1, 0.3, -0.2, 0.0]), [0, 0, 0.25 * G, 0, 0, 0], atol=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        (dict(mass=0.0, com=[0, 0, 0], inertia=np.eye(3)), "mass"),
        (dict(mass=-1.0, com=[0, 0, 0], inertia=np.eye(3)), "mass"),
        (dict(mass=float("nan"), com=[0, 0, 0], inertia=np.eye(3)), "mass"),
        (dict(mass=1.0, com=[0, 0, 0], inertia=[[1, 0.1, 0], [0, 1, 0], [0, 0, 1]]), "inertia"),
        (dict(mass=1.0, com=[0, 0, 0], inertia=np.diag([1.0, 1.0, -0.1])), "inertia"),
        (dict(mass=1.0, com=[0, 0, 0], inertia=np.diag([1.0, 1.0, 3.0])), "inertia"),
    ],
)
def test_invalid_payload_is_refused_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        coopctl.Payload(**kwargs)


def test_bad_arguments_raise_value_errors_naming_them():
    with pytest.raises(ValueError, match="com"):
        coopctl.Payload(mass=1.0, com=[0, 0], inertia=np.eye(3))
    with pytest.raises(ValueError, match="com"):
        coopctl.Payload(mass=1.0, com=[0, np.nan, 0], inertia=np.eye(3))
    with pytest.raises(ValueError, match="inertia"):
        coopctl.Payload(mass=1.0, com=[0, 0, 0], inertia=np.eye(2))
    with pytest.raises(ValueError, match="width"):
        coopctl.Payload.cuboid(0.1, 0.0, 0.1, 1.0)
    with pytest.raises(ValueError, match="thickness"):
        coopctl.Payload.cuboid(0.1, 0.1, float("inf"), 1.0)
    p = coopctl.Payload.paper()
    with pytest.raises(ValueError, match="x0"):
        p.mass_matrix(np.zeros(5))
    with pytest.raises(ValueError, match="xd"):
        p.coriolis_matrix(np.zeros(6), [0, 0, 0, np.inf, 0, 0])
    with pytest.raises(ValueError, match="xdd"):
        p.inverse_dynamics(np.zeros(6), np.zeros(6), np.full(6, np.nan))
    with pytest.raises(ValueError, match="xdd_r"):
        p.regressor(np.zeros(6), np.zeros(6), np.zeros(6), np.zeros((6, 1)))
    with pytest.raises(TypeError, match="x0"):
        p.gravity("not an array")
