//! The exact plant: the state of both arms and the plate, advanced by an integrator
//! (fixed-step RK4 by default, `integrator.rs`) over the closed-chain evaluator
//! (`constrained_dynamics.rs`), and kept on the constraint manifold (DESIGN.md §4):
//! after every step the state is projected back (Newton on the grasp-2 pose error, then
//! the velocity constraint), so the grasp error stays at round-off level. The queries
//! (object state, energy, violation, grasp wrenches) read the evaluator's workspace.

use nalgebra::{DVector, Matrix6xX, Vector6};

use crate::closed_chain::DualArmModel;
use crate::dynamics;
use crate::error::{check_finite, check_vector, Error, Result};
use crate::integrator::{Integrator, Rk4, Start};
use crate::kinematics::{self, ArmData};

// The evaluator's types and functions, where the plant's users have always found them.
pub(crate) use crate::constrained_dynamics::{chain_kinematics, grasp_error, plate_world_inertia, prepare_after_poses, Terms};
pub use crate::constrained_dynamics::{
    evaluate, grasp_wrenches, internal_wrench, kinematics_at, object_acceleration, object_coordinates, prepare, solve, PlantData,
};
use crate::spatial::Force;

/// Tolerances of the manifold projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantOptions {
    /// Grasp pose error (m and rad) the position projection iterates down to. 1e-13: a
    /// few ulps of the 0.5 m workspace, far below the 1e-9 the plant promises. For joints
    /// wound beyond half a turn an error up to `max|q| / pi` times it that Newton no
    /// longer halves (their angles' own roundoff) is accepted too.
    pub projection_tolerance: f64,
    /// Newton iterations allowed per projection; 2-3 are used in practice.
    pub projection_iterations: usize,
}

impl Default for PlantOptions {
    fn default() -> Self {
        PlantOptions {
            projection_tolerance: 1e-13,
            projection_iterations: 10,
        }
    }
}

/// The plant's state.
#[derive(Debug, Clone, PartialEq)]
pub struct PlantState {
    /// s
    pub t: f64,
    /// (N) joints of both arms, rad.
    pub q: DVector<f64>,
    /// (N) joint rates, rad/s.
    pub qd: DVector<f64>,
}

/// What a log row asks of the plant at its state under the applied torques, from one
/// evaluation ([`Plant::observe`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Squeeze force along the grasp line, N (positive: the arms press the plate).
    pub squeeze: f64,
    /// Grasp pose error (max of m and rad) and grasp velocity error `|Phi qd|`.
    pub violation: f64,
    pub velocity_violation: f64,
    /// Kinetic and potential energy of the whole system, J.
    pub kinetic: f64,
    pub potential: f64,
}

/// The plant: model, options, state and workspaces (RK4 stages preallocated).
#[derive(Debug, Clone)]
pub struct Plant {
    pub model: DualArmModel,
    pub options: PlantOptions,
    pub state: PlantState,
    pub steps: usize,
    pub data: PlantData,
    /// (N) torques of the last step (zero-order hold), for `grasp_wrenches`.
    pub last_tau: DVector<f64>,
    /// The step method ([`Rk4`] unless [`Plant::with_integrator`] chose another).
    pub integrator: Box<dyn Integrator>,
    /// What `data` holds at the state `(ready_q, ready_qd)` (and, when
    /// [`Start::Evaluated`], under `ready_tau`): a step from that state starts from it.
    ready: Start,
    ready_q: DVector<f64>,
    ready_qd: DVector<f64>,
    ready_tau: DVector<f64>,
    new_q: DVector<f64>,
    new_qd: DVector<f64>,
    proj: DVector<f64>,
}

impl Plant {
    /// A plant at the object pose `x0` (feasible) with object velocity `x0_dot` (in the
    /// feasible directions). Joints on the branch nearest `seeds` (or the model's home).
    pub fn new(model: DualArmModel, x0: &[f64], x0_dot: &[f64], seeds: Option<[&[f64]; 2]>) -> Result<Plant> {
        check_vector("pose", x0, 6)?;
        check_vector("velocity", x0_dot, 6)?;
        let x0v = Vector6::from_row_slice(x0);
        let xdv = Vector6::from_row_slice(x0_dot);
        let joints = model.joints(&x0v, seeds)?;
        let n1 = model.arms[0].dof();
        let n = model.joint_count();
        let mut q = DVector::zeros(n);
        q.as_mut_slice()[..n1].copy_from_slice(&joints[0]);
        q.as_mut_slice()[n1..].copy_from_slice(&joints[1]);
        // Joint rates: each arm follows its tool twist R_0i x0_dot exactly (least squares
        // on J; a residual means the velocity is not feasible).
        let mut qd = DVector::zeros(n);
        let po = crate::closed_chain::object_pose(&x0v);
        for i in 0..2 {
            let arm = &model.arms[i];
            let mut ad = ArmData::new(arm);
            kinematics::forward_kinematics(arm, &mut ad, &joints[i]);
            kinematics::jacobian(arm, &mut ad);
            let mut jw = Matrix6xX::zeros(arm.dof());
            ad.world_jacobian(arm, &mut jw);
            let r = po.rot * model.grasps[i].pos;
            let twist = crate::closed_chain::rate_map(&x0v, &r) * xdv;
            // nalgebra's SVD may never return on a NaN: refuse a non-finite Jacobian first.
            if jw.iter().any(|v| !v.is_finite()) {
                return Err(Error::Singular {
                    during: "plant initial state",
                    detail: format!("{}'s Jacobian at its initial joints is not finite", arm.name),
                });
            }
            let sv = jw.singular_values();
            let (smin, smax) = (sv.min(), sv.max());
            if !(smin > 1e-8 * smax) {
                return Err(Error::Singular {
                    during: "plant initial state",
                    detail: format!(
                        "{} is at a singular configuration (Jacobian singular values {smin:.3e} of {smax:.3e}); the closed chain cannot be driven from there",
                        arm.name
                    ),
                });
            }
            let jtj = jw.transpose() * &jw;
            let jt_t = jw.transpose() * twist;
            let sol = jtj.cholesky().ok_or_else(|| Error::Singular {
                during: "initial joint rates",
                detail: format!("{} is at a singular configuration", arm.name),
            })?;
            let qdi = sol.solve(&jt_t);
            let resid = (&jw * &qdi - twist).norm();
            if resid > 1e-9 * (1.0 + twist.norm()) {
                return Err(Error::Infeasible {
                    what: "object velocity",
                    detail: format!(
                        "{} cannot follow it (tool twist residual {resid:.3e}); feasible directions are the free coordinates ({}){}",
                        arm.name,
                        model.free.names().join(", "),
                        if model.free.dependent_move {
                            // Zeros in the dependent slots are not feasible for such a pair.
                            " and the dependent rates follow from them: for free rates xi_dot, x0_dot is system.object_model(xi, xi_dot).velocity[-6:]"
                        } else {
                            ""
                        }
                    ),
                });
            }
            let off = if i == 0 { 0 } else { n1 };
            qd.as_mut_slice()[off..off + arm.dof()].copy_from_slice(qdi.as_slice());
        }
        let data = PlantData::new(&model);
        let z = || DVector::zeros(n);
        let mut plant = Plant {
            options: PlantOptions::default(),
            state: PlantState { t: 0.0, q, qd },
            steps: 0,
            data,
            last_tau: z(),
            integrator: Box::new(Rk4::new(n)),
            ready: Start::Fresh,
            ready_q: z(),
            ready_qd: z(),
            ready_tau: z(),
            new_q: z(),
            new_qd: z(),
            proj: z(),
            model,
        };
        let (e, _) = plant.constraint_violation();
        if e > 1e-9 {
            return Err(Error::Infeasible {
                what: "object pose",
                detail: format!("the grasps cannot both hold it (error {e:.3e})"),
            });
        }
        Ok(plant)
    }

    /// The same plant stepping with `integrator` (e.g. [`crate::integrator::SemiImplicitEuler`]).
    pub fn with_integrator(mut self, integrator: Box<dyn Integrator>) -> Plant {
        self.integrator = integrator;
        self
    }

    /// Number of joints N.
    pub fn joint_count(&self) -> usize {
        self.model.joint_count()
    }

    /// One step of `dt` under constant torques `tau` (N) by the plant's integrator (RK4
    /// by default), then the projection onto the manifold. On error the state is unchanged.
    pub fn step(&mut self, tau: &[f64], dt: f64) -> Result<()> {
        let n = self.joint_count();
        check_vector("tau", tau, n)?;
        if let Some(j) = beyond_max_torque(tau) {
            return Err(Error::InvalidArgument {
                what: "tau",
                reason: format!(
                    "joint torque {j} (robot 1's joints first) is {:e} N m, beyond {MAX_TORQUE:e} N m: no actuator gives it, and the dynamics lose their precision there",
                    tau[j]
                ),
            });
        }
        if !(dt.is_finite() && dt > 0.0) {
            return Err(Error::InvalidArgument {
                what: "dt",
                reason: format!("must be a positive finite time step in s, got {dt}"),
            });
        }
        // What the controller's sample or a log row's observation left at exactly this
        // state is the start of the step's first evaluation, so it is used, not repeated.
        let start = match self.ready_at_state() {
            Start::Evaluated if self.ready_tau.as_slice() == tau => Start::Evaluated,
            Start::Evaluated | Start::Prepared => Start::Prepared,
            Start::Fresh => Start::Fresh,
            Start::Posed => Start::Posed,
        };
        self.ready = Start::Fresh;
        let model = &self.model;
        let data = &mut self.data;
        let (t, steps) = (self.state.t, self.steps);
        self.integrator
            .step(model, data, &self.state.q, &self.state.qd, tau, dt, start, &mut self.new_q, &mut self.new_qd)
            .map_err(|e| Error::Diverged {
                t,
                step: steps,
                detail: e.to_string(),
            })?;
        project(model, data, &self.options, &mut self.new_q, &mut self.new_qd, &mut self.proj).map_err(|e| Error::Diverged {
            t,
            step: steps,
            // Far off the manifold is what a step too long for the motion leaves.
            detail: format!("{e}, after an RK4 step of {} s", crate::error::Num(dt)),
        })?;
        // One pass over the rates: `!(|v| <= max)` also catches NaN and infinities.
        let runaway = self.new_qd.iter().position(|v| !(v.abs() <= MAX_JOINT_RATE));
        if check_finite("state", self.new_q.as_slice()).is_err() || runaway.is_some_and(|j| !self.new_qd[j].is_finite()) {
            return Err(Error::Diverged {
                t,
                step: steps,
                detail: "the state became non-finite".into(),
            });
        }
        if let Some(j) = runaway {
            return Err(Error::Diverged {
                t,
                step: steps,
                detail: format!(
                    "joint {j}'s rate reached {} rad/s, beyond {MAX_JOINT_RATE:e} rad/s: the state ran away (the torques were {} N m at most)",
                    crate::error::Num(self.new_qd[j]),
                    crate::error::Num(tau.iter().fold(0.0_f64, |m, v| m.max(v.abs())))
                ),
            });
        }
        self.state.q.as_mut_slice().copy_from_slice(self.new_q.as_slice());
        self.state.qd.as_mut_slice().copy_from_slice(self.new_qd.as_slice());
        self.state.t += dt;
        self.steps += 1;
        self.last_tau.copy_from_slice(tau);
        // The projection's last pass was at the new configuration: the next sample or
        // step starts from its poses instead of recomputing them.
        self.mark_ready(Start::Posed);
        Ok(())
    }

    /// Evaluates the dynamics at the current state under `tau` (fills `self.data`), in
    /// full: a query's cost does not depend on what was asked before it.
    pub fn evaluate(&mut self, tau: &[f64]) -> Result<()> {
        check_vector("tau", tau, self.joint_count())?;
        self.ready = Start::Fresh;
        evaluate(&self.model, &mut self.data, self.state.q.as_slice(), self.state.qd.as_slice(), tau)?;
        self.mark_ready(Start::Evaluated);
        self.ready_tau.copy_from_slice(tau);
        Ok(())
    }

    /// [`Plant::evaluate`], from the controller's preparation at this state when there
    /// is one ([`Plant::sample_object_state`]): only the torque-dependent rest is solved.
    fn evaluate_reusing(&mut self, tau: &[f64]) -> Result<()> {
        check_vector("tau", tau, self.joint_count())?;
        match self.ready_at_state() {
            Start::Fresh => {
                self.ready = Start::Fresh;
                evaluate(&self.model, &mut self.data, self.state.q.as_slice(), self.state.qd.as_slice(), tau)?;
            }
            Start::Posed => {
                self.ready = Start::Fresh;
                prepare_after_poses(&self.model, &mut self.data, self.state.qd.as_slice())?;
                solve(&self.model, &mut self.data, tau);
            }
            Start::Prepared | Start::Evaluated => solve(&self.model, &mut self.data, tau),
        }
        self.mark_ready(Start::Evaluated);
        self.ready_tau.copy_from_slice(tau);
        Ok(())
    }

    /// What `data` holds at the current state ([`Start::Fresh`] if it is of another).
    fn ready_at_state(&self) -> Start {
        if self.ready != Start::Fresh && self.ready_q.as_slice() == self.state.q.as_slice() && self.ready_qd.as_slice() == self.state.qd.as_slice() {
            self.ready
        } else {
            Start::Fresh
        }
    }

    /// A query about to overwrite the chain kinematics in `data` by their own recursions
    /// ([`kinematics_at`]), which round differently from [`prepare`]'s: what `data` held
    /// for the next step no longer counts, so that a step's result does not depend on the
    /// questions asked before it (a checkpointed plant continues bit for bit).
    fn kinematics_query(&mut self) {
        self.ready = Start::Fresh;
    }

    fn mark_ready(&mut self, what: Start) {
        self.ready = what;
        self.ready_q.as_mut_slice().copy_from_slice(self.state.q.as_slice());
        self.ready_qd.as_mut_slice().copy_from_slice(self.state.qd.as_slice());
    }

    /// Everything a log row reports at the current state under the applied torques `tau`
    /// (N), from one evaluation: the squeeze (from the grasp wrenches), the grasp errors
    /// and the energies, equal to [`internal_wrench`], [`Plant::constraint_violation`]
    /// and [`Plant::energy`] asked one by one. A [`Plant::step`] that follows at the same
    /// state and torques starts from this evaluation instead of repeating it.
    pub fn observe(&mut self, tau: &[f64]) -> Result<Observation> {
        self.evaluate_reusing(tau)?;
        let model = &self.model;
        let data = &self.data;
        let f = grasp_wrenches(model, data);
        let (squeeze, _) = internal_wrench(data, &f);
        let (violation, velocity_violation) = self.violation_from_data();
        let (mut kinetic, mut potential) = (0.0, 0.0);
        let n1 = model.arms[0].dof();
        let (qd1, qd2) = self.state.qd.as_slice().split_at(n1);
        for (i, qd) in [qd1, qd2].into_iter().enumerate() {
            // 1/2 qd^T M qd from the factor of M the evaluation left in place (a tenth of
            // a pass over the links' twists, which the query `energy` runs and the tests
            // compare against).
            kinetic += crate::linalg::half_quadratic_from_factor(data.arm[i].mass_matrix.as_slice(), qd.len(), qd);
            potential += dynamics::potential_after_frames(&model.arms[i], &data.arm[i]);
        }
        // Robot 1's last link carries the plate (data.link_inertia), so its mass matrix
        // and the kinetic energy above include the plate's; its potential energy is not
        // in the arm's.
        let ip = plate_world_inertia(model, &data.object);
        potential += model.gravity() * (ip.mass * data.object.pos.z + ip.h.z);
        Ok(Observation { squeeze, violation, velocity_violation, kinetic, potential })
    }

    /// The object state a controller samples before it chooses the torques of the next
    /// step: [`Plant::object_state`], from [`prepare`] at the state, which the step that
    /// follows then needs only to [`solve`] (one evaluation a step fewer in a closed loop).
    pub fn sample_object_state(&mut self) -> Result<(Vector6<f64>, Vector6<f64>)> {
        let ready = self.ready_at_state();
        if matches!(ready, Start::Fresh | Start::Posed) {
            self.ready = Start::Fresh;
            // Reported as the step would have: the chain cannot be driven from here.
            let (t, step) = (self.state.t, self.steps);
            let (q, qd) = (self.state.q.as_slice(), self.state.qd.as_slice());
            match ready {
                Start::Posed => prepare_after_poses(&self.model, &mut self.data, qd),
                _ => prepare(&self.model, &mut self.data, q, qd),
            }
            .map_err(|e| Error::Diverged { t, step, detail: e.to_string() })?;
            self.mark_ready(Start::Prepared);
        }
        object_coordinates(&self.data)
    }

    /// Grasp pose and velocity errors from the chain kinematics in `data` at the state.
    fn violation_from_data(&self) -> (f64, f64) {
        let e = grasp_error(&self.model, &self.data);
        let pos = e.fixed_rows::<3>(0).norm().max(e.fixed_rows::<3>(3).norm());
        // |Phi qd| over Phi's contiguous columns.
        let mut pq = [0.0f64; 6];
        for (col, v) in self.data.phi.as_slice().chunks_exact(6).zip(self.state.qd.as_slice()) {
            for r in 0..6 {
                pq[r] += col[r] * v;
            }
        }
        (pos, pq.iter().fold(0.0, |m, x| m.max(x.abs())))
    }

    /// Object pose `x0` and velocity `x0_dot` at the current state.
    pub fn object_state(&mut self) -> Result<(Vector6<f64>, Vector6<f64>)> {
        self.kinematics_query();
        kinematics_at(&self.model, &mut self.data, self.state.q.as_slice(), self.state.qd.as_slice());
        object_coordinates(&self.data)
    }

    /// Total kinetic and potential energy (J) at the current state, computed from each
    /// body's own twist (independent of the mass matrices the integrator uses).
    pub fn energy(&mut self) -> (f64, f64) {
        self.kinematics_query();
        let n1 = self.model.arms[0].dof();
        let (q1, q2) = self.state.q.as_slice().split_at(n1);
        let (qd1, qd2) = self.state.qd.as_slice().split_at(n1);
        let mut kinetic = 0.0;
        let mut potential = 0.0;
        for (i, (qi, qdi)) in [(q1, qd1), (q2, qd2)].into_iter().enumerate() {
            let arm = &self.model.arms[i];
            kinetic += dynamics::kinetic_energy(arm, &mut self.data.arm[i], qi, qdi);
            potential += dynamics::potential_energy(arm, &mut self.data.arm[i], qi);
        }
        kinematics_at(&self.model, &mut self.data, self.state.q.as_slice(), self.state.qd.as_slice());
        let ip = plate_world_inertia(&self.model, &self.data.object);
        kinetic += ip.kinetic_energy(&self.data.object_twist);
        potential += self.model.gravity() * (ip.mass * self.data.object.pos.z + ip.h.z);
        (kinetic, potential)
    }

    /// Grasp pose error (max of m and rad) and grasp velocity error `|Phi qd|`.
    pub fn constraint_violation(&mut self) -> (f64, f64) {
        self.kinematics_query();
        kinematics_at(&self.model, &mut self.data, self.state.q.as_slice(), self.state.qd.as_slice());
        self.violation_from_data()
    }

    /// Grasp wrenches at the current state under the last applied torques.
    pub fn grasp_wrenches(&mut self) -> Result<[Force; 2]> {
        let tau = std::mem::take(&mut self.last_tau);
        let r = self.grasp_wrenches_under(tau.as_slice());
        self.last_tau = tau;
        r
    }

    /// Grasp wrenches at the current state under joint torques `tau` (N).
    pub fn grasp_wrenches_under(&mut self, tau: &[f64]) -> Result<[Force; 2]> {
        self.evaluate(tau)?;
        Ok(grasp_wrenches(&self.model, &self.data))
    }
}

/// Projects `(q, qd)` onto the manifold: Gauss-Newton minimum-norm corrections
/// `dq = -Phi^T (Phi Phi^T)^-1 e` until the grasp error is below tolerance, then
/// `qd -= Phi^T (Phi Phi^T)^-1 Phi qd`. `scratch` (N).
/// Largest joint torque the plant takes, N m: ten orders above the paper scenario's
/// peaks (tens of N m) and any actuator, yet small enough that the plant's accelerations
/// stay inside floating point (a step that torque drives to a runaway fails on
/// [`MAX_JOINT_RATE`]). `simulate` fails a run at the sample that commands more,
/// naming the joint; [`Plant::step`] refuses it.
pub const MAX_TORQUE: f64 = 1e12;

/// The first torque of `tau` that is NaN, infinite or beyond [`MAX_TORQUE`] in magnitude
/// (`!(|v| <= max)` is true for all three).
#[inline]
pub(crate) fn beyond_max_torque(tau: &[f64]) -> Option<usize> {
    tau.iter().position(|v| !(v.abs() <= MAX_TORQUE))
}

/// Largest joint rate a step may end with, rad/s: five orders above any motor, and where
/// the constraints' roundoff (`ulp(q) |qd|`, a joint winding by a radian a microsecond)
/// still stays far below a micrometre a second. A step beyond it has run away (a torque
/// of 1e8 N m on a wrist), and is a divergence, not a state to project and go on from.
pub const MAX_JOINT_RATE: f64 = 1e6;

/// Turns of a joint up to which [`project`] takes its angles' roundoff as the limit of
/// its accuracy: a million (a passive run over hours); beyond, the joint is no wound-up
/// arm but a state gone wrong, and the projection must meet its tolerance or fail.
const MAX_WOUND_TURNS: f64 = 1e6;

fn project(
    model: &DualArmModel,
    data: &mut PlantData,
    options: &PlantOptions,
    q: &mut DVector<f64>,
    qd: &mut DVector<f64>,
    scratch: &mut DVector<f64>,
) -> Result<()> {
    scratch.fill(0.0);
    // A pose computed from joint angles of magnitude |q| carries their own roundoff,
    // ulp(q) ~ 2.2e-16 |q| each: an arm wound up by turns (a passive run over minutes)
    // may not meet an absolute 1e-13. Up to `floor`, which grows with the turns, an
    // error that Newton no longer halves is that roundoff, and is accepted; an error it
    // still reduces is iterated on, so unwound joints are projected as tightly as ever.
    // (The floor is only worked out for a stagnating error: not on the common path.)
    let floor = |q: &DVector<f64>| {
        options.projection_tolerance * (q.iter().fold(0.0_f64, |m, v| m.max(v.abs())) / std::f64::consts::PI).clamp(1.0, MAX_WOUND_TURNS)
    };
    let mut err = f64::INFINITY;
    let mut last = f64::INFINITY;
    for _ in 0..=options.projection_iterations {
        chain_kinematics(model, data, q.as_slice(), scratch.as_slice(), Terms::Poses);
        let e = grasp_error(model, data);
        err = e.norm();
        if !err.is_finite() {
            break;
        }
        if err < options.projection_tolerance || (err > 0.5 * last && err < floor(q)) {
            // Velocity projection at the projected configuration.
            let mut pq = Vector6::zeros();
            for (c, v) in qd.as_slice().iter().enumerate() {
                pq += phi_column(data, c) * *v;
            }
            let lam = solve_phi_phit(data, &pq)?;
            for (c, v) in qd.as_mut_slice().iter_mut().enumerate() {
                *v -= phi_column(data, c).dot(&lam);
            }
            return Ok(());
        }
        last = err;
        let lam = solve_phi_phit(data, &e)?;
        for (c, v) in q.as_mut_slice().iter_mut().enumerate() {
            *v -= phi_column(data, c).dot(&lam);
        }
    }
    Err(Error::NoConvergence {
        solver: "manifold projection",
        iterations: options.projection_iterations,
        residual: err,
        tolerance: options.projection_tolerance,
    })
}

/// Column `c` of the grasp constraint Jacobian `Phi` (6 x N, column-major).
#[inline]
fn phi_column(data: &PlantData, c: usize) -> Vector6<f64> {
    Vector6::from_column_slice(&data.phi.as_slice()[6 * c..6 * c + 6])
}

fn solve_phi_phit(data: &PlantData, rhs: &Vector6<f64>) -> Result<Vector6<f64>> {
    // Phi Phi^T as a sum of the columns' outer products (one pass over contiguous columns).
    let ch = crate::linalg::Cholesky6::new(&crate::linalg::gram_lower6(data.phi.as_slice())).ok_or_else(|| Error::Singular {
        during: "manifold projection",
        detail: "the grasp constraint Jacobian lost rank".into(),
    })?;
    Ok(ch.solve(rhs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::PAPER_INITIAL_POSE;
    use crate::spatial::{rpy_rate_matrix, Vec3};
    use crate::object_model::{self, ObjectModelData};

    const V0: [f64; 6] = [0.05, 0.0, -0.04, 0.3, -0.2, 0.0];

    fn paper(gravity: f64) -> DualArmModel {
        DualArmModel::paper().unwrap().with_gravity(gravity).unwrap()
    }

    /// Max relative drift of `energy` over a passive run of `t_end` s at `dt`, and the
    /// largest constraint violation seen.
    fn passive_run(gravity: f64, dt: f64, t_end: f64, kinetic_only: bool) -> (f64, f64) {
        let mut p = Plant::new(paper(gravity), &PAPER_INITIAL_POSE, &V0, None).unwrap();
        let tau = vec![0.0; p.joint_count()];
        let e = |p: &mut Plant| {
            let (k, u) = p.energy();
            if kinetic_only { k } else { k + u }
        };
        let e0 = e(&mut p);
        let scale = p.energy().0;
        let mut drift: f64 = 0.0;
        let mut viol: f64 = 0.0;
        let steps = (t_end / dt).round() as usize;
        for _ in 0..steps {
            p.step(&tau, dt).unwrap();
            drift = drift.max((e(&mut p) - e0).abs() / scale);
            let (pos, vel) = p.constraint_violation();
            viol = viol.max(pos).max(vel);
        }
        (drift, viol)
    }

    #[test]
    fn passive_run_without_gravity_keeps_kinetic_energy_to_rk4_order() {
        let (d1, v1) = passive_run(0.0, 1e-3, 10.0, true);
        assert!(d1 < 1e-8, "relative kinetic-energy drift {d1:.3e}");
        assert!(v1 < 1e-9, "constraint violation {v1:.3e}");
        let (d4, _) = passive_run(0.0, 8e-3, 2.0, true);
        let (d8, _) = passive_run(0.0, 16e-3, 2.0, true);
        // RK4 is fourth order: halving dt divides the drift by about 2^4 = 16.
        assert!(d8 / d4 > 10.0 && d8 / d4 < 26.0, "halving dt cut the drift by {:.2} ({d8:.3e} -> {d4:.3e}), not about 16", d8 / d4);
    }

    #[test]
    fn passive_run_with_gravity_keeps_total_energy_to_rk4_order() {
        let (d1, v1) = passive_run(9.81, 1e-3, 10.0, false);
        assert!(d1 < 1e-8, "relative total-energy drift {d1:.3e}");
        assert!(v1 < 1e-9, "constraint violation {v1:.3e}");
        let (d4, _) = passive_run(9.81, 8e-3, 2.0, false);
        let (d8, _) = passive_run(9.81, 16e-3, 2.0, false);
        // RK4 is fourth order: halving dt divides the drift by about 2^4 = 16.
        assert!(d8 / d4 > 10.0 && d8 / d4 < 26.0, "halving dt cut the drift by {:.2} ({d8:.3e} -> {d4:.3e}), not about 16", d8 / d4);
    }

    /// One 1 ms step of each of two plants under the same torques (the comparisons of
    /// what a plant kept from before a step against a plant that did not).
    fn step_both(a: &mut Plant, b: &mut Plant, tau: &[f64]) {
        a.step(tau, 1e-3).unwrap();
        b.step(tau, 1e-3).unwrap();
    }

    fn state_with_torques() -> (Plant, Vec<f64>) {
        state_with_torques_seeded(0)
    }

    /// A plant moved away from the initial state by `50 + 40 seed` steps under
    /// seed-dependent torques (from another start velocity), and those torques: so that
    /// the torque-based checks run at several unremarkable states.
    fn state_with_torques_seeded(seed: u64) -> (Plant, Vec<f64>) {
        let mut rng = crate::kinematics::tests::Rng(0x9E37_79B9_7F4A_7C15 ^ (seed + 1));
        let v0: [f64; 6] = if seed == 0 {
            V0
        } else {
            [rng.uniform(-0.05, 0.05), 0.0, rng.uniform(-0.05, 0.05), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), 0.0]
        };
        let mut p = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &v0, None).unwrap();
        let tau: Vec<f64> = if seed == 0 {
            (0..p.joint_count()).map(|i| 0.3 * ((i as f64) * 1.7).sin() + 0.2).collect()
        } else {
            rng.vec(p.joint_count(), -1.0, 1.0)
        };
        for _ in 0..(50 + 40 * seed) {
            p.step(&tau, 1e-3).unwrap();
        }
        (p, tau)
    }

    #[test]
    fn grasp_wrenches_satisfy_each_arm_and_the_plate_equations() {
        for seed in 0..4 {
        let (mut p, tau) = state_with_torques_seeded(seed);
        p.evaluate(&tau).unwrap();
        let f = grasp_wrenches(&p.model, &p.data);
        let n1 = p.model.arms[0].dof();
        let qdd = p.data.qdd.clone();
        for i in 0..2 {
            let arm = p.model.arms[i].clone();
            let off = if i == 0 { 0 } else { n1 };
            let ni = arm.dof();
            let q = &p.state.q.as_slice()[off..off + ni];
            let qd = &p.state.qd.as_slice()[off..off + ni];
            let mut ad = ArmData::new(&arm);
            dynamics::rnea(&arm, &mut ad, q, qd, &qdd.as_slice()[off..off + ni]);
            // eq. (13): M qdd + C qd + G = tau + J^T F (J and F both in the world frame).
            let fw = f[i].to_vector();
            for r in 0..ni {
                let mut jtf = 0.0;
                for k in 0..6 {
                    jtf += p.data.arm[i].jacobian[(k, r)] * fw[k];
                }
                let res = ad.tau[r] - tau[off + r] - jtf;
                assert!(res.abs() < 1e-9, "arm {} joint {}: residual {res:.3e}", i + 1, r + 1);
            }
        }
        // The plate: generalised force of the arms' wrenches equals the payload's own
        // inverse dynamics in x0 coordinates (an independent formulation).
        let (x0, xd) = object_coordinates(&p.data).unwrap();
        let xdd = object_acceleration(&p.data).unwrap();
        let id = crate::payload::inverse_dynamics(&p.model.payload, &x0, &xd, &xdd);
        let o = p.data.object.pos;
        let mut w = Force::ZERO;
        for i in 0..2 {
            let d = p.data.tool[i].pos - o;
            w = w - Force::new(f[i].lin, f[i].ang + d.cross(&f[i].lin));
        }
        let e = rpy_rate_matrix(&Vec3::new(x0[3], x0[4], x0[5]));
        let qn = e.transpose() * w.ang;
        let gen = Vector6::new(w.lin.x, w.lin.y, w.lin.z, qn.x, qn.y, qn.z);
        assert!((gen - id).norm() < 1e-9, "plate residual {:.3e}", (gen - id).norm());
        }
    }

    #[test]
    fn plant_acceleration_equals_the_object_model_prediction() {
        for seed in 0..4 {
        let (mut p, tau) = state_with_torques_seeded(seed);
        p.evaluate(&tau).unwrap();
        let (x0, xd) = object_coordinates(&p.data).unwrap();
        let xdd = object_acceleration(&p.data).unwrap();
        let m = p.model.clone();
        let mut od = ObjectModelData::new(&m);
        let free = m.free.free.clone();
        let xi: Vec<f64> = free.iter().map(|&i| x0[i]).collect();
        let xid: Vec<f64> = free.iter().map(|&i| xd[i]).collect();
        // Start the completion from the plant's joints so the branch is the same.
        od.chain.q[0].copy_from_slice(&p.state.q.as_slice()[..5]);
        od.chain.q[1].copy_from_slice(&p.state.q.as_slice()[5..]);
        od.chain.x0 = x0;
        object_model::object_model(&m, &mut od, &xi, &xid).unwrap();
        let pred = object_model::predicted_acceleration(&od, &xid, &tau).unwrap();
        for (j, &i) in free.iter().enumerate() {
            assert!((pred[j] - xdd[i]).abs() < 1e-8 * (1.0 + xdd[i].abs()), "{}: model {} plant {}", crate::closed_chain::COORDINATE_NAMES[i], pred[j], xdd[i]);
        }
        for &i in &m.free.dependent {
            assert!(xdd[i].abs() < 1e-9, "dependent coordinate {i} accelerates: {}", xdd[i]);
        }
        // Null-space torques change the squeeze, not the motion.
        let nullb = object_model::squeeze_directions(&od);
        assert_eq!(nullb.ncols(), 6);
        let base = p.grasp_wrenches().unwrap();
        let tau2: Vec<f64> = (0..10).map(|r| tau[r] + 2.0 * nullb[(r, 0)] - 1.5 * nullb[(r, 3)]).collect();
        p.evaluate(&tau2).unwrap();
        let xdd2 = object_acceleration(&p.data).unwrap();
        assert!((xdd2 - xdd).norm() < 1e-9, "null-space torques moved the plate: {:.3e}", (xdd2 - xdd).norm());
        let f2 = grasp_wrenches(&p.model, &p.data);
        let dw = (f2[0].to_vector() - base[0].to_vector()).norm();
        assert!(dw > 1e-3, "null-space torques did not change the grasp wrench");
        // The change is internal: the net wrench on the plate is the same, the internal
        // part of [F1; F2] moved.
        let net = |f: &[Force; 2]| {
            let o = p.data.object.pos;
            let mut w = Force::ZERO;
            for i in 0..2 {
                let d = p.data.tool[i].pos - o;
                w += Force::new(f[i].lin, f[i].ang + d.cross(&f[i].lin));
            }
            w.to_vector()
        };
        assert!((net(&f2) - net(&base)).norm() < 1e-9, "null-space torques changed the net plate wrench");
        let (_, int0) = internal_wrench(&p.data, &base);
        let (_, int2) = internal_wrench(&p.data, &f2);
        let dint: f64 = int0.iter().zip(&int2).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
        assert!((dint - dw.hypot((f2[1].to_vector() - base[1].to_vector()).norm())).abs() < 1e-9, "the whole change of [F1; F2] should be internal");
        }
    }

    /// The internal part of `[F1; F2]` from the closed-form `G G^T` equals what remains
    /// after the pseudo-inverse of the dense 6 x 12 grasp map (nalgebra's SVD) removes the
    /// net wrench's least-squares pair, for wrenches at the plant's grasps and for tools
    /// placed off the symmetric grasp (where `d1 + d2 != 0` couples force and moment);
    /// and it exerts no net wrench on the plate.
    #[test]
    fn internal_wrench_equals_the_pseudo_inverse_split() {
        let mut rng = crate::kinematics::tests::Rng(5);
        for seed in 1..9 {
            let (mut p, tau) = state_with_torques_seeded(seed);
            p.evaluate(&tau).unwrap();
            let mut f = grasp_wrenches(&p.model, &p.data);
            if seed > 3 {
                // Tools and wrenches anywhere: the closed form must not lean on symmetry.
                for i in 0..2 {
                    p.data.tool[i].pos += Vec3::new(rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3));
                    f[i] = Force::new(Vec3::new(rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0), rng.uniform(-5.0, 5.0)), Vec3::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0)));
                }
            }
            let (_, internal) = internal_wrench(&p.data, &f);
            let mut g = nalgebra::SMatrix::<f64, 6, 12>::zeros();
            let mut fv = nalgebra::SVector::<f64, 12>::zeros();
            for i in 0..2 {
                let d = p.data.tool[i].pos - p.data.object.pos;
                for k in 0..6 {
                    g[(k, 6 * i + k)] = 1.0;
                }
                g.fixed_view_mut::<3, 3>(3, 6 * i).copy_from(&crate::spatial::skew(&d));
                fv.fixed_rows_mut::<6>(6 * i).copy_from(&f[i].to_vector());
            }
            let pinv = g.pseudo_inverse(1e-12).unwrap();
            let want = fv - pinv * (g * fv);
            let scale = fv.amax();
            for k in 0..12 {
                assert!((internal[k] - want[k]).abs() < 1e-11 * scale, "seed {seed}, entry {k}: {} vs {}", internal[k], want[k]);
            }
            let net = g * nalgebra::SVector::<f64, 12>::from_column_slice(&internal);
            assert!(net.amax() < 1e-11 * scale, "the internal part moves the plate: {net}");
            assert!(want.amax() > 1e-3 * scale, "a state with some internal wrench");
        }
    }

    #[test]
    fn a_plant_step_and_an_object_model_evaluation_do_not_allocate() {
        let (mut p, tau) = state_with_torques();
        p.step(&tau, 1e-3).unwrap();
        let before = crate::alloc_counter::allocations();
        for _ in 0..100 {
            p.step(&tau, 1e-3).unwrap();
        }
        let steps = crate::alloc_counter::allocations() - before;
        assert_eq!(steps, 0, "100 plant steps allocated {steps} times");
        let m = p.model.clone();
        let mut od = ObjectModelData::new(&m);
        let xi = [0.13, 0.16, 0.22, 0.05];
        let xid = [0.04, -0.07, 0.25, -0.15];
        let mut t = vec![0.0; 10];
        object_model::object_model(&m, &mut od, &xi, &xid).unwrap();
        let before = crate::alloc_counter::allocations();
        object_model::object_model(&m, &mut od, &xi, &xid).unwrap();
        object_model::distribute(&mut od, &[1.0, 0.0, 0.0, 0.0], None, &mut t).unwrap();
        object_model::regressor(&m, &mut od, &xid, &xi).unwrap();
        let n = crate::alloc_counter::allocations() - before;
        assert_eq!(n, 0, "an object-model evaluation allocated {n} times");
    }

    #[test]
    fn object_regressor_times_parameters_is_the_object_model() {
        for g in [9.81, 0.0, 3.7] {
            let m = paper(g);
            let mut od = ObjectModelData::new(&m);
            let xi = [0.13, 0.16, 0.22, 0.05];
            let xid = [0.04, -0.07, 0.25, -0.15];
            let zeta = [0.1, 0.2, -0.3, 0.05];
            let zeta_dot = [-0.4, 0.3, 0.2, 0.6];
            object_model::object_model(&m, &mut od, &xi, &xid).unwrap();
            object_model::regressor(&m, &mut od, &zeta, &zeta_dot).unwrap();
            let rho = DVector::from_vec(object_model::system_parameters(&m));
            let lhs = &od.y_bar * &rho;
            let rhs = &od.m_bar * DVector::from_column_slice(&zeta_dot) + &od.c_bar * DVector::from_column_slice(&zeta) + &od.g_bar;
            let err = (&lhs - &rhs).amax();
            assert!(err < 1e-9 * (1.0 + rhs.amax()), "g = {g}: |Y rho - (M zd + C z + G)| = {err:.3e}");
            // Linear in the parameters: a heavier payload changes the result by Y delta.
            let mut heavier = m.clone();
            heavier.payload = crate::payload::Payload::new(0.4, heavier.payload.com, heavier.payload.inertia * 1.6).unwrap();
            let mut od2 = ObjectModelData::new(&heavier);
            object_model::object_model(&heavier, &mut od2, &xi, &xid).unwrap();
            let rhs2 = &od2.m_bar * DVector::from_column_slice(&zeta_dot) + &od2.c_bar * DVector::from_column_slice(&zeta) + &od2.g_bar;
            let rho2 = DVector::from_vec(object_model::system_parameters(&heavier));
            let pred = &rhs + &od.y_bar * (&rho2 - &rho);
            assert!((pred - rhs2).amax() < 1e-9 * (1.0 + rhs.amax()));
        }
    }

    #[test]
    fn a_step_that_fails_midway_leaves_the_state_as_it_was() {
        // Steps far too long for the dynamics: the RK4 stages leave the manifold so far
        // that an evaluation or the projection fails inside the step.
        let mut p = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &V0, None).unwrap();
        let tau = [0.0, 30.0, -30.0, 10.0, 5.0, 0.0, -30.0, 30.0, -10.0, 5.0];
        let mut failures = 0;
        for dt in [0.5, 2.0, 8.0, 32.0] {
            let before = p.state.clone();
            let steps = p.steps;
            match p.step(&tau, dt) {
                Err(e) => {
                    assert!(matches!(e, Error::Diverged { .. }), "{e}");
                    assert_eq!(p.state, before, "a failed step changed the state");
                    assert_eq!(p.steps, steps);
                    failures += 1;
                }
                Ok(()) => {
                    p.state = before;
                    p.steps = steps;
                }
            }
        }
        assert!(failures > 0, "no step failed: the test did not exercise a mid-step failure");
        // And the plant still works from the kept state.
        p.step(&[0.0; 10], 1e-3).unwrap();
        assert!(p.constraint_violation().0 < 1e-9);
    }

    #[test]
    fn bad_input_is_refused_and_leaves_the_plant_untouched() {
        let mut p = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &V0, None).unwrap();
        let before = p.state.clone();
        let mut tau = vec![0.0; 10];
        tau[3] = f64::NAN;
        assert!(matches!(p.step(&tau, 1e-3), Err(Error::NonFinite { .. })));
        assert!(matches!(p.step(&[0.0; 9], 1e-3), Err(Error::Shape { .. })));
        assert!(matches!(p.step(&[0.0; 10], -1e-3), Err(Error::InvalidArgument { .. })));
        assert_eq!(p.state, before);
        let mut bad = PAPER_INITIAL_POSE;
        bad[5] = 0.1; // yaw is not feasible
        assert!(Plant::new(paper(9.81), &bad, &V0, None).is_err());
        let mut vbad = V0;
        vbad[1] = 0.01; // y velocity is not feasible
        let e = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &vbad, None).unwrap_err();
        assert!(matches!(e, Error::Infeasible { .. }), "{e}");
        // Robot 2 at full stretch: its wrist centre is exactly a2 + a3 from its shoulder.
        let stretched = [-0.128, 0.0, 0.125, 0.0, 0.0, 0.0];
        let e = Plant::new(paper(9.81), &stretched, &[0.0; 6], None).unwrap_err();
        assert!(matches!(e, Error::Singular { .. }) && e.to_string().contains("robot2"), "{e}");
        let mut od = ObjectModelData::new(&paper(9.81));
        let before = od.chain.x0;
        let e = object_model::object_model(&paper(9.81), &mut od, &[-0.128, 0.125, 0.0, 0.0], &[0.0; 4]).unwrap_err();
        assert!(matches!(e, Error::Singular { .. } | Error::NoConvergence { .. }), "{e}");
        assert_eq!(od.chain.x0, before, "a failed completion must leave the last good pose");
        let far = [1.5, 0.0, 0.2, 0.0, 0.0, 0.0];
        assert!(matches!(Plant::new(paper(9.81), &far, &V0, None), Err(Error::Unreachable { .. })));
    }

    #[test]
    fn object_model_is_symmetric_positive_definite_with_skew_mdot_minus_2c() {
        let m = paper(9.81);
        let mut od = ObjectModelData::new(&m);
        let xi = [0.13, 0.16, 0.22, 0.05];
        let xid = [0.04, -0.07, 0.25, -0.15];
        object_model::object_model(&m, &mut od, &xi, &xid).unwrap();
        let mb = od.m_bar.clone();
        assert!((&mb - mb.transpose()).abs().max() < 1e-12);
        assert!(mb.clone().cholesky().is_some());
        let h = 1e-6;
        let mut mp = od.clone();
        let mut mm = od.clone();
        let xp: Vec<f64> = xi.iter().zip(&xid).map(|(a, b)| a + h * b).collect();
        let xm: Vec<f64> = xi.iter().zip(&xid).map(|(a, b)| a - h * b).collect();
        object_model::object_model(&m, &mut mp, &xp, &xid).unwrap();
        object_model::object_model(&m, &mut mm, &xm, &xid).unwrap();
        let mdot = (&mp.m_bar - &mm.m_bar) / (2.0 * h);
        let s = &mdot - &od.c_bar * 2.0;
        let skew_err = (&s + s.transpose()).abs().max();
        assert!(skew_err < 1e-6 * (1.0 + mdot.abs().max()), "Mdot - 2C not skew: {skew_err:.3e}");
        // The right inverse reproduces the demanded generalised force, weighted or not.
        let tb = [1.0, -2.0, 0.3, 0.1];
        let mut t = vec![0.0; 10];
        for w in [None, Some(&[1.0, 2.0, 3.0, 1.0, 0.5, 1.0, 2.0, 3.0, 1.0, 0.5][..])] {
            object_model::distribute(&mut od, &tb, w, &mut t).unwrap();
            let back = &od.b * DVector::from_column_slice(&t);
            for j in 0..4 {
                assert!((back[j] - tb[j]).abs() < 1e-10);
            }
        }
    }

    /// One observation answers what the separate queries answer, to the bit (energy by
    /// its own chain passes, the violation by its own kinematics), and a step that starts
    /// from it ends where a step without it ends, to the bit; a step under other torques,
    /// or after the state was changed by hand, does not reuse it.
    #[test]
    fn observe_equals_the_queries_and_the_step_after_it_is_unchanged() {
        let (mut p, tau) = state_with_torques();
        let mut fresh = p.clone();
        let obs = p.observe(&tau).unwrap();
        let mut q = p.clone();
        let f = q.grasp_wrenches_under(&tau).unwrap();
        assert_eq!(obs.squeeze, internal_wrench(&q.data, &f).0);
        assert_eq!((obs.violation, obs.velocity_violation), q.constraint_violation());
        // The log row's energies come from the link-frame terms of the evaluation, the
        // query's from each body's own twist: the same to rounding.
        let (kinetic, potential) = q.energy();
        assert!((obs.kinetic - kinetic).abs() < 1e-13 * (1.0 + kinetic.abs()), "{} vs {kinetic}", obs.kinetic);
        assert!((obs.potential - potential).abs() < 1e-13 * (1.0 + potential.abs()), "{} vs {potential}", obs.potential);
        step_both(&mut p, &mut fresh, &tau);
        assert_eq!(p.state, fresh.state);
        // other torques: no reuse
        let (mut a, tau) = state_with_torques();
        let mut b = a.clone();
        a.observe(&tau).unwrap();
        let other: Vec<f64> = tau.iter().map(|t| t + 0.25).collect();
        step_both(&mut a, &mut b, &other);
        assert_eq!(a.state, b.state);
        // the state changed by hand after the observation: no reuse
        let (mut a, tau) = state_with_torques();
        a.observe(&tau).unwrap();
        a.state.qd[3] += 1e-3;
        let mut b = a.clone();
        b.evaluate(&tau).unwrap();
        step_both(&mut a, &mut b, &tau);
        assert_eq!(a.state, b.state);
        let before = crate::alloc_counter::allocations();
        for _ in 0..3 {
            a.observe(&tau).unwrap();
            a.step(&tau, 1e-3).unwrap();
        }
        assert_eq!(crate::alloc_counter::allocations(), before);
        // The reuse is real: the step takes its first stage from the observation (a
        // stage spoiled after observing changes the step; without observing it cannot).
        let (mut a, tau) = state_with_torques();
        let mut b = a.clone();
        a.observe(&tau).unwrap();
        b.observe(&tau).unwrap();
        b.data.qdd[0] += 1.0;
        step_both(&mut a, &mut b, &tau);
        assert_ne!(a.state, b.state);
    }

    /// A step leaves the projection's poses at the new configuration, and what follows
    /// (a sample, a log row, the next step) starts from them: the same bits as a plant
    /// that forgot them, over a run of samples, observations and steps; spoiling the kept
    /// poses changes the result (the reuse is real); changing the state drops them.
    #[test]
    fn the_projection_poses_start_the_next_step_without_changing_it() {
        let (mut a, tau) = state_with_torques();
        for k in 0..20 {
            let mut b = a.clone();
            b.ready = Start::Fresh;
            match k % 3 {
                0 => assert_eq!(a.sample_object_state().unwrap(), b.sample_object_state().unwrap()),
                1 => assert_eq!(a.observe(&tau).unwrap(), b.observe(&tau).unwrap()),
                _ => {}
            }
            step_both(&mut a, &mut b, &tau);
            assert_eq!(a.state, b.state, "step {k}");
            assert_eq!(a.ready, Start::Posed);
        }
        let mut b = a.clone();
        // The link-frame dynamics read the kept DH factors (the Jacobians, the frames).
        b.data.arm[1].joint_dh[3].d += 1e-6;
        step_both(&mut a, &mut b, &tau);
        assert_ne!(a.state, b.state);
        let mut b = a.clone();
        b.state.q[7] += 1e-5;
        let mut c = b.clone();
        c.ready = Start::Fresh;
        step_both(&mut b, &mut c, &tau);
        assert_eq!(b.state, c.state);
    }

    /// Joints wound up by a thousand turns are the same configuration: a passive plant
    /// steps from them as from the unwound joints (to the roundoff of angles of 6e3 rad),
    /// where an absolute projection tolerance of 1e-13 could no longer be met (a healthy
    /// run of minutes "diverged").
    #[test]
    fn wound_joints_step_like_the_unwound_ones() {
        let model = DualArmModel::paper().unwrap();
        let mut a = Plant::new(model, &PAPER_INITIAL_POSE, &[0.05, 0.0, -0.04, 0.3, -0.2, 0.0], None).unwrap();
        let mut b = a.clone();
        let turn = 2.0 * std::f64::consts::PI;
        for (i, q) in b.state.q.iter_mut().enumerate() {
            *q += turn * if i % 2 == 0 { 1000.0 } else { -1000.0 };
        }
        let tau = [0.0; 10];
        for _ in 0..200 {
            a.step(&tau, 1e-3).unwrap();
            b.step(&tau, 1e-3).unwrap();
        }
        for (qa, qb) in a.state.q.iter().zip(b.state.q.iter()) {
            let d = (qb - qa).rem_euclid(turn);
            assert!(d.min(turn - d) < 1e-9, "{qa} {qb}");
        }
        for (va, vb) in a.state.qd.iter().zip(b.state.qd.iter()) {
            assert!((va - vb).abs() < 1e-8, "{va} {vb}");
        }
        let (pos, _) = b.constraint_violation();
        assert!(pos < 1e-11, "{pos:e}");
    }

    #[test]
    fn a_controller_sample_prepares_the_step_without_changing_it() {
        let (mut p, tau) = state_with_torques();
        let mut fresh = p.clone();
        let mut queried = p.clone();
        assert_eq!(p.sample_object_state().unwrap(), queried.object_state().unwrap());
        step_both(&mut p, &mut fresh, &tau);
        assert_eq!(p.state, fresh.state);
        // A sample, then a log row's observation, then the step: the same state again.
        let (mut a, tau) = state_with_torques();
        let mut b = a.clone();
        a.sample_object_state().unwrap();
        let obs = a.observe(&tau).unwrap();
        assert_eq!(obs, b.clone().observe(&tau).unwrap());
        step_both(&mut a, &mut b, &tau);
        assert_eq!(a.state, b.state);
        // Queries between the sample and the step (their own kinematics recursions)
        // do not change the step.
        let (mut a, tau) = state_with_torques();
        let mut b = a.clone();
        a.sample_object_state().unwrap();
        a.object_state().unwrap();
        a.constraint_violation();
        a.energy();
        step_both(&mut a, &mut b, &tau);
        assert_eq!(a.state, b.state);
        // The state changed after the sample: the step starts afresh.
        let (mut a, tau) = state_with_torques();
        a.sample_object_state().unwrap();
        a.state.q[2] += 1e-4;
        let mut b = a.clone();
        b.ready = Start::Fresh;
        step_both(&mut a, &mut b, &tau);
        assert_eq!(a.state, b.state);
        // The reuse is real: spoiling the prepared bias changes the step.
        let (mut a, tau) = state_with_torques();
        let mut b = a.clone();
        a.sample_object_state().unwrap();
        b.sample_object_state().unwrap();
        b.data.arm[1].tau[0] += 1.0;
        step_both(&mut a, &mut b, &tau);
        assert_ne!(a.state, b.state);
        let before = crate::alloc_counter::allocations();
        for _ in 0..3 {
            a.sample_object_state().unwrap();
            a.step(&tau, 1e-3).unwrap();
        }
        assert_eq!(crate::alloc_counter::allocations(), before);
    }

    /// The projection from configurations off the manifold (by 1e-6 to 0.1 rad a joint,
    /// joint rates off the constraint too) ends on it, checked by fresh kinematics: grasp
    /// error at round-off and `Phi qd = 0`; and the velocity correction is the least-norm
    /// one, `Phi^T lambda` (in the row space of `Phi`, so orthogonal to the rates kept).
    #[test]
    fn the_projection_lands_on_the_manifold_with_the_least_norm_velocity_correction() {
        let p = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &V0, None).unwrap();
        let n = p.joint_count();
        let mut data = PlantData::new(&p.model);
        let mut scratch = DVector::zeros(n);
        for scale in [1e-6, 1e-3, 3e-2, 0.1] {
            let mut q = p.state.q.clone();
            let mut qd = p.state.qd.clone();
            for i in 0..n {
                q[i] += scale * ((i as f64) * 0.9 + 0.3).sin();
                qd[i] += 0.2 * ((i as f64) * 1.7).cos();
            }
            let qd_before = qd.clone();
            project(&p.model, &mut data, &p.options, &mut q, &mut qd, &mut scratch).unwrap();
            kinematics_at(&p.model, &mut data, q.as_slice(), qd.as_slice());
            let e = grasp_error(&p.model, &data).norm();
            assert!(e < 1e-12, "off by {scale}: grasp error {e:.3e} after the projection");
            let pq = (&data.phi * &qd).amax();
            assert!(pq < 1e-12, "off by {scale}: |Phi qd| {pq:.3e} after the projection");
            let removed = &qd_before - &qd;
            assert!(removed.norm() > 1e-3, "the rates were off the constraint");
            let phit = data.phi.transpose();
            let lam = (&data.phi * &phit).cholesky().unwrap().solve(&(&data.phi * &removed));
            let off_rows = (&removed - &phit * lam).amax();
            assert!(off_rows < 1e-12, "off by {scale}: correction outside the row space of Phi by {off_rows:.3e}");
            assert!(removed.dot(&qd).abs() < 1e-12 * qd_before.norm_squared(), "off by {scale}: correction not orthogonal to the kept rates");
        }
    }

    /// Beyond a million turns a wound joint is a state gone wrong, not roundoff to accept:
    /// at 1e14 rad an angle's own ulp (0.016 rad) is far above the largest floor the
    /// projection allows (`projection_tolerance` times a million, 1e-7), so the projection
    /// must fail to converge rather than accept the error it stagnates at.
    #[test]
    fn the_projection_refuses_a_joint_wound_beyond_a_million_turns() {
        let p = Plant::new(paper(9.81), &PAPER_INITIAL_POSE, &V0, None).unwrap();
        let n = p.joint_count();
        let mut data = PlantData::new(&p.model);
        let mut scratch = DVector::zeros(n);
        for j in [0, 2, 6] {
            let mut q = p.state.q.clone();
            let mut qd = p.state.qd.clone();
            q[j] += 2.0 * std::f64::consts::PI * 1.6e13;
            let r = project(&p.model, &mut data, &p.options, &mut q, &mut qd, &mut scratch);
            assert!(matches!(r, Err(Error::NoConvergence { .. })), "joint {j}: {r:?}");
        }
    }
}
