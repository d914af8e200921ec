//! Integrators of the plant's joint ODE `d/dt (q, qd) = (qd, qdd(q, qd, tau))`, with
//! `qdd` from the closed-chain evaluator ([`crate::constrained_dynamics::evaluate`])
//! under torques held constant over the step (zero-order hold). The plant projects the
//! result back onto the grasp manifold afterwards, so an integrator need not preserve
//! the constraint itself. [`Rk4`] is the default; [`SemiImplicitEuler`] is the cheap
//! first-order alternative (one evaluation a step). Each holds its own stage buffers,
//! allocated once: a step does not allocate.

use nalgebra::DVector;

use crate::closed_chain::DualArmModel;
use crate::constrained_dynamics::{evaluate, prepare_after_poses, solve, PlantData};
use crate::error::Result;

/// One fixed step of the joint ODE. `step` writes `(new_q, new_qd)` from `(q, qd)`
/// (each N) over `dt` s under `tau` (N), using `data` as the evaluator's workspace; on
/// error it leaves `q`, `qd` untouched (the plant keeps its state). `start` says what
/// `data` already holds at `(q, qd)`; a method uses it instead of evaluating again.
pub trait Integrator: Send + Sync + std::fmt::Debug {
    /// Short name ("rk4", "semi_implicit_euler").
    fn name(&self) -> &'static str;
    /// Evaluations of the dynamics per step.
    fn evaluations(&self) -> usize;
    #[allow(clippy::too_many_arguments)]
    fn step(
        &mut self,
        model: &DualArmModel,
        data: &mut PlantData,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
        dt: f64,
        start: Start,
        new_q: &mut DVector<f64>,
        new_qd: &mut DVector<f64>,
    ) -> Result<()>;
    /// A copy (plants are cloned, e.g. to branch a run).
    fn box_clone(&self) -> Box<dyn Integrator>;
}

impl Clone for Box<dyn Integrator> {
    fn clone(&self) -> Self {
        self.box_clone()
    }
}

/// What the evaluator's workspace already holds at a step's start state `(q, qd)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Start {
    /// Nothing of use: the first stage evaluates in full.
    Fresh,
    /// The configuration's part of the chain kinematics
    /// (`constrained_dynamics::chain_poses`) at `q`, left by the projection that
    /// ended the previous step: the first stage starts from them.
    Posed,
    /// The torque-independent terms ([`crate::constrained_dynamics::prepare`]), left by
    /// the controller's sample of the state: the first stage needs only [`solve`].
    Prepared,
    /// The whole evaluation under the step's torques (a log row's observation).
    Evaluated,
}

impl Start {
    /// The first evaluation of a step at `(q, qd)` under `tau`, from what `data` holds.
    pub fn complete(self, model: &DualArmModel, data: &mut PlantData, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<()> {
        match self {
            Start::Fresh => evaluate(model, data, q, qd, tau),
            Start::Posed => {
                prepare_after_poses(model, data, qd)?;
                solve(model, data, tau);
                Ok(())
            }
            Start::Prepared => {
                solve(model, data, tau);
                Ok(())
            }
            Start::Evaluated => Ok(()),
        }
    }
}

/// Why stage `s` (0-based) of a step of `dt` could not be evaluated, when its state is
/// not finite: the step overflowed it (a step far too long for the accelerations), which
/// the evaluation would report only as a singular mass matrix of NaN angles. `None` for
/// a finite stage state (the evaluation's own error stands).
#[cold]
fn stage_overflow(model: &DualArmModel, s: usize, dt: f64, q: &[f64], qd: &[f64]) -> Option<crate::Error> {
    let (what, j) = match q.iter().position(|v| !v.is_finite()) {
        Some(j) => ("angle", j),
        None => ("rate", qd.iter().position(|v| !v.is_finite())?),
    };
    let n1 = model.arms[0].dof();
    let (arm, joint) = if j < n1 { (&model.arms[0], j) } else { (&model.arms[1], j - n1) };
    // Named neither dt nor plant_step: Plant.step takes the one, simulate the other.
    Some(crate::Error::InvalidArgument {
        what: "the plant step",
        reason: format!(
            "an RK4 step of {} s overflowed the state: {} joint {}'s {what} is not finite at stage {} of 4; take a shorter step",
            crate::error::Num(dt),
            arm.name,
            joint + 1,
            s + 1
        ),
    })
}

/// The classical fourth-order Runge-Kutta method: four evaluations a step, global error
/// O(dt^4) (a passive run's energy drift falls ~16x when dt halves, plant.rs tests).
#[derive(Debug, Clone)]
pub struct Rk4 {
    /// (n) the configuration of stages 2-4.
    stage_q: DVector<f64>,
    /// (n) the stage velocities of stages 2-4 (`kq[0]` is unused: stage 1's is `qd`),
    /// which are the rates of `q` the step sums.
    kq: [DVector<f64>; 4],
    /// (n) the stage accelerations.
    kv: [DVector<f64>; 4],
}

impl Rk4 {
    /// Buffers for `n` joints.
    pub fn new(n: usize) -> Rk4 {
        let z = || DVector::zeros(n);
        Rk4 {
            stage_q: z(),
            kq: [z(), z(), z(), z()],
            kv: [z(), z(), z(), z()],
        }
    }
}

impl Integrator for Rk4 {
    fn name(&self) -> &'static str {
        "rk4"
    }

    fn evaluations(&self) -> usize {
        4
    }

    fn step(
        &mut self,
        model: &DualArmModel,
        data: &mut PlantData,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
        dt: f64,
        start: Start,
        new_q: &mut DVector<f64>,
        new_qd: &mut DVector<f64>,
    ) -> Result<()> {
        let n = q.len();
        let c = [0.0, 0.5 * dt, 0.5 * dt, dt];
        start.complete(model, data, q.as_slice(), qd.as_slice(), tau)?;
        self.kv[0].as_mut_slice().copy_from_slice(data.qdd.as_slice());
        for s in 1..4 {
            // On slices cut to n: the loops index without bounds checks. Stage 1's
            // velocity is qd itself.
            let (q, qd) = (&q.as_slice()[..n], &qd.as_slice()[..n]);
            let kv = &self.kv[s - 1].as_slice()[..n];
            let (done, rest) = self.kq.split_at_mut(s);
            let kq_prev = if s == 1 { qd } else { &done[s - 1].as_slice()[..n] };
            let (sq, sqd) = (&mut self.stage_q.as_mut_slice()[..n], &mut rest[0].as_mut_slice()[..n]);
            for r in 0..n {
                sq[r] = q[r] + c[s] * kq_prev[r];
                sqd[r] = qd[r] + c[s] * kv[r];
            }
            if let Err(e) = evaluate(model, data, self.stage_q.as_slice(), self.kq[s].as_slice(), tau) {
                return Err(stage_overflow(model, s, dt, self.stage_q.as_slice(), self.kq[s].as_slice()).unwrap_or(e));
            }
            self.kv[s].as_mut_slice().copy_from_slice(data.qdd.as_slice());
        }
        let k0 = &qd.as_slice()[..n];
        let [_, k1, k2, k3] = self.kq.each_ref().map(|k| &k.as_slice()[..n]);
        let [v0, v1, v2, v3] = self.kv.each_ref().map(|k| &k.as_slice()[..n]);
        let (nq, nqd) = (&mut new_q.as_mut_slice()[..n], &mut new_qd.as_mut_slice()[..n]);
        let (q, qd) = (&q.as_slice()[..n], &qd.as_slice()[..n]);
        for r in 0..n {
            nq[r] = q[r] + dt / 6.0 * (k0[r] + 2.0 * k1[r] + 2.0 * k2[r] + k3[r]);
            nqd[r] = qd[r] + dt / 6.0 * (v0[r] + 2.0 * v1[r] + 2.0 * v2[r] + v3[r]);
        }
        Ok(())
    }

    fn box_clone(&self) -> Box<dyn Integrator> {
        Box::new(self.clone())
    }
}

/// Semi-implicit (symplectic) Euler: `qd+ = qd + dt qdd(q, qd)`, `q+ = q + dt qd+`. One
/// evaluation a step, first order; for unconstrained mechanics it keeps energy bounded
/// (no secular drift) where explicit Euler gains it.
#[derive(Debug, Clone, Default)]
pub struct SemiImplicitEuler;

impl Integrator for SemiImplicitEuler {
    fn name(&self) -> &'static str {
        "semi_implicit_euler"
    }

    fn evaluations(&self) -> usize {
        1
    }

    fn step(
        &mut self,
        model: &DualArmModel,
        data: &mut PlantData,
        q: &DVector<f64>,
        qd: &DVector<f64>,
        tau: &[f64],
        dt: f64,
        start: Start,
        new_q: &mut DVector<f64>,
        new_qd: &mut DVector<f64>,
    ) -> Result<()> {
        start.complete(model, data, q.as_slice(), qd.as_slice(), tau)?;
        for r in 0..q.len() {
            new_qd[r] = qd[r] + dt * data.qdd[r];
            new_q[r] = q[r] + dt * new_qd[r];
        }
        Ok(())
    }

    fn box_clone(&self) -> Box<dyn Integrator> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::PAPER_INITIAL_POSE;
    use crate::plant::Plant;

    /// Joints after `t_end` s of the unactuated paper plant from a moving start.
    fn final_joints(integrator: Box<dyn Integrator>, dt: f64, t_end: f64) -> DVector<f64> {
        let model = DualArmModel::paper().unwrap();
        let mut p = Plant::new(model, &PAPER_INITIAL_POSE, &[0.05, 0.0, -0.04, 0.3, -0.2, 0.0], None)
            .unwrap()
            .with_integrator(integrator);
        let tau = vec![0.0; p.joint_count()];
        for _ in 0..(t_end / dt).round() as usize {
            p.step(&tau, dt).unwrap();
        }
        p.state.q.clone()
    }

    /// A step so long that a stage's state overflows says so, naming dt, instead of the
    /// "mass matrix not positive definite" the NaN angles would give; the state is
    /// unchanged. A long step whose stages stay finite keeps its own error (the runaway).
    #[test]
    fn a_step_that_overflows_its_stage_state_names_dt() {
        let model = DualArmModel::paper().unwrap();
        let mut p = Plant::new(model, &PAPER_INITIAL_POSE, &[0.0; 6], None).unwrap();
        let tau = vec![0.0; p.joint_count()];
        let q0 = p.state.q.clone();
        let e = p.step(&tau, 1e300).unwrap_err().to_string();
        assert!(e.contains("the plant step: an RK4 step of 1e300 s overflowed the state: robot") && e.contains("take a shorter step"), "{e}");
        assert_eq!(p.state.q, q0);
        // 10 s under gravity: finite stages, a rate beyond the runaway bound.
        let e = p.step(&tau, 10.0).unwrap_err().to_string();
        assert!(!e.contains("overflowed") && e.contains("ran away"), "{e}");
    }

    /// The orders the docs claim, measured against a fine RK4 reference: halving the
    /// step cuts the semi-implicit Euler error about 2x (first order) and the RK4 error
    /// about 16x (fourth order). Both go through the same projection and evaluator.
    #[test]
    fn each_integrator_converges_at_its_order() {
        let t_end = 0.2;
        let reference = final_joints(Box::new(Rk4::new(10)), 1.25e-4, t_end);
        let err = |i: Box<dyn Integrator>, dt: f64| (final_joints(i, dt, t_end) - &reference).norm();
        let (e1, e2) = (err(Box::new(SemiImplicitEuler), 4e-3), err(Box::new(SemiImplicitEuler), 2e-3));
        let ratio = e1 / e2;
        println!("semi-implicit Euler: {e1:.3e} -> {e2:.3e} (ratio {ratio:.2})");
        assert!(ratio > 1.7 && ratio < 2.4, "first order expected, ratio {ratio:.2}");
        let (r1, r2) = (err(Box::new(Rk4::new(10)), 1e-2), err(Box::new(Rk4::new(10)), 5e-3));
        let ratio = r1 / r2;
        println!("RK4: {r1:.3e} -> {r2:.3e} (ratio {ratio:.1})");
        assert!(ratio > 10.0 && ratio < 24.0, "fourth order expected, ratio {ratio:.1}");
        assert!(r2 < e2, "RK4 at a larger step should still beat Euler");
    }

    #[test]
    fn the_plant_reports_its_integrator_and_a_step_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut p = Plant::new(model, &PAPER_INITIAL_POSE, &[0.0; 6], None).unwrap();
        assert_eq!(p.integrator.name(), "rk4");
        assert_eq!(p.integrator.evaluations(), 4);
        let mut p2 = p.clone().with_integrator(Box::new(SemiImplicitEuler));
        assert_eq!((p2.integrator.name(), p2.integrator.evaluations()), ("semi_implicit_euler", 1));
        let tau = vec![0.1; 10];
        p.step(&tau, 1e-3).unwrap();
        p2.step(&tau, 1e-3).unwrap();
        let before = crate::alloc_counter::allocations();
        for _ in 0..3 {
            p.step(&tau, 1e-3).unwrap();
            p2.step(&tau, 1e-3).unwrap();
        }
        assert_eq!(crate::alloc_counter::allocations(), before);
        // a clone is independent: stepping it leaves the original where it was
        let t = p.state.t;
        let mut c = p.clone();
        c.step(&tau, 1e-3).unwrap();
        assert_eq!(p.state.t, t);
    }
}
