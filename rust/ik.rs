//! Closed-form and numeric inverse kinematics of one arm.
//!
//! [`closed_form`] solves the paper's RRRRR arm (Table 1; the paper's "inverse kinematic
//! problem" of section 2) and every arm of the same DH structure; [`numeric`] solves any
//! DH arm by damped least squares from a seed. Both take the tool pose (DH frame n) in
//! the arm's BASE frame (DH frame 0), not the world.
//!
//! # The closed form
//! The structure (checked by [`supports_closed_form`]): 5 joints, `alpha = (-pi/2, 0, 0,
//! -pi/2, 0)`, `a1 = a4 = a5 = 0`, `d2 = d3 = d4 = 0`, `a2 != 0`, `a3 != 0`; `d1`, `a2`,
//! `a3`, `d5` and the offsets are free. Then joints 2-4 turn about one axis `z1`
//! (horizontal), so the arm lies in the vertical plane through the base axis at angle
//! `theta1`; the wrist centre `p_w = p - d5 a` (origin of frames 3 and 4) is placed by the
//! planar 2R chain of joints 2 and 3, the approach axis `a = z4 = z5` is turned in that
//! plane by `theta2 + theta3 + theta4`, and joint 5 turns the tool about `a`.
//!
//! A 5-DOF arm reaches only the poses whose approach axis lies in the arm's vertical
//! plane; since `p = p_w + d5 a`, that plane also holds the tool origin `p`. Others give
//! [`Error::OrientationUnattainable`], or with [`IkOptions::nearest`] the nearest
//! attainable pose (same position, approach axis projected into the plane through `p`:
//! the plane is fixed by `p`, so no iteration on `theta1` is needed).
//!
//! Solutions come in a fixed order, `[front/elbow up, front/elbow down, back/elbow up,
//! back/elbow down]`, and `[front, back]` on the elbow-straight or elbow-folded boundary:
//! - **front**: `x1` (the horizontal direction joint 1 points the arm) points from the
//!   base axis toward the wrist centre (toward the tool when the wrist centre is on the
//!   axis); **back**: `theta1 + pi`, the arm reaches over its own base axis.
//! - **elbow up**: seen with the front direction pointing right and the base `z` up,
//!   the elbow lies to the left of the directed line from the shoulder (the origin of
//!   frame 1) to the wrist centre, i.e. above it when the wrist centre is in front of the
//!   shoulder. For the paper arm (`a2, a3 > 0`) that is `q3 > 0` for front solutions and
//!   `q3 < 0` for back ones.
//!
//! Every angle is wrapped to `(-pi, pi]`; with joint limits a solution is shifted by
//! `2 pi` when that brings it inside, else dropped.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use nalgebra::{Matrix6, Vector6};

use crate::error::{check_finite, check_vector, Error, Result};
use crate::kinematics::{forward_kinematics, jacobian, ArmData};
use crate::model::ArmModel;
use crate::spatial::{rotation_vector, Mat3, Pose, Vec3};

/// Options of [`closed_form`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkOptions {
    /// Instead of failing on an orientation the arm cannot take, solve for the nearest
    /// attainable pose and report it in [`IkSolutions::attained`].
    pub nearest: bool,
    /// rad. How far the approach axis may leave the arm's vertical plane and still count
    /// as in it. Default 1e-9 rad: far above the rounding of a pose computed by forward
    /// kinematics (~1e-16), far below any orientation a user means.
    pub orientation_tolerance: f64,
}

impl Default for IkOptions {
    fn default() -> Self {
        IkOptions {
            nearest: false,
            orientation_tolerance: 1e-9,
        }
    }
}

/// Result of [`closed_form`].
#[derive(Debug, Clone, PartialEq)]
pub struct IkSolutions {
    /// Joint vectors (n each) in the order documented in the module docs.
    pub solutions: Vec<Vec<f64>>,
    /// The pose every solution attains: the target itself, unless
    /// [`IkOptions::nearest`] projected it onto the attainable set.
    pub attained: Pose,
}

/// Options of [`numeric`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NumericIkOptions {
    /// Iterations (Jacobian evaluations) before giving up. Default 200: from a seed in the
    /// basin of a regular solution the iteration converges in well under 20 steps.
    pub max_iterations: usize,
    /// m for the position error, rad for the orientation error; converged when both
    /// norms are at most this. Default 1e-12: a few hundred times the rounding of forward
    /// kinematics of a 1 m arm.
    pub tolerance: f64,
    /// m^2. The initial damping `lambda^2` added to the diagonal of `J_w J_w^T`
    /// (Levenberg-Marquardt with Nielsen's update: lowered by up to 3x after a step that
    /// lowers the error as the linear model predicts, raised and the step retried after
    /// one that does not). Default 1e-6 (`lambda` = 1 mm):
    /// small against `sigma^2` of a regular arm Jacobian (~1e-2 m^2), so a first step
    /// removes all but ~1e-4 of the error, large enough to bound the step near
    /// singularities. 0 is allowed only for arms whose `J J^T` is invertible (n >= 6).
    pub damping: f64,
    /// m/rad. The length one radian of orientation error counts as in the weighted
    /// least-squares step. Default 1.0 m/rad, about the reach of the arms here.
    pub orientation_weight: f64,
}

impl Default for NumericIkOptions {
    fn default() -> Self {
        NumericIkOptions {
            max_iterations: 200,
            tolerance: 1e-12,
            damping: 1e-6,
            orientation_weight: 1.0,
        }
    }
}

/// rad. Largest joint change of one damped least-squares step: keeps the linearisation
/// meaningful when the seed is far or a singular value is tiny (one step of 0.5 rad
/// already moves a 1 m arm by up to 0.5 m).
const MAX_STEP: f64 = 0.5;

/// The damping falls after each successful step, down to `damping * DAMPING_FLOOR`:
/// near a singular configuration a fixed `lambda^2` of 1e-6 m^2 would let the error along
/// a singular value of ~1e-3 m shrink by only half per step; 1e-6 of it still keeps the
/// 6x6 system of a 5-DOF arm positive definite.
const DAMPING_FLOOR: f64 = 1e-6;

/// m^2. Damping beyond which a step is so short that, if it still does not lower the
/// error, the error is at a (local) minimum: stop instead of burning iterations.
const STALL_DAMPING: f64 = 1e6;

/// m/rad. The range of `orientation_weight`: from 1e-6 to 1e6 m per rad of orientation
/// error covers every weighting that means something; beyond it the squared weight
/// overflows double precision (or the orientation drops out of the error).
const MIN_ORIENTATION_WEIGHT: f64 = 1e-6;
const MAX_ORIENTATION_WEIGHT: f64 = 1e6;

/// Tolerance of the DH structure check (m and rad): values are typed in, not computed.
const STRUCTURE_TOL: f64 = 1e-12;

/// m. Below this horizontal distance a point counts as on the base axis, where it fixes
/// no arm plane.
const ON_AXIS: f64 = 1e-12;

/// m. A wrist centre this close to the reach boundary is put exactly on it (elbow
/// straight or folded): one solution per side instead of two numerically equal ones.
/// The snap moves the wrist centre by at most this, within the 1e-12 of the tests.
const BOUNDARY_TOL: f64 = 1e-13;

/// The DH numbers the closed form uses.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    d1: f64,
    a2: f64,
    a3: f64,
    d5: f64,
    offset: [f64; 5],
}

fn geometry(model: &ArmModel) -> Result<Geometry> {
    let unsupported = |reason: String| Error::Unsupported {
        what: "closed-form inverse kinematics",
        model: model.name.clone(),
        reason: format!(
            "{reason}; the closed form needs the paper's RRRRR structure (5 joints, alpha = \
             (-pi/2, 0, 0, -pi/2, 0), a1 = a4 = a5 = 0, d2 = d3 = d4 = 0, a2 and a3 nonzero); \
             use the numeric solver (ik::numeric, Arm.ik_numeric) instead"
        ),
    };
    let j = &model.joints;
    if j.len() != 5 {
        return Err(unsupported(format!("the arm has {} joints", j.len())));
    }
    let alpha = [-FRAC_PI_2, 0.0, 0.0, -FRAC_PI_2, 0.0];
    for (i, (jt, want)) in j.iter().zip(alpha).enumerate() {
        // alpha is an angle: compare on the circle.
        if wrap(jt.alpha - want).abs() > STRUCTURE_TOL {
            return Err(unsupported(format!("alpha{} = {} (needs {want})", i + 1, jt.alpha)));
        }
    }
    for (i, field, v) in [
        (1, "a", j[0].a),
        (4, "a", j[3].a),
        (5, "a", j[4].a),
        (2, "d", j[1].d),
        (3, "d", j[2].d),
        (4, "d", j[3].d),
    ] {
        if v.abs() > STRUCTURE_TOL {
            return Err(unsupported(format!("{field}{i} = {v} (needs 0)")));
        }
    }
    for (i, v) in [(2, j[1].a), (3, j[2].a)] {
        if v.abs() <= STRUCTURE_TOL {
            return Err(unsupported(format!("a{i} = {v} (needs a nonzero link)")));
        }
    }
    Ok(Geometry {
        d1: j[0].d,
        a2: j[1].a,
        a3: j[2].a,
        d5: j[4].d,
        offset: [j[0].offset, j[1].offset, j[2].offset, j[3].offset, j[4].offset],
    })
}

/// Whether [`closed_form`] can solve `model`.
pub fn supports_closed_form(model: &ArmModel) -> bool {
    geometry(model).is_ok()
}

/// Wraps an angle to `(-pi, pi]`.
#[inline]
pub fn wrap(x: f64) -> f64 {
    PI - (PI - x).rem_euclid(TAU)
}

pub(crate) fn check_pose(what: &'static str, pose: &Pose) -> Result<()> {
    check_finite(what, pose.rot.as_slice())?;
    check_finite(what, pose.pos.as_slice())?;
    let ortho = (pose.rot.transpose() * pose.rot - Mat3::identity()).abs().max();
    if ortho > 1e-9 || pose.rot.determinant() < 0.0 {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("the rotation is not a proper rotation (|R^T R - I| = {ortho:.3e})"),
        });
    }
    Ok(())
}

#[inline]
fn horizontal(v: &Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, 0.0)
}

/// `theta1` of the front solution for wrist centre `p_w`, tool origin `p` and approach
/// axis `a`. For an attainable pose the horizontal parts of `p_w`, `p` and `a` are
/// collinear; the longer of `p_w` and `p` sets the plane, because near the base axis
/// (the paper path takes robot 1's wrist centre across it, DESIGN.md §3.2) the direction
/// of a short vector is mostly rounding.
fn front_theta1(p_w: &Vec3, p: &Vec3, a: &Vec3) -> Result<f64> {
    let (w, t) = (horizontal(p_w), horizontal(p));
    let u = if w.norm() >= t.norm() { w } else { t };
    if u.norm() >= ON_AXIS {
        let th = u.y.atan2(u.x);
        // Front faces the wrist centre; u = p may point the other way.
        return Ok(if u.dot(&w) < 0.0 { th + PI } else { th });
    }
    let ah = horizontal(a);
    if ah.norm() >= ON_AXIS {
        return Ok(ah.y.atan2(ah.x));
    }
    Err(Error::Singular {
        during: "closed-form inverse kinematics",
        detail: format!(
            "tool and wrist centre on the base axis with a vertical approach axis (p = [{:.6}, {:.6}, {:.6}]): theta1 is free",
            p.x, p.y, p.z
        ),
    })
}

/// Normal of the arm plane at `theta1` (`z1`, the axis of joints 2-4).
#[inline]
fn plane_normal(th1: f64) -> Vec3 {
    let (s, c) = th1.sin_cos();
    Vec3::new(-s, c, 0.0)
}

/// The attainable pose nearest `target`: same position, approach axis projected into the
/// vertical plane through the tool origin, x axis orthogonalised against it.
fn nearest_pose(model: &ArmModel, target: &Pose) -> Result<Pose> {
    let singular = |detail: String| Error::Singular {
        during: "nearest attainable pose",
        detail,
    };
    let p = target.pos;
    let ph = horizontal(&p);
    if ph.norm() < ON_AXIS {
        // The tool on the base axis: the plane through the approach axis holds it all.
        return Ok(*target);
    }
    let n = plane_normal(ph.y.atan2(ph.x));
    let a: Vec3 = target.rot.column(2).into_owned();
    let a_in = a - n * a.dot(&n);
    if a_in.norm() < 1e-9 {
        return Err(singular(format!(
            "{}: the approach axis is perpendicular to the arm plane, so every in-plane axis is equally near",
            model.name
        )));
    }
    let a_new = a_in.normalize();
    let x: Vec3 = target.rot.column(0).into_owned();
    let x_in = x - a_new * x.dot(&a_new);
    // |x_in| -> 0 only when a was perpendicular to the plane (excluded above).
    if x_in.norm() < 1e-9 {
        return Err(singular(format!(
            "{}: the target x axis is parallel to the projected approach axis",
            model.name
        )));
    }
    let x_new = x_in.normalize();
    let y_new = a_new.cross(&x_new);
    Ok(Pose::new(Mat3::from_columns(&[x_new, y_new, a_new]), p))
}

/// All closed-form solutions for the tool pose `target` (in the BASE frame).
///
/// Errors: [`Error::Unsupported`] for another DH structure, [`Error::InvalidArgument`] /
/// [`Error::NonFinite`] for a bad target, [`Error::OrientationUnattainable`] (without
/// `nearest`), [`Error::Unreachable`], [`Error::Singular`] (tool on the base axis with a
/// vertical approach axis), [`Error::JointLimits`].
pub fn closed_form(model: &ArmModel, target: &Pose, opts: &IkOptions) -> Result<IkSolutions> {
    let g = geometry(model)?;
    check_pose("target", target)?;
    if !(opts.orientation_tolerance >= 0.0 && opts.orientation_tolerance.is_finite()) {
        return Err(Error::InvalidArgument {
            what: "orientation_tolerance",
            reason: format!("must be finite and >= 0, got {}", opts.orientation_tolerance),
        });
    }
    let z0 = Vec3::z();
    let plane = |pose: &Pose| -> Result<(f64, f64)> {
        let a: Vec3 = pose.rot.column(2).into_owned();
        let p_w = pose.pos - a * g.d5;
        let th1 = front_theta1(&p_w, &pose.pos, &a)?;
        let angle = a.dot(&plane_normal(th1)).clamp(-1.0, 1.0).asin();
        Ok((th1, angle))
    };
    let (mut th1, angle) = plane(target)?;
    let mut attained = *target;
    if angle.abs() > opts.orientation_tolerance {
        if !opts.nearest {
            return Err(Error::OrientationUnattainable {
                arm: model.name.clone(),
                angle,
            });
        }
        attained = nearest_pose(model, target)?;
        th1 = plane(&attained)?.0;
    }

    let a: Vec3 = attained.rot.column(2).into_owned();
    let x_t: Vec3 = attained.rot.column(0).into_owned();
    let p_w = attained.pos - a * g.d5;
    let shoulder = z0 * g.d1;

    // Planar 2R in frame 1 (same distance for both sides).
    let (s1, c1) = th1.sin_cos();
    let x_front = c1 * p_w.x + s1 * p_w.y;
    let y_plane = -(p_w.z - g.d1);
    let r = x_front.hypot(y_plane);
    let (min_reach, max_reach) = ((g.a2.abs() - g.a3.abs()).abs(), g.a2.abs() + g.a3.abs());
    let unreachable = |excess: f64| Error::Unreachable {
        arm: model.name.clone(),
        distance: (p_w - shoulder).norm(),
        min_reach,
        max_reach,
        excess,
    };
    if r > max_reach + BOUNDARY_TOL {
        return Err(unreachable(r - max_reach));
    }
    if r < min_reach - BOUNDARY_TOL {
        return Err(unreachable(min_reach - r));
    }
    // The elbow angle magnitude; on the boundary the arm is straight or folded.
    let boundary = r >= max_reach - BOUNDARY_TOL || r <= min_reach + BOUNDARY_TOL;
    // The outer boundary is cos(theta3) = sign(a2 a3), the inner one the opposite (with
    // a3 < 0, theta3 = 0 folds the arm).
    let th3_mag = if r >= max_reach - BOUNDARY_TOL {
        (g.a2 * g.a3).signum().acos()
    } else if r <= min_reach + BOUNDARY_TOL {
        (-(g.a2 * g.a3).signum()).acos()
    } else {
        ((r * r - g.a2 * g.a2 - g.a3 * g.a3) / (2.0 * g.a2 * g.a3))
            .clamp(-1.0, 1.0)
            .acos()
    };
    // In frame 1 coordinates, elbow x wrist = a2 a3 sin(theta3); "up" is a positive
    // cross product about z1 on the front side, where z1 = z0 x x1.
    let up_sign = (g.a2 * g.a3).signum();

    let mut solutions: Vec<Vec<f64>> = Vec::with_capacity(4);
    for (side, th1_side) in [(1.0, th1), (-1.0, th1 + PI)] {
        let (s1, c1) = th1_side.sin_cos();
        let x1 = Vec3::new(c1, s1, 0.0);
        let y1 = -z0;
        let z1 = Vec3::new(-s1, c1, 0.0);
        let x = x1.dot(&(p_w - shoulder));
        let y = y1.dot(&(p_w - shoulder));
        // theta2 + theta3 + theta4: the approach axis in frame 1 is (-s234, c234, 0).
        let th234 = (-x1.dot(&a)).atan2(y1.dot(&a));
        let (s234, c234) = th234.sin_cos();
        let x4 = x1 * c234 + y1 * s234;
        let y4 = -z1;
        let th5 = x_t.dot(&y4).atan2(x_t.dot(&x4));
        let elbows: &[f64] = if boundary { &[1.0] } else { &[1.0, -1.0] };
        for &elbow in elbows {
            let th3 = elbow * side * up_sign * th3_mag;
            let (s3, c3) = th3.sin_cos();
            let th2 = y.atan2(x) - (g.a3 * s3).atan2(g.a2 + g.a3 * c3);
            let th4 = th234 - th2 - th3;
            let theta = [th1_side, th2, th3, th4, th5];
            solutions.push(
                theta
                    .iter()
                    .zip(g.offset)
                    .map(|(t, o)| wrap(t - o))
                    .collect(),
            );
        }
    }

    if model.limits.is_some() {
        let found = solutions.len();
        solutions = solutions.into_iter().filter_map(|q| within_joint_limits(model, q).ok()).collect();
        if solutions.is_empty() {
            return Err(Error::JointLimits {
                arm: model.name.clone(),
                solutions: found,
            });
        }
    }
    Ok(IkSolutions { solutions, attained })
}

/// Index of the solution nearest `reference` in wrapped-angle distance
/// (sum of squared differences, each wrapped to `(-pi, pi]`). `None` when there are no
/// solutions, or `reference` is not finite or has another length than the solutions.
pub fn nearest_solution(solutions: &[Vec<f64>], reference: &[f64]) -> Option<usize> {
    if reference.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut best: Option<(usize, f64)> = None;
    for (i, q) in solutions.iter().enumerate() {
        if q.len() != reference.len() {
            return None;
        }
        let d: f64 = q.iter().zip(reference).map(|(a, b)| wrap(a - b).powi(2)).sum();
        if best.is_none_or(|(_, bd)| d < bd) {
            best = Some((i, d));
        }
    }
    best.map(|(i, _)| i)
}

/// Numeric inverse kinematics of any DH arm: damped least squares (steps
/// `dq = J_w^T (J_w J_w^T + lambda^2 I)^-1 e_w`, `lambda` adapted as Levenberg-Marquardt does) on the 6-D pose error
/// `[p_target - p; rotation_vector(R_target R^T)]`, world-aligned in the base frame like
/// the Jacobian rows `[v; omega]`, with the orientation rows weighted by
/// `orientation_weight`. Starts from `seed`; the result is not wrapped, so it stays on
/// the seed's branch. Works in `data` (forward kinematics and Jacobian fields); the only
/// allocation is the returned vector.
///
/// Converged when `|p error| <= tolerance` (m) and `|rotation error| <= tolerance` (rad).
/// `max_iterations` counts trial steps (each one forward kinematics; accepted ones also
/// a Jacobian).
/// A pose the arm cannot take (e.g. a 5-DOF arm and an out-of-plane orientation), a
/// seed in the basin of a singularity or too few iterations give
/// [`Error::NoConvergence`] with the residual (the larger of the two norms), or
/// [`Error::BeyondReach`] where the target is farther than [`max_reach`]. With joint
/// limits the solution is moved into them by whole turns where that does it, else
/// [`Error::JointLimits`]. Near a
/// singular target (smallest singular value of `J` below ~1e-4 m, e.g. a stretched
/// elbow) two solutions nearly coincide and convergence is only linear: raise
/// `max_iterations` or start from the closed form where there is one.
pub fn numeric(
    model: &ArmModel,
    data: &mut ArmData,
    target: &Pose,
    seed: &[f64],
    opts: &NumericIkOptions,
) -> Result<Vec<f64>> {
    let n = model.dof();
    check_vector("seed", seed, n)?;
    check_pose("target", target)?;
    if data.frame.len() != n + 1 || data.jacobian.ncols() != n {
        return Err(Error::InvalidArgument {
            what: "data",
            reason: format!("workspace built for another arm than {} ({} joints)", model.name, n),
        });
    }
    let positive = |what: &'static str, v: f64, zero_ok: bool| -> Result<()> {
        if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
            Ok(())
        } else {
            Err(Error::InvalidArgument {
                what,
                reason: format!("must be finite and {} 0, got {v}", if zero_ok { ">=" } else { ">" }),
            })
        }
    };
    positive("tolerance", opts.tolerance, false)?;
    positive("damping", opts.damping, true)?;
    positive("orientation_weight", opts.orientation_weight, false)?;
    if opts.damping > STALL_DAMPING {
        return Err(Error::InvalidArgument {
            what: "damping",
            reason: format!(
                "must be at most {STALL_DAMPING:e} m^2, got {:e}: a step that damped does not move, and the solver would stop before its first",
                opts.damping
            ),
        });
    }
    if !(MIN_ORIENTATION_WEIGHT..=MAX_ORIENTATION_WEIGHT).contains(&opts.orientation_weight) {
        return Err(Error::InvalidArgument {
            what: "orientation_weight",
            reason: format!(
                "must be from {MIN_ORIENTATION_WEIGHT:e} to {MAX_ORIENTATION_WEIGHT:e} m/rad, got {:e}: its square weighs the orientation error against the position's, and beyond these it overflows or drops out",
                opts.orientation_weight
            ),
        });
    }
    if opts.max_iterations == 0 {
        return Err(Error::InvalidArgument {
            what: "max_iterations",
            reason: "must be at least 1".into(),
        });
    }
    // J J^T (6 x 6) of a 6 x n Jacobian has rank at most n: below six joints an undamped
    // step is singular at every q. Said here rather than left to the factorisation, whose
    // last pivot then comes out as rounding noise of either sign.
    if opts.damping == 0.0 && n < 6 {
        return Err(Error::Singular {
            during: "numeric IK",
            detail: format!(
                "{}: J J^T of its 6 x {n} Jacobian has rank at most {n} < 6, so undamped steps are singular (damping must be > 0)",
                model.name
            ),
        });
    }

    let w = opts.orientation_weight;
    let floor = opts.damping * DAMPING_FLOOR;
    let mut lambda2 = opts.damping;
    let mut nu = 2.0;
    let mut q = seed.to_vec();
    let mut trial = seed.to_vec();
    forward_kinematics(model, data, &q);
    let (mut e, mut residual) = pose_error(target, data.tool(), w);
    let mut iterations = 0;
    while residual.is_finite() && residual > opts.tolerance && iterations < opts.max_iterations {
        // data holds the kinematics of q here.
        jacobian(model, data);
        let row_w = |k: usize| if k < 3 { 1.0 } else { w };
        let mut jjt = Matrix6::<f64>::zeros();
        for r in 0..6 {
            for c in 0..=r {
                let mut s = 0.0;
                for j in 0..n {
                    s += data.jacobian[(r, j)] * data.jacobian[(c, j)];
                }
                s *= row_w(r) * row_w(c);
                jjt[(r, c)] = s;
                jjt[(c, r)] = s;
            }
        }
        // Marquardt: retry with more damping until a step lowers the weighted error.
        let mut accepted = false;
        while !accepted && iterations < opts.max_iterations && lambda2 <= STALL_DAMPING {
            iterations += 1;
            let mut a = jjt;
            for k in 0..6 {
                a[(k, k)] += lambda2;
            }
            let Some(ch) = a.cholesky() else {
                return Err(Error::Singular {
                    during: "numeric IK",
                    detail: format!(
                        "{}: J J^T + damping I is not positive definite at q = {q:?} (damping = {:e}; a rank-deficient Jacobian needs damping > 0)",
                        model.name, opts.damping
                    ),
                });
            };
            let y = ch.solve(&e);
            // dq = J_w^T y, scaled down as a whole if any joint would move more than MAX_STEP.
            let mut largest: f64 = 0.0;
            for j in 0..n {
                let mut s = 0.0;
                for k in 0..6 {
                    s += data.jacobian[(k, j)] * row_w(k) * y[k];
                }
                data.scratch[j] = s;
                largest = largest.max(s.abs());
            }
            let scale = if largest > MAX_STEP { MAX_STEP / largest } else { 1.0 };
            for (j, t) in trial.iter_mut().enumerate() {
                *t = q[j] + scale * data.scratch[j];
            }
            forward_kinematics(model, data, &trial);
            let (e_t, residual_t) = pose_error(target, data.tool(), w);
            // Nielsen's update of the damping from the gain ratio (actual over predicted
            // decrease of |e|^2; the linear model predicts e - J dq = lambda^2 y).
            let predicted = if scale == 1.0 {
                e.norm_squared() - lambda2 * lambda2 * y.norm_squared()
            } else {
                e.norm_squared() - (e - (jjt * y) * scale).norm_squared()
            };
            let rho = (e.norm_squared() - e_t.norm_squared()) / predicted.max(f64::MIN_POSITIVE);
            if e_t.norm_squared() < e.norm_squared() {
                q.copy_from_slice(&trial);
                e = e_t;
                residual = residual_t;
                lambda2 = (lambda2 * (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0)).max(floor);
                nu = 2.0;
                accepted = true;
            } else {
                lambda2 *= nu;
                nu *= 2.0;
            }
        }
        if !accepted {
            // Out of iterations, or no step lowers the error: a (local) minimum.
            break;
        }
    }
    if residual <= opts.tolerance {
        return within_joint_limits(model, q);
    }
    // Farther than any configuration reaches: say so, rather than that it did not converge.
    let (distance, max_reach) = (target.pos.norm(), max_reach(model));
    if distance > max_reach {
        return Err(Error::BeyondReach {
            arm: model.name.clone(),
            distance,
            max_reach,
            excess: distance - max_reach,
        });
    }
    Err(Error::NoConvergence {
        solver: "numeric IK",
        iterations,
        residual,
        tolerance: opts.tolerance,
    })
}

/// How far from its base origin an arm's tool can be at most, m: each joint moves the
/// next frame's origin by `d` along one axis and `a` along a perpendicular one, so no
/// configuration puts the tool beyond the sum of `sqrt(a^2 + d^2)` (a bound, reached by
/// a stretched arm whose offsets line up).
pub fn max_reach(model: &ArmModel) -> f64 {
    model.joints.iter().map(|j| j.a.hypot(j.d)).sum()
}

/// `q` shifted by whole turns into the joint limits where a turn does it, as the closed
/// form's solutions are; [`Error::JointLimits`] where a joint cannot be (the numeric
/// solution stays on its seed's branch: another seed may find one within them).
fn within_joint_limits(model: &ArmModel, mut q: Vec<f64>) -> Result<Vec<f64>> {
    let Some(limits) = &model.limits else { return Ok(q) };
    let fits = q.iter_mut().zip(limits).all(|(v, lim)| {
        for cand in [*v, *v + TAU, *v - TAU] {
            if cand >= lim.lower && cand <= lim.upper {
                *v = cand;
                return true;
            }
        }
        false
    });
    if fits {
        Ok(q)
    } else {
        Err(Error::JointLimits { arm: model.name.clone(), solutions: 1 })
    }
}

/// The weighted 6-D error `[p_t - p; w rotation_vector(R_t R^T)]` and the convergence
/// residual `max(|p error| (m), |rotation error| (rad))`.
#[inline]
fn pose_error(target: &Pose, tool: &Pose, w: f64) -> (Vector6<f64>, f64) {
    let e_p = target.pos - tool.pos;
    let e_r = rotation_vector(&(target.rot * tool.rot.transpose()));
    let residual = e_p.norm().max(e_r.norm());
    (
        Vector6::new(e_p.x, e_p.y, e_p.z, w * e_r.x, w * e_r.y, w * e_r.z),
        residual,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::tests::Rng;
    use crate::model::{ArmSpec, DhJoint, JointLimit};

    fn fk(model: &ArmModel, q: &[f64]) -> Pose {
        let mut d = ArmData::new(model);
        forward_kinematics(model, &mut d, q);
        *d.tool()
    }

    fn pose_err(a: &Pose, b: &Pose) -> (f64, f64) {
        ((a.pos - b.pos).norm(), (a.rot - b.rot).abs().max())
    }

    fn same_angles(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.iter().zip(b).all(|(x, y)| wrap(x - y).abs() < tol)
    }

    /// A paper-structured arm with other lengths, a negative a3 and nonzero offsets.
    fn odd_arm() -> ArmModel {
        let p = ArmModel::paper();
        let dh = |offset, d, a, alpha| DhJoint { offset, d, a, alpha };
        ArmModel::new(ArmSpec {
            name: "odd".into(),
            joints: vec![
                dh(0.3, 0.3, 0.0, -FRAC_PI_2),
                dh(-0.7, 0.0, 0.35, 0.0),
                dh(1.1, 0.0, -0.22, 0.0),
                dh(0.2, 0.0, 0.0, -FRAC_PI_2),
                dh(-2.5, 0.09, 0.0, 0.0),
            ],
            links: p.links.clone(),
            limits: None,
            base: p.base,
        })
        .unwrap()
    }

    #[test]
    fn closed_form_reproduces_every_random_reachable_pose_with_four_solutions() {
        for model in [ArmModel::paper(), odd_arm()] {
            let mut rng = Rng(42);
            for _ in 0..2000 {
                let q = rng.vec(5, -PI, PI);
                let target = fk(&model, &q);
                let sols = closed_form(&model, &target, &IkOptions::default()).unwrap();
                assert_eq!(sols.solutions.len(), 4, "{} q = {q:?}", model.name);
                assert_eq!(sols.attained, target);
                for s in &sols.solutions {
                    let (ep, er) = pose_err(&fk(&model, s), &target);
                    assert!(ep < 1e-12 && er < 1e-12, "{}: q = {q:?} sol {s:?}: {ep:e} {er:e}", model.name);
                    assert!(s.iter().all(|v| *v > -PI && *v <= PI));
                }
                assert!(
                    sols.solutions.iter().any(|s| same_angles(s, &q, 1e-9)),
                    "{}: q = {q:?} not among {:?}",
                    model.name,
                    sols.solutions
                );
                let best = nearest_solution(&sols.solutions, &q).unwrap();
                assert!(same_angles(&sols.solutions[best], &q, 1e-9));
                // The four are distinct configurations.
                for i in 0..4 {
                    for j in 0..i {
                        assert!(!same_angles(&sols.solutions[i], &sols.solutions[j], 1e-6));
                    }
                }
            }
        }
    }

    #[test]
    fn solution_order_is_front_up_front_down_back_up_back_down() {
        let model = ArmModel::paper();
        let mut d = ArmData::new(&model);
        let mut rng = Rng(5);
        for _ in 0..200 {
            let q = rng.vec(5, -PI, PI);
            let target = fk(&model, &q);
            let sols = closed_form(&model, &target, &IkOptions::default()).unwrap();
            let p_w = target.pos - target.rot.column(2) * 0.148;
            for (k, s) in sols.solutions.iter().enumerate() {
                forward_kinematics(&model, &mut d, s);
                let shoulder = d.frame[1].pos;
                let elbow = d.frame[2].pos;
                // front: x1 points toward the wrist centre (horizontally).
                let x1 = d.frame[1].rot.column(0).into_owned();
                let front = x1.dot(&horizontal(&p_w)) > 0.0;
                assert_eq!(front, k < 2, "solution {k} of q = {q:?}");
                // up: elbow left of shoulder -> wrist seen with the front direction right.
                let h = if k < 2 { x1 } else { -x1 };
                let m = Vec3::z().cross(&h);
                let up = (elbow - shoulder).cross(&(p_w - shoulder)).dot(&m) > 0.0;
                assert_eq!(up, k % 2 == 0, "solution {k} of q = {q:?}");
            }
        }
    }

    #[test]
    fn wrist_centre_on_the_base_axis_is_solved_from_the_tool_position() {
        let model = ArmModel::paper();
        // Wrist centre exactly above the base, approach axis tilted: theta1 comes from p.
        for tilt in [0.3f64, 1.0, -2.0] {
            let a = Vec3::new(tilt.sin(), 0.0, -tilt.cos());
            let x = Vec3::new(0.0, 1.0, 0.0).cross(&a);
            let rot = Mat3::from_columns(&[x, a.cross(&x), a]);
            for offset in [0.0, 1e-13, 1e-9, 1e-6] {
                let p_w = Vec3::new(offset, 0.0, 0.3);
                let target = Pose::new(rot, p_w + a * 0.148);
                let sols = closed_form(&model, &target, &IkOptions::default()).unwrap();
                assert!(!sols.solutions.is_empty());
                for s in &sols.solutions {
                    let (ep, er) = pose_err(&fk(&model, s), &target);
                    assert!(ep < 1e-12 && er < 1e-12, "tilt {tilt} offset {offset}: {ep:e} {er:e}");
                }
            }
        }
        // Tool and wrist centre on the axis, approach vertical: theta1 is free.
        let target = Pose::new(Mat3::identity(), Vec3::new(0.0, 0.0, 0.4));
        assert!(matches!(
            closed_form(&model, &target, &IkOptions::default()),
            Err(Error::Singular { .. })
        ));
    }

    #[test]
    fn elbow_straight_and_folded_poses_have_two_solutions() {
        // (model, q3 with theta3 = 0 or pi, whether the original q must come back: with
        // a2 = a3 the folded paper arm puts the wrist centre on the shoulder, theta2 free).
        for (model, q3, unique) in [
            (ArmModel::paper(), 0.0, true),
            (ArmModel::paper(), PI, false),
            (odd_arm(), -1.1, true),
            (odd_arm(), PI - 1.1, true),
        ] {
            let q = [0.4, -0.6, q3, 0.9, -1.3];
            let target = fk(&model, &q);
            let sols = closed_form(&model, &target, &IkOptions::default()).unwrap();
            assert_eq!(sols.solutions.len(), 2, "{} q3 = {q3}", model.name);
            for s in &sols.solutions {
                let (ep, er) = pose_err(&fk(&model, s), &target);
                assert!(ep < 1e-12 && er < 1e-12, "{} q3 = {q3}: {ep:e} {er:e} {s:?}", model.name);
            }
            if unique {
                assert!(sols.solutions.iter().any(|s| same_angles(s, &q, 1e-9)), "{} q3 = {q3}", model.name);
            }
        }
    }

    #[test]
    fn out_of_reach_reports_the_excess_distance() {
        let model = ArmModel::paper();
        // Approach axis straight down; wrist centre 0.5 m in front of the shoulder.
        let rot = Mat3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let (c, s) = (0.7f64.cos(), 0.7f64.sin());
        let p_w = Vec3::new(0.5 * c, 0.5 * s, 0.125);
        let target = Pose::new(rot, p_w + rot.column(2) * 0.148);
        match closed_form(&model, &target, &IkOptions::default()) {
            Err(Error::Unreachable { distance, max_reach, excess, .. }) => {
                assert!((distance - 0.5).abs() < 1e-12);
                assert!((max_reach - 0.4).abs() < 1e-15);
                assert!((excess - 0.1).abs() < 1e-12);
            }
            other => panic!("expected Unreachable, got {other:?}"),
        }
        // The odd arm has an inner boundary |0.35 - 0.22| = 0.13 m.
        let odd = odd_arm();
        let p_w = Vec3::new(0.05, 0.0, 0.3);
        let target = Pose::new(rot, p_w + rot.column(2) * 0.09);
        match closed_form(&odd, &target, &IkOptions::default()) {
            Err(Error::Unreachable { min_reach, excess, .. }) => {
                assert!((min_reach - 0.13).abs() < 1e-15);
                assert!((excess - 0.08).abs() < 1e-12);
            }
            other => panic!("expected Unreachable, got {other:?}"),
        }
    }

    #[test]
    fn out_of_plane_orientation_fails_or_projects_to_the_nearest_attainable_pose() {
        let mut rng = Rng(9);
        for model in [ArmModel::paper(), odd_arm()] {
            let mut checked = 0;
            for _ in 0..300 {
                let q = rng.vec(5, -PI, PI);
                let reachable = fk(&model, &q);
                // Tilt the approach axis out of the plane by rotating about the in-plane
                // horizontal direction through the tool.
                let ph = horizontal(&reachable.pos);
                if ph.norm() < 1e-3 {
                    continue;
                }
                let tilt = rng.uniform(0.01, 0.5);
                let axis = ph.normalize();
                let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), tilt);
                let target = Pose::new(r.matrix() * reachable.rot, reachable.pos);
                match closed_form(&model, &target, &IkOptions::default()) {
                    Err(Error::OrientationUnattainable { angle, .. }) => assert!(angle.abs() > 1e-9),
                    other => panic!("expected OrientationUnattainable, got {other:?}"),
                }
                let opts = IkOptions { nearest: true, ..IkOptions::default() };
                let sols = match closed_form(&model, &target, &opts) {
                    Ok(s) => s,
                    // Projecting may move the wrist centre out of reach.
                    Err(Error::Unreachable { .. }) => continue,
                    Err(e) => panic!("{e}"),
                };
                let att = sols.attained;
                assert!((att.pos - target.pos).norm() == 0.0);
                // Approach axis: the normalised projection of the target's onto the
                // vertical plane through the tool origin.
                let n = Vec3::z().cross(&ph).normalize();
                let a = target.rot.column(2).into_owned();
                let proj = (a - n * a.dot(&n)).normalize();
                assert!((att.rot.column(2) - proj).norm() < 1e-14);
                assert!((att.rot.transpose() * att.rot - Mat3::identity()).abs().max() < 1e-14);
                // x axis: the target's orthogonalised against the new approach axis.
                let x = target.rot.column(0).into_owned();
                assert!((att.rot.column(0) - (x - proj * x.dot(&proj)).normalize()).norm() < 1e-14);
                assert!(!sols.solutions.is_empty());
                for s in &sols.solutions {
                    let (ep, er) = pose_err(&fk(&model, s), &att);
                    assert!(ep < 1e-12 && er < 1e-12);
                }
                checked += 1;
            }
            assert!(checked > 100, "{checked}");
        }
    }

    #[test]
    fn joint_limits_drop_solutions_and_shift_by_two_pi() {
        let base = ArmModel::paper();
        let q = [0.2, -0.9, 1.1, 0.4, 2.9];
        let target = fk(&base, &q);
        let all = closed_form(&base, &target, &IkOptions::default()).unwrap().solutions;
        assert_eq!(all.len(), 4);
        // Limits that admit only q3 > 0 and joint 5 in [0, 2 pi].
        let limits = vec![
            JointLimit { lower: -PI, upper: PI },
            JointLimit { lower: -PI, upper: PI },
            JointLimit { lower: 0.0, upper: PI },
            JointLimit { lower: -PI, upper: PI },
            JointLimit { lower: 0.0, upper: TAU },
        ];
        let mut spec = crate::model::presets::paper_arm_spec("limited", Pose::identity());
        spec.limits = Some(limits.clone());
        let limited = ArmModel::new(spec.clone()).unwrap();
        let got = closed_form(&limited, &target, &IkOptions::default()).unwrap().solutions;
        let expected: Vec<&Vec<f64>> = all.iter().filter(|s| s[2] >= 0.0).collect();
        assert_eq!(got.len(), expected.len());
        for (g, e) in got.iter().zip(expected) {
            assert!(same_angles(g, e, 1e-15));
            assert!(limited.within_limits(g), "{g:?}");
        }
        // Nothing fits joint 1 in a window that no solution's theta1 falls in.
        spec.limits = Some(
            limits
                .iter()
                .enumerate()
                .map(|(i, l)| if i == 0 { JointLimit { lower: 1.0, upper: 1.5 } } else { *l })
                .collect(),
        );
        let none = ArmModel::new(spec).unwrap();
        assert!(matches!(
            closed_form(&none, &target, &IkOptions::default()),
            Err(Error::JointLimits { solutions: 4, .. })
        ));
    }

    #[test]
    fn other_structures_are_refused_and_bad_targets_rejected() {
        let puma = ArmModel::puma560();
        assert!(!supports_closed_form(&puma));
        assert!(supports_closed_form(&ArmModel::paper()) && supports_closed_form(&odd_arm()));
        match closed_form(&puma, &Pose::identity(), &IkOptions::default()) {
            Err(e @ Error::Unsupported { .. }) => assert!(e.to_string().contains("numeric")),
            other => panic!("{other:?}"),
        }
        let mut spec = crate::model::presets::paper_arm_spec("d3", Pose::identity());
        spec.joints[2].d = 0.01;
        assert!(!supports_closed_form(&ArmModel::new(spec).unwrap()));
        let model = ArmModel::paper();
        let mut bad = fk(&model, &[0.1, 0.2, 0.3, 0.4, 0.5]);
        bad.rot[(0, 0)] *= 1.01;
        assert!(matches!(
            closed_form(&model, &bad, &IkOptions::default()),
            Err(Error::InvalidArgument { .. })
        ));
        bad.pos.x = f64::NAN;
        assert!(matches!(
            closed_form(&model, &bad, &IkOptions::default()),
            Err(Error::NonFinite { .. })
        ));
        assert_eq!(nearest_solution(&[], &[0.0; 5]), None);
        assert_eq!(nearest_solution(&[vec![0.0; 5]], &[f64::NAN; 5]), None);
        assert_eq!(nearest_solution(&[vec![0.0; 5]], &[0.0; 4]), None);
        // Wrapped distance: 3.1 and -3.1 are 0.083 apart, not 6.2.
        assert_eq!(nearest_solution(&[vec![0.0], vec![3.1]], &[-3.1]), Some(1));
    }

    #[test]
    fn numeric_ik_converges_for_the_puma_from_a_seed_near_a_solution() {
        let model = ArmModel::puma560();
        let mut data = ArmData::new(&model);
        let mut rng = Rng(3);
        let mut solved = 0;
        while solved < 200 {
            let q = rng.vec(6, -PI, PI);
            // Near-singular targets converge only linearly (see `numeric`); a random q
            // lands there now and then.
            forward_kinematics(&model, &mut data, &q);
            jacobian(&model, &mut data);
            if data.jacobian.singular_values().min() < 1e-4 {
                continue;
            }
            solved += 1;
            let target = fk(&model, &q);
            let seed: Vec<f64> = q.iter().map(|v| v + rng.uniform(-0.1, 0.1)).collect();
            let sol = numeric(&model, &mut data, &target, &seed, &NumericIkOptions::default())
                .unwrap_or_else(|e| panic!("q = {q:?}: {e}"));
            let (ep, er) = pose_err(&fk(&model, &sol), &target);
            assert!(ep < 1e-12 && er < 1e-12, "{ep:e} {er:e}");
        }
        // The paper arm and an attainable pose also converge, to the closed-form branch.
        let paper = ArmModel::paper();
        let mut pdata = ArmData::new(&paper);
        for _ in 0..100 {
            let q = rng.vec(5, -PI, PI);
            let target = fk(&paper, &q);
            let seed: Vec<f64> = q.iter().map(|v| v + rng.uniform(-0.05, 0.05)).collect();
            let sol = numeric(&paper, &mut pdata, &target, &seed, &NumericIkOptions::default()).unwrap();
            let (ep, er) = pose_err(&fk(&paper, &sol), &target);
            assert!(ep < 1e-12 && er < 1e-12);
        }
    }

    #[test]
    fn numeric_ik_of_an_unattainable_orientation_does_not_converge() {
        let model = ArmModel::paper();
        let mut data = ArmData::new(&model);
        let q = [0.3, -0.5, 0.9, 0.2, 0.1];
        let reachable = fk(&model, &q);
        let axis = nalgebra::Unit::new_normalize(horizontal(&reachable.pos));
        let r = nalgebra::Rotation3::from_axis_angle(&axis, 0.2);
        let target = Pose::new(r.matrix() * reachable.rot, reachable.pos);
        match numeric(&model, &mut data, &target, &q, &NumericIkOptions::default()) {
            Err(Error::NoConvergence { iterations, residual, .. }) => {
                assert!(iterations <= 200);
                assert!(residual > 1e-3);
            }
            other => panic!("expected NoConvergence, got {other:?}"),
        }
        // Bad options and inputs are errors, not loops or NaNs.
        let bad = NumericIkOptions { tolerance: 0.0, ..NumericIkOptions::default() };
        assert!(matches!(numeric(&model, &mut data, &target, &q, &bad), Err(Error::InvalidArgument { .. })));
        assert!(matches!(
            numeric(&model, &mut data, &target, &[0.0; 4], &NumericIkOptions::default()),
            Err(Error::Shape { .. })
        ));
        let undamped = NumericIkOptions { damping: 0.0, ..NumericIkOptions::default() };
        assert!(matches!(numeric(&model, &mut data, &target, &q, &undamped), Err(Error::Singular { .. })));
    }

    /// A general arm's numeric IK keeps its joint limits as the closed form does: a
    /// solution outside them by a whole turn is moved in, one outside them otherwise is
    /// refused; and a target beyond every configuration's reach says so.
    #[test]
    fn numeric_ik_keeps_the_joint_limits_and_knows_when_a_pose_is_beyond_reach() {
        use crate::model::{presets::puma560_spec, JointLimit};
        let q = [0.4, -0.7, 0.5, 0.3, 0.9, -0.2];
        let free = ArmModel::puma560();
        let target = fk(&free, &q);
        let mut data = ArmData::new(&free);
        let opts = NumericIkOptions::default();
        // Limits around q, but joint 1 only on the next turn: found, moved in by 2 pi.
        let mut spec = puma560_spec("limited", Pose::identity());
        let mut limits: Vec<JointLimit> = q.iter().map(|v| JointLimit { lower: v - 0.5, upper: v + 0.5 }).collect();
        limits[0] = JointLimit { lower: q[0] + TAU - 0.5, upper: q[0] + TAU + 0.5 };
        spec.limits = Some(limits.clone());
        let limited = ArmModel::new(spec.clone()).unwrap();
        let seed: Vec<f64> = q.iter().map(|v| v + 0.05).collect();
        let sol = numeric(&limited, &mut data, &target, &seed, &opts).unwrap();
        assert!(limited.within_limits(&sol), "{sol:?}");
        assert!((sol[0] - (q[0] + TAU)).abs() < 1e-9, "{sol:?}");
        let (ep, er) = pose_err(&fk(&limited, &sol), &target);
        assert!(ep < 1e-12 && er < 1e-12);
        // Joint 3 held away from the only solution near the seed: refused, not returned.
        limits[2] = JointLimit { lower: q[2] + 1.0, upper: q[2] + 2.0 };
        spec.limits = Some(limits);
        let tight = ArmModel::new(spec).unwrap();
        assert!(matches!(numeric(&tight, &mut data, &target, &seed, &opts), Err(Error::JointLimits { solutions: 1, .. })));
        // The reach bound holds at every configuration, and beyond it the error says so.
        let bound = max_reach(&free);
        let mut rng = Rng(11);
        for _ in 0..2000 {
            let p = fk(&free, &rng.vec(6, -PI, PI)).pos.norm();
            assert!(p <= bound + 1e-12, "{p} > {bound}");
        }
        let far = Pose::new(target.rot, target.pos * (1.2 * bound / target.pos.norm()));
        match numeric(&free, &mut data, &far, &seed, &opts) {
            Err(Error::BeyondReach { distance, max_reach: m, excess, .. }) => {
                assert!((distance - 1.2 * bound).abs() < 1e-12 && m == bound && (excess - 0.2 * bound).abs() < 1e-12);
            }
            other => panic!("expected BeyondReach, got {other:?}"),
        }
    }

    #[test]
    fn wrap_lands_in_the_half_open_interval() {
        for (x, w) in [(PI, PI), (-PI, PI), (3.0 * PI, PI), (0.5, 0.5), (-0.5 - TAU, -0.5)] {
            assert!((wrap(x) - w).abs() < 1e-12, "{x}");
        }
    }
}

