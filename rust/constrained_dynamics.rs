//! The closed-chain evaluator: the constrained multibody dynamics of both arms and the
//! plate at one state (DESIGN.md §4). State `(q, qd)` and torques in; joint
//! accelerations, the object's acceleration and the grasp wrenches out, written into a
//! [`PlantData`] workspace. The integrator (`integrator.rs`) and the plant (`plant.rs`:
//! state, projection, queries) are built on it.
//!
//! Formulation: the generalised coordinates are the joints `q = [q1; q2]` (N = n1 + n2).
//! The plate is rigidly fixed to robot 1's tool (grasp 1 holds exactly by construction),
//! so it is part of robot 1's last link (its inertia added to the link's once, in the
//! tool frame, and carried by the arm's own mass-and-bias pass); grasp 2 is a 6-D velocity constraint
//! `Phi(q) qd = 0` with multiplier `lambda`, which is the wrench the payload exerts on
//! robot 2's tool (`F2` of eq. 13). `F1` follows from the plate's Newton-Euler equations.
//! This is a formulation independent of the object-space model of `object_model.rs`,
//! against which the tests check it.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6, Matrix6xX, Vector6};

use crate::closed_chain::{pose_coordinates, DualArmModel};
use crate::dynamics;
use crate::error::{Error, Result};
use crate::kinematics::{self, ArmData};
use crate::linalg::{self, Cholesky6};
use crate::spatial::{rotation_vector, rpy_rate_matrix_dot, rpy_rate_matrix_inverse, skew, Force, Motion, Pose, SpatialInertia, Vec3};

/// Workspace of one constrained-dynamics evaluation. All fields written by [`evaluate`].
#[derive(Debug, Clone)]
pub struct PlantData {
    /// Each arm's workspace: its frames in world coordinates, and so its Jacobian, and
    /// its DH factors ([`kinematics::forward_kinematics_from_trig`] the arm's base pose); the
    /// tool link's velocity and acceleration of its mass-and-bias pass (every link's, and
    /// the wrenches, when the arms do not pair: [`PlantData::pair`]), its
    /// bias `C qd + g` in `tau` and, after [`prepare`], the Cholesky factor `L_i` of its
    /// mass matrix in `mass_matrix` (lower triangle, factored in place): robot 1's with
    /// the plate.
    pub arm: [ArmData; 2],
    /// World `Jdot qd` of tool i.
    pub jw_dot_qd: [Motion; 2],
    /// (n_i) `(sin, cos)` of each arm's joint angles plus offsets, computed for both arms
    /// at once (joint i of each in one pair): what the forward kinematics start from.
    pub joint_trig: [Vec<(f64, f64)>; 2],
    /// Pose of each tool in the world.
    pub tool: [Pose; 2],
    /// Pose of the object frame in the world (from robot 1's tool and grasp 1).
    pub object: Pose,
    /// Object twist (velocity of the object-frame origin, angular velocity), world.
    pub object_twist: Motion,
    /// (6 x n1) map from q1_dot to `object_twist`.
    pub jo: Matrix6xX<f64>,
    /// Object acceleration at `qdd = 0` (classical, of the object-frame origin).
    pub object_bias: Motion,
    /// Object acceleration (classical, of the object-frame origin), world.
    pub object_acc: Motion,
    /// (n_i) reciprocals of the diagonal of `L_i`, the Cholesky factor of arm i's mass
    /// matrix that [`prepare`] leaves in `arm[i].mass_matrix`: the solves multiply by them.
    pub m_inv_diag: [DVector<f64>; 2],
    /// (6 x N) grasp-2 constraint Jacobian `Phi`.
    pub phi: DMatrix<f64>,
    /// `gamma = Phi qdd` right-hand side.
    pub gamma: Vector6<f64>,
    /// (6 x N) `Z^T`, with `Z = L^-1 Phi^T` and `M = L L^T` block by block
    /// (`Phi M^-1 Phi^T = Z^T Z`): column c is row c of Z.
    pub zt: Matrix6xX<f64>,
    /// (N) joint accelerations.
    pub qdd: DVector<f64>,
    /// Cholesky factor `L_S` of `S = Z^T Z = Phi M^-1 Phi^T` (with its reciprocal pivots).
    pub s_chol: Cholesky6,
    /// Multiplier: wrench of the payload on robot 2's tool, world, at its origin.
    pub lambda: Vector6<f64>,

    // ---- set by PlantData::new from the model (a PlantData belongs to its model, as its
    // shapes do) ----
    /// (n_i) each arm's link inertias in their own frames, robot 1's last link (the
    /// tool's frame) with the plate, which is welded to it, added (about the tool origin,
    /// tool axes): what the mass-and-bias pass takes.
    pub link_inertia: [Vec<SpatialInertia>; 2],
    /// Both arms side by side (arm i in lane i, `link_inertia` paired) when they have the
    /// same joint count n, at most [`dynamics::PAIR_MAX_DOF`] (both presets' pairs): the
    /// evaluator then runs both arms' mass-and-bias passes as one
    /// ([`dynamics::mass_and_bias_in_link_frames_pair`], the same results bit for bit for
    /// about half the instructions; it writes `pair.data`). `None` otherwise: one arm at a
    /// time.
    pub pair: Option<dynamics::PairedArms>,
}

impl PlantData {
    pub fn new(model: &DualArmModel) -> PlantData {
        let [a1, a2] = &model.arms;
        let (n1, n2) = (a1.dof(), a2.dof());
        let n = n1 + n2;
        // The object frame is at g1^-1 in tool 1's frame.
        let link_inertia = {
            let mut with_plate = a1.inertia.clone();
            with_plate[n1 - 1] = with_plate[n1 - 1].plus(&dynamics::inertia_to_parent(&model.payload.spatial, &model.grasps[0].inverse()));
            [with_plate, a2.inertia.clone()]
        };
        let pair = dynamics::PairedArms::new([a1, a2], [&link_inertia[0], &link_inertia[1]]);
        PlantData {
            arm: [ArmData::new(a1), ArmData::new(a2)],
            jw_dot_qd: [Motion::ZERO; 2],
            joint_trig: [vec![(0.0, 1.0); n1], vec![(0.0, 1.0); n2]],
            tool: [Pose::identity(); 2],
            object: Pose::identity(),
            object_twist: Motion::ZERO,
            jo: Matrix6xX::zeros(n1),
            object_bias: Motion::ZERO,
            object_acc: Motion::ZERO,
            m_inv_diag: [DVector::zeros(n1), DVector::zeros(n2)],
            phi: DMatrix::zeros(6, n),
            gamma: Vector6::zeros(),
            zt: Matrix6xX::zeros(n),
            qdd: DVector::zeros(n),
            s_chol: Cholesky6 { l: Matrix6::identity(), inv_diag: [1.0; 6] },
            lambda: Vector6::zeros(),
            link_inertia,
            pair,
        }
    }
}

/// `m x` for a 6 x n map `m` (column-major: each column a whole 6-vector).
fn motion_of(m: &Matrix6xX<f64>, x: &[f64]) -> Motion {
    let mut o = Vector6::zeros();
    for (col, xc) in m.as_slice().chunks_exact(6).zip(x) {
        o += Vector6::from_column_slice(col) * *xc;
    }
    Motion::from_slice(o.as_slice())
}

/// Transport of a twist from a point to another at offset `d` (world): `[v + w x d; w]`.
#[inline]
fn shift(m: &Motion, d: &Vec3) -> Motion {
    Motion::new(m.lin + m.ang.cross(d), m.ang)
}

/// Kinematics of the closed chain at `(q, qd)`: tools, object pose and twist, `jo`,
/// the bias accelerations and `phi`, `gamma`. Writes those fields of `data`.
pub fn kinematics_at(model: &DualArmModel, data: &mut PlantData, q: &[f64], qd: &[f64]) {
    chain_kinematics(model, data, q, qd, Terms::Bias);
}

/// How much of the chain [`chain_kinematics`] evaluates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Terms {
    /// Poses, Jacobians and `phi` only ([`chain_poses`]); the rate and acceleration terms
    /// (`object_twist`, `object_bias`, `jw_dot_qd`, `gamma`) are left stale: what the
    /// projection needs.
    Poses,
    /// Everything [`kinematics_at`] writes, the tool biases by their own recursion.
    Bias,
    /// The same, and each arm's mass matrix and bias
    /// ([`dynamics::mass_and_bias_in_link_frames`]), whose velocity and acceleration
    /// pass gives the tool biases: what [`prepare`] needs.
    Dynamics,
}

/// [`kinematics_at`] to the depth `terms` says: [`chain_poses`] at `q`, then (unless
/// `terms` is [`Terms::Poses`]) [`chain_rates`] at `qd`.
pub(crate) fn chain_kinematics(model: &DualArmModel, data: &mut PlantData, q: &[f64], qd: &[f64], terms: Terms) {
    chain_poses(model, data, q);
    if terms != Terms::Poses {
        chain_rates(model, data, qd, terms);
    }
}

/// The configuration's part of the chain kinematics, which the rates do not touch: each
/// arm's frames (world coordinates), DH factors and Jacobian (`data.arm[i]`) and tool
/// pose (`data.tool`), the object pose (`data.object`), its Jacobian through arm 1
/// (`data.jo`, 6 x n1) and the grasp constraint Jacobian (`data.phi`, 6 x N).
pub(crate) fn chain_poses(model: &DualArmModel, data: &mut PlantData, q: &[f64]) {
    let n1 = model.arms[0].dof();
    let (q1, q2) = q.split_at(n1);
    kinematics::joint_trig_of_both([&model.arms[0], &model.arms[1]], [q1, q2], &mut data.joint_trig);
    let n2 = model.arms[1].dof();
    for i in 0..2 {
        let arm = &model.arms[i];
        let ad = &mut data.arm[i];
        // In world coordinates from the start (the frames, the Jacobian, the tool).
        kinematics::forward_kinematics_from_trig(arm, ad, &data.joint_trig[i], &arm.base);
        kinematics::jacobian(arm, ad);
        data.tool[i] = *ad.tool();
    }
    let g1inv = model.grasps[0].inverse();
    data.object = data.tool[0].compose(&g1inv);
    let r = data.object.pos - data.tool[0].pos;
    // Grasp 2: J2 qd2 = A(d) V_O, with V_O = Jo qd1.
    let d = data.tool[1].pos - data.object.pos;
    let (phi1, phi2) = data.phi.as_mut_slice().split_at_mut(6 * n1);
    let j1 = &data.arm[0].jacobian.as_slice()[..6 * n1];
    for ((jw, jo), phi) in j1.chunks_exact(6).zip(data.jo.as_mut_slice().chunks_exact_mut(6)).zip(phi1.chunks_exact_mut(6)) {
        // The twist at the object origin, v + w x r, and at tool 2's, negated.
        let col = shift(&Motion::from_slice(jw), &r);
        jo[..3].copy_from_slice(col.lin.as_slice());
        jo[3..].copy_from_slice(col.ang.as_slice());
        let at2 = shift(&col, &d);
        phi[..3].copy_from_slice((-at2.lin).as_slice());
        phi[3..].copy_from_slice((-at2.ang).as_slice());
    }
    phi2[..6 * n2].copy_from_slice(&data.arm[1].jacobian.as_slice()[..6 * n2]);
}

/// The rates' part of the chain kinematics at `qd`, after [`chain_poses`] at the same
/// configuration: each arm's tool bias `Jdot qd` (`data.jw_dot_qd`, by its own recursion
/// for [`Terms::Bias`], from the mass-and-bias pass for [`Terms::Dynamics`], which also
/// writes each arm's mass matrix and bias), the object twist and bias
/// (`data.object_twist`, `data.object_bias`) and the constraint's `gamma` (grasp 2's
/// `J2 qd2 = A(d) V_O` differentiated once).
pub(crate) fn chain_rates(model: &DualArmModel, data: &mut PlantData, qd: &[f64], terms: Terms) {
    let n1 = model.arms[0].dof();
    let (qd1, qd2) = qd.split_at(n1);
    let paired = match (&mut data.pair, terms) {
        (Some(pair), Terms::Dynamics) => {
            let [a1, a2] = &mut data.arm;
            dynamics::mass_and_bias_in_link_frames_pair([&model.arms[0], &model.arms[1]], [a1, a2], [qd1, qd2], &pair.inertias, &mut pair.data);
            true
        }
        _ => false,
    };
    for (i, qdi) in [qd1, qd2].into_iter().enumerate() {
        let arm = &model.arms[i];
        let ad = &mut data.arm[i];
        let b = match terms {
            Terms::Poses => continue,
            Terms::Bias => kinematics::bias_acceleration(arm, ad, qdi),
            Terms::Dynamics => {
                if !paired {
                    dynamics::mass_and_bias_in_link_frames(arm, ad, qdi, &data.link_inertia[i]);
                }
                dynamics::tool_bias_after_link_terms(arm, ad)
            }
        };
        // The frames are in world coordinates (chain_poses), and so is b.
        data.jw_dot_qd[i] = b;
    }
    let r = data.object.pos - data.tool[0].pos;
    let v1 = motion_of(&data.arm[0].jacobian, qd1);
    data.object_twist = shift(&v1, &r);
    let w = data.object_twist.ang;
    let b1 = data.jw_dot_qd[0];
    data.object_bias = Motion::new(b1.lin + b1.ang.cross(&r) + w.cross(&w.cross(&r)), b1.ang);
    let d = data.tool[1].pos - data.object.pos;
    let ob = data.object_bias;
    let rhs = Motion::new(ob.lin + ob.ang.cross(&d) + w.cross(&w.cross(&d)), ob.ang) - data.jw_dot_qd[1];
    data.gamma = rhs.to_vector();
}

/// Plate inertia about the object origin in world axes.
pub(crate) fn plate_world_inertia(model: &DualArmModel, object: &Pose) -> SpatialInertia {
    let s = &model.payload.spatial;
    SpatialInertia {
        mass: s.mass,
        h: object.rot * s.h,
        i_o: object.rot * s.i_o * object.rot.transpose(),
    }
}

/// Wrench the plate needs (at the object origin, world) for the classical acceleration
/// `acc` of its origin, with gravity: Newton-Euler about a body point.
fn plate_wrench(ip: &SpatialInertia, w: &Vec3, acc: &Motion, gravity: f64) -> Force {
    let g = Vec3::new(0.0, 0.0, -gravity);
    let lin_acc = ip.mul(acc);
    Force::new(
        lin_acc.lin + w.cross(&w.cross(&ip.h)) - g * ip.mass,
        lin_acc.ang + w.cross(&(ip.i_o * w)) - ip.h.cross(&g),
    )
}

/// One evaluation of the constrained dynamics at `(q, qd)` under joint torques `tau`
/// (N): [`prepare`] then [`solve`]. Writes `data.qdd`, `data.lambda`, `data.object_acc`
/// and everything [`prepare`] writes.
pub fn evaluate(model: &DualArmModel, data: &mut PlantData, q: &[f64], qd: &[f64], tau: &[f64]) -> Result<()> {
    prepare(model, data, q, qd)?;
    solve(model, data, tau);
    Ok(())
}

/// The part of an evaluation that does not depend on the torques (nine tenths of its
/// cost): everything [`kinematics_at`] writes, the mass matrices and biases with the
/// plate (`data.arm[i].mass_matrix` factored in place, `data.arm[i].tau`), `data.zt` (`Z^T`) and the factor of
/// `S = Z^T Z` (`data.s_chol`). A controller samples the state before it chooses the
/// torques; the step that follows at that state needs only [`solve`].
pub fn prepare(model: &DualArmModel, data: &mut PlantData, q: &[f64], qd: &[f64]) -> Result<()> {
    chain_poses(model, data, q);
    prepare_after_poses(model, data, qd)
}

/// [`prepare`] when `data` already holds [`chain_poses`] at the configuration (what the
/// projection at the end of a step leaves): the rates' part and the KKT blocks at `qd`.
pub(crate) fn prepare_after_poses(model: &DualArmModel, data: &mut PlantData, qd: &[f64]) -> Result<()> {
    chain_rates(model, data, qd, Terms::Dynamics);
    let n1 = model.arms[0].dof();
    // chain_rates ran each arm's mass-and-bias pass just above (robot 1's with the plate
    // on its last link): M_i in arm[i].mass_matrix, h_i = C qd + g in arm[i].tau.
    // KKT by the Cholesky factors M_i = L_i L_i^T, block by block:
    // u = L^-1 (tau - h), Z = L^-1 Phi^T, S = Z^T Z = Phi M^-1 Phi^T,
    // lambda = S^-1 (gamma - Z^T u), qdd = L^-T (u + Z lambda).
    // Z is kept transposed, `zt = Z^T` (6 x N), so that every step below works on whole
    // 6-vectors (a column of `zt` is a row of Z).
    let offsets = [0, n1];
    for i in 0..2 {
        let ni = model.arms[i].dof();
        let off = offsets[i];
        let l = data.arm[i].mass_matrix.as_mut_slice();
        linalg::cholesky_slice_inv(l, ni, data.m_inv_diag[i].as_mut_slice()).map_err(|j| Error::Singular {
            during: "plant dynamics",
            detail: format!("the mass matrix of {} is not positive definite (pivot {})", model.arms[i].name, j + 1),
        })?;
        // L_i Z_i = Phi_i^T, on the rows of Z_i (the columns of zt).
        let cols = 6 * off..6 * (off + ni);
        linalg::forward_substitute_rows6_inv_from(
            l,
            data.m_inv_diag[i].as_slice(),
            ni,
            &data.phi.as_slice()[cols.clone()],
            &mut data.zt.as_mut_slice()[cols],
        );
    }
    // S = sum over the rows z_c of Z of z_c z_c^T.
    let s = linalg::gram_lower6(data.zt.as_slice());
    data.s_chol = Cholesky6::new(&s).ok_or_else(|| singular_constraints(model, data))?;
    Ok(())
}

/// Why `S = Phi M^-1 Phi^T` could not be factored (the failure path only): where the
/// grasp Jacobian `Phi` itself is regular the configuration is not singular, and `S` lost
/// its definiteness to the ratio of the bodies' masses (a 1e20 kg plate on 1 kg links
/// leaves `M^-1` a direction 1e-20 times the others, below double precision), which
/// `Error::Infeasible` says; otherwise an arm is at a singular configuration.
#[cold]
fn singular_constraints(model: &DualArmModel, data: &PlantData) -> Error {
    // A bounded SVD of finite entries (NaN angles from an overflowed stage are the
    // integrator's to name; an SVD would not converge on them).
    let sv = if data.phi.iter().all(|v| v.is_finite()) {
        nalgebra::SVD::try_new(data.phi.clone(), false, false, f64::EPSILON, 1000).map(|s| s.singular_values)
    } else {
        None
    };
    let (smin, smax) = sv.as_ref().map_or((0.0, 0.0), |s| (s.min(), s.max()));
    if sv.is_some() && smin > 1e-8 * smax {
        let masses = model.arms.iter().flat_map(|a| a.links.iter().map(|l| l.mass)).chain([model.payload.mass]);
        let (lightest, heaviest) = masses.filter(|m| *m > 0.0).fold((f64::INFINITY, 0.0_f64), |(lo, hi), m| (lo.min(m), hi.max(m)));
        return Error::Infeasible {
            what: "plant dynamics",
            detail: format!(
                "the grasp constraints' Phi M^-1 Phi^T is not positive definite in double precision at a regular configuration (grasp Jacobian singular values {smin:.3e} to {smax:.3e}): the bodies' masses are too far apart (from {} kg to {} kg, the plate's {} kg)",
                crate::error::Num(lightest),
                crate::error::Num(heaviest),
                crate::error::Num(model.payload.mass)
            ),
        };
    }
    Error::Singular {
        during: "plant dynamics",
        detail: match sv {
            Some(_) => format!("the grasp constraints are singular: an arm is at a singular configuration (grasp Jacobian singular values {smin:.3e} of {smax:.3e})"),
            None => "the grasp constraints are singular (Phi M^-1 Phi^T is not positive definite)".into(),
        },
    }
}

/// The torque-dependent rest of an evaluation, after [`prepare`] at the same state:
/// `u = L^-1 (tau - h)`, `lambda = S^-1 (gamma - Z^T u)`, `qdd = L^-T (u + Z lambda)`.
/// Writes `data.qdd`, `data.lambda` and `data.object_acc`.
pub fn solve(model: &DualArmModel, data: &mut PlantData, tau: &[f64]) {
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    for i in 0..2 {
        let ni = model.arms[i].dof();
        let off = offsets[i];
        let u = &mut data.qdd.as_mut_slice()[off..off + ni];
        for ((u, t), h) in u.iter_mut().zip(&tau[off..off + ni]).zip(data.arm[i].tau.as_slice()) {
            *u = t - h;
        }
        linalg::forward_substitute_inv(data.arm[i].mass_matrix.as_slice(), data.m_inv_diag[i].as_slice(), ni, u);
    }
    let mut rhs = data.gamma;
    for (zc, uc) in data.zt.as_slice().chunks_exact(6).zip(data.qdd.as_slice()) {
        rhs -= Vector6::from_column_slice(zc) * *uc;
    }
    data.s_chol.solve_mut(&mut rhs);
    data.lambda = rhs;
    for (zc, q) in data.zt.as_slice().chunks_exact(6).zip(data.qdd.as_mut_slice()) {
        *q += Vector6::from_column_slice(zc).dot(&data.lambda);
    }
    for i in 0..2 {
        let ni = model.arms[i].dof();
        let off = offsets[i];
        linalg::back_substitute_inv(data.arm[i].mass_matrix.as_slice(), data.m_inv_diag[i].as_slice(), ni, &mut data.qdd.as_mut_slice()[off..off + ni]);
    }
    let a1 = motion_of(&data.jo, &data.qdd.as_slice()[..n1]);
    data.object_acc = a1 + data.object_bias;
}

/// Grasp wrenches `[F1, F2]` of eq. (13) after [`evaluate`]: the wrench the payload exerts
/// on each tool, world frame, moment about the tool origin.
pub fn grasp_wrenches(model: &DualArmModel, data: &PlantData) -> [Force; 2] {
    let f2 = Force::from_slice(data.lambda.as_slice());
    let w = data.object_twist.ang;
    let wp = plate_wrench(&plate_world_inertia(model, &data.object), &w, &data.object_acc, model.gravity());
    // The plate gets -F2 at tool 2; move it to the object origin.
    let d = data.tool[1].pos - data.object.pos;
    let from2 = Force::new(-f2.lin, -f2.ang + d.cross(&(-f2.lin)));
    let from1 = wp - from2;
    let r = data.object.pos - data.tool[0].pos;
    let f1 = Force::new(-from1.lin, -(from1.ang + r.cross(&from1.lin)));
    [f1, f2]
}

/// Squeeze force (N) along the line from tool 1 to tool 2, positive when the arms press
/// the plate together, and the internal part of `[F1; F2]` (12): what remains after
/// removing the least-squares pair that produces the same net wrench on the plate.
pub fn internal_wrench(data: &PlantData, f: &[Force; 2]) -> (f64, [f64; 12]) {
    let e = data.tool[1].pos - data.tool[0].pos;
    let e = e / e.norm().max(1e-300);
    let squeeze = 0.5 * (f[1].lin - f[0].lin).dot(&e);
    // Net wrench on the plate at its origin: -(G1 F1 + G2 F2), G_i = [1 0; [d_i]x 1] with
    // d_i the tool's offset from the origin. The least-squares pair is G^T (G G^T)^-1 G F,
    // and G G^T = sum_i [1, -[d_i]x; [d_i]x, 1 - [d_i]x^2] in closed form (a log row asks
    // for this at every row: no 6 x 12 products).
    let o = data.object.pos;
    let d = [data.tool[0].pos - o, data.tool[1].pos - o];
    let sd = skew(&(d[0] + d[1]));
    let mut ggt = Matrix6::<f64>::zeros();
    let mut lower = Matrix3::<f64>::identity() * 2.0;
    for di in &d {
        // -[d]x^2 = |d|^2 1 - d d^T
        lower += Matrix3::identity() * di.norm_squared() - di * di.transpose();
    }
    ggt.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * 2.0));
    ggt.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sd));
    ggt.fixed_view_mut::<3, 3>(3, 0).copy_from(&sd);
    ggt.fixed_view_mut::<3, 3>(3, 3).copy_from(&lower);
    let mut net = Vector6::zeros();
    for (fi, di) in f.iter().zip(&d) {
        let moment = fi.ang + di.cross(&fi.lin);
        for k in 0..3 {
            net[k] += fi.lin[k];
            net[k + 3] += moment[k];
        }
    }
    let mut internal = [0.0; 12];
    if let Some(ch) = ggt.cholesky() {
        let x = ch.solve(&net);
        let (x_lin, x_ang) = (Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]));
        for (i, (fi, di)) in f.iter().zip(&d).enumerate() {
            // G_i^T x = [x_lin - d_i x x_ang; x_ang]
            let lin = fi.lin - (x_lin - di.cross(&x_ang));
            let ang = fi.ang - x_ang;
            internal[6 * i..6 * i + 3].copy_from_slice(lin.as_slice());
            internal[6 * i + 3..6 * i + 6].copy_from_slice(ang.as_slice());
        }
    }
    (squeeze, internal)
}

/// `x0`, `x0_dot` from the object frame and twist in `data` (after `kinematics_at`).
pub fn object_coordinates(data: &PlantData) -> Result<(Vector6<f64>, Vector6<f64>)> {
    let x0 = pose_coordinates(&data.object);
    let einv = rpy_rate_matrix_inverse(&Vec3::new(x0[3], x0[4], x0[5]), "object velocity")?;
    let tw = &data.object_twist;
    let rd = einv * tw.ang;
    Ok((x0, Vector6::new(tw.lin.x, tw.lin.y, tw.lin.z, rd.x, rd.y, rd.z)))
}

/// Object acceleration `x0_ddot` after [`evaluate`].
pub fn object_acceleration(data: &PlantData) -> Result<Vector6<f64>> {
    let (x0, xd) = object_coordinates(data)?;
    let rpy = Vec3::new(x0[3], x0[4], x0[5]);
    let rd = Vec3::new(xd[3], xd[4], xd[5]);
    let einv = rpy_rate_matrix_inverse(&rpy, "object acceleration")?;
    let a = &data.object_acc;
    let rdd = einv * (a.ang - rpy_rate_matrix_dot(&rpy, &rd) * rd);
    Ok(Vector6::new(a.lin.x, a.lin.y, a.lin.z, rdd.x, rdd.y, rdd.z))
}

/// Grasp-2 pose error `[p2 - p_target; rotvec(R2 R_target^T)]` (world), after `kinematics_at`.
pub(crate) fn grasp_error(model: &DualArmModel, data: &PlantData) -> Vector6<f64> {
    let target = data.object.compose(&model.grasps[1]);
    let dp = data.tool[1].pos - target.pos;
    let dr = rotation_vector(&(data.tool[1].rot * target.rot.transpose()));
    Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::PAPER_INITIAL_POSE;

    /// A singular `S` is put on the masses only where the grasp Jacobian is regular by
    /// its own singular values; with `Phi` rank-deficient (a row zeroed: the arms cannot
    /// move the grasp along it) it is a singular configuration, as before.
    #[test]
    fn a_singular_s_is_blamed_on_the_masses_only_where_the_grasp_jacobian_is_regular() {
        let model = DualArmModel::paper().unwrap();
        let q = model.joints(&nalgebra::Vector6::from(PAPER_INITIAL_POSE), None).unwrap().concat();
        let mut data = PlantData::new(&model);
        prepare(&model, &mut data, &q, &vec![0.0; q.len()]).unwrap();
        assert!(matches!(singular_constraints(&model, &data), Error::Infeasible { what: "plant dynamics", .. }));
        data.phi.row_mut(2).fill(0.0);
        assert!(matches!(singular_constraints(&model, &data), Error::Singular { .. }));
        data.phi[(0, 0)] = f64::NAN;
        let e = singular_constraints(&model, &data);
        assert!(matches!(e, Error::Singular { .. }) && !e.to_string().contains("NaN"), "{e}");
    }

    /// A plate whose centre of mass is off the object origin (the paper's is on it, so
    /// the first moment `h` of `plate_wrench` is zero there and its terms go untested):
    /// with the plate turning (`w x (w x h)`) under gravity (`h x g`), the grasp wrenches
    /// must still satisfy each arm's own inverse dynamics, `RNEA(q, qd, qdd) = tau + J^T F`
    /// (robot 1's without the plate), and the plate's independent inverse dynamics in
    /// `x0` coordinates (`payload::inverse_dynamics`): the net wrench of `-F1`, `-F2`.
    #[test]
    fn grasp_wrenches_hold_for_a_plate_with_its_centre_of_mass_off_the_origin() {
        use crate::kinematics::ArmData;
        use crate::payload::{inverse_dynamics, Payload};
        use crate::plant::Plant;
        use crate::spatial::{rpy_rate_matrix, Mat3};
        let mut model = DualArmModel::paper().unwrap();
        model.payload = Payload::new(0.4, Vec3::new(0.03, -0.02, 0.015), Mat3::from_diagonal(&Vec3::new(1.1e-3, 1.6e-3, 2.2e-3))).unwrap();
        let v0 = [0.05, 0.0, -0.04, 0.8, -0.6, 0.0];
        let p = Plant::new(model, &PAPER_INITIAL_POSE, &v0, None).unwrap();
        let (model, q, qd) = (&p.model, p.state.q.as_slice(), p.state.qd.as_slice());
        let tau: Vec<f64> = (0..q.len()).map(|i| 0.4 * ((i as f64) * 1.3).cos() - 0.1).collect();
        let mut data = PlantData::new(model);
        evaluate(model, &mut data, q, qd, &tau).unwrap();
        let f = grasp_wrenches(model, &data);
        // The plate turns, and its first moment about the origin is not small.
        let h = plate_world_inertia(model, &data.object).h;
        assert!(data.object_twist.ang.norm() > 0.5 && h.norm() > 0.01);
        let n1 = model.arms[0].dof();
        for (i, (arm, fi)) in model.arms.iter().zip(&f).enumerate() {
            let (off, ni) = (if i == 0 { 0 } else { n1 }, arm.dof());
            let mut ad = ArmData::new(arm);
            dynamics::rnea(arm, &mut ad, &q[off..off + ni], &qd[off..off + ni], &data.qdd.as_slice()[off..off + ni]);
            let jtf = data.arm[i].jacobian.transpose() * fi.to_vector();
            for r in 0..ni {
                let res = ad.tau[r] - tau[off + r] - jtf[r];
                assert!(res.abs() < 1e-9, "arm {} joint {}: residual {res:.3e}", i + 1, r + 1);
            }
        }
        let (x0, xd) = object_coordinates(&data).unwrap();
        let xdd = object_acceleration(&data).unwrap();
        let id = inverse_dynamics(&model.payload, &x0, &xd, &xdd);
        let mut w = Force::ZERO;
        for (fi, tool) in f.iter().zip(&data.tool) {
            let d = tool.pos - data.object.pos;
            w = w - Force::new(fi.lin, fi.ang + d.cross(&fi.lin));
        }
        let en = rpy_rate_matrix(&Vec3::new(x0[3], x0[4], x0[5])).transpose() * w.ang;
        let gen = Vector6::new(w.lin.x, w.lin.y, w.lin.z, en.x, en.y, en.z);
        assert!((gen - id).norm() < 1e-9 * (1.0 + id.norm()), "plate residual {:.3e} of {:.3e}", (gen - id).norm(), id.norm());
    }

    /// A closed form for the squeeze: at rest without gravity, torques `tau_i = J_i^T W_i`
    /// with `W_1 = s e`, `W_2 = -s e` (each tool pushing on the plate along the grasp line
    /// `e` from tool 1 to tool 2, a couple-free pair of opposite forces on one line) hold
    /// the plate in equilibrium: the unique solution is `qdd = 0` with the payload's
    /// wrenches on the tools `F_i = -W_i`, all of it internal, and a squeeze of exactly
    /// `s`, positive as the arms press the plate together.
    #[test]
    fn opposite_pushes_along_the_grasp_line_are_a_pure_squeeze_of_their_size() {
        let model = DualArmModel::paper().unwrap().with_gravity(0.0).unwrap();
        let q = model.joints(&nalgebra::Vector6::from(PAPER_INITIAL_POSE), None).unwrap().concat();
        let qd = vec![0.0; q.len()];
        let mut data = PlantData::new(&model);
        kinematics_at(&model, &mut data, &q, &qd);
        let line = data.tool[1].pos - data.tool[0].pos;
        let e = line / line.norm();
        for s in [3.0, -1.5] {
            let w = [Force::new(e * s, Vec3::zeros()), Force::new(-e * s, Vec3::zeros())];
            let mut tau = Vec::new();
            for (arm, wi) in data.arm.iter().zip(&w) {
                tau.extend((arm.jacobian.transpose() * wi.to_vector()).iter());
            }
            evaluate(&model, &mut data, &q, &qd, &tau).unwrap();
            assert!(data.qdd.amax() < 1e-9, "the plate should stay at rest: qdd {:.3e}", data.qdd.amax());
            let f = grasp_wrenches(&model, &data);
            for i in 0..2 {
                let err = (f[i].to_vector() + w[i].to_vector()).amax();
                assert!(err < 1e-9 * s.abs(), "F{} is not -W{}: {err:.3e}", i + 1, i + 1);
            }
            let (squeeze, internal) = internal_wrench(&data, &f);
            assert!((squeeze - s).abs() < 1e-9 * s.abs(), "squeeze {squeeze} for pushes of {s}");
            let whole = [f[0].to_vector(), f[1].to_vector()];
            for (k, v) in internal.iter().enumerate() {
                assert!((v - whole[k / 6][k % 6]).abs() < 1e-9 * s.abs(), "the pair is all internal: entry {k} {v}");
            }
        }
    }

    /// Whether `Phi` is regular is a ratio of its singular values, free of scale (of the
    /// units of its rows, say): `Phi` scaled by 1e-6 or 1e6 is blamed as `Phi` is, on the
    /// masses where it is regular and on the configuration where a row is zero.
    #[test]
    fn the_blame_for_a_singular_s_does_not_depend_on_the_scale_of_phi() {
        let model = DualArmModel::paper().unwrap();
        let q = model.joints(&nalgebra::Vector6::from(PAPER_INITIAL_POSE), None).unwrap().concat();
        let mut data = PlantData::new(&model);
        prepare(&model, &mut data, &q, &vec![0.0; q.len()]).unwrap();
        let phi = data.phi.clone();
        for c in [1e-6, 1e6] {
            data.phi = &phi * c;
            assert!(matches!(singular_constraints(&model, &data), Error::Infeasible { .. }), "scale {c}");
            data.phi.row_mut(2).fill(0.0);
            assert!(matches!(singular_constraints(&model, &data), Error::Singular { .. }), "scale {c}");
        }
    }
}
