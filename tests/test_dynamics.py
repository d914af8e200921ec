"""Rigid-body dynamics of one arm (coopctl.Arm): RNEA, CRBA, the Christoffel-consistent
Coriolis matrix, forward dynamics, energies and the Slotine-Li regressor.

Truth comes from outside the recursions under test: energies recomputed in numpy from
the link frames, Euler-Lagrange by finite differences of the energies, finite
differences of M for Mdot, the parameter vector rebuilt from the link data, and an RK4
integration whose energy drift must shrink at fourth order.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np
import numpy.typing as npt
import pytest

import coopctl

F = npt.NDArray[np.float64]
G = 9.81


def robot2_base() -> F:
    """Robot 2's base: at (0.5, 0, 0), rotated by pi about z (DESIGN.md §1)."""
    t = np.eye(4)
    t[:2, :2] = [[-1.0, 0.0], [0.0, -1.0]]
    t[0, 3] = 0.5
    return t


ARMS: dict[str, Callable[[], coopctl.Arm]] = {
    "paper": coopctl.Arm.paper,
    "paper_robot2": lambda: coopctl.Arm.paper().with_base(robot2_base()),
    "puma560": coopctl.Arm.puma560,
}


@pytest.fixture(params=sorted(ARMS))
def arm(request: pytest.FixtureRequest) -> coopctl.Arm:
    return ARMS[request.param]()


def states(arm: coopctl.Arm, count: int, seed: int) -> list[tuple[F, F, F, F]]:
    rng = np.random.default_rng(seed)
    n = arm.dof
    return [
        (
            rng.uniform(-math.pi, math.pi, n),
            rng.uniform(-2.0, 2.0, n),
            rng.uniform(-2.0, 2.0, n),
            rng.uniform(-3.0, 3.0, n),
        )
        for _ in range(count)
    ]


def world_frames(arm: coopctl.Arm, q: F) -> F:
    out: F = np.einsum("ij,kjl->kil", arm.base, arm.frames(q))
    return out


def numpy_kinetic_energy(arm: coopctl.Arm, q: F, qd: F, h: float = 1e-6) -> float:
    """T = sum 1/2 m |v_c|^2 + 1/2 w^T R I_C R^T w, with the com velocity and the angular
    velocity of every link from central differences of its frame along qd."""
    fp, fm, f0 = world_frames(arm, q + h * qd), world_frames(arm, q - h * qd), world_frames(arm, q)
    t = 0.0
    for i, link in enumerate(arm.links):
        k = i + 1
        c = np.append(link.com, 1.0)
        v_c = (fp[k] @ c - fm[k] @ c)[:3] / (2 * h)
        rdot = (fp[k][:3, :3] - fm[k][:3, :3]) / (2 * h)
        r = f0[k][:3, :3]
        w_hat = rdot @ r.T
        w = np.array([w_hat[2, 1], w_hat[0, 2], w_hat[1, 0]])
        t += 0.5 * link.mass * v_c @ v_c + 0.5 * w @ (r @ link.inertia @ r.T) @ w
    return float(t)


def numpy_potential_energy(arm: coopctl.Arm, q: F) -> float:
    f = world_frames(arm, q)
    return float(sum(l.mass * G * (f[i + 1] @ np.append(l.com, 1.0))[2] for i, l in enumerate(arm.links)))


def numpy_parameters(arm: coopctl.Arm) -> F:
    """[m, m c, I_O] per link from (mass, com, I_C): I_O = I_C - m [c]x^2."""
    out = []
    for l in arm.links:
        c = l.com
        s = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
        i_o = l.inertia - l.mass * s @ s
        out.append([l.mass, *(l.mass * c), i_o[0, 0], i_o[0, 1], i_o[0, 2], i_o[1, 1], i_o[1, 2], i_o[2, 2]])
    return np.concatenate(out)


def test_energies_match_an_independent_numpy_formulation(arm: coopctl.Arm) -> None:
    for q, qd, _, _ in states(arm, 5, 1):
        t = arm.kinetic_energy(q, qd)
        assert t > 0.1
        assert t == pytest.approx(numpy_kinetic_energy(arm, q, qd), rel=1e-7)
        m = arm.mass_matrix(q)
        assert t == pytest.approx(0.5 * qd @ m @ qd, rel=1e-12)
        assert arm.potential_energy(q) == pytest.approx(numpy_potential_energy(arm, q), rel=1e-12, abs=1e-12)


def test_parameters_are_the_ten_standard_parameters_of_the_links(arm: coopctl.Arm) -> None:
    np.testing.assert_allclose(arm.parameters(), numpy_parameters(arm), rtol=1e-13, atol=1e-15)


def test_mass_matrix_is_spd_and_its_columns_are_rnea_accelerations(arm: coopctl.Arm) -> None:
    n = arm.dof
    z = np.zeros(n)
    for q, _, _, _ in states(arm, 10, 2):
        m = arm.mass_matrix(q)
        np.testing.assert_allclose(m, m.T, atol=1e-14 * np.abs(m).max())
        assert np.linalg.eigvalsh(m).min() > 0
        g = arm.gravity(q)
        np.testing.assert_allclose(arm.inverse_dynamics(q, z, z), g, atol=1e-13 * (1 + np.abs(g).max()))
        for j in range(n):
            col = arm.inverse_dynamics(q, z, np.eye(n)[j]) - g
            np.testing.assert_allclose(col, m[:, j], atol=1e-12 * np.abs(m).max())


def test_inverse_dynamics_is_m_qdd_plus_c_qd_plus_g(arm: coopctl.Arm) -> None:
    for q, qd, _, qdd in states(arm, 10, 3):
        tau = arm.inverse_dynamics(q, qd, qdd)
        split = arm.mass_matrix(q) @ qdd + arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)
        np.testing.assert_allclose(split, tau, atol=1e-12 * (1 + np.abs(tau).max()))
        np.testing.assert_allclose(arm.slotine_li(q, qd, qd, qdd), tau, atol=1e-12 * (1 + np.abs(tau).max()))


def test_mdot_minus_two_c_is_skew(arm: coopctl.Arm) -> None:
    h = 1e-6
    for q, qd, _, _ in states(arm, 10, 4):
        mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        c = arm.coriolis_matrix(q, qd)
        s = mdot - 2 * c
        assert np.abs(s + s.T).max() < 1e-7 * (1 + np.abs(mdot).max())
        assert np.abs(c @ qd).max() > 1e-3  # not vacuous


def test_euler_lagrange_from_the_energies_equals_inverse_dynamics(arm: coopctl.Arm) -> None:
    """tau = d/dt dL/dqd - dL/dq, every derivative by finite differences of the energies."""
    n = arm.dof
    eye = np.eye(n)

    def momentum(q: F, qd: F) -> F:
        # Central differences in qd are exact for any step: T is quadratic in qd.
        return np.array([(arm.kinetic_energy(q, qd + e) - arm.kinetic_energy(q, qd - e)) / 2 for e in eye])

    def lagrangian(q: F, qd: F) -> float:
        return arm.kinetic_energy(q, qd) - arm.potential_energy(q)

    for q, qd, _, qdd in states(arm, 5, 5):
        ht = 1e-4
        pdot = np.zeros(n)
        for t, w in [(2 * ht, -1.0), (ht, 8.0), (-ht, -8.0), (-2 * ht, 1.0)]:
            pdot += w * momentum(q + t * qd + 0.5 * t * t * qdd, qd + t * qdd) / (12 * ht)
        hq = 1e-5
        dldq = np.array([(lagrangian(q + hq * e, qd) - lagrangian(q - hq * e, qd)) / (2 * hq) for e in eye])
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(pdot - dldq, tau, atol=1e-6 * (1 + np.abs(tau).max()))


def test_forward_dynamics_inverts_inverse_dynamics(arm: coopctl.Arm) -> None:
    for q, qd, _, qdd in states(arm, 10, 6):
        tau = arm.inverse_dynamics(q, qd, qdd)
        np.testing.assert_allclose(arm.forward_dynamics(q, qd, tau), qdd, atol=1e-10)


def test_regressor_times_parameters_is_the_slotine_li_torque(arm: coopctl.Arm) -> None:
    rho = arm.parameters()
    n = arm.dof
    for q, qd, qd_r, qdd_r in states(arm, 10, 7):
        y = arm.regressor(q, qd, qd_r, qdd_r)
        assert y.shape == (n, 10 * n)
        want = arm.mass_matrix(q) @ qdd_r + arm.coriolis_matrix(q, qd) @ qd_r + arm.gravity(q)
        np.testing.assert_allclose(y @ rho, want, atol=1e-10)
        np.testing.assert_allclose(arm.slotine_li(q, qd, qd_r, qdd_r), want, atol=1e-10)
        np.testing.assert_allclose(
            arm.slotine_li(q, qd, qd_r, qdd_r, gravity=False), want - arm.gravity(q), atol=1e-10
        )
        # Link i moves no joint beyond it: Y is block upper triangular.
        for i in range(n):
            assert np.all(y[i + 1 :, 10 * i : 10 * i + 10] == 0.0)


def test_regressor_is_linear_in_one_links_parameters(arm: coopctl.Arm) -> None:
    n = arm.dof
    for k, (q, qd, qd_r, qdd_r) in enumerate(states(arm, n, 8)):
        links = arm.links
        old = links[k]
        links[k] = coopctl.Link(
            mass=old.mass * 1.7,
            com=old.com + [0.03, -0.02, 0.05],
            inertia=0.6 * old.inertia + np.diag([0.01, 0.02, 0.015]),
        )
        other = coopctl.Arm(dh=arm.dh, links=links, base=arm.base, name="changed")
        delta = other.parameters() - arm.parameters()
        assert np.abs(delta[10 * k : 10 * k + 10]).max() > 1e-3
        assert np.all(np.delete(delta, np.s_[10 * k : 10 * k + 10]) == 0.0)
        change = other.slotine_li(q, qd, qd_r, qdd_r) - arm.slotine_li(q, qd, qd_r, qdd_r)
        assert np.abs(change).max() > 1e-3
        np.testing.assert_allclose(arm.regressor(q, qd, qd_r, qdd_r) @ delta, change, atol=1e-10)
        # with_parameters rebuilds the changed arm from its parameters alone.
        rebuilt = arm.with_parameters(other.parameters())
        np.testing.assert_allclose(rebuilt.parameters(), other.parameters(), rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(rebuilt.links[k].com, links[k].com, atol=1e-12)
        np.testing.assert_allclose(rebuilt.links[k].inertia, links[k].inertia, atol=1e-12)


def rk4_energy_drift(arm: coopctl.Arm, q0: F, t_end: float, dt: float) -> float:
    """Largest |E(t) - E(0)| of the free arm (zero torque) integrated by RK4."""
    n = arm.dof
    tau = np.zeros(n)

    def f(x: F) -> F:
        return np.concatenate([x[n:], arm.forward_dynamics(x[:n], x[n:], tau)])

    def energy(x: F) -> float:
        return arm.kinetic_energy(x[:n], x[n:]) + arm.potential_energy(x[:n])

    x = np.concatenate([q0, np.zeros(n)])
    e0 = energy(x)
    worst = 0.0
    for _ in range(round(t_end / dt)):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(energy(x) - e0))
    return worst


@pytest.mark.parametrize("name,dt", [("paper", 0.02), ("puma560", 0.01)])
def test_free_arm_under_gravity_keeps_its_energy_to_rk4_order(name: str, dt: float) -> None:
    arm = ARMS[name]()
    q0 = np.array([0.3, 0.8, -0.6, 0.9, 0.4, -0.5])[: arm.dof]
    coarse = rk4_energy_drift(arm, q0, 2.0, dt)
    fine = rk4_energy_drift(arm, q0, 2.0, dt / 2)
    assert 0.0 < fine < 1e-3
    assert 10.0 < coarse / fine < 26.0, (coarse, fine)  # fourth order: about 2^4 = 16


@pytest.mark.parametrize(
    "method,args",
    [
        ("inverse_dynamics", ("q", "qd", "qdd")),
        ("slotine_li", ("q", "qd", "qd_r", "qdd_r")),
        ("mass_matrix", ("q",)),
        ("coriolis_matrix", ("q", "qd")),
        ("gravity", ("q",)),
        ("forward_dynamics", ("q", "qd", "tau")),
        ("kinetic_energy", ("q", "qd")),
        ("potential_energy", ("q",)),
        ("regressor", ("q", "qd", "qd_r", "qdd_r")),
    ],
)
def test_bad_shapes_and_nans_are_value_errors_naming_the_argument(method: str, args: tuple[str, ...]) -> None:
    arm = coopctl.Arm.paper()
    call = getattr(arm, method)
    good: list[object] = [np.full(5, 0.1) for _ in args]
    call(*good)
    for k, name in enumerate(args):
        for bad in (np.zeros(4), np.zeros((5, 1)), np.array([0.1, 0.2, math.nan, 0.0, 0.0])):
            argv = list(good)
            argv[k] = bad
            with pytest.raises(ValueError, match=rf"^{name}\b(?!_)"):
                call(*argv)
        argv = list(good)
        argv[k] = "not an array"
        with pytest.raises((TypeError, ValueError), match=rf"^{name}\b(?!_)"):
            call(*argv)


def test_physically_inconsistent_parameters_are_refused() -> None:
    arm = coopctl.Arm.puma560()
    rho = arm.parameters()
    arm.with_parameters(rho)
    cases = {
        "mass": (10, -1.0),  # negative mass of link 2
        "inertia": (11, rho[11] + 10.0),  # com 0.57 m away: I about the com not positive definite
    }
    for field, (index, value) in cases.items():
        bad = rho.copy()
        bad[index] = value
        with pytest.raises(ValueError, match=field):
            arm.with_parameters(bad)
    bad = rho.copy()
    bad[49] = 1.0  # link 5 (com at its origin): Izz > Ixx + Iyy
    with pytest.raises(ValueError, match="triangle"):
        arm.with_parameters(bad)
    bad = rho.copy()
    bad[49] = math.nan
    with pytest.raises(ValueError, match="rho"):
        arm.with_parameters(bad)
    with pytest.raises(ValueError, match="rho"):
        arm.with_parameters(rho[:-1])
