//! Rigid-body dynamics of one arm: RNEA, CRBA, the Coriolis matrix, the Slotine-Li
//! regressor, forward dynamics and the energies; [`paired`]: the link-frame passes of two
//! arms at once.
//!
//! Conventions (DESIGN.md §2): link i is attached to DH frame i and its spatial inertia
//! `model.inertia[i]` is about frame i's origin, in frame i; joint i rotates about
//! `z_{i-1}`, so its motion subspace in frame i-1 is `s = [0; e_z]`. Link quantities of
//! `ArmData` (`v`, `v_r`, `a`, `f`, `composite`) are in the link's own frame. Gravity is
//! `model.gravity_base` (world -z rotated into the base) and enters as the base
//! acceleration `a_0 = [-g; 0]`.
//!
//! The Coriolis factorisation is the Christoffel-consistent one (Niemeyer & Slotine 1991;
//! Echeandia & Wensing 2021): every body contributes `I a_r + B(v) v_r` with
//! `B(v) w = 1/2 [v x* I w - I (v x w) + w x* I v]` ([`coriolis_wrench`]), so that
//! `Mdot - 2C` is skew (what the paper's eq. 37 needs of `C_i`) and
//! `Y(q, qd, qd_r, qdd_r) rho = M qdd_r + C(q, qd) qd_r + g` (the linearity behind eq. 39)
//! uses the same `C` as [`coriolis_matrix`]. The arm model is the paper's eq. (13),
//! `M_i qdd_i + C_i qd_i + G_i = tau_i + J^T F_i`, without the grasp wrench here;
//! [`forward_dynamics`] is eq. (14).
//!
//! Every kernel takes `q` (and the rates) as slices trusted to have length n and runs
//! forward kinematics itself; the `*_checked` wrappers validate length and finiteness
//! first. None of the kernels allocates.

use crate::error::{check_vector, Error, Result};
use crate::kinematics::{forward_kinematics, ArmData, DhStep};
use crate::linalg::{back_substitute_inv, cholesky_slice_inv, forward_substitute_inv};
use crate::model::{ArmModel, Link};
use crate::pair::Lane;
use nalgebra::Vector3;
use crate::spatial::{body_regressor, coriolis_wrench, skew, Force, Mat3, Motion, Pose, SpatialInertia, Vec3};

pub mod paired;
pub use paired::*;

/// Whether the gravity torques are part of a Slotine-Li evaluation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Gravity {
    /// `M qdd_r + C qd_r + g`.
    #[default]
    Included,
    /// `M qdd_r + C qd_r` (e.g. the columns of `C`).
    Excluded,
}

/// `e_z`, the joint axis in the joint's parent frame.
const EZ: Vec3 = Vec3::new(0.0, 0.0, 1.0);

/// The joint motion `s x` for a revolute joint about `z` of the parent frame.
#[inline(always)]
fn joint_motion(x: f64) -> Motion {
    Motion::new(Vec3::zeros(), EZ * x)
}

/// Forward pass: `data.v`, `data.v_r`, `data.a` for rates given by index.
/// `v_i = X_i (v_{i-1} + s qd_i)`, `v_r,i = X_i (v_r,{i-1} + s qd_r,i)`,
/// `a_i = X_i (a_{i-1} + s qdd_r,i + v_{i-1} x s qd_r,i)` with `a_0 = [-g; 0]` or 0.
/// `v_{i-1} x s qd_r,i` equals `v_i x s qd_r,i` since `s x s = 0`: the reference
/// acceleration is `d/dt` of the reference velocity along the actual motion. With
/// `SAME_RATES` the caller promises `qd_r = qd`, and `v_r` is copied from `v`, not
/// transformed again.
#[inline(always)]
fn motion_pass<const SAME_RATES: bool>(
    model: &ArmModel,
    data: &mut ArmData,
    qd: impl Fn(usize) -> f64,
    qd_r: impl Fn(usize) -> f64,
    qdd_r: impl Fn(usize) -> f64,
    gravity: Gravity,
) {
    let mut v_prev = Motion::ZERO;
    let mut vr_prev = Motion::ZERO;
    let mut a_prev = match gravity {
        Gravity::Included => Motion::new(-model.gravity_base, Vec3::zeros()),
        Gravity::Excluded => Motion::ZERO,
    };
    let n = model.dof();
    // Every slice cut to n up front: the loop indexes them without bounds checks.
    let steps = &data.joint_dh[..n];
    let (v_out, vr_out, a_out) = (&mut data.v[..n], &mut data.v_r[..n], &mut data.a[..n]);
    for i in 0..n {
        let step = &steps[i];
        let v = step.motion_to_child(&v_prev.plus_joint(qd(i)));
        let vr = if SAME_RATES { v } else { step.motion_to_child(&vr_prev.plus_joint(qd_r(i))) };
        let a = step.motion_to_child(&(a_prev.plus_joint(qdd_r(i)) + v_prev.cross_joint(qd_r(i))));
        v_out[i] = v;
        vr_out[i] = vr;
        a_out[i] = a;
        v_prev = v;
        vr_prev = vr;
        a_prev = a;
    }
}

/// Body wrenches and backward pass: `data.f` (transmitted wrench onto link i, frame i)
/// and `data.tau`. With `SLOTINE_LI` the body wrench is `I a + B(v) v_r`, otherwise the
/// plain Newton-Euler `I a + v x* I v` (the same value when `v_r = v`, fewer flops).
#[inline(always)]
fn wrench_pass<const SLOTINE_LI: bool>(model: &ArmModel, data: &mut ArmData) {
    let n = model.dof();
    let inertias = &model.inertia[..n];
    let steps = &data.joint_dh[..n];
    let (v, v_r, a) = (&data.v[..n], &data.v_r[..n], &data.a[..n]);
    let f = &mut data.f[..n];
    let tau = &mut data.tau.as_mut_slice()[..n];
    for i in 0..n {
        let inertia = &inertias[i];
        let bias = if SLOTINE_LI {
            coriolis_wrench(inertia, &v[i], &v_r[i])
        } else {
            v[i].cross_force(&inertia.mul(&v[i]))
        };
        f[i] = inertia.mul(&a[i]) + bias;
    }
    for i in (1..n).rev() {
        let fp = steps[i].force_to_parent(&f[i]);
        tau[i] = fp.ang.z;
        f[i - 1] += fp;
    }
    // The base joint's torque is the z moment in frame 0, nothing else of the transform.
    tau[0] = steps[0].moment_z_in_parent(&f[0]);
}

/// Recursive Newton-Euler: `data.tau = M qdd + C qd + g`. Also fills `data.joint_dh`,
/// `data.frame`, `data.v`, `data.v_r` (= `v`), `data.a` and `data.f`.
pub fn rnea(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64], qdd: &[f64]) {
    forward_kinematics(model, data, q);
    motion_pass::<true>(model, data, |i| qd[i], |i| qd[i], |i| qdd[i], Gravity::Included);
    wrench_pass::<false>(model, data);
}

/// [`crba`] on the poses `data.joint_dh` of an earlier forward-kinematics pass.
pub fn crba_after_kinematics(model: &ArmModel, data: &mut ArmData) {
    crba_from_poses(model, data);
}

/// Slotine-Li form: `data.tau = M qdd_r + C(q, qd) qd_r [+ g]` with the
/// Christoffel-consistent `C`. With `qd_r = qd` this is [`rnea`].
pub fn slotine_li(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
) {
    forward_kinematics(model, data, q);
    motion_pass::<false>(model, data, |i| qd[i], |i| qd_r[i], |i| qdd_r[i], gravity);
    wrench_pass::<true>(model, data);
}

/// `I` of a child frame at `pose`, re-expressed about the parent origin in parent axes
/// (`X^T I X`): `h' = R h + m p`, `I_O' = R I_O R^T - ([R h][p] + [p][R h]) - m [p]^2`.
/// Written in `(m, h, I_O)` so that it is exact (no division by the mass), with the skew
/// products in closed form (`[a][b] + [b][a] = a b^T + b a^T - 2 (a.b) 1`,
/// `[p]^2 = p p^T - |p|^2 1`) and the symmetric result built from one triangle: the
/// CRBA's cost is mostly this function.
#[inline(always)]
pub(crate) fn inertia_to_parent(inertia: &SpatialInertia, pose: &Pose) -> SpatialInertia {
    let r = &pose.rot;
    let p = &pose.pos;
    let rh = r * inertia.h;
    let ri = r * inertia.i_o;
    let m = inertia.mass;
    // -([rh][p] + [p][rh]) - m [p]^2 = 2 (rh.p) 1 - rh p^T - p rh^T + m (|p|^2 1 - p p^T).
    let diag = 2.0 * rh.dot(p) + m * p.norm_squared();
    let mut i_o = Mat3::zeros();
    for c in 0..3 {
        for k in c..3 {
            let rir = ri[(k, 0)] * r[(c, 0)] + ri[(k, 1)] * r[(c, 1)] + ri[(k, 2)] * r[(c, 2)];
            let mut v = rir - rh[k] * p[c] - p[k] * rh[c] - m * p[k] * p[c];
            if k == c {
                v += diag;
            }
            i_o[(k, c)] = v;
            i_o[(c, k)] = v;
        }
    }
    SpatialInertia {
        mass: m,
        h: rh + p * m,
        i_o,
    }
}

/// CRBA on an already computed `data.joint_dh`.
fn crba_from_poses(model: &ArmModel, data: &mut ArmData) {
    crate::linalg::for_small_sizes!(crba_body, model.dof(), model, data)
}

#[inline(always)]
fn crba_body(model: &ArmModel, data: &mut ArmData, n: usize) {
    link_frame_backward::<false, f64>(
        &data.joint_dh[..n],
        &model.inertia,
        &mut [],
        &mut [],
        &mut data.composite[..n],
        &mut data.mass_matrix.as_mut_slice()[..n * n],
    );
}

/// Composite rigid body algorithm: `data.mass_matrix` (symmetric, both triangles) and
/// `data.composite` (composite inertia of links i..n in frame i).
pub fn crba(model: &ArmModel, data: &mut ArmData, q: &[f64]) {
    forward_kinematics(model, data, q);
    crba_from_poses(model, data);
}

/// Coriolis matrix `data.coriolis` with `Mdot - 2C` skew: column j is
/// `slotine_li(q, qd, e_j, 0, Gravity::Excluded)`, computed from one velocity pass and,
/// per column, only the links at and beyond joint j (links before it carry no reference
/// motion). Uses `data.v` and `data.f` as workspace.
pub fn coriolis_matrix(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) {
    forward_kinematics(model, data, q);
    motion_pass::<false>(model, data, |i| qd[i], |_| 0.0, |_| 0.0, Gravity::Excluded);
    let n = model.dof();
    for j in 0..n {
        let s = joint_motion(1.0);
        let v_parent = if j == 0 { Motion::ZERO } else { data.v[j - 1] };
        let mut vr = s;
        let mut a = v_parent.cross(&s);
        for i in j..n {
            let pose = &data.joint_pose(i);
            vr = vr.to_child(pose);
            a = a.to_child(pose);
            let inertia = &model.inertia[i];
            data.f[i] = inertia.mul(&a) + coriolis_wrench(inertia, &data.v[i], &vr);
        }
        let mut carried = Force::ZERO;
        for i in (0..n).rev() {
            if i >= j {
                carried += data.f[i];
            }
            carried = carried.to_parent(&data.joint_pose(i));
            data.coriolis[(i, j)] = carried.ang.z;
        }
    }
}

/// Gravity torques `data.gravity = g(q)` (RNEA at rest). Also overwrites `data.tau`.
pub fn gravity(model: &ArmModel, data: &mut ArmData, q: &[f64]) {
    forward_kinematics(model, data, q);
    motion_pass::<true>(model, data, |_| 0.0, |_| 0.0, |_| 0.0, Gravity::Included);
    wrench_pass::<false>(model, data);
    data.gravity.copy_from(&data.tau);
}

/// Forward dynamics `data.qdd = M^-1 (tau - C qd - g)`: CRBA into `data.mass_matrix`,
/// its Cholesky factor into `data.mass_chol` (and its pivots' reciprocals into
/// `data.mass_chol_inv_diag`), the bias `C qd + g` into `data.tau`.
/// `Err(Error::Singular)` if `M` is not numerically positive definite.
pub fn forward_dynamics(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<()> {
    forward_kinematics(model, data, q);
    crba_from_poses(model, data);
    motion_pass::<true>(model, data, |i| qd[i], |i| qd[i], |_| 0.0, Gravity::Included);
    wrench_pass::<false>(model, data);
    for ((out, t), bias) in data.qdd.iter_mut().zip(tau).zip(data.tau.iter()) {
        *out = t - bias;
    }
    data.mass_chol.copy_from(&data.mass_matrix);
    let n = model.dof();
    // The pivots' reciprocals in data.mass_chol_inv_diag: the substitutions multiply.
    if let Err(pivot) = cholesky_slice_inv(data.mass_chol.as_mut_slice(), n, data.mass_chol_inv_diag.as_mut_slice()) {
        return Err(Error::Singular {
            during: "forward_dynamics",
            detail: format!(
                "{}: the joint-space inertia is not positive definite (Cholesky pivot {} of {})",
                model.name,
                pivot + 1,
                model.dof()
            ),
        });
    }
    let (l, inv) = (data.mass_chol.as_slice(), data.mass_chol_inv_diag.as_slice());
    forward_substitute_inv(l, inv, n, data.qdd.as_mut_slice());
    back_substitute_inv(l, inv, n, data.qdd.as_mut_slice());
    Ok(())
}

/// Kinetic energy `sum 1/2 v_i^T I_i v_i` (J). Fills `data.v`.
pub fn kinetic_energy(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    let mut v = Motion::ZERO;
    let mut t = 0.0;
    for (i, inertia) in model.inertia.iter().enumerate() {
        v = v.plus_joint(qd[i]).to_child(&data.joint_pose(i));
        data.v[i] = v;
        t += inertia.kinetic_energy(&v);
    }
    t
}

/// Potential energy `sum m_i (-g_world . p_com_i)` with `p_com_i` in the world (J); zero
/// when every centre of mass is at the height of the world origin.
pub fn potential_energy(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> f64 {
    forward_kinematics(model, data, q);
    potential_after_frames(model, data)
}

/// [`potential_energy`] (J) on the frames of an earlier forward-kinematics pass (base or
/// world coordinates, [`crate::kinematics::forward_kinematics_from`]).
pub fn potential_after_frames(model: &ArmModel, data: &ArmData) -> f64 {
    let g_world = model.base.rot * model.gravity_base;
    // The world position of the frames' coordinates: the base's after forward
    // kinematics, the world's own after `forward_kinematics_from` the base pose.
    let origin = model.base.compose(&data.frame[0].inverse());
    let lift = -g_world.dot(&origin.pos);
    let g = frames_gravity(model, &data.frame);
    let mut u = 0.0;
    for (i, inertia) in model.inertia.iter().enumerate() {
        let fr = &data.frame[i + 1];
        // m p_com in the frames' coordinates = m p_i + R_i h_i, linear in the parameters.
        let first_moment = fr.pos * inertia.mass + fr.rot * inertia.h;
        u -= g.dot(&first_moment);
        u += inertia.mass * lift;
    }
    u
}

/// Gravity in the coordinates `frames` are in: those of DH frame 0's parent, which is the
/// base after [`forward_kinematics`] (`frames[0]` the identity: `gravity_base` itself) and
/// the world after [`crate::kinematics::forward_kinematics_from`] the base pose. What the
/// potential energy is measured against, and what [`tool_bias_after_link_terms`] takes
/// out of the last link's acceleration (`a_0 = [-g; 0]`), so that both hold in either.
#[inline]
fn frames_gravity(model: &ArmModel, frames: &[Pose]) -> Vec3 {
    frames[0].rot * model.gravity_base
}

/// The joint-space inertia `data.mass_matrix` (both triangles) and bias
/// `data.tau = C qd + g` from one pass in the links' own frames on the DH factors
/// `data.joint_dh` of an earlier forward-kinematics pass, for the links' spatial
/// inertias `inertias` (n, each about its link frame: the model's, or with a body fixed
/// to the tool added to the last: the plant's robot 1 carrying the plate). Out: the RNEA
/// at `qdd = 0` (`v_i = X_i (v_{i-1} + s qd_i)`,
/// `a_i = X_i (a_{i-1} + v_{i-1} x s qd_i)` from `a_0 = [-g; 0]`,
/// `f_i = I_i a_i + v_i x* I_i v_i`); back: the CRBA's composites moved across each joint
/// by its DH factors ([`DhStep::inertia_to_parent`]) and the wrenches and composite
/// columns carried down by them ([`DhStep::force_to_parent`]), in one loop. Each joint's
/// change of frame mixes two coordinates at a time, where a pass in base coordinates
/// (Featherstone 2008, §5.3) turns every link inertia by a full rotation first: that
/// form, which the evaluator ran before, took a tenth more instructions. What the
/// closed-chain evaluator runs four times a step. Writes `mass_matrix`, `tau`, `v`, `a`
/// (gravity included), `f` and `composite` (composite inertia of links i..n in frame i);
/// `v_r` is not written.
pub fn mass_and_bias_in_link_frames(model: &ArmModel, data: &mut ArmData, qd: &[f64], inertias: &[SpatialInertia]) {
    // The body for each joint count as a literal: its loops unrolled.
    crate::linalg::for_small_sizes!(mass_and_bias_body, model.dof(), model, data, qd, inertias)
}

#[inline(always)]
fn mass_and_bias_body(model: &ArmModel, data: &mut ArmData, qd: &[f64], inertias: &[SpatialInertia], n: usize) {
    let steps = &data.joint_dh[..n];
    let inertias = &inertias[..n];
    let (v_out, a_out) = (&mut data.v[..n], &mut data.a[..n]);
    let f = &mut data.f[..n];
    link_frame_forward(steps, inertias, &qd[..n], -model.gravity_base, f, |i, v, a| {
        v_out[i] = *v;
        a_out[i] = *a;
    });
    let tau = &mut data.tau.as_mut_slice()[..n];
    link_frame_backward::<true, f64>(steps, inertias, f, tau, &mut data.composite[..n], &mut data.mass_matrix.as_mut_slice()[..n * n]);
}

/// The RNEA's outward pass at `qdd = 0` in link frames on the DH factors `steps` (n):
/// `v_i = X_i (v_{i-1} + s qd_i)`, `a_i = X_i (a_{i-1} + v_{i-1} x s qd_i)` from
/// `a_0 = [gravity_up; 0]` (minus gravity, in the frames' coordinates), and the body
/// wrenches `f_i = I_i a_i + v_i x* I_i v_i`; `store(i, v_i, a_i)` gets each link's
/// velocity and acceleration. On `f64` (one arm) or on pairs (two arms at once).
#[inline(always)]
fn link_frame_forward<T: Lane>(
    steps: &[DhStep<T>],
    inertias: &[SpatialInertia<T>],
    qd: &[T],
    gravity_up: Vector3<T>,
    f: &mut [Force<T>],
    mut store: impl FnMut(usize, &Motion<T>, &Motion<T>),
) {
    let n = steps.len();
    let (inertias, qd, f) = (&inertias[..n], &qd[..n], &mut f[..n]);
    let mut v_prev = Motion::zero();
    let mut a_prev = Motion::new(gravity_up, Vector3::zeros());
    for i in 0..n {
        let step = &steps[i];
        let v = step.motion_to_child(&v_prev.plus_joint(qd[i]));
        let a = step.motion_to_child(&(a_prev + v_prev.cross_joint(qd[i])));
        let li = &inertias[i];
        f[i] = li.mul(&a) + v.cross_force(&li.mul(&v));
        store(i, &v, &a);
        v_prev = v;
        a_prev = a;
    }
}


/// The backward pass in link frames on the DH factors `steps` (n): the composites
/// `composite[i]` of `inertias` (links i..n, in frame i), the CRBA's mass matrix `m`
/// (n x n, both triangles) from each composite's wrench for a unit rate carried down the
/// chain, and with `BIAS` the RNEA's: the body wrenches `f` summed down the chain and the
/// joint torques `tau` read from them (without it `f` and `tau` are not touched). One body
/// for [`crba_after_kinematics`] and [`mass_and_bias_in_link_frames`]. The base joint needs
/// only z entries in frame 0 ([`DhStep::moment_z_in_parent`],
/// [`DhStep::inertia_zz_in_parent`]).
#[inline(always)]
fn link_frame_backward<const BIAS: bool, T: Lane>(
    steps: &[DhStep<T>],
    inertias: &[SpatialInertia<T>],
    f: &mut [Force<T>],
    tau: &mut [T],
    composite: &mut [SpatialInertia<T>],
    m: &mut [T],
) {
    let n = steps.len();
    let (inertias, composite, m) = (&inertias[..n], &mut composite[..n], &mut m[..n * n]);
    // Cut to n up front (one check each), unless they are not read.
    let (f, tau) = if BIAS { (&mut f[..n], &mut tau[..n]) } else { (f, tau) };
    // The subtree beyond link i, in frame i (nothing beyond the last link: adding zeros
    // is exact).
    let mut beyond = SpatialInertia::zero();
    let ez = Vector3::new(T::zero(), T::zero(), T::one());
    for i in (0..n).rev() {
        let ic = inertias[i].plus(&beyond);
        composite[i] = ic;
        let step = &steps[i];
        if i == 0 {
            // Only joint 1's torque and M_11 are left: the z entries in frame 0.
            if BIAS {
                tau[0] = step.moment_z_in_parent(&f[0]);
            }
            m[0] = step.inertia_zz_in_parent(&ic);
            break;
        }
        if BIAS {
            let fp = step.force_to_parent(&f[i]);
            tau[i] = fp.ang.z;
            f[i - 1] += fp;
        }
        // The subtree in frame i-1, where joint i's axis is e_z; its wrench for a unit
        // rate of joint i, carried down: M_ji = s_j . (its moment in frame j-1).
        let icp = step.inertia_to_parent(&ic);
        let mut col = Force::new(-icp.h.cross(&ez), icp.i_o.column(2).into_owned());
        m[i * n + i] = col.ang.z;
        for j in (1..i).rev() {
            col = steps[j].force_to_parent(&col);
            m[i * n + j] = col.ang.z;
            m[j * n + i] = col.ang.z;
        }
        let m0 = steps[0].moment_z_in_parent(&col);
        m[i * n] = m0;
        m[i] = m0;
        beyond = icp;
    }
}

/// The tool's acceleration bias `Jdot qd` (classical, in the frames' coordinates: what
/// [`crate::kinematics::bias_acceleration`] returns) from the last link's velocity and
/// acceleration that [`mass_and_bias_in_link_frames`] left in its own frame, the tool's:
/// with gravity taken out of `a` (`a_0 = [-g; 0]` reaches the last link as
/// `-R_n^T g`), the tool origin's acceleration is `a_lin + omega x v_lin`, turned into
/// the frames' axes by the tool's rotation.
pub fn tool_bias_after_link_terms(model: &ArmModel, data: &ArmData) -> Motion {
    let n = model.dof();
    let (v, a) = (&data.v[n - 1], &data.a[n - 1]);
    let r = &data.frame[n].rot;
    let lin = a.lin + r.tr_mul(&frames_gravity(model, &data.frame)) + v.ang.cross(&v.lin);
    Motion::new(r * lin, r * a.ang)
}

/// [`kinetic_energy`] and [`potential_energy`] (J) from the link velocities that
/// [`mass_and_bias_in_link_frames`] left, with the `inertias` it was given (the kinetic
/// energy of a body fixed to the tool is then included, its potential energy is not: the
/// potential is the arm's own, from the frames).
pub fn energy_after_link_terms(model: &ArmModel, data: &ArmData, inertias: &[SpatialInertia]) -> (f64, f64) {
    let n = model.dof();
    let kinetic = inertias[..n].iter().zip(&data.v[..n]).map(|(i, v)| i.kinetic_energy(v)).sum();
    (kinetic, potential_after_frames(model, data))
}

/// Slotine-Li regressor `data.regressor` (n x 10n) with
/// `Y rho = M qdd_r + C(q, qd) qd_r + g`, `rho = model.parameters()`. The body wrench
/// `I a + B(v) v_r` of link i is `Phi_i rho_i` with
/// `Phi = K(a - 1/2 v x v_r) + 1/2 (v x* K(v_r) + v_r x* K(v))`; its columns are carried
/// down the chain once, giving `Y_{j, i} = s_j^T X^T ... Phi_i` for `j <= i`. Also
/// fills `data.v`, `data.v_r`, `data.a`.
pub fn regressor(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
) {
    forward_kinematics(model, data, q);
    motion_pass::<false>(model, data, |i| qd[i], |i| qd_r[i], |i| qdd_r[i], Gravity::Included);
    let n = model.dof();
    for i in 0..n {
        let mut cols = body_regressor(&data.v[i], &data.v_r[i], &data.a[i]);
        for j in (0..=i).rev() {
            let pose = &data.joint_pose(j);
            for (k, c) in cols.iter_mut().enumerate() {
                *c = c.to_parent(pose);
                data.regressor[(j, 10 * i + k)] = c.ang.z;
            }
        }
        // Link i moves no joint beyond it.
        for j in (i + 1)..n {
            for k in 0..10 {
                data.regressor[(j, 10 * i + k)] = 0.0;
            }
        }
    }
}

fn check_rates(model: &ArmModel, named: &[(&'static str, &[f64])]) -> Result<()> {
    for (what, v) in named {
        check_vector(what, v, model.dof())?;
    }
    Ok(())
}

/// [`rnea`] after validating every argument (length n, finite).
pub fn rnea_checked(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64], qdd: &[f64]) -> Result<()> {
    check_rates(model, &[("q", q), ("qd", qd), ("qdd", qdd)])?;
    rnea(model, data, q, qd, qdd);
    Ok(())
}

/// [`slotine_li`] after validating every argument.
pub fn slotine_li_checked(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
) -> Result<()> {
    check_rates(model, &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)])?;
    slotine_li(model, data, q, qd, qd_r, qdd_r, gravity);
    Ok(())
}

/// [`crba`] after validating `q`.
pub fn crba_checked(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> Result<()> {
    check_rates(model, &[("q", q)])?;
    crba(model, data, q);
    Ok(())
}

/// [`coriolis_matrix`] after validating `q`, `qd`.
pub fn coriolis_matrix_checked(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) -> Result<()> {
    check_rates(model, &[("q", q), ("qd", qd)])?;
    coriolis_matrix(model, data, q, qd);
    Ok(())
}

/// [`gravity`] after validating `q`.
pub fn gravity_checked(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> Result<()> {
    check_rates(model, &[("q", q)])?;
    gravity(model, data, q);
    Ok(())
}

/// [`forward_dynamics`] after validating `q`, `qd`, `tau`.
pub fn forward_dynamics_checked(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    tau: &[f64],
) -> Result<()> {
    check_rates(model, &[("q", q), ("qd", qd), ("tau", tau)])?;
    forward_dynamics(model, data, q, qd, tau)
}

/// [`kinetic_energy`] after validating `q`, `qd`.
pub fn kinetic_energy_checked(model: &ArmModel, data: &mut ArmData, q: &[f64], qd: &[f64]) -> Result<f64> {
    check_rates(model, &[("q", q), ("qd", qd)])?;
    Ok(kinetic_energy(model, data, q, qd))
}

/// [`potential_energy`] after validating `q`.
pub fn potential_energy_checked(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> Result<f64> {
    check_rates(model, &[("q", q)])?;
    Ok(potential_energy(model, data, q))
}

/// [`regressor`] after validating every argument.
pub fn regressor_checked(
    model: &ArmModel,
    data: &mut ArmData,
    q: &[f64],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
) -> Result<()> {
    check_rates(model, &[("q", q), ("qd", qd), ("qd_r", qd_r), ("qdd_r", qdd_r)])?;
    regressor(model, data, q, qd, qd_r, qdd_r);
    Ok(())
}

/// Links `(mass, com, inertia about the com)` from ten parameters per link
/// (`[m, m c, I_O]`, the order of [`ArmModel::parameters`]): `c = h / m`,
/// `I_C = I_O + m [c]^2`. Refuses a non-positive or non-finite mass here; the inertia
/// (positive definite, triangle inequality) is checked by [`ArmModel::with_links`].
pub fn links_from_parameters(model: &ArmModel, rho: &[f64]) -> Result<Vec<Link>> {
    let n = model.dof();
    check_vector("parameters", rho, 10 * n)?;
    let mut links = Vec::with_capacity(n);
    for (i, p) in rho.chunks_exact(10).enumerate() {
        let inertia = SpatialInertia::from_parameters(p);
        let m = inertia.mass;
        // NaN was refused above; only the sign is left to check.
        if m <= 0.0 {
            return Err(Error::InvalidLink {
                model: model.name.clone(),
                link: i + 1,
                field: "mass",
                reason: format!("parameter {} (mass) must be positive, got {m}", 10 * i),
            });
        }
        let com = inertia.h / m;
        let s = skew(&com);
        let i_c: Mat3 = inertia.i_o + s * s * m;
        links.push(Link {
            mass: m,
            com,
            // Symmetric by construction up to rounding; make it exact for the validator.
            inertia: (i_c + i_c.transpose()) * 0.5,
        });
    }
    Ok(links)
}

/// The same arm whose links take the inertial parameters `rho` (10 n), validated as
/// physically consistent (positive mass, inertia about the centre of mass positive
/// definite and obeying the triangle inequality).
pub fn with_parameters(model: &ArmModel, rho: &[f64]) -> Result<ArmModel> {
    model.with_links(links_from_parameters(model, rho)?)
}

/// `data.gravity` of [`gravity`] from the frames `data.frame` of an earlier
/// forward-kinematics pass at the same `q` (the controllers' staged object model runs
/// kinematics once per sample), as the gradient of [`potential_energy`]: joint i turns
/// the links beyond it about `z_i` through `p_i`, so
/// `g_i = -z_i . ((H_i - M_i p_i) x g)` with `M_i` and `H_i` the mass and first moment
/// of links i..n in the base. O(n) with no spatial transforms, where RNEA at rest
/// carries a wrench down the chain.
pub fn gravity_after_kinematics(model: &ArmModel, data: &mut ArmData) {
    let g = model.gravity_base;
    let mut mass = 0.0;
    let mut first_moment = Vec3::zeros();
    for i in (0..model.dof()).rev() {
        let inertia = &model.inertia[i];
        let fr = &data.frame[i + 1];
        mass += inertia.mass;
        first_moment += fr.pos * inertia.mass + fr.rot * inertia.h;
        let joint = &data.frame[i];
        let z = Vec3::new(joint.rot[(0, 2)], joint.rot[(1, 2)], joint.rot[(2, 2)]);
        data.gravity[i] = -z.dot(&(first_moment - joint.pos * mass).cross(&g));
    }
}

/// [`slotine_li`] on the poses `data.joint_dh` of an earlier forward-kinematics pass
/// (one pass out and one back; fills `data.v`, `data.v_r`, `data.a` and the body
/// wrenches `data.f`).
pub fn slotine_li_after_kinematics(
    model: &ArmModel,
    data: &mut ArmData,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
) {
    slotine_li_on_poses(model, data, &model.inertia, qd, qd_r, qdd_r, gravity);
}

/// [`slotine_li_after_kinematics`] and [`crba_after_kinematics`] in one pass out and one
/// back (the CRBA's composites, the Slotine-Li wrenches and the composite columns carried
/// down together, [`mass_and_bias_in_link_frames`]'s backward pass): `data.mass_matrix`
/// and `data.tau = M qdd_r + C(q, qd) qd_r [+ g]`, what a law that needs the object
/// inertia and the model force at one sample runs (robust with inertia weights). Writes
/// what both write.
pub fn mass_and_slotine_li_in_link_frames(
    model: &ArmModel,
    data: &mut ArmData,
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
) {
    slotine_li_on_poses_with::<true, _>(model, data, &model.inertia, qd, qd_r, qdd_r, gravity, |_, _, _, _, _| {});
}

/// [`slotine_li_after_kinematics`] (gravity included) for the links' spatial inertias
/// `inertias` (n, about each link frame, e.g. an adaptive estimate) instead of the
/// model's: `data.tau = Y(q, qd, qd_r, qdd_r) rho` for the parameters `rho` of
/// `inertias`, in O(n) instead of forming `Y` (the adaptive law's `Y rho_hat`).
/// Leaves `data.v`, `data.v_r`, `data.a` for [`regressor_transpose_after_slotine_li`].
pub fn slotine_li_with_inertias_after_kinematics(
    model: &ArmModel,
    data: &mut ArmData,
    inertias: &[SpatialInertia],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
) {
    slotine_li_on_poses(model, data, inertias, qd, qd_r, qdd_r, Gravity::Included);
}

/// The Slotine-Li recursion of [`motion_pass`] and [`wrench_pass`] in one loop out and
/// one back, with the body wrench `I a + B(v) v_r` as
/// `I (a - v x v_r / 2) + (v x* I v_r + v_r x* I v) / 2` ([`coriolis_wrench`] with its
/// two products by `I` on accelerations merged: three products by `I` instead of four).
#[inline]
fn slotine_li_on_poses(
    model: &ArmModel,
    data: &mut ArmData,
    inertias: &[SpatialInertia],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
) {
    slotine_li_on_poses_with::<false, _>(model, data, inertias, qd, qd_r, qdd_r, gravity, |_, _, _, _, _| {});
}

/// [`slotine_li_with_inertias_after_kinematics`] and
/// [`regressor_transpose_after_slotine_li`] for the weights `u` (n) in one loop out,
/// each link's `Y^T` entries (`out`, 10 n) paired as soon as its rates are known instead
/// of stored and read back: what the adaptive law needs at a sample.
#[allow(clippy::too_many_arguments)]
pub fn slotine_li_and_regressor_transpose_after_kinematics(
    model: &ArmModel,
    data: &mut ArmData,
    inertias: &[SpatialInertia],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    u: &[f64],
    out: &mut [f64],
) {
    let n = model.dof();
    let (u, out) = (&u[..n], &mut out[..10 * n]);
    let mut w = Motion::ZERO;
    slotine_li_on_poses_with::<false, _>(model, data, inertias, qd, qd_r, qdd_r, Gravity::Included, |i, step, v, v_r, a| {
        w = step.motion_to_child(&w.plus_joint(u[i]));
        out[10 * i..10 * i + 10].copy_from_slice(&body_regressor_transpose(v, v_r, a, &w));
    });
}

/// The body of [`slotine_li_on_poses`], calling `per_link(i, step_i, v_i, v_r_i, a_i)`
/// as each link's rates are found (link frame); with `MASS` the way back is
/// [`link_frame_backward`], which also writes the mass matrix and the composites of
/// `inertias` ([`mass_and_slotine_li_in_link_frames`]). Dispatches on the joint count to
/// `slotine_li_body`, the same parameters and `n` a literal.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn slotine_li_on_poses_with<const MASS: bool, F: FnMut(usize, &DhStep, &Motion, &Motion, &Motion)>(
    model: &ArmModel,
    data: &mut ArmData,
    inertias: &[SpatialInertia],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
    per_link: F,
) {
    // The body for each joint count as a literal: its loops unrolled.
    crate::linalg::for_small_sizes!(slotine_li_body::<MASS, F>, model.dof(), model, data, inertias, qd, qd_r, qdd_r, gravity, per_link)
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn slotine_li_body<const MASS: bool, F: FnMut(usize, &DhStep, &Motion, &Motion, &Motion)>(
    model: &ArmModel,
    data: &mut ArmData,
    inertias: &[SpatialInertia],
    qd: &[f64],
    qd_r: &[f64],
    qdd_r: &[f64],
    gravity: Gravity,
    mut per_link: F,
    n: usize,
) {
    let gravity_up = match gravity {
        Gravity::Included => -model.gravity_base,
        Gravity::Excluded => Vec3::zeros(),
    };
    // Every slice cut to n up front: the loops index them without bounds checks.
    let (steps, inertias) = (&data.joint_dh[..n], &inertias[..n]);
    let (f_out, v_out, vr_out, a_out) = (&mut data.f[..n], &mut data.v[..n], &mut data.v_r[..n], &mut data.a[..n]);
    slotine_li_forward(steps, inertias, [&qd[..n], &qd_r[..n], &qdd_r[..n]], gravity_up, f_out, |i, step, v, v_r, a| {
        v_out[i] = *v;
        vr_out[i] = *v_r;
        a_out[i] = *a;
        per_link(i, step, v, v_r, a);
    });
    let tau = &mut data.tau.as_mut_slice()[..n];
    if MASS {
        // The CRBA's composites of the same inertias in the same loop back.
        link_frame_backward::<true, f64>(steps, inertias, f_out, tau, &mut data.composite[..n], &mut data.mass_matrix.as_mut_slice()[..n * n]);
        return;
    }
    torques_backward(steps, f_out, tau);
}

/// The way back of a recursion without the mass matrix: the body wrenches `f` (n, link
/// frames) summed down the chain on the DH factors `steps`, each joint's torque
/// `tau[i]` (n) the z moment of what is beyond it, in its parent frame. On `f64` (one
/// arm) or on pairs (two arms at once).
#[inline(always)]
fn torques_backward<T: Lane>(steps: &[DhStep<T>], f: &[Force<T>], tau: &mut [T]) {
    let n = steps.len();
    let (f, tau) = (&f[..n], &mut tau[..n]);
    let mut carried = Force::zero();
    for i in (1..n).rev() {
        carried = steps[i].force_to_parent(&(carried + f[i]));
        tau[i] = carried.ang.z;
    }
    tau[0] = steps[0].moment_z_in_parent(&(carried + f[0]));
}

/// The Slotine-Li recursion's way out on the DH factors `steps` (n) at the rates
/// `[qd, qd_r, qdd_r]` (n each) from `a_0 = [gravity_up; 0]`: each link's `v`, `v_r`,
/// `a` (link frame) handed to `per_link(i, step_i, v_i, v_r_i, a_i)` and its body wrench
/// `I (a - v x v_r / 2) + (v x* I v_r + v_r x* I v) / 2` written to `f` (n). On `f64`
/// (one arm) or on pairs (two arms at once).
#[inline(always)]
fn slotine_li_forward<T: Lane>(
    steps: &[DhStep<T>],
    inertias: &[SpatialInertia<T>],
    rates: [&[T]; 3],
    gravity_up: Vector3<T>,
    f: &mut [Force<T>],
    mut per_link: impl FnMut(usize, &DhStep<T>, &Motion<T>, &Motion<T>, &Motion<T>),
) {
    let n = steps.len();
    let (inertias, f) = (&inertias[..n], &mut f[..n]);
    let (qd, qd_r, qdd_r) = (&rates[0][..n], &rates[1][..n], &rates[2][..n]);
    let half = T::splat(0.5);
    let mut v = Motion::zero();
    let mut v_r = Motion::zero();
    let mut a = Motion::new(gravity_up, Vector3::zeros());
    for i in 0..n {
        let step = &steps[i];
        a = step.motion_to_child(&(a.plus_joint(qdd_r[i]) + v.cross_joint(qd_r[i])));
        v = step.motion_to_child(&v.plus_joint(qd[i]));
        v_r = step.motion_to_child(&v_r.plus_joint(qd_r[i]));
        let inertia = &inertias[i];
        f[i] = inertia.mul(&(a - v.cross(&v_r) * half)) + (v.cross_force(&inertia.mul(&v_r)) + v_r.cross_force(&inertia.mul(&v))) * half;
        per_link(i, step, &v, &v_r, &a);
    }
}

/// `out = Y(q, qd, qd_r, qdd_r)^T u` (10 n) for joint-space weights `u` (n), after
/// [`slotine_li_with_inertias_after_kinematics`] (or any pass that left `data.v`,
/// `data.v_r`, `data.a` for the same rates) without forming `Y`: row `(i, k)` of `Y^T`
/// pairs link i's body-regressor column `Phi_i e_k` with `w_i`, the twist of link i
/// when the joints move at rates `u` (the adjoint of the backward pass that builds `Y`
/// in [`regressor`]). With `m . (n x* f) = -(n x m) . f` the pairing
/// `w . Phi e_k = w . K(a - v x v_r / 2) e_k - (v x w) . K(v_r) e_k / 2 - (v_r x w) . K(v) e_k / 2`
/// needs no column of `Phi`. The adaptation law `rho_hat_dot = -Gamma Y^T s` in O(n).
pub fn regressor_transpose_after_slotine_li(model: &ArmModel, data: &ArmData, u: &[f64], out: &mut [f64]) {
    let mut w = Motion::ZERO;
    for i in 0..model.dof() {
        w = data.joint_dh[i].motion_to_child(&w.plus_joint(u[i]));
        let cols = body_regressor_transpose(&data.v[i], &data.v_r[i], &data.a[i], &w);
        out[10 * i..10 * i + 10].copy_from_slice(&cols);
    }
}

/// `Phi(v, v_r, a)^T w` of [`crate::spatial::body_regressor`] (10), without its columns
/// (of one arm, or of two on pairs).
#[inline]
pub fn body_regressor_transpose<T: Lane>(v: &Motion<T>, v_r: &Motion<T>, a: &Motion<T>, w: &Motion<T>) -> [T; 10] {
    let half = T::splat(0.5);
    let p0 = inertia_pairing(w, &(*a - v.cross(v_r) * half));
    let p1 = inertia_pairing(&v.cross(w), v_r);
    let p2 = inertia_pairing(&v_r.cross(w), v);
    let mut out = [T::zero(); 10];
    for k in 0..10 {
        out[k] = p0[k] - half * (p1[k] + p2[k]);
    }
    out
}

/// `m . K(n) e_k` for the ten columns of [`crate::spatial::inertia_map`]: the gradient of
/// `m^T I(rho) n` in the ten parameters `rho`, in closed form (pairing each column as a
/// 6-vector would multiply by its zeros: floating-point products by 0 are not folded).
/// With `I n = [mass n_l - h x n_a; h x n_l + I_O n_a]`: `d/d mass = m_l . n_l`,
/// `d/dh = m_l x n_a + n_l x m_a`, and `m_a^T I_O n_a` gives the six inertia entries.
#[inline(always)]
fn inertia_pairing<T: Lane>(m: &Motion<T>, n: &Motion<T>) -> [T; 10] {
    let (ml, ma, nl, na) = (&m.lin, &m.ang, &n.lin, &n.ang);
    let dh = ml.cross(na) + nl.cross(ma);
    [
        ml.x * nl.x + ml.y * nl.y + ml.z * nl.z,
        dh.x,
        dh.y,
        dh.z,
        ma.x * na.x,
        ma.x * na.y + ma.y * na.x,
        ma.x * na.z + ma.z * na.x,
        ma.y * na.y,
        ma.y * na.z + ma.z * na.y,
        ma.z * na.z,
    ]
}

#[cfg(test)]
mod tests {

    #[test]
    fn no_dynamics_kernel_allocates() {
        let model = ArmModel::paper();
        let mut d = ArmData::new(&model);
        let q = [0.1, -0.7, 1.2, -0.4, 0.3];
        let qd = [0.5, -0.2, 0.3, 0.1, -0.6];
        let qdd = [0.2, 0.1, -0.3, 0.4, 0.05];
        let tau = [0.3, -0.1, 0.2, 0.0, 0.1];
        let inertias = model.inertia.clone();
        // Warm up once so that nothing lazily initialised is counted.
        rnea(&model, &mut d, &q, &qd, &qdd);
        let before = crate::alloc_counter::allocations();
        rnea(&model, &mut d, &q, &qd, &qdd);
        slotine_li(&model, &mut d, &q, &qd, &qdd, &qd, Gravity::Included);
        crba(&model, &mut d, &q);
        coriolis_matrix(&model, &mut d, &q, &qd);
        gravity(&model, &mut d, &q);
        let _ = forward_dynamics(&model, &mut d, &q, &qd, &tau);
        let _ = kinetic_energy(&model, &mut d, &q, &qd);
        let _ = potential_energy(&model, &mut d, &q);
        regressor(&model, &mut d, &q, &qd, &qdd, &qd);
        mass_and_bias_in_link_frames(&model, &mut d, &qd, &inertias);
        let _ = tool_bias_after_link_terms(&model, &d);
        let _ = energy_after_link_terms(&model, &d, &inertias);
        mass_and_slotine_li_in_link_frames(&model, &mut d, &qd, &qdd, &qd, Gravity::Included);
        let n = crate::alloc_counter::allocations() - before;
        assert_eq!(n, 0, "the dynamics kernels allocated {n} times");
    }
    use super::*;
    use crate::kinematics::tests::Rng;
    use nalgebra::{DMatrix, DVector};
    use std::f64::consts::PI;

    pub(super) fn robot2_base() -> Pose {
        Pose::new(
            Mat3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0),
            Vec3::new(0.5, 0.0, 0.0),
        )
    }

    fn models() -> Vec<ArmModel> {
        let paper = ArmModel::paper();
        let paper2 = paper.with_base(robot2_base()).unwrap();
        vec![paper, paper2, ArmModel::puma560()]
    }

    /// What the fused link-frame passes are checked on: [`models`] and a PUMA under
    /// another g.
    fn checked_models() -> Vec<ArmModel> {
        let mut m = models();
        m.push(ArmModel::puma560().with_gravity(3.7).unwrap());
        m
    }

    fn dv(s: &[f64]) -> DVector<f64> {
        DVector::from_column_slice(s)
    }

    fn mass(model: &ArmModel, d: &mut ArmData, q: &[f64]) -> DMatrix<f64> {
        crba(model, d, q);
        d.mass_matrix.clone()
    }

    fn tau_rnea(model: &ArmModel, d: &mut ArmData, q: &[f64], qd: &[f64], qdd: &[f64]) -> DVector<f64> {
        rnea(model, d, q, qd, qdd);
        d.tau.clone()
    }

    fn scale(v: &DVector<f64>) -> f64 {
        1.0 + v.amax()
    }

    #[test]
    fn inertia_to_parent_is_x_transpose_i_x() {
        let i = SpatialInertia::from_com(
            1.7,
            &Vec3::new(0.1, -0.2, 0.05),
            &Mat3::new(0.3, 0.01, 0.0, 0.01, 0.25, 0.02, 0.0, 0.02, 0.2),
        );
        let pose = Pose::new(crate::spatial::rot_from_rpy(&Vec3::new(0.4, -1.1, 2.0)), Vec3::new(0.3, 0.1, -0.6));
        let ip = inertia_to_parent(&i, &pose);
        let v = Motion::new(Vec3::new(0.3, -0.7, 1.1), Vec3::new(-0.4, 0.9, 0.2));
        let direct = ip.mul(&v);
        let via_child = i.mul(&v.to_child(&pose)).to_parent(&pose);
        assert!((direct - via_child).to_vector().norm() < 1e-13);
    }


    /// The link-frame pass (what the plant runs, robot 1 with the plate as the last link's
    /// extra inertia) against the RNEA of the heavier arm (its bias, and the mass matrix
    /// by columns, `M e_j = rnea(e_j) - rnea(0)`, which the CRBA's composite transforms
    /// take no part in) and `1/2 qd^T M qd` against the kinetic energy by link velocities
    /// and general pose transforms; the tool bias against the frames' own recursion and
    /// the energies against theirs. On frames in world coordinates of tilted bases under
    /// another g, as the plant runs them (the tool bias then in world axes), and on base
    /// frames. Dropping the tip (using the model's last link) fails every comparison.
    #[test]
    fn link_frame_pass_equals_the_rnea_of_the_arm_with_its_tip() {
        let tilted = Pose::new(crate::spatial::rot_from_rpy(&Vec3::new(0.4, -0.7, 2.1)), Vec3::new(0.3, -0.2, 0.6));
        let mut arms = checked_models();
        arms.push(ArmModel::puma560().with_base(tilted).unwrap());
        arms.push(ArmModel::paper().with_base(tilted).unwrap().with_gravity(3.7).unwrap());
        let tip = SpatialInertia::from_com(0.8, &Vec3::new(0.05, -0.1, 0.2), &Mat3::new(0.02, 0.001, 0.0, 0.001, 0.03, -0.002, 0.0, -0.002, 0.01));
        for model in arms {
            let n = model.dof();
            let mut heavier = model.clone();
            heavier.inertia[n - 1] = model.inertia[n - 1].plus(&tip);
            let with_tip = heavier.inertia.clone();
            let (mut d, mut w) = (ArmData::new(&model), ArmData::new(&model));
            let mut rng = Rng(29);
            let zero = vec![0.0; n];
            for trial in 0..12 {
                let q = rng.vec(n, -3.0, 3.0);
                let qd = rng.vec(n, -2.0, 2.0);
                let world = trial % 2 == 0;
                let origin = if world { model.base } else { Pose::identity() };
                crate::kinematics::forward_kinematics_from(&model, &mut w, &q, &origin);
                mass_and_bias_in_link_frames(&model, &mut w, &qd, &with_tip);
                let h = tau_rnea(&heavier, &mut d, &q, &qd, &zero);
                let g = tau_rnea(&heavier, &mut d, &q, &zero, &zero);
                let m = DMatrix::from_fn(n, n, |r, c| {
                    let mut e = zero.clone();
                    e[c] = 1.0;
                    tau_rnea(&heavier, &mut d, &q, &zero, &e)[r] - g[r]
                });
                let name = &model.name;
                assert!((&w.mass_matrix - &m).amax() < 1e-12 * (1.0 + m.amax()), "{name}: M differs");
                assert!((&w.tau - &h).amax() < 1e-12 * scale(&h), "{name}: C qd + g differs");
                let (t, u) = energy_after_link_terms(&model, &w, &with_tip);
                let quad = 0.5 * dv(&qd).dot(&(&m * dv(&qd)));
                let t_ref = kinetic_energy(&heavier, &mut d, &q, &qd);
                assert!((t - quad).abs() < 1e-12 * (1.0 + quad) && (t - t_ref).abs() < 1e-12 * (1.0 + t_ref), "{name}: kinetic energy");
                let mut frames = ArmData::new(&model);
                crate::kinematics::forward_kinematics_from(&model, &mut frames, &q, &origin);
                let u_ref = potential_energy(&model, &mut ArmData::new(&model), &q);
                assert!((u - u_ref).abs() < 1e-12 * (1.0 + u_ref.abs()), "{name}: potential energy");
                let bias = tool_bias_after_link_terms(&model, &w);
                let reference = crate::kinematics::bias_acceleration(&model, &mut frames, &qd);
                let e = (bias - reference).to_vector().norm();
                assert!(e < 1e-12 * (1.0 + reference.to_vector().norm()), "{name}: tool bias off by {e:.1e}");
            }
        }
    }

    /// The fused mass and Slotine-Li pass against the CRBA and the Slotine-Li recursion
    /// run apart, and against `M qdd_r + C qd_r + g` with the Coriolis matrix (which
    /// shares no code with either), both gravities, on the paper arm, the paper's second
    /// arm, a PUMA and a PUMA under another g.
    #[test]
    fn fused_mass_and_slotine_li_equals_the_crba_and_the_recursion() {
        for model in checked_models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut b = ArmData::new(&model);
            let mut rng = Rng(41);
            for trial in 0..20 {
                let q = rng.vec(n, -3.0, 3.0);
                let qd = rng.vec(n, -2.0, 2.0);
                let qd_r = rng.vec(n, -2.0, 2.0);
                let qdd_r = rng.vec(n, -5.0, 5.0);
                let gravity = if trial % 2 == 0 { Gravity::Included } else { Gravity::Excluded };
                let m = mass(&model, &mut d, &q);
                slotine_li(&model, &mut d, &q, &qd, &qd_r, &qdd_r, gravity);
                let sl = d.tau.clone();
                coriolis_matrix(&model, &mut d, &q, &qd);
                let c = d.coriolis.clone();
                let mut by_matrices = &m * dv(&qdd_r) + &c * dv(&qd_r);
                if gravity == Gravity::Included {
                    super::gravity(&model, &mut d, &q);
                    by_matrices += &d.gravity;
                }
                forward_kinematics(&model, &mut b, &q);
                mass_and_slotine_li_in_link_frames(&model, &mut b, &qd, &qd_r, &qdd_r, gravity);
                assert!((&b.mass_matrix - &m).amax() < 1e-12 * (1.0 + m.amax()), "M differs");
                assert!((&b.tau - &sl).amax() < 1e-12 * scale(&sl), "Slotine-Li form differs from the recursion");
                assert!((&b.tau - &by_matrices).amax() < 1e-11 * scale(&by_matrices), "differs from M qdd_r + C qd_r + g");
            }
        }
    }

    #[test]
    fn mass_matrix_is_spd_and_matches_rnea_columns() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(3);
            let zero = vec![0.0; n];
            for _ in 0..20 {
                let q = rng.vec(n, -PI, PI);
                let m = mass(&model, &mut d, &q);
                assert!((&m - m.transpose()).amax() < 1e-14 * m.amax());
                assert!(m.clone().cholesky().is_some(), "{}: M not PD", model.name);
                let g = tau_rnea(&model, &mut d, &q, &zero, &zero);
                for j in 0..n {
                    let mut e = zero.clone();
                    e[j] = 1.0;
                    let col = tau_rnea(&model, &mut d, &q, &zero, &e) - &g;
                    assert!((col - m.column(j)).amax() < 1e-12 * m.amax(), "{}: column {j}", model.name);
                }
            }
        }
    }

    #[test]
    fn rnea_splits_into_mass_coriolis_and_gravity() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(5);
            let zero = vec![0.0; n];
            for _ in 0..20 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qdd = rng.vec(n, -3.0, 3.0);
                let tau = tau_rnea(&model, &mut d, &q, &qd, &qdd);
                let m = mass(&model, &mut d, &q);
                coriolis_matrix(&model, &mut d, &q, &qd);
                let c = d.coriolis.clone();
                gravity(&model, &mut d, &q);
                let g = d.gravity.clone();
                let split = &m * dv(&qdd) + &c * dv(&qd) + &g;
                assert!((&split - &tau).amax() < 1e-12 * scale(&tau), "{}", model.name);
                let g_rnea = tau_rnea(&model, &mut d, &q, &zero, &zero);
                assert!((g_rnea - &g).amax() < 1e-13 * scale(&g));
                // Slotine-Li with qd_r = qd is RNEA; with gravity excluded it drops g.
                slotine_li(&model, &mut d, &q, &qd, &qd, &qdd, Gravity::Included);
                assert!((&d.tau - &tau).amax() < 1e-12 * scale(&tau));
                slotine_li(&model, &mut d, &q, &qd, &qd, &qdd, Gravity::Excluded);
                assert!((&d.tau + &g - &tau).amax() < 1e-12 * scale(&tau));
            }
        }
    }

    #[test]
    fn slotine_li_uses_the_coriolis_matrix() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(17);
            for _ in 0..20 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qdr = rng.vec(n, -2.0, 2.0);
                let qddr = rng.vec(n, -3.0, 3.0);
                let m = mass(&model, &mut d, &q);
                coriolis_matrix(&model, &mut d, &q, &qd);
                let c = d.coriolis.clone();
                gravity(&model, &mut d, &q);
                let want = &m * dv(&qddr) + &c * dv(&qdr) + &d.gravity;
                slotine_li(&model, &mut d, &q, &qd, &qdr, &qddr, Gravity::Included);
                assert!((&d.tau - &want).amax() < 1e-12 * scale(&want));
            }
        }
    }

    #[test]
    fn mdot_minus_two_c_is_skew() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(23);
            let h = 1e-6;
            for _ in 0..20 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qp: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
                let qm: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
                let mdot = (mass(&model, &mut d, &qp) - mass(&model, &mut d, &qm)) / (2.0 * h);
                coriolis_matrix(&model, &mut d, &q, &qd);
                let s = &mdot - &d.coriolis * 2.0;
                let sym = &s + s.transpose();
                assert!(sym.amax() < 1e-7 * (1.0 + mdot.amax()), "{}: |S + S^T| = {:e}", model.name, sym.amax());
                // Not vacuous: C qd is the Coriolis-centrifugal torque, not zero.
                assert!((&d.coriolis * dv(&qd)).amax() > 1e-3);
                // Christoffel-consistent: Mdot = C + C^T.
                assert!((&mdot - &d.coriolis - d.coriolis.transpose()).amax() < 1e-7 * (1.0 + mdot.amax()));
            }
        }
    }

    #[test]
    fn euler_lagrange_from_the_energies_equals_rnea() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(29);
            for _ in 0..10 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qdd = rng.vec(n, -3.0, 3.0);
                let tau = tau_rnea(&model, &mut d, &q, &qd, &qdd);
                // p = dT/dqd by central differences in qd (exact for any step: T is
                // quadratic in qd), then dp/dt along q(t) = q + t qd + t^2/2 qdd.
                let momentum = |q: &[f64], qd: &[f64], d: &mut ArmData| -> Vec<f64> {
                    (0..n)
                        .map(|j| {
                            let (mut a, mut b) = (qd.to_vec(), qd.to_vec());
                            a[j] += 1.0;
                            b[j] -= 1.0;
                            (kinetic_energy(&model, d, q, &a) - kinetic_energy(&model, d, q, &b)) / 2.0
                        })
                        .collect()
                };
                let ht = 1e-4;
                let path = |t: f64| -> (Vec<f64>, Vec<f64>) {
                    let qt = (0..n).map(|k| q[k] + t * qd[k] + 0.5 * t * t * qdd[k]).collect();
                    let qdt = (0..n).map(|k| qd[k] + t * qdd[k]).collect();
                    (qt, qdt)
                };
                // Fourth-order central stencil in t.
                let mut pdot = vec![0.0; n];
                for (t, w) in [(2.0 * ht, -1.0), (ht, 8.0), (-ht, -8.0), (-2.0 * ht, 1.0)] {
                    let (qt, qdt) = path(t);
                    let p = momentum(&qt, &qdt, &mut d);
                    for k in 0..n {
                        pdot[k] += w * p[k] / (12.0 * ht);
                    }
                }
                let hq = 1e-5;
                let mut el = vec![0.0; n];
                for k in 0..n {
                    let (mut a, mut b) = (q.clone(), q.clone());
                    a[k] += hq;
                    b[k] -= hq;
                    let dl = (kinetic_energy(&model, &mut d, &a, &qd) - potential_energy(&model, &mut d, &a)
                        - kinetic_energy(&model, &mut d, &b, &qd)
                        + potential_energy(&model, &mut d, &b))
                        / (2.0 * hq);
                    el[k] = pdot[k] - dl;
                }
                let err = (dv(&el) - &tau).amax();
                assert!(err < 1e-6 * scale(&tau), "{}: Euler-Lagrange off by {err:e}", model.name);
            }
        }
    }

    #[test]
    fn potential_energy_gradient_is_the_gravity_torque() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(41);
            for _ in 0..10 {
                let q = rng.vec(n, -PI, PI);
                gravity(&model, &mut d, &q);
                let g = d.gravity.clone();
                assert!(g.amax() > 0.1);
                let h = 1e-6;
                for k in 0..n {
                    let (mut a, mut b) = (q.clone(), q.clone());
                    a[k] += h;
                    b[k] -= h;
                    let dvdq = (potential_energy(&model, &mut d, &a) - potential_energy(&model, &mut d, &b)) / (2.0 * h);
                    assert!((dvdq - g[k]).abs() < 1e-7 * scale(&g), "{}: joint {k}", model.name);
                }
            }
        }
    }

    #[test]
    fn potential_energy_counts_the_base_height() {
        // Raising the base by 0.3 m raises every centre of mass by 0.3 m.
        let m1 = ArmModel::paper();
        let lifted = m1
            .with_base(Pose::new(Mat3::identity(), Vec3::new(0.0, 0.0, 0.3)))
            .unwrap();
        let total_mass: f64 = m1.links.iter().map(|l| l.mass).sum();
        let mut d = ArmData::new(&m1);
        let q = [0.2, -0.5, 0.9, 0.3, -0.1];
        let dv_ = potential_energy(&lifted, &mut d, &q) - potential_energy(&m1, &mut d, &q);
        assert!((dv_ - total_mass * 9.81 * 0.3).abs() < 1e-12);
    }

    #[test]
    fn forward_dynamics_inverts_inverse_dynamics() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(31);
            for _ in 0..20 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qdd = rng.vec(n, -3.0, 3.0);
                let tau: Vec<f64> = tau_rnea(&model, &mut d, &q, &qd, &qdd).iter().copied().collect();
                forward_dynamics(&model, &mut d, &q, &qd, &tau).unwrap();
                assert!((&d.qdd - dv(&qdd)).amax() < 1e-10, "{}", model.name);
            }
        }
    }

    #[test]
    fn regressor_times_parameters_is_slotine_li_and_linear() {
        for model in models() {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut rng = Rng(37);
            let rho = dv(&model.parameters());
            for trial in 0..10 {
                let q = rng.vec(n, -PI, PI);
                let qd = rng.vec(n, -2.0, 2.0);
                let qdr = rng.vec(n, -2.0, 2.0);
                let qddr = rng.vec(n, -3.0, 3.0);
                regressor(&model, &mut d, &q, &qd, &qdr, &qddr);
                let y = d.regressor.clone();
                let m = mass(&model, &mut d, &q);
                coriolis_matrix(&model, &mut d, &q, &qd);
                let c = d.coriolis.clone();
                gravity(&model, &mut d, &q);
                let want = &m * dv(&qddr) + &c * dv(&qdr) + &d.gravity;
                assert!((&y * &rho - &want).amax() < 1e-10, "{}", model.name);

                // Change one link physically (new mass, com, inertia) and compare.
                let k = trial % n;
                let mut links = model.links.clone();
                links[k].mass *= 1.7;
                links[k].com += Vec3::new(0.03, -0.02, 0.05);
                links[k].inertia = links[k].inertia * 0.6 + Mat3::from_diagonal(&Vec3::new(0.01, 0.02, 0.015));
                let other = model.with_links(links).unwrap();
                let rho2 = dv(&other.parameters());
                let delta = &rho2 - &rho;
                assert!(delta.rows(10 * k, 10).amax() > 1e-3);
                let mut d2 = ArmData::new(&other);
                slotine_li(&model, &mut d, &q, &qd, &qdr, &qddr, Gravity::Included);
                slotine_li(&other, &mut d2, &q, &qd, &qdr, &qddr, Gravity::Included);
                let change = &d2.tau - &d.tau;
                assert!((&y * &delta - &change).amax() < 1e-10, "{}: link {k}", model.name);
                assert!(change.amax() > 1e-3);
            }
        }
    }

    fn energy(model: &ArmModel, d: &mut ArmData, q: &[f64], qd: &[f64]) -> f64 {
        kinetic_energy(model, d, q, qd) + potential_energy(model, d, q)
    }

    /// RK4 on the free arm (zero torque); returns the largest |E(t) - E(0)| over the run
    /// (the final value alone can pass through zero).
    fn rk4_energy_drift(model: &ArmModel, q0: &[f64], t_end: f64, dt: f64) -> f64 {
        let n = model.dof();
        let mut d = ArmData::new(model);
        let zero = vec![0.0; n];
        let mut acc = |q: &[f64], qd: &[f64]| -> Vec<f64> {
            forward_dynamics(model, &mut d, q, qd, &zero).unwrap();
            d.qdd.iter().copied().collect()
        };
        let mut q = q0.to_vec();
        let mut qd = vec![0.0; n];
        let add = |x: &[f64], k: &[f64], h: f64| -> Vec<f64> { x.iter().zip(k).map(|(a, b)| a + h * b).collect() };
        let steps = (t_end / dt).round() as usize;
        let mut de = ArmData::new(model);
        let e0 = energy(model, &mut de, &q, &qd);
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            let k1q = qd.clone();
            let k1v = acc(&q, &qd);
            let k2q = add(&qd, &k1v, dt / 2.0);
            let k2v = acc(&add(&q, &k1q, dt / 2.0), &k2q);
            let k3q = add(&qd, &k2v, dt / 2.0);
            let k3v = acc(&add(&q, &k2q, dt / 2.0), &k3q);
            let k4q = add(&qd, &k3v, dt);
            let k4v = acc(&add(&q, &k3q, dt), &k4q);
            for i in 0..n {
                q[i] += dt / 6.0 * (k1q[i] + 2.0 * k2q[i] + 2.0 * k3q[i] + k4q[i]);
                qd[i] += dt / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
            }
            worst = worst.max((energy(model, &mut de, &q, &qd) - e0).abs());
        }
        worst
    }

    #[test]
    fn free_arm_under_gravity_keeps_its_energy_to_rk4_order() {
        for (model, dt) in [(ArmModel::paper(), 0.02), (ArmModel::puma560(), 0.01)] {
            let q0 = [0.3, 0.8, -0.6, 0.9, 0.4, -0.5];
            let q0 = &q0[..model.dof()];
            let coarse = rk4_energy_drift(&model, q0, 2.0, dt);
            let fine = rk4_energy_drift(&model, q0, 2.0, dt / 2.0);
            eprintln!("{}: dt {dt}: drift {coarse:e}, dt/2: {fine:e}", model.name);
            assert!(fine < 1e-3 && fine > 0.0, "{}: drift {fine:e}", model.name);
            // Fourth order: about 2^4 = 16 when dt halves.
            assert!(coarse / fine > 10.0 && coarse / fine < 26.0, "{}: drift ratio {} ({coarse:e} / {fine:e})", model.name, coarse / fine);
        }
    }

    #[test]
    fn checked_wrappers_refuse_bad_input() {
        let model = ArmModel::paper();
        let mut d = ArmData::new(&model);
        let ok = [0.1; 5];
        let mut nan = ok;
        nan[2] = f64::NAN;
        assert!(matches!(rnea_checked(&model, &mut d, &ok, &ok[..4], &ok), Err(Error::Shape { what: "qd", .. })));
        assert!(matches!(rnea_checked(&model, &mut d, &ok, &ok, &nan), Err(Error::NonFinite { what: "qdd", index: 2, .. })));
        assert!(matches!(crba_checked(&model, &mut d, &[0.0; 6]), Err(Error::Shape { what: "q", .. })));
        assert!(matches!(forward_dynamics_checked(&model, &mut d, &ok, &ok, &nan), Err(Error::NonFinite { what: "tau", .. })));
        assert!(matches!(regressor_checked(&model, &mut d, &ok, &ok, &nan, &ok), Err(Error::NonFinite { what: "qd_r", .. })));
        assert!(rnea_checked(&model, &mut d, &ok, &ok, &ok).is_ok());
    }

    #[test]
    fn parameters_round_trip_and_inconsistent_ones_are_refused() {
        let model = ArmModel::puma560();
        let rho = model.parameters();
        let back = with_parameters(&model, &rho).unwrap();
        let err = dv(&back.parameters()) - dv(&rho);
        assert!(err.amax() < 1e-12);
        for l in 0..model.dof() {
            assert!((back.links[l].com - model.links[l].com).norm() < 1e-12);
        }
        // Negative mass.
        let mut bad = rho.clone();
        bad[10] = -1.0;
        assert!(matches!(with_parameters(&model, &bad), Err(Error::InvalidLink { link: 2, field: "mass", .. })));
        // First moment far outside the body: I_C = I_O + m [c]^2 loses positive definiteness.
        let mut bad = rho.clone();
        bad[11] += 10.0;
        assert!(matches!(with_parameters(&model, &bad), Err(Error::InvalidLink { link: 2, field: "inertia", .. })));
        // Triangle inequality: Izz larger than Ixx + Iyy about the com (com at origin on link 5).
        let mut bad = rho.clone();
        bad[40 + 9] = 1.0;
        assert!(matches!(with_parameters(&model, &bad), Err(Error::InvalidLink { link: 5, field: "inertia", .. })));
        assert!(matches!(with_parameters(&model, &rho[..10]), Err(Error::Shape { .. })));
        let mut nan = rho.clone();
        nan[3] = f64::NAN;
        assert!(matches!(with_parameters(&model, &nan), Err(Error::NonFinite { .. })));
    }

    #[test]
    fn singular_mass_matrix_is_an_error() {
        // Validation refuses such a model, so bypass it: a negative moment of the last link
        // about its own joint axis (z_4 = z_5) makes M_55 negative.
        let mut model = ArmModel::paper();
        model.inertia[4].i_o[(2, 2)] = -1e3;
        let mut d = ArmData::new(&model);
        let z = [0.0; 5];
        assert!(matches!(forward_dynamics(&model, &mut d, &z, &z, &z), Err(Error::Singular { .. })));
    }
}
