//! The check of a path before a run: every pose of the trajectory, on a grid, reachable
//! by both arms on the branch the plant is on, within the joint limits, not singular and
//! not at gimbal lock, with errors that name the arm, the time on the path and the pose.

use nalgebra::Vector6;

use crate::error::{Error, Num, Result};
use crate::plant::Plant;
use crate::trajectory::Trajectory;

/// Largest spacing of the grid [`check_path`] checks a path on, s. 10 ms: a path the
/// arms can follow at all does not leave the workspace and come back within it.
pub const PATH_CHECK_STEP: f64 = 0.01;

/// An arm whose world Jacobian has a smallest singular value below this fraction of its
/// largest counts as singular on the path (the plant's start check uses 1e-8: exactly
/// singular; along a path the object-space model needs the inverse well before that).
pub const PATH_SINGULAR_RATIO: f64 = 1e-4;

/// Checks, before a run, that every pose of `trajectory` over `[0, min(duration,
/// end_time)]` (on a grid of at most [`PATH_CHECK_STEP`], at least 100 intervals of a
/// moving path, plus the end) is reachable by both arms on the branch the plant is on
/// (inverse kinematics from the previous grid point's joints) and not singular
/// ([`PATH_SINGULAR_RATIO`]), nor at gimbal lock. The dependent object coordinates are
/// those of the plant's current pose, or, for a pair whose dependent coordinates move
/// ([`DualArmModel::dependent_coordinates_move`](crate::closed_chain::DualArmModel::dependent_coordinates_move)), where the closed chain puts them
/// (completed by Newton from the previous point, within the joint limits). Errors name
/// the arm, the time on the path and the pose:
/// [`Error::Unreachable`], [`Error::OrientationUnattainable`], [`Error::JointLimits`],
/// [`Error::Singular`], or [`Error::Infeasible`] when the numeric solver finds no pose.
/// [`PathCheck`] runs the same check a part at a time.
pub fn check_path(plant: &mut Plant, trajectory: &Trajectory, duration: f64) -> Result<()> {
    let mut check = PathCheck::new(plant, trajectory, duration)?;
    while !check.advance(plant, trajectory, usize::MAX)? {}
    Ok(())
}

/// [`check_path`] in parts: [`PathCheck::advance`] checks the next grid points, so that a
/// caller can look for Ctrl-C or a cancel between parts (a long path at a 10 ms grid is
/// millions of points, seconds of inverse kinematics).
pub struct PathCheck {
    /// The plant's object pose at the start: the dependent coordinates of every point.
    start: Vector6<f64>,
    /// Each arm's joints at the last point checked, the next point's IK seed.
    seeds: [Vec<f64>; 2],
    end: f64,
    intervals: usize,
    /// The next grid point to check (0 ..= intervals).
    next: usize,
    xi: Vec<f64>,
    xd: Vec<f64>,
    xdd: Vec<f64>,
    data: [crate::kinematics::ArmData; 2],
    jw: [nalgebra::Matrix6xX<f64>; 2],
    /// For a pair whose dependent coordinates move with the free ones
    /// ([`DualArmModel::dependent_coordinates_move`](crate::closed_chain::DualArmModel::dependent_coordinates_move)): the closed chain at the last point
    /// checked, from which the next is completed on the manifold (holding the dependent
    /// coordinates at their start would leave it). `None` where they stay still.
    chain: Option<Box<crate::closed_chain::DualArmData>>,
}

impl PathCheck {
    /// The check of `trajectory` over `[0, min(duration, end_time)]` from the plant's
    /// current state (nothing checked yet). A trajectory of the wrong size checks nothing
    /// (`Simulation::new` reports it).
    pub fn new(plant: &mut Plant, trajectory: &Trajectory, duration: f64) -> Result<PathCheck> {
        let (start, _) = plant.object_state()?;
        let model = &plant.model;
        let k = trajectory.len();
        let n1 = model.arms[0].dof();
        let q = plant.state.q.as_slice();
        let end = trajectory.end_time().min(duration).max(0.0);
        let intervals = if end > 0.0 { ((end / PATH_CHECK_STEP).ceil() as usize).max(100) } else { 0 };
        let chain = if model.dependent_coordinates_move() {
            let mut chain = crate::closed_chain::DualArmData::new(model);
            chain.q[0].copy_from_slice(&q[..n1]);
            chain.q[1].copy_from_slice(&q[n1..]);
            chain.x0 = start;
            Some(Box::new(chain))
        } else {
            None
        };
        Ok(PathCheck {
            start,
            seeds: [q[..n1].to_vec(), q[n1..].to_vec()],
            end,
            intervals,
            next: if k == model.free.free.len() { 0 } else { intervals + 1 },
            xi: vec![0.0; k],
            xd: vec![0.0; k],
            xdd: vec![0.0; k],
            data: [crate::kinematics::ArmData::new(&model.arms[0]), crate::kinematics::ArmData::new(&model.arms[1])],
            jw: [nalgebra::Matrix6xX::zeros(n1), nalgebra::Matrix6xX::zeros(model.arms[1].dof())],
            chain,
        })
    }

    /// Checks up to `points` more grid points; `Ok(true)` once the whole path is checked.
    pub fn advance(&mut self, plant: &Plant, trajectory: &Trajectory, points: usize) -> Result<bool> {
        let model = &plant.model;
        let stop = self.next.saturating_add(points).min(self.intervals + 1);
        while self.next < stop {
            let step = self.next;
            let t = if self.intervals == 0 { 0.0 } else { self.end * step as f64 / self.intervals as f64 };
            trajectory.sample(t, &mut self.xi, &mut self.xd, &mut self.xdd)?;
            let mut x0 = self.start;
            for (j, &i) in model.free.free.iter().enumerate() {
                x0[i] = self.xi[j];
            }
            let joints = match self.chain.as_deref_mut() {
                None => model
                    .joints(&x0, Some([&self.seeds[0], &self.seeds[1]]))
                    .map_err(|e| at_path_point(e, t, &x0))?,
                Some(chain) => {
                    // Newton from the last point keeps the branch; the IK of a pose with
                    // the dependent coordinates held would not be on the manifold. On
                    // failure the pose named is the last point's with these free
                    // coordinates (nearer the truth than the start's dependent ones).
                    x0 = chain.x0;
                    for (j, &i) in model.free.free.iter().enumerate() {
                        x0[i] = self.xi[j];
                    }
                    if let Err(e) = crate::closed_chain::complete(model, chain, &self.xi) {
                        // Newton says only that it did not converge: the arms' own inverse
                        // kinematics at that pose says why where it can (out of reach, an
                        // orientation a 5-DOF arm cannot take), naming the arm.
                        let why = match model.joints(&x0, Some([chain.q[0].as_slice(), chain.q[1].as_slice()])) {
                            Err(specific @ (Error::Unreachable { .. } | Error::BeyondReach { .. } | Error::JointLimits { .. } | Error::Infeasible { .. })) => specific,
                            _ => e,
                        };
                        return Err(at_path_point(why, t, &x0));
                    }
                    x0 = chain.x0;
                    for (i, arm) in model.arms.iter().enumerate() {
                        if let Some(e) = beyond_joint_limits(arm, chain.q[i].as_slice()) {
                            return Err(at_path_point(e, t, &x0));
                        }
                    }
                    [chain.q[0].as_slice().to_vec(), chain.q[1].as_slice().to_vec()]
                }
            };
            // The controllers' object coordinates are roll-pitch-yaw: a path through
            // gimbal lock cannot be followed in them.
            if let Err(Error::Singular { during, detail }) = crate::spatial::check_rpy_rates(x0[4], x0[4].cos(), "the trajectory check") {
                return Err(Error::Singular {
                    during,
                    detail: format!("at t = {t:.4} s of the path ({}): {detail}", pose_text(&x0)),
                });
            }
            for (i, qi) in joints.iter().enumerate() {
                let arm = &model.arms[i];
                crate::kinematics::forward_kinematics(arm, &mut self.data[i], qi);
                crate::kinematics::jacobian(arm, &mut self.data[i]);
                self.data[i].world_jacobian(arm, &mut self.jw[i]);
                if clearly_regular(&self.jw[i]) {
                    continue;
                }
                let sv = self.jw[i].clone().singular_values();
                let (smin, smax) = (sv.min(), sv.max());
                if !(smin > PATH_SINGULAR_RATIO * smax) {
                    return Err(Error::Singular {
                        during: "the trajectory check",
                        detail: format!(
                            "{} at t = {t:.4} s of the path ({}): Jacobian singular values {smin:.3e} of {smax:.3e} (below {PATH_SINGULAR_RATIO:e} of the largest)",
                            arm.name,
                            pose_text(&x0)
                        ),
                    });
                }
            }
            self.seeds = joints;
            self.next += 1;
        }
        Ok(self.next > self.intervals)
    }
}

/// A sufficient test that `j` (6 x n, n <= 6) is not singular in [`check_path`]'s sense,
/// a twentieth of an SVD's cost: with `G = J^T J`, `smin > r smax` is
/// `lambda_min(G) > r^2 lambda_max(G)`, and `lambda_max <= trace G`, so a Cholesky
/// factorisation of `G - t 1` with `t` a little above `r^2 trace G` that succeeds proves
/// it (the margin covers the factorisation's rounding, about `n eps |G|`). When it fails
/// the SVD decides, and reports.
fn clearly_regular(j: &nalgebra::Matrix6xX<f64>) -> bool {
    let n = j.ncols();
    if n > 6 {
        return false;
    }
    let mut g = nalgebra::Matrix6::<f64>::identity();
    let mut trace = 0.0;
    for c in 0..n {
        for r in c..n {
            let v = j.column(r).dot(&j.column(c));
            g[(r, c)] = v;
        }
        trace += g[(c, c)];
    }
    let t = 1.01 * PATH_SINGULAR_RATIO * PATH_SINGULAR_RATIO * trace;
    for c in 0..n {
        g[(c, c)] -= t;
    }
    // The unused rows and columns beyond n stay the identity's.
    g.cholesky().is_some()
}

/// The first joint of `q` outside `arm`'s limits, as an error (the plant's joints do
/// not wrap: a limit is where the closed chain's completion must stay).
fn beyond_joint_limits(arm: &crate::model::ArmModel, q: &[f64]) -> Option<Error> {
    let limits = arm.limits.as_ref()?;
    let (j, (v, lim)) = q.iter().zip(limits).enumerate().find(|(_, (v, lim))| !(**v >= lim.lower && **v <= lim.upper))?;
    Some(Error::Infeasible {
        what: "trajectory",
        detail: format!("{}: joint {} at {} rad leaves its limits [{}, {}]", arm.name, j + 1, Num(*v), Num(lim.lower), Num(lim.upper)),
    })
}

fn pose_text(x0: &Vector6<f64>) -> String {
    let parts: Vec<String> = x0.iter().map(|v| format!("{v:.4}")).collect();
    format!("x0 = [{}]", parts.join(", "))
}

/// `e` from the inverse kinematics of a path point, with the time and the pose added.
fn at_path_point(e: Error, t: f64, x0: &Vector6<f64>) -> Error {
    let at = format!("at t = {t:.4} s of the path ({})", pose_text(x0));
    match e {
        Error::Unreachable { arm, distance, min_reach, max_reach, excess } => Error::Unreachable {
            arm: format!("{arm} {at}"),
            distance,
            min_reach,
            max_reach,
            excess,
        },
        Error::BeyondReach { arm, distance, max_reach, excess } => Error::BeyondReach { arm: format!("{arm} {at}"), distance, max_reach, excess },
        Error::OrientationUnattainable { arm, angle } => Error::OrientationUnattainable { arm: format!("{arm} {at}"), angle },
        Error::JointLimits { arm, solutions } => Error::JointLimits { arm: format!("{arm} {at}"), solutions },
        other => Error::Infeasible {
            what: "trajectory",
            detail: format!("{at}: {other}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `clearly_regular` against the SVD on Jacobians built with prescribed singular
    /// values (random orthogonal factors): it never passes one whose ratio is below the
    /// threshold, passes the clearly regular ones, and says nothing of a 7-column one.
    #[test]
    fn the_path_checks_sufficient_regularity_test_never_passes_a_singular_jacobian() {
        let mut rng = crate::kinematics::tests::Rng(7);
        let mut orthogonal = |n: usize| {
            let a = nalgebra::DMatrix::<f64>::from_fn(n, n, |_, _| rng.uniform(-1.0, 1.0));
            a.qr().q()
        };
        for n in [5usize, 6] {
            for ratio in [0.5, 1e-2, 2e-4, 1.02e-4, 1.0e-4, 0.99e-4, 1e-6, 0.0] {
                let (u, v) = (orthogonal(6), orthogonal(n));
                let mut s = nalgebra::DMatrix::<f64>::zeros(6, n);
                for k in 0..n {
                    // Singular values from 3.0 down to 3.0 * ratio.
                    s[(k, k)] = 3.0 * (1.0 - (1.0 - ratio) * k as f64 / (n - 1) as f64);
                }
                let j = nalgebra::Matrix6xX::from_column_slice((u * s * v.transpose()).as_slice());
                let sv = j.clone().singular_values();
                let singular = !(sv.min() > PATH_SINGULAR_RATIO * sv.max());
                if singular {
                    assert!(!clearly_regular(&j), "n = {n}, ratio {ratio}: passed a singular Jacobian");
                }
                if ratio >= 2e-4 {
                    assert!(clearly_regular(&j), "n = {n}, ratio {ratio}: a clearly regular Jacobian not passed");
                }
            }
        }
        assert!(!clearly_regular(&nalgebra::Matrix6xX::<f64>::identity(7)));
    }
}
