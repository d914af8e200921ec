"""Base parameters of an arm: the reduced regressor reproduces every torque."""

import numpy as np
import pytest

import coopctl


@pytest.mark.parametrize("arm", [coopctl.Arm.paper(), coopctl.Arm.puma560()], ids=["paper", "puma"])
def test_base_parameters_reproduce_the_torques_at_random_states(arm):
    bp = arm.base_parameters()
    ind, dep, k = bp["independent"], bp["dependent"], bp["K"]
    assert len(ind) + len(dep) == 10 * arm.dof
    rng = np.random.default_rng(4)
    for _ in range(20):
        q, qd, qdr, qddr = (rng.uniform(-2, 2, arm.dof) for _ in range(4))
        y = arm.regressor(q, qd, qdr, qddr)
        # Independent truth: the Slotine-Li torque M qdd_r + C qd_r + g from the matrices.
        tau = arm.mass_matrix(q) @ qddr + arm.coriolis_matrix(q, qd) @ qdr + arm.gravity(q)
        np.testing.assert_allclose(y[:, ind] @ bp["values"], tau, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(y[:, dep], y[:, ind] @ k, rtol=1e-7, atol=1e-9)


def test_paper_arm_has_29_base_parameters_as_the_rank_of_its_regressor():
    arm = coopctl.Arm.paper()
    rng = np.random.default_rng(0)
    w = np.vstack([arm.regressor(*(rng.uniform(-3, 3, 5) for _ in range(4))) for _ in range(80)])
    s = np.linalg.svd(w, compute_uv=False)
    rank = int(np.sum(s > 1e-9 * s[0]))
    assert len(arm.base_parameters()["independent"]) == rank == 29


def test_too_few_samples_is_a_value_error():
    with pytest.raises(ValueError, match="samples"):
        coopctl.Arm.paper().base_parameters(samples=2)
