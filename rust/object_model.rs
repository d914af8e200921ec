//! The object-space model of the cooperative system (paper eqs. 29-35; the torque
//! distribution of eq. 36 is `distribution.rs`), made exact on the free object
//! coordinates `xi` (DESIGN.md §3.1, §3.5).
//!
//! With `Gamma` the velocity map `[q1_dot; q2_dot; x0_dot] = Gamma xi_dot` of
//! `closed_chain::tangent_map`, and the block-diagonal full model
//! `M = diag(M1, M2, H_o)`, `C = diag(C1, C2, B_o)`, `G = [G1; G2; g_o]`:
//!
//! `M_bar = Gamma^T M Gamma`, `C_bar = Gamma^T C Gamma + Gamma^T M Gamma_dot`,
//! `G_bar = Gamma^T G`, `B = Gamma_q^T` (k x N), so that
//! `M_bar xi_ddot + C_bar xi_dot + G_bar = B tau` (eq. 33). Where the paper writes
//! `R_0i^T J_Ai^{-T}` (eq. 35) this has the rows of `Gamma_q`, which exist for 6x5
//! Jacobians. `M_bar_dot - 2 C_bar` is skew because each block's `Mdot - 2C` is.

use nalgebra::{DMatrix, DVector, Vector6};

use crate::closed_chain::{self, DualArmData, DualArmModel};
use crate::dynamics;
use crate::error::{check_len, check_vector, Error, Result};
use crate::kinematics;
use crate::payload;
use crate::spatial::{rotation_vector, skew, Mat3, Pose, RpyTrig, SpatialInertia, Vec3};

// The torque distribution from `B` has its own file; its names stay reachable here.
pub use crate::distribution::{distribute, squeeze_directions};

/// Workspace of the object-space model. Every field is written by [`object_model`]; the
/// staged evaluations ([`object_kinematics`], [`object_inertia`], [`object_gravity`],
/// [`object_force`]) write the parts they name and leave the rest as it was.
#[derive(Debug, Clone)]
pub struct ObjectModelData {
    /// The closed chain's own workspace (pose, joints, `Gamma`, `Gamma_dot`).
    pub chain: DualArmData,
    /// (N) `[q1_dot; q2_dot; x0_dot] = Gamma xi_dot`.
    pub velocity: DVector<f64>,
    /// (N x N), (N x N), (N): the full block-diagonal model.
    pub m_full: DMatrix<f64>,
    pub c_full: DMatrix<f64>,
    pub g_full: DVector<f64>,
    /// (k x k) `M_bar`, eq. (29).
    pub m_bar: DMatrix<f64>,
    /// (k x k) `C_bar`, eq. (30) with the `d/dt Gamma` term.
    pub c_bar: DMatrix<f64>,
    /// (k) `G_bar`, eq. (31).
    pub g_bar: DVector<f64>,
    /// (k x n1+n2) input map `B` (the paper's `W`, eqs. 34-35).
    pub b: DMatrix<f64>,

    // ---- computed by object_model::regressor (reference rates also by object_force) ----
    /// (k x P), P = 10 n1 + 10 n2 + 10: `Y_bar` of eqs. (39)-(40) in Slotine-Li form,
    /// `Y_bar rho_bar = M_bar zeta_dot + C_bar zeta + G_bar`, `rho_bar` = [arm 1; arm 2; payload].
    pub y_bar: DMatrix<f64>,
    /// (N) reference rates `Gamma zeta` and accelerations `Gamma zeta_dot + Gamma_dot zeta`.
    pub reference_velocity: DVector<f64>,
    pub reference_acceleration: DVector<f64>,

    // ---- computed by object_model::object_force ----
    /// (N) the stacked Slotine-Li forces `[tau_1; tau_2; w_o]` of the bodies at the
    /// reference rates, before `Gamma^T`.
    pub body_force: DVector<f64>,
    // scratch
    tmp: DMatrix<f64>,
    pub(crate) bbt: DMatrix<f64>,
    pub(crate) kvec: DVector<f64>,
    /// The block factorisation of the tangent map left by [`object_kinematics`], reused
    /// within the sample for `Gamma_dot zeta` ([`object_force`], [`regressor_products`]).
    tangent: Tangent,
    /// The joints before the Newton steps of the last [`object_kinematics`] (restored
    /// when it fails).
    q_backup: [DVector<f64>; 2],
    /// Rotation, `E(rpy)` and their trigonometry at the object pose of the last
    /// [`object_kinematics`], and `d/dt E(rpy)` along the rates of the last
    /// [`staged_reference_rates`].
    object_rot: Mat3,
    object_rate: Mat3,
    object_trig: RpyTrig,
    object_rate_dot: Mat3,
    /// (N) `Gamma s` for [`regressor_products`].
    weights: DVector<f64>,
    /// (N) the rows of `Gamma` padded with zeros to six columns (k <= 6), so that the
    /// products with `Gamma` (`M_bar`, `Gamma u`, `Gamma^T x`) have fixed bounds.
    gamma_rows: Vec<[f64; 6]>,
    /// Both arms' link inertias side by side and the workspace of their passes as one
    /// (the CRBA, the Slotine-Li force, the adaptive law's products) when the arms pair
    /// ([`dynamics::PairedArms::new`]); `None` otherwise (one arm at a time).
    pair: Option<dynamics::PairedArms>,
    /// (n_i) `(sin, cos)` of each arm's joint angles plus offsets, both arms' at once.
    joint_trig: [Vec<(f64, f64)>; 2],
    /// Per arm: the links' spatial inertias of a parameter vector ([`regressor_products`]).
    inertias: [Vec<SpatialInertia>; 2],
    /// (n when the arms pair, else empty) `inertias` of both arms side by side.
    inertia_pairs: Vec<SpatialInertia<crate::pair::Pair>>,
}

/// Factors of `[J; S] Gamma = [0; I]` by blocks (DESIGN.md §3.1): per arm, Gaussian
/// elimination with row pivoting on the columns of its 6 x n_i world Jacobian, carried
/// along the rate map: `P_i [J_i | R_0i] = [L_i; L2_i] [U_i | G_i]` with
/// `G_i = L_i^-1 P_i R_0i` (6 x 6). The last `6 - n_i` rows of `G_i` are the part of
/// `R_0i x0_dot` the arm's tool cannot follow: they fix the dependent object rates (a
/// `6 - k` square system), then `U_i q_i_dot` is the rest. O(n^2) per arm instead of the
/// dense LU of the N x N system (eq. 10's structure: the arms couple only through `x0`).
/// The rate map's columns are reduced with the Jacobian's, row by row (one pass, rows
/// contiguous), rather than by forward elimination after it.
#[derive(Debug, Clone)]
struct Tangent {
    /// Whether the factors belong to the current pose (else the dense LU of
    /// `closed_chain::tangent_map` holds `Gamma`, e.g. near a singularity).
    valid: bool,
    /// Per arm, by rows: `U_i` on and above the diagonal of the first n_i columns, the
    /// multipliers of `L_i` (unit) below it, `G_i` in the next six columns; and the row
    /// interchanges (applied to whole rows, in order).
    arm: [[[f64; 12]; 6]; 2],
    perm_arm: [[usize; 6]; 2],
    /// Per arm, `1 / U_i[c][c]` (n_i): the solves multiply by these instead of dividing
    /// by the pivots (a division costs several multiplications' time).
    inv_arm: [[f64; 6]; 2],
    /// LU factors (by columns, m x m, m dependent coordinates) and row interchanges.
    lu: [[f64; 6]; 6],
    pivots: [usize; 6],
    /// `1 / U[c][c]` of `lu` (m).
    inv_lu: [f64; 6],
}

impl Tangent {
    fn new() -> Tangent {
        Tangent {
            valid: false,
            arm: [[[0.0; 12]; 6]; 2],
            perm_arm: [[0; 6]; 2],
            inv_arm: [[0.0; 6]; 2],
            lu: [[0.0; 6]; 6],
            pivots: [0; 6],
            inv_lu: [0.0; 6],
        }
    }

    /// `b <- L_i^-1 P_i b` over all six rows (the last `6 - n_i` become the residual).
    #[inline(always)]
    fn eliminate(&self, i: usize, n: usize, b: &mut [f64; 6]) {
        let (a, perm) = (&self.arm[i], &self.perm_arm[i]);
        match n {
            1 => eliminate_n::<1>(a, perm, b),
            2 => eliminate_n::<2>(a, perm, b),
            3 => eliminate_n::<3>(a, perm, b),
            4 => eliminate_n::<4>(a, perm, b),
            5 => eliminate_n::<5>(a, perm, b),
            _ => eliminate_n::<6>(a, perm, b),
        }
    }

    /// `y <- A^-1 y` for the dependent-coordinate system (m x m), on W right-hand sides
    /// at once (`y[row][j]`).
    #[inline(always)]
    fn solve_dependent<const W: usize>(&self, m: usize, y: &mut [[f64; W]; 6]) {
        let lu = &self.lu;
        for c in 0..m {
            y.swap(c, self.pivots[c]);
            let yc = y[c];
            for r in c + 1..m {
                let l = lu[c][r];
                for j in 0..W {
                    y[r][j] -= l * yc[j];
                }
            }
        }
        for c in (0..m).rev() {
            let r = self.inv_lu[c];
            for v in y[c].iter_mut() {
                *v *= r;
            }
            let yc = y[c];
            for r in 0..c {
                let l = lu[c][r];
                for j in 0..W {
                    y[r][j] -= l * yc[j];
                }
            }
        }
    }

    /// `x <- U_i^-1 x` on the first n_i rows.
    #[inline(always)]
    fn back_substitute(&self, i: usize, n: usize, x: &mut [f64; 6]) {
        let (a, inv) = (&self.arm[i], &self.inv_arm[i]);
        match n {
            1 => back_substitute_n::<1>(a, inv, x),
            2 => back_substitute_n::<2>(a, inv, x),
            3 => back_substitute_n::<3>(a, inv, x),
            4 => back_substitute_n::<4>(a, inv, x),
            5 => back_substitute_n::<5>(a, inv, x),
            _ => back_substitute_n::<6>(a, inv, x),
        }
    }

    /// Row `r` of column `col` of `G_i` for an arm of `n` joints.
    #[inline(always)]
    fn g(&self, i: usize, n: usize, r: usize, col: usize) -> f64 {
        self.arm[i][r][n + col]
    }
}

impl ObjectModelData {
    pub fn new(model: &DualArmModel) -> ObjectModelData {
        let nq = model.joint_count();
        let nn = nq + 6;
        let k = model.free.free.len();
        let [a1, a2] = &model.arms;
        let pair = dynamics::PairedArms::new([a1, a2], [&a1.inertia, &a2.inertia]);
        ObjectModelData {
            chain: DualArmData::new(model),
            velocity: DVector::zeros(nn),
            m_full: DMatrix::zeros(nn, nn),
            c_full: DMatrix::zeros(nn, nn),
            g_full: DVector::zeros(nn),
            m_bar: DMatrix::zeros(k, k),
            c_bar: DMatrix::zeros(k, k),
            g_bar: DVector::zeros(k),
            b: DMatrix::zeros(k, nq),
            y_bar: DMatrix::zeros(k, 10 * nq + 10),
            reference_velocity: DVector::zeros(nn),
            reference_acceleration: DVector::zeros(nn),
            body_force: DVector::zeros(nn),
            tmp: DMatrix::zeros(nn, k),
            bbt: DMatrix::zeros(k, k),
            kvec: DVector::zeros(k),
            tangent: Tangent::new(),
            q_backup: [DVector::zeros(model.arms[0].dof()), DVector::zeros(model.arms[1].dof())],
            object_rot: Mat3::identity(),
            object_rate: Mat3::identity(),
            object_trig: RpyTrig::new(&Vec3::zeros()),
            object_rate_dot: Mat3::zeros(),
            weights: DVector::zeros(nn),
            gamma_rows: vec![[0.0; 6]; nn],
            inertias: [model.arms[0].inertia.clone(), model.arms[1].inertia.clone()],
            joint_trig: [vec![(0.0, 1.0); model.arms[0].dof()], vec![(0.0, 1.0); model.arms[1].dof()]],
            pair: pair.clone(),
            inertia_pairs: pair.map(|p| p.inertias).unwrap_or_default(),
        }
    }
}

/// Evaluates the object-space model at free coordinates `xi` and rates `xi_dot` (k):
/// completes the pose on the manifold (from the previous solution in `data`), then fills
/// `m_bar`, `c_bar`, `g_bar`, `b`. On error `data.chain` keeps the pose it had before.
pub fn object_model(model: &DualArmModel, data: &mut ObjectModelData, xi: &[f64], xi_dot: &[f64]) -> Result<()> {
    let k = model.free.free.len();
    check_vector("xi_dot", xi_dot, k)?;
    // The pose, Gamma and B (and the world Jacobians and rate maps at the pose).
    object_kinematics(model, data, xi)?;
    let nq = model.joint_count();
    let x0_dot = rates_and_gamma_dot(model, data, xi_dot);

    data.m_full.fill(0.0);
    data.c_full.fill(0.0);
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    for i in 0..2 {
        let arm = &model.arms[i];
        let ni = arm.dof();
        let off = offsets[i];
        let ad = &mut data.chain.arm[i];
        let qi = data.chain.q[i].as_slice();
        let qdi = &data.velocity.as_slice()[off..off + ni];
        dynamics::crba(arm, ad, qi);
        dynamics::coriolis_matrix(arm, ad, qi, qdi);
        dynamics::gravity(arm, ad, qi);
        for r in 0..ni {
            for c in 0..ni {
                data.m_full[(off + r, off + c)] = ad.mass_matrix[(r, c)];
                data.c_full[(off + r, off + c)] = ad.coriolis[(r, c)];
            }
            data.g_full[off + r] = ad.gravity[r];
        }
    }
    let x0 = data.chain.x0;
    let h = payload::mass_matrix(&model.payload, &x0);
    let bo = payload::coriolis_matrix(&model.payload, &x0, &x0_dot);
    // payload::gravity is for standard gravity; it is linear in g.
    let go = payload::gravity(&model.payload, &x0) * (model.gravity() / crate::spatial::GRAVITY);
    for r in 0..6 {
        for c in 0..6 {
            data.m_full[(nq + r, nq + c)] = h[(r, c)];
            data.c_full[(nq + r, nq + c)] = bo[(r, c)];
        }
        data.g_full[nq + r] = go[r];
    }
    let gamma = &data.chain.gamma;
    // M_bar = Gamma^T (M Gamma)
    data.m_full.mul_to(gamma, &mut data.tmp);
    gamma.tr_mul_to(&data.tmp, &mut data.m_bar);
    // C_bar = Gamma^T (C Gamma) + Gamma^T (M Gamma_dot)
    data.c_full.mul_to(gamma, &mut data.tmp);
    gamma.tr_mul_to(&data.tmp, &mut data.c_bar);
    data.m_full.mul_to(&data.chain.gamma_dot, &mut data.tmp);
    gamma.tr_mul_to(&data.tmp, &mut data.bbt);
    data.c_bar += &data.bbt;
    gamma.tr_mul_to(&data.g_full, &mut data.g_bar);
    Ok(())
}

/// The kinematic part of [`object_model`] that every law needs: completes the pose at
/// `xi` on the manifold (from the previous solution in `data`), the tangent map `Gamma`
/// and the input map `b` (eqs. 34-35). On error `data.chain` keeps the pose it had
/// before. No allocation. The staged evaluations below build on it, so that a law
/// computes only what it uses ([`object_inertia`], [`object_gravity`], [`object_force`],
/// [`regressor_products`]).
///
/// A measured state is on the manifold or close to it, so the grasp residual is checked
/// first (the check `closed_chain::complete` starts with) and Newton's steps, where
/// needed, are solved with the block factorisation of `Tangent` that also gives
/// `Gamma` (and, later in the sample, `Gamma_dot zeta`); close to a singular
/// configuration `closed_chain::complete` and the dense LU of `closed_chain::tangent_map`
/// take over (and report the singularity). `data.chain.system_jacobian` is left as it
/// was unless they ran.
pub fn object_kinematics(model: &DualArmModel, data: &mut ObjectModelData, xi: &[f64]) -> Result<()> {
    let k = model.free.free.len();
    check_vector("xi", xi, k)?;
    let x0_before = data.chain.x0;
    for (j, &i) in model.free.free.iter().enumerate() {
        data.chain.x0[i] = xi[j];
    }
    both_arms_kinematics(model, data);
    let (mut po, mut trig) = object_pose(&data.chain.x0);
    // Gamma maps through E(rpy)^-1: at gimbal lock the model is singular, and near it
    // roundoff (cos(pi/2) is 6e-17 in floating point). A dependent pitch is checked at
    // its last value, before completion moves it.
    if let Err(e) = crate::spatial::check_rpy_rates(data.chain.x0[4], trig.cos_pitch(), "object model") {
        data.chain.x0 = x0_before;
        return Err(e);
    }
    let mut r = [[0.0; 6]; 2];
    let on_manifold = grasp_residual(model, &data.chain, &po, &mut r) < closed_chain::NEWTON_TOL;
    // closed_chain::complete (its own Newton's method and LU) only where the block
    // factors cannot take its steps; it leaves the Jacobians and rate maps evaluated.
    if !on_manifold {
        for i in 0..2 {
            data.q_backup[i].copy_from(&data.chain.q[i]);
        }
    }
    let by_lu = !on_manifold && !newton_by_blocks(model, data, &mut po, &mut trig, r);
    if by_lu {
        data.chain.x0 = x0_before;
        for i in 0..2 {
            data.chain.q[i].copy_from(&data.q_backup[i]);
        }
        closed_chain::complete(model, &mut data.chain, xi)?;
        (po, trig) = object_pose(&data.chain.x0);
    }
    let e = trig.rate();
    if !by_lu {
        jacobians_and_rate_maps(model, &mut data.chain, &po, &e);
    }
    data.object_rot = po.rot;
    data.object_rate = e;
    data.object_trig = trig;
    data.tangent.valid = factor_tangent(model, &data.chain, &mut data.tangent);
    if data.tangent.valid {
        gamma_by_blocks(model, &data.tangent, &mut data.chain.gamma, &mut data.b, &mut data.gamma_rows);
    } else {
        if !by_lu {
            closed_chain::system_jacobian(model, &mut data.chain);
        }
        if let Err(e) = closed_chain::tangent_map(model, &mut data.chain) {
            if by_lu {
                closed_chain::restore(&mut data.chain);
            } else {
                data.chain.x0 = x0_before;
                if !on_manifold {
                    for i in 0..2 {
                        data.chain.q[i].copy_from(&data.q_backup[i]);
                    }
                }
            }
            return Err(e);
        }
        fill_from_gamma(model, data);
    }
    Ok(())
}

/// Both arms' forward kinematics (base coordinates) at `data.chain.q`, their joint
/// angles' trigonometry two at a time (`kinematics::joint_trig_of_both`, the same
/// numbers as `kinematics::forward_kinematics` to the bit).
fn both_arms_kinematics(model: &DualArmModel, data: &mut ObjectModelData) {
    let [q1, q2] = &data.chain.q;
    kinematics::joint_trig_of_both([&model.arms[0], &model.arms[1]], [q1.as_slice(), q2.as_slice()], &mut data.joint_trig);
    for i in 0..2 {
        kinematics::forward_kinematics_from_trig(&model.arms[i], &mut data.chain.arm[i], &data.joint_trig[i], &Pose::identity());
    }
}

/// `closed_chain::object_pose` of `x0`, with its trigonometry (for `E(rpy)` and its rate
/// at the same pose).
fn object_pose(x0: &Vector6<f64>) -> (Pose, RpyTrig) {
    let trig = RpyTrig::new(&Vec3::new(x0[3], x0[4], x0[5]));
    (Pose::new(trig.rot(), Vec3::new(x0[0], x0[1], x0[2])), trig)
}

/// What `closed_chain::system_jacobian` leaves but its 12 x N matrix (the block factors
/// work on the arms' blocks): the world Jacobians and the rate maps `R_0i` at the pose
/// `po` with `E(rpy)` = `e`, after forward kinematics.
fn jacobians_and_rate_maps(model: &DualArmModel, chain: &mut DualArmData, po: &Pose, e: &Mat3) {
    for i in 0..2 {
        let (arm, ad) = (&model.arms[i], &mut chain.arm[i]);
        kinematics::jacobian(arm, ad);
        ad.world_jacobian(arm, &mut chain.world_jacobian[i]);
        let r = po.rot * model.grasps[i].pos;
        // closed_chain::rate_map with the sample's E(rpy).
        let rm = &mut chain.rate_map[i];
        *rm = nalgebra::Matrix6::identity();
        rm.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-skew(&r) * e));
        rm.fixed_view_mut::<3, 3>(3, 3).copy_from(e);
    }
}

/// Newton's method of `closed_chain::complete` on the grasp constraints from the pose
/// in `data.chain` (forward kinematics done, `po` its object pose, `r` its grasp
/// residual): the same steps `[J_q, J_dep] [dq; dy] = r` for the same residual `r` (each
/// evaluated once, for the test and the next step), each solved with the block
/// factors of [`factor_tangent`] (the step is [`solve_tangent`] with `c = r`)
/// instead of a 12 x 12 LU. Measured states sit off the manifold by the plant's
/// tolerance, so a closed loop takes a step or two at every sample. `false` (the
/// pose then half-updated) where a factor is refused, the residual is not finite or the
/// iterations run out: the caller falls back to `closed_chain::complete`.
fn newton_by_blocks(model: &DualArmModel, data: &mut ObjectModelData, po: &mut Pose, trig: &mut RpyTrig, mut r: [[f64; 6]; 2]) -> bool {
    let nq = model.joint_count();
    let n1 = model.arms[0].dof();
    let mut w = [0.0; 18];
    for _ in 0..closed_chain::NEWTON_ITERATIONS {
        jacobians_and_rate_maps(model, &mut data.chain, po, &trig.rate());
        if !factor_tangent(model, &data.chain, &mut data.tangent) {
            return false;
        }
        solve_tangent(model, &data.tangent, &r, &mut w[..nq + 6]);
        for c in 0..n1 {
            data.chain.q[0][c] -= w[c];
        }
        for c in n1..nq {
            data.chain.q[1][c - n1] -= w[c];
        }
        for &d in &model.free.dependent {
            data.chain.x0[d] -= w[nq + d];
        }
        both_arms_kinematics(model, data);
        (*po, *trig) = object_pose(&data.chain.x0);
        let residual = grasp_residual(model, &data.chain, po, &mut r);
        if !residual.is_finite() {
            return false;
        }
        if residual < closed_chain::NEWTON_TOL {
            return true;
        }
    }
    false
}

/// `b = Gamma_q^T` and the padded rows of `Gamma` (where the dense tangent map gave it).
fn fill_from_gamma(model: &DualArmModel, data: &mut ObjectModelData) {
    let k = model.free.free.len();
    let nq = model.joint_count();
    let nn = nq + 6;
    let gs = data.chain.gamma.as_slice();
    let bs = data.b.as_mut_slice();
    for r in 0..k {
        for c in 0..nq {
            bs[c * k + r] = gs[r * nn + c];
        }
    }
    for (c, row) in data.gamma_rows.iter_mut().enumerate() {
        *row = [0.0; 6];
        for r in 0..k {
            row[r] = gs[r * nn + c];
        }
    }
}

/// The grasp residual of `closed_chain::complete` (the same operations) for the object
/// pose `po` of `chain.x0`: per arm `[dp; dr]` into `out`, and its norm.
fn grasp_residual(model: &DualArmModel, chain: &DualArmData, po: &Pose, out: &mut [[f64; 6]; 2]) -> f64 {
    let mut norm2: f64 = 0.0;
    for i in 0..2 {
        let tool = chain.arm[i].tool_world(&model.arms[i]);
        let target = po.compose(&model.grasps[i]);
        let dp = tool.pos - target.pos;
        let dr = rotation_vector(&(tool.rot * target.rot.transpose()));
        for k in 0..3 {
            out[i][k] = dp[k];
            out[i][k + 3] = dr[k];
        }
        norm2 += dp.norm_squared() + dr.norm_squared();
    }
    norm2.sqrt()
}

/// Relative size below which a pivot of the block factorisation hands the tangent map
/// to the dense LU (whose own, smaller tolerance decides whether it is singular).
const BLOCK_PIVOT_TOLERANCE: f64 = 1e-4;

/// [`Tangent::eliminate`] for an arm of N joints (fixed size: the loops unroll).
#[inline(always)]
fn eliminate_n<const N: usize>(a: &[[f64; 12]; 6], perm: &[usize; 6], b: &mut [f64; 6]) {
    for c in 0..N {
        b.swap(c, perm[c]);
    }
    for c in 0..N {
        let x = b[c];
        for r in c + 1..6 {
            b[r] -= a[r][c] * x;
        }
    }
}

/// [`Tangent::back_substitute`] for an arm of N joints.
#[inline(always)]
fn back_substitute_n<const N: usize>(a: &[[f64; 12]; 6], inv: &[f64; 6], x: &mut [f64; 6]) {
    for c in (0..N).rev() {
        x[c] *= inv[c];
        let xc = x[c];
        for r in 0..c {
            x[r] -= a[r][c] * xc;
        }
    }
}

/// Elimination with row pivoting of `[J | R]` (6 x N world Jacobian `j` and 6 x 6 rate
/// map `rate`, both by columns) into `a`, `perm` and the pivots' reciprocals `inv`
/// ([`Tangent`]); `false` at a pivot below `BLOCK_PIVOT_TOLERANCE` of the Jacobian's
/// largest entry.
#[inline(always)]
fn factor_arm<const N: usize>(j: &[f64], rate: &[f64], a: &mut [[f64; 12]; 6], perm: &mut [usize; 6], inv: &mut [f64; 6]) -> bool {
    let (j, rate) = (&j[..6 * N], &rate[..36]);
    // The largest |entry| by comparisons (a NaN entry is passed over, as by f64::max).
    let mut scale = 0.0_f64;
    for r in 0..6 {
        for c in 0..N {
            a[r][c] = j[6 * c + r];
            let v = j[6 * c + r].abs();
            if v > scale {
                scale = v;
            }
        }
        for c in 0..6 {
            a[r][N + c] = rate[6 * c + r];
        }
    }
    for c in 0..N {
        let mut p = c;
        let mut big = a[c][c].abs();
        for r in c + 1..6 {
            if a[r][c].abs() > big {
                p = r;
                big = a[r][c].abs();
            }
        }
        if !(big > BLOCK_PIVOT_TOLERANCE * scale) {
            return false;
        }
        perm[c] = p;
        if p != c {
            a.swap(c, p);
        }
        let pivot = a[c];
        for row in a[c + 1..].iter_mut() {
            let l = row[c] / pivot[c];
            row[c] = l;
            for col in c + 1..N + 6 {
                row[col] -= l * pivot[col];
            }
        }
    }
    for c in 0..N {
        inv[c] = 1.0 / a[c][c];
    }
    true
}

/// Factors the tangent map by blocks ([`Tangent`]) from the world Jacobians and rate maps
/// in `chain`. `false` if a pivot is small (near a singularity) or the sizes do not fit.
fn factor_tangent(model: &DualArmModel, chain: &DualArmData, t: &mut Tangent) -> bool {
    let dep = &model.free.dependent;
    let m = dep.len();
    let mut rows = 0;
    for i in 0..2 {
        let n = model.arms[i].dof();
        if n > 6 {
            return false;
        }
        rows += 6 - n;
        let (j, rate) = (chain.world_jacobian[i].as_slice(), chain.rate_map[i].as_slice());
        let (a, perm, inv) = (&mut t.arm[i], &mut t.perm_arm[i], &mut t.inv_arm[i]);
        let factored = match n {
            1 => factor_arm::<1>(j, rate, a, perm, inv),
            2 => factor_arm::<2>(j, rate, a, perm, inv),
            3 => factor_arm::<3>(j, rate, a, perm, inv),
            4 => factor_arm::<4>(j, rate, a, perm, inv),
            5 => factor_arm::<5>(j, rate, a, perm, inv),
            _ => factor_arm::<6>(j, rate, a, perm, inv),
        };
        if !factored {
            return false;
        }
    }
    if rows != m {
        return false;
    }
    // The dependent-coordinate system: the residual rows of the rate maps' columns.
    let mut row = 0;
    for i in 0..2 {
        let n = model.arms[i].dof();
        for r in n..6 {
            for (c, &d) in dep.iter().enumerate() {
                t.lu[c][row] = t.g(i, n, r, d);
            }
            row += 1;
        }
    }
    let lu = &mut t.lu;
    let scale = lu[..m].iter().flat_map(|c| &c[..m]).fold(0.0_f64, |s, x| s.max(x.abs()));
    for c in 0..m {
        let p = (c..m).fold(c, |p, r| if lu[c][r].abs() > lu[c][p].abs() { r } else { p });
        if !(lu[c][p].abs() > BLOCK_PIVOT_TOLERANCE * scale) {
            return false;
        }
        t.pivots[c] = p;
        for col in lu[c..m].iter_mut() {
            col.swap(c, p);
        }
        let inv = 1.0 / lu[c][c];
        t.inv_lu[c] = inv;
        for r in c + 1..m {
            lu[c][r] *= inv;
        }
        let pivot_col = lu[c];
        for col in lu[c + 1..m].iter_mut() {
            let x = col[c];
            for r in c + 1..m {
                col[r] -= pivot_col[r] * x;
            }
        }
    }
    true
}

/// `Gamma` and `b = Gamma_q^T` from the factors of [`factor_tangent`]: [`solve_tangent`]
/// for the k columns `f = e_j` at once: the dependent rates of every column from one
/// pass over the dependent system's factors, which gives the object rows `W = Gamma_o`;
/// then per arm `U_i^-1 G_i W` on all k columns. The columns are padded to four (k <= 4)
/// or six, so that the loops have fixed bounds; `rows` receives them, padded.
fn gamma_by_blocks(model: &DualArmModel, t: &Tangent, gamma: &mut DMatrix<f64>, b: &mut DMatrix<f64>, rows: &mut [[f64; 6]]) {
    if model.free.free.len() <= 4 {
        gamma_by_blocks_w::<4>(model, t, gamma, b, rows)
    } else {
        gamma_by_blocks_w::<6>(model, t, gamma, b, rows)
    }
}

/// [`gamma_by_blocks`] on W padded columns.
#[inline(always)]
fn gamma_by_blocks_w<const W: usize>(model: &DualArmModel, t: &Tangent, gamma: &mut DMatrix<f64>, b: &mut DMatrix<f64>, rows: &mut [[f64; 6]]) {
    let free = &model.free.free;
    let dep = &model.free.dependent;
    let (k, m) = (free.len(), dep.len());
    let nq = model.joint_count();
    let nn = nq + 6;
    // y[row][j]: the dependent system's right-hand sides (the residual rows of the free
    // columns, negated), then its solutions.
    let mut y = [[0.0; W]; 6];
    let mut row = 0;
    for i in 0..2 {
        let n = model.arms[i].dof();
        for r in n..6 {
            for (j, &fi) in free.iter().enumerate() {
                y[row][j] = -t.g(i, n, r, fi);
            }
            row += 1;
        }
    }
    t.solve_dependent(m, &mut y);
    // w[c][j]: row c of Gamma_o.
    let mut w = [[0.0; W]; 6];
    for (j, &fi) in free.iter().enumerate() {
        w[fi][j] = 1.0;
    }
    for (&d, yd) in dep.iter().zip(&y) {
        w[d] = *yd;
    }
    let mut off = 0;
    for i in 0..2 {
        let n = model.arms[i].dof();
        let (a, inv, x) = (&t.arm[i], &t.inv_arm[i], &mut rows[off..off + n]);
        match n {
            1 => arm_columns::<1, W>(a, inv, &w, x),
            2 => arm_columns::<2, W>(a, inv, &w, x),
            3 => arm_columns::<3, W>(a, inv, &w, x),
            4 => arm_columns::<4, W>(a, inv, &w, x),
            5 => arm_columns::<5, W>(a, inv, &w, x),
            _ => arm_columns::<6, W>(a, inv, &w, x),
        }
        off += n;
    }
    for (row, wc) in rows[nq..nn].iter_mut().zip(&w) {
        row[..W].copy_from_slice(wc);
    }
    // Gamma and B = Gamma_q^T by columns from the rows.
    for (j, col) in gamma.as_mut_slice().chunks_exact_mut(nn).enumerate() {
        for (g, row) in col.iter_mut().zip(rows.iter()) {
            *g = row[j];
        }
    }
    for (col, row) in b.as_mut_slice().chunks_exact_mut(k).zip(rows.iter()) {
        for (v, &x) in col.iter_mut().zip(row) {
            *v = x;
        }
    }
}

/// The joint rows `x = U^-1 G W` of `Gamma` for an arm of N joints (`x[r]` the row of
/// joint r, its first W columns written).
#[inline(always)]
fn arm_columns<const N: usize, const W: usize>(a: &[[f64; 12]; 6], inv: &[f64; 6], w: &[[f64; W]; 6], x: &mut [[f64; 6]]) {
    // Cut to N rows: the loops below then index without checks (callers pass N rows).
    let x = &mut x[..N];
    for r in 0..N {
        let mut v = [0.0; W];
        for c in 0..6 {
            let g = a[r][N + c];
            for j in 0..W {
                v[j] += g * w[c][j];
            }
        }
        x[r][..W].copy_from_slice(&v);
    }
    for c in (0..N).rev() {
        let r = inv[c];
        for v in x[c][..W].iter_mut() {
            *v *= r;
        }
        let xc = x[c];
        for r in 0..c {
            let u = a[r][c];
            for j in 0..W {
                x[r][j] -= u * xc[j];
            }
        }
    }
}

/// The `w = [w_q1; w_q2; w_o]` (N) with `J_i w_qi - R_0i w_o = c_i` for both arms and
/// `w_o = D y` (zero on the free coordinates), by the factors of [`factor_tangent`]:
/// Newton's steps (`c` the grasp residual) and `Gamma_dot zeta`
/// (`c_i = -(Jdot_i u_qi - Rdot_0i u_o)`).
fn solve_tangent(model: &DualArmModel, t: &Tangent, c: &[[f64; 6]; 2], out: &mut [f64]) {
    let dep = &model.free.dependent;
    let m = dep.len();
    let nq = model.joint_count();
    // h_i = L_i^-1 P_i c_i
    let mut h = *c;
    for i in 0..2 {
        t.eliminate(i, model.arms[i].dof(), &mut h[i]);
    }
    let mut y = [[0.0; 1]; 6];
    let mut row = 0;
    for i in 0..2 {
        for r in model.arms[i].dof()..6 {
            y[row][0] = -h[i][r];
            row += 1;
        }
    }
    t.solve_dependent(m, &mut y);
    let mut w_o = [0.0; 6];
    let mut off = 0;
    for i in 0..2 {
        let n = model.arms[i].dof();
        let mut x = h[i];
        for (j, &d) in dep.iter().enumerate() {
            w_o[d] = y[j][0];
            for r in 0..6 {
                x[r] += t.g(i, n, r, d) * y[j][0];
            }
        }
        t.back_substitute(i, n, &mut x);
        out[off..off + n].copy_from_slice(&x[..n]);
        off += n;
    }
    out[nq..nq + 6].copy_from_slice(&w_o);
}

/// [`object_kinematics`], then `m_bar` (eq. 29) alone: what a law that needs only the
/// inertia and the input map uses (the discrete adaptive-robust law). `c_bar`, `g_bar`,
/// `velocity` and `Gamma_dot` are left as they were. No allocation.
pub fn object_inertia(model: &DualArmModel, data: &mut ObjectModelData, xi: &[f64]) -> Result<()> {
    object_kinematics(model, data, xi)?;
    inertia_after_kinematics(model, data);
    Ok(())
}

/// The `m_bar` of [`object_inertia`] on the sample's kinematics and `Gamma`.
fn inertia_after_kinematics(model: &DualArmModel, data: &mut ObjectModelData) {
    if let Some(pair) = &mut data.pair {
        let [a1, a2] = &mut data.chain.arm;
        dynamics::crba_pair_after_kinematics([a1, a2], &pair.inertias, &mut pair.data);
    } else {
        for i in 0..2 {
            dynamics::crba_after_kinematics(&model.arms[i], &mut data.chain.arm[i]);
        }
    }
    m_bar_from_arm_masses(model, data);
}

/// `m_bar` from each arm's `mass_matrix` (left in `data.chain.arm` by the CRBA or the
/// combined pass of [`object_inertia_and_force`]) and the payload's.
fn m_bar_from_arm_masses(model: &DualArmModel, data: &mut ObjectModelData) {
    let k = model.free.free.len();
    let nq = model.joint_count();
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    // M_bar = sum over the blocks of diag(M1, M2, H_o) of Gamma_b^T M_b Gamma_b: the
    // block-diagonal structure makes this O(n^2 k) instead of the dense O(N^2 k). On the
    // rows of Gamma padded to four columns (k <= 4) or six, with fixed bounds; the upper
    // triangle is kept and mirrored (M_bar is symmetric to the last bit).
    let mut acc = [[0.0; 6]; 6];
    let rows = &data.gamma_rows;
    let mut project = |mass: &[f64], nb: usize, off: usize| {
        let rows = &rows[off..off + nb];
        match (nb, k <= 4) {
            (1, true) => project_block::<1, 4>(mass, rows, &mut acc),
            (2, true) => project_block::<2, 4>(mass, rows, &mut acc),
            (3, true) => project_block::<3, 4>(mass, rows, &mut acc),
            (4, true) => project_block::<4, 4>(mass, rows, &mut acc),
            (5, true) => project_block::<5, 4>(mass, rows, &mut acc),
            (6, true) => project_block::<6, 4>(mass, rows, &mut acc),
            (1, false) => project_block::<1, 6>(mass, rows, &mut acc),
            (2, false) => project_block::<2, 6>(mass, rows, &mut acc),
            (3, false) => project_block::<3, 6>(mass, rows, &mut acc),
            (4, false) => project_block::<4, 6>(mass, rows, &mut acc),
            (5, false) => project_block::<5, 6>(mass, rows, &mut acc),
            (6, false) => project_block::<6, 6>(mass, rows, &mut acc),
            _ => project_block_dyn(mass, rows, &mut acc),
        }
    };
    for i in 0..2 {
        project(data.chain.arm[i].mass_matrix.as_slice(), model.arms[i].dof(), offsets[i]);
    }
    let h = payload::mass_matrix_at(&model.payload, &data.object_rot, &data.object_rate);
    project(h.as_slice(), 6, nq);
    let mb = data.m_bar.as_mut_slice();
    for c in 0..k {
        for r in 0..=c {
            mb[c * k + r] = acc[r][c];
            mb[r * k + c] = acc[r][c];
        }
    }
}

/// Adds `X^T M_b X` to `acc` for the block `M_b` (N x N, by columns) and its rows `x` of
/// `Gamma` (the first W columns; the rest are zero), in fixed size (the arms have at
/// most six joints, the payload six coordinates).
#[inline(always)]
fn project_block<const N: usize, const W: usize>(mass: &[f64], x: &[[f64; 6]], acc: &mut [[f64; 6]; 6]) {
    let (mass, x) = (&mass[..N * N], &x[..N]);
    // t = M_b X, by rows.
    let mut t = [[0.0; W]; N];
    for (r, tr) in t.iter_mut().enumerate() {
        for (c, xc) in x.iter().enumerate() {
            let m = mass[c * N + r];
            for j in 0..W {
                tr[j] += m * xc[j];
            }
        }
    }
    for (xr, tr) in x.iter().zip(&t) {
        for i in 0..W {
            let v = xr[i];
            for j in 0..W {
                acc[i][j] += v * tr[j];
            }
        }
    }
}

/// [`project_block`] for a block of any size.
fn project_block_dyn(mass: &[f64], x: &[[f64; 6]], acc: &mut [[f64; 6]; 6]) {
    let nb = x.len();
    for r in 0..nb {
        let mut tr = [0.0; 6];
        for (c, xc) in x.iter().enumerate() {
            let m = mass[c * nb + r];
            for j in 0..6 {
                tr[j] += m * xc[j];
            }
        }
        for i in 0..6 {
            for j in 0..6 {
                acc[i][j] += x[r][i] * tr[j];
            }
        }
    }
}

/// After [`object_kinematics`] at the same state: `g_bar = Gamma^T G` (eq. 31) alone, by
/// one gravity pass per arm on the sample's kinematics and the payload's gravity (what
/// PD with gravity compensation needs). No allocation.
pub fn object_gravity(model: &DualArmModel, data: &mut ObjectModelData) {
    let nq = model.joint_count();
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    for i in 0..2 {
        let arm = &model.arms[i];
        let ad = &mut data.chain.arm[i];
        dynamics::gravity_after_kinematics(arm, ad);
        data.g_full.as_mut_slice()[offsets[i]..offsets[i] + arm.dof()].copy_from_slice(ad.gravity.as_slice());
    }
    // payload::gravity is for standard gravity; it is linear in g.
    let go = payload::gravity(&model.payload, &data.chain.x0) * (model.gravity() / crate::spatial::GRAVITY);
    data.g_full.as_mut_slice()[nq..nq + 6].copy_from_slice(go.as_slice());
    gamma_transpose_times(&data.gamma_rows, data.g_full.as_slice(), data.g_bar.as_mut_slice());
}

/// `out = Gamma^T x` (k) on the rows of `Gamma` padded to four columns (k <= 4) or six,
/// all columns at once (each entry summed over the rows in order, as `DMatrix::tr_mul`
/// does).
#[inline]
fn gamma_transpose_times(rows: &[[f64; 6]], x: &[f64], out: &mut [f64]) {
    fn padded<const W: usize>(rows: &[[f64; 6]], x: &[f64], out: &mut [f64]) {
        let mut acc = [0.0; W];
        for (row, &xr) in rows.iter().zip(x) {
            for j in 0..W {
                acc[j] += row[j] * xr;
            }
        }
        out.copy_from_slice(&acc[..out.len()]);
    }
    if out.len() <= 4 {
        padded::<4>(rows, x, out)
    } else {
        padded::<6>(rows, x, out)
    }
}

/// `Gamma u` (N) for u (k) on the rows of `Gamma` padded to four or six columns.
#[inline]
fn gamma_times(rows: &[[f64; 6]], u: &[f64], out: &mut [f64]) {
    fn padded<const W: usize>(rows: &[[f64; 6]], u: &[f64], out: &mut [f64]) {
        let mut uw = [0.0; W];
        uw[..u.len()].copy_from_slice(u);
        for (o, row) in out.iter_mut().zip(rows) {
            let mut v = 0.0;
            for j in 0..W {
                v += row[j] * uw[j];
            }
            *o = v;
        }
    }
    if u.len() <= 4 {
        padded::<4>(rows, u, out)
    } else {
        padded::<6>(rows, u, out)
    }
}

/// After [`object_kinematics`] at the same state: the model force
/// `out = M_bar zeta_dot + C_bar(xi, xi_dot) zeta + G_bar` (k) for reference rates `zeta`
/// and `zeta_dot` (k), without forming `M_bar` or `C_bar`: with the reference joint and
/// object rates `Gamma zeta` and accelerations `Gamma zeta_dot + Gamma_dot zeta`, one
/// Slotine-Li recursion per arm (one for both where they pair) and the payload's
/// Slotine-Li wrench, mapped by `Gamma^T`. Equal to [`object_model`]'s
/// `M_bar zeta_dot + C_bar zeta + G_bar` because
/// `C_bar = Gamma^T C Gamma + Gamma^T M Gamma_dot` is exactly what the recursion with
/// those reference rates applies. Fills `velocity`, `reference_velocity`,
/// `reference_acceleration` and `body_force` (`Gamma_dot` as a matrix only where the
/// dense tangent map took over). No allocation.
pub fn object_force(
    model: &DualArmModel,
    data: &mut ObjectModelData,
    xi_dot: &[f64],
    zeta: &[f64],
    zeta_dot: &[f64],
    out: &mut [f64],
) -> Result<()> {
    force_after_kinematics(model, data, xi_dot, zeta, zeta_dot, out, ArmPass::SlotineLi)
}

/// After [`object_kinematics`] at the same state: `m_bar` of [`object_inertia`] and the
/// model force of [`object_force`] at once (the same numbers to rounding, tests), each
/// arm's mass matrix and Slotine-Li force from one link-frame pass
/// ([`dynamics::mass_and_slotine_li_in_link_frames`]: the CRBA's composites carried back
/// with the recursion's wrenches): what a law needing `M_bar` and the model force at one
/// sample costs (robust with inertia weights). Writes what both write. No allocation.
pub fn object_inertia_and_force(
    model: &DualArmModel,
    data: &mut ObjectModelData,
    xi_dot: &[f64],
    zeta: &[f64],
    zeta_dot: &[f64],
    out: &mut [f64],
) -> Result<()> {
    force_after_kinematics(model, data, xi_dot, zeta, zeta_dot, out, ArmPass::MassAndSlotineLi)?;
    m_bar_from_arm_masses(model, data);
    Ok(())
}

/// Which recursion gives each arm's Slotine-Li force in [`force_after_kinematics`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum ArmPass {
    /// The link-frame recursion alone.
    SlotineLi,
    /// The fused link-frame pass that also writes the arm's mass matrix.
    MassAndSlotineLi,
}

fn force_after_kinematics(
    model: &DualArmModel,
    data: &mut ObjectModelData,
    xi_dot: &[f64],
    zeta: &[f64],
    zeta_dot: &[f64],
    out: &mut [f64],
    pass: ArmPass,
) -> Result<()> {
    let k = model.free.free.len();
    check_vector("xi_dot", xi_dot, k)?;
    check_vector("zeta", zeta, k)?;
    check_vector("zeta_dot", zeta_dot, k)?;
    check_len("out", out, k)?;
    let nq = model.joint_count();
    let x0_dot = staged_reference_rates(model, data, xi_dot, zeta, zeta_dot);
    let stacked = [data.velocity.as_slice(), data.reference_velocity.as_slice(), data.reference_acceleration.as_slice()];
    let rates = |i: usize| arm_slices(model, i, stacked);
    // Both arms' pass as one on pairs where they pair (the same numbers to the bit).
    let paired = match &mut data.pair {
        Some(pair) => {
            let [a1, a2] = &mut data.chain.arm;
            let gravity = [&model.arms[0].gravity_base, &model.arms[1].gravity_base];
            let (arms, inertias, pair) = ([a1, a2], &pair.inertias, &mut pair.data);
            match pass {
                ArmPass::SlotineLi => dynamics::slotine_li_in_link_frames_pair(arms, [rates(0), rates(1)], gravity, inertias, pair),
                ArmPass::MassAndSlotineLi => dynamics::mass_and_slotine_li_in_link_frames_pair(arms, [rates(0), rates(1)], gravity, inertias, pair),
            }
            true
        }
        None => false,
    };
    for i in 0..2 {
        let arm = &model.arms[i];
        let (ni, off) = (arm.dof(), arm_offset(model, i));
        let ad = &mut data.chain.arm[i];
        let [qd, qd_r, qdd_r] = rates(i);
        match pass {
            _ if paired => {}
            ArmPass::SlotineLi => dynamics::slotine_li_after_kinematics(arm, ad, qd, qd_r, qdd_r, dynamics::Gravity::Included),
            ArmPass::MassAndSlotineLi => dynamics::mass_and_slotine_li_in_link_frames(arm, ad, qd, qd_r, qdd_r, dynamics::Gravity::Included),
        }
        data.body_force.as_mut_slice()[off..off + ni].copy_from_slice(ad.tau.as_slice());
    }
    let (xd_r, xdd_r) = payload_reference(model, data);
    let wo = payload::slotine_li_at(&model.payload, &data.object_pose_rates(), &x0_dot, &xd_r, &xdd_r);
    data.body_force.as_mut_slice()[nq..nq + 6].copy_from_slice(wo.as_slice());
    gamma_transpose_times(&data.gamma_rows, data.body_force.as_slice(), out);
    Ok(())
}

/// The payload's reference rates from `reference_velocity`, `reference_acceleration`:
/// the payload's Slotine-Li form and regressor carry standard gravity; gravity of a free
/// body is its inertia times a uniform upward acceleration, so another g is a shift of
/// the reference acceleration along z.
#[inline]
fn payload_reference(model: &DualArmModel, data: &ObjectModelData) -> (Vector6<f64>, Vector6<f64>) {
    let nq = model.joint_count();
    let xd_r = Vector6::from_column_slice(&data.reference_velocity.as_slice()[nq..nq + 6]);
    let mut xdd_r = Vector6::from_column_slice(&data.reference_acceleration.as_slice()[nq..nq + 6]);
    xdd_r[2] += model.gravity() - crate::spatial::GRAVITY;
    (xd_r, xdd_r)
}

/// After [`object_kinematics`]: `velocity = Gamma xi_dot`, `reference_velocity =
/// Gamma zeta` and `reference_acceleration = Gamma zeta_dot + Gamma_dot zeta`; returns
/// `x0_dot`. `Gamma_dot zeta` solves `J w = -J_dot (Gamma zeta)`, `S w = 0` with the
/// sample's factors (no `Gamma_dot` matrix: one solve instead of k).
fn staged_reference_rates(
    model: &DualArmModel,
    data: &mut ObjectModelData,
    xi_dot: &[f64],
    zeta: &[f64],
    zeta_dot: &[f64],
) -> Vector6<f64> {
    if !data.tangent.valid {
        let x0_dot = rates_and_gamma_dot(model, data, xi_dot);
        reference_rates(data, zeta, zeta_dot);
        return x0_dot;
    }
    let nq = model.joint_count();
    let nn = nq + 6;
    let (vel, vr, ar) = (data.velocity.as_mut_slice(), data.reference_velocity.as_mut_slice(), data.reference_acceleration.as_mut_slice());
    gamma_times(&data.gamma_rows, xi_dot, vel);
    gamma_times(&data.gamma_rows, zeta, vr);
    gamma_times(&data.gamma_rows, zeta_dot, ar);
    let x0_dot = Vector6::from_column_slice(&vel[nq..nn]);
    // d/dt R_0i u_o = [-(rd x E u) - r x (Edot u); Edot u] for the angular part u of
    // u_o, rd = omega x r (closed_chain::rate_map_dot applied to a vector, with E(rpy)
    // and Edot shared by both grasps).
    let e_dot = data.object_trig.rate_dot(&Vec3::new(x0_dot[3], x0_dot[4], x0_dot[5]));
    data.object_rate_dot = e_dot;
    let u_ang = Vec3::new(vr[nq + 3], vr[nq + 4], vr[nq + 5]);
    let (e_u, e_dot_u) = (data.object_rate * u_ang, e_dot * u_ang);
    let omega = data.object_rate * Vec3::new(x0_dot[3], x0_dot[4], x0_dot[5]);
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    let mut c = [[0.0; 6]; 2];
    for i in 0..2 {
        let arm = &model.arms[i];
        let ni = arm.dof();
        let off = offsets[i];
        let ad = &mut data.chain.arm[i];
        let jd = kinematics::jacobian_dot_times(arm, ad, &vel[off..off + ni], &vr[off..off + ni]);
        let rot = &arm.base.rot;
        let (lin, ang) = (rot * jd.lin, rot * jd.ang);
        let r = data.object_rot * model.grasps[i].pos;
        let rd_lin = -omega.cross(&r).cross(&e_u) - r.cross(&e_dot_u);
        for k in 0..3 {
            c[i][k] = rd_lin[k] - lin[k];
            c[i][k + 3] = e_dot_u[k] - ang[k];
        }
    }
    let mut w = [0.0; 18];
    solve_tangent(model, &data.tangent, &c, &mut w[..nn]);
    for r in 0..nn {
        ar[r] += w[r];
    }
    x0_dot
}

/// After [`object_kinematics`] at the same state: `y_rho = Y_bar rho` (k) and
/// `yt_s = Y_bar^T s` (P) of [`regressor`] (P = 10 n1 + 10 n2 + 10) for parameters
/// `rho` (P) and weights `s` (k), without forming `Y_bar` (eqs. 39-40): `Y_bar rho` is
/// the Slotine-Li force of the bodies with the inertias of `rho`, and
/// `Y_bar^T s = diag(Y1, Y2, Y_o)^T (Gamma s)` pairs each body's regressor with the
/// twist of `Gamma s`, both from one pass per arm
/// (`dynamics::slotine_li_and_regressor_transpose_after_kinematics`), or one for both
/// where the arms pair (`dynamics::slotine_li_and_regressor_transpose_pair`). What the
/// adaptive law needs (`tau_bar = Y_bar rho_hat - K_D sigma`,
/// `rho_hat_dot = -Gamma Y_bar^T sigma`). `rho` need not be physical. No allocation.
#[allow(clippy::too_many_arguments)]
pub fn regressor_products(
    model: &DualArmModel,
    data: &mut ObjectModelData,
    xi_dot: &[f64],
    zeta: &[f64],
    zeta_dot: &[f64],
    rho: &[f64],
    s: &[f64],
    y_rho: &mut [f64],
    yt_s: &mut [f64],
) -> Result<()> {
    let k = model.free.free.len();
    let nq = model.joint_count();
    let p = 10 * nq + 10;
    check_vector("xi_dot", xi_dot, k)?;
    check_vector("zeta", zeta, k)?;
    check_vector("zeta_dot", zeta_dot, k)?;
    check_vector("s", s, k)?;
    check_len("y_rho", y_rho, k)?;
    check_vector("rho", rho, p)?;
    check_len("yt_s", yt_s, p)?;
    let x0_dot = staged_reference_rates(model, data, xi_dot, zeta, zeta_dot);
    let nn = nq + 6;
    gamma_times(&data.gamma_rows, s, data.weights.as_mut_slice());
    let n1 = model.arms[0].dof();
    if let Some(pair) = &mut data.pair {
        // Both arms' pass as one on pairs (the same numbers to the bit).
        for (l, inertia) in data.inertia_pairs.iter_mut().enumerate() {
            let link = |off: usize| SpatialInertia::from_parameters(&rho[10 * (off + l)..10 * (off + l) + 10]);
            *inertia = dynamics::pair_of(&link(0), &link(n1));
        }
        let stacked = [data.velocity.as_slice(), data.reference_velocity.as_slice(), data.reference_acceleration.as_slice()];
        let weights = |i: usize| arm_slices(model, i, [data.weights.as_slice()])[0];
        let (yt1, yt2) = yt_s[..10 * nq].split_at_mut(10 * n1);
        let [a1, a2] = &mut data.chain.arm;
        dynamics::slotine_li_and_regressor_transpose_pair(
            [a1, a2],
            [arm_slices(model, 0, stacked), arm_slices(model, 1, stacked)],
            [weights(0), weights(1)],
            [&model.arms[0].gravity_base, &model.arms[1].gravity_base],
            &data.inertia_pairs,
            &mut pair.data,
            [yt1, yt2],
        );
        let bf = data.body_force.as_mut_slice();
        bf[..n1].copy_from_slice(a1.tau.as_slice());
        bf[n1..nq].copy_from_slice(a2.tau.as_slice());
    } else {
        arms_regressor_products(model, data, rho, yt_s);
    }
    let (xd_r, xdd_r) = payload_reference(model, data);
    let i_b = SpatialInertia::from_parameters(&rho[10 * nq..p]);
    let u_o = Vector6::from_column_slice(&data.weights.as_slice()[nq..nn]);
    let (wo, yt_o) = payload::slotine_li_and_regressor_transpose(&i_b, &data.object_pose_rates(), &x0_dot, &xd_r, &xdd_r, &u_o);
    data.body_force.as_mut_slice()[nq..nn].copy_from_slice(wo.as_slice());
    yt_s[10 * nq..p].copy_from_slice(&yt_o);
    gamma_transpose_times(&data.gamma_rows, data.body_force.as_slice(), y_rho);
    Ok(())
}

/// [`regressor_products`]' arms one at a time (where they do not pair): each arm's
/// `Y_i rho_i` into `body_force` and `Y_i^T (Gamma s)_i` into `yt_s`.
fn arms_regressor_products(model: &DualArmModel, data: &mut ObjectModelData, rho: &[f64], yt_s: &mut [f64]) {
    for i in 0..2 {
        let arm = &model.arms[i];
        let (ni, off) = (arm.dof(), arm_offset(model, i));
        let [qd, qd_r, qdd_r, w] =
            arm_slices(model, i, [data.velocity.as_slice(), data.reference_velocity.as_slice(), data.reference_acceleration.as_slice(), data.weights.as_slice()]);
        for (l, inertia) in data.inertias[i].iter_mut().enumerate() {
            *inertia = SpatialInertia::from_parameters(&rho[10 * (off + l)..10 * (off + l) + 10]);
        }
        let ad = &mut data.chain.arm[i];
        dynamics::slotine_li_and_regressor_transpose_after_kinematics(
            arm,
            ad,
            &data.inertias[i],
            qd,
            qd_r,
            qdd_r,
            w,
            &mut yt_s[10 * off..10 * (off + ni)],
        );
        data.body_force.as_mut_slice()[off..off + ni].copy_from_slice(ad.tau.as_slice());
    }
}

/// Where arm i's joints start in the system's stacked joint vector (`[q1; q2]`, then the
/// object's six coordinates).
fn arm_offset(model: &DualArmModel, i: usize) -> usize {
    if i == 0 { 0 } else { model.arms[0].dof() }
}

/// Arm i's part of each of the stacked joint vectors `stacked` (its rates, reference rates,
/// the weights `Gamma s`): the one place the per-arm slices are cut.
fn arm_slices<'a, const K: usize>(model: &DualArmModel, i: usize, stacked: [&'a [f64]; K]) -> [&'a [f64]; K] {
    let (off, ni) = (arm_offset(model, i), model.arms[i].dof());
    stacked.map(|v| &v[off..off + ni])
}

/// The rates on the manifold for `xi_dot` (`data.velocity = Gamma xi_dot`) and, along
/// them, `Gamma_dot` (`data.chain.gamma_dot`); returns `x0_dot`. After the tangent map:
/// column j of `Gamma_dot` solves `J w = -J_dot Gamma e_j`, `S w = 0` with the sample's
/// block factors (or the dense LU where it took over).
fn rates_and_gamma_dot(model: &DualArmModel, data: &mut ObjectModelData, xi_dot: &[f64]) -> Vector6<f64> {
    let nq = model.joint_count();
    let k = model.free.free.len();
    for r in 0..nq + 6 {
        let mut v = 0.0;
        for j in 0..k {
            v += data.chain.gamma[(r, j)] * xi_dot[j];
        }
        data.velocity[r] = v;
    }
    let x0_dot = Vector6::from_fn(|r, _| data.velocity[nq + r]);
    data.object_rate_dot = data.object_trig.rate_dot(&Vec3::new(x0_dot[3], x0_dot[4], x0_dot[5]));
    closed_chain::system_jacobian_dot(model, &mut data.chain, &data.velocity.as_slice()[..nq], &x0_dot);
    if !data.tangent.valid {
        closed_chain::tangent_map_dot(model, &mut data.chain);
        return x0_dot;
    }
    let nn = nq + 6;
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    let mut w = [0.0; 18];
    for j in 0..k {
        let gj = &data.chain.gamma.as_slice()[j * nn..(j + 1) * nn];
        let mut c = [[0.0; 6]; 2];
        for i in 0..2 {
            let jd = &data.chain.world_jacobian_dot[i];
            let rd = &data.chain.rate_map_dot[i];
            for r in 0..6 {
                let mut v = 0.0;
                for col in 0..6 {
                    v += rd[(r, col)] * gj[nq + col];
                }
                for col in 0..model.arms[i].dof() {
                    v -= jd[(r, col)] * gj[offsets[i] + col];
                }
                c[i][r] = v;
            }
        }
        solve_tangent(model, &data.tangent, &c, &mut w[..nn]);
        data.chain.gamma_dot.column_mut(j).copy_from_slice(&w[..nn]);
    }
    x0_dot
}

/// Reference rates `Gamma zeta` and accelerations `Gamma zeta_dot + Gamma_dot zeta` of
/// every joint and the object (`data.reference_velocity`, `data.reference_acceleration`).
fn reference_rates(data: &mut ObjectModelData, zeta: &[f64], zeta_dot: &[f64]) {
    let gamma = &data.chain.gamma;
    let gamma_dot = &data.chain.gamma_dot;
    for r in 0..gamma.nrows() {
        let (mut v, mut a) = (0.0, 0.0);
        for j in 0..zeta.len() {
            v += gamma[(r, j)] * zeta[j];
            a += gamma[(r, j)] * zeta_dot[j] + gamma_dot[(r, j)] * zeta[j];
        }
        data.reference_velocity[r] = v;
        data.reference_acceleration[r] = a;
    }
}

/// Ten inertial parameters of every body of the system, `(10 n1 + 10 n2 + 10)`:
/// arm 1's links, arm 2's links, the payload (each `[m, m c, I about the frame origin]`).
pub fn system_parameters(model: &DualArmModel) -> Vec<f64> {
    let mut p = model.arms[0].parameters();
    p.extend(model.arms[1].parameters());
    p.extend(payload::parameters(&model.payload));
    p
}

/// The object-space regressor (eqs. 39-40, Slotine-Li form, DESIGN.md §3.10):
/// `data.y_bar = Gamma^T diag(Y1, Y2, Y_o)` with the reference rates
/// `Gamma zeta` and accelerations `Gamma zeta_dot + Gamma_dot zeta` fed to each body's
/// regressor, so that `Y_bar rho_bar = M_bar zeta_dot + C_bar zeta + G_bar`. Call after
/// [`object_model`] at the current state; `zeta`, `zeta_dot` (k) are the reference
/// object rates of the adaptive controller (eq. 44). No allocation.
pub fn regressor(model: &DualArmModel, data: &mut ObjectModelData, zeta: &[f64], zeta_dot: &[f64]) -> Result<()> {
    let k = model.free.free.len();
    check_vector("zeta", zeta, k)?;
    check_vector("zeta_dot", zeta_dot, k)?;
    let nq = model.joint_count();
    reference_rates(data, zeta, zeta_dot);
    let gamma = &data.chain.gamma;
    data.y_bar.fill(0.0);
    let n1 = model.arms[0].dof();
    let offsets = [0, n1];
    for i in 0..2 {
        let arm = &model.arms[i];
        let ni = arm.dof();
        let off = offsets[i];
        let ad = &mut data.chain.arm[i];
        let vel = data.velocity.as_slice();
        let vr = data.reference_velocity.as_slice();
        let ar = data.reference_acceleration.as_slice();
        dynamics::regressor(
            arm,
            ad,
            data.chain.q[i].as_slice(),
            &vel[off..off + ni],
            &vr[off..off + ni],
            &ar[off..off + ni],
        );
        // Y_bar[:, block i] = Gamma_i^T Y_i
        let col0 = 10 * off;
        for r in 0..k {
            for c in 0..10 * ni {
                let mut v = 0.0;
                for j in 0..ni {
                    v += gamma[(off + j, r)] * ad.regressor[(j, c)];
                }
                data.y_bar[(r, col0 + c)] = v;
            }
        }
    }
    let x0 = data.chain.x0;
    let x0_dot = Vector6::from_fn(|r, _| data.velocity[nq + r]);
    let xd_r = Vector6::from_fn(|r, _| data.reference_velocity[nq + r]);
    // payload::regressor carries standard gravity; gravity of a free body is its inertia
    // times a uniform upward acceleration, so another g is a shift of the reference
    // acceleration along z.
    let mut xdd_r = Vector6::from_fn(|r, _| data.reference_acceleration[nq + r]);
    xdd_r[2] += model.gravity() - crate::spatial::GRAVITY;
    let yo = payload::regressor(&x0, &x0_dot, &xd_r, &xdd_r);
    let col0 = 10 * nq;
    for r in 0..k {
        for c in 0..10 {
            let mut v = 0.0;
            for j in 0..6 {
                v += gamma[(nq + j, r)] * yo[(j, c)];
            }
            data.y_bar[(r, col0 + c)] = v;
        }
    }
    Ok(())
}

impl ObjectModelData {
    /// The object pose's trigonometry of the sample, after [`staged_reference_rates`] or
    /// [`rates_and_gamma_dot`].
    fn object_pose_rates(&self) -> payload::PoseRates {
        payload::PoseRates { rot: self.object_rot, e: self.object_rate, e_dot: self.object_rate_dot }
    }

    /// The Cholesky factor of `B W^-1 B^T` left by the last [`distribute`].
    pub fn bbt_factor(&self) -> &DMatrix<f64> {
        &self.bbt
    }
}

/// `xi_ddot` the model predicts for joint torques `tau` after [`object_model`]:
/// `M_bar^-1 (B tau - C_bar xi_dot - G_bar)`. Allocates (analysis helper).
pub fn predicted_acceleration(data: &ObjectModelData, xi_dot: &[f64], tau: &[f64]) -> Result<DVector<f64>> {
    let rhs = &data.b * DVector::from_column_slice(tau) - &data.c_bar * DVector::from_column_slice(xi_dot) - &data.g_bar;
    let ch = data.m_bar.clone().cholesky().ok_or_else(|| Error::Singular {
        during: "object model",
        detail: "M_bar is not positive definite".into(),
    })?;
    Ok(ch.solve(&rhs))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states() -> Vec<([f64; 4], [f64; 4], [f64; 4], [f64; 4])> {
        vec![
            ([0.12, 0.2, 0.15, 0.0], [0.0; 4], [0.0; 4], [0.0; 4]),
            ([0.13, 0.17, 0.2, 0.04], [0.05, -0.08, 0.3, -0.2], [0.02, 0.01, -0.1, 0.3], [0.4, -0.3, 1.2, 0.7]),
            ([0.145, 0.11, 0.29, 0.09], [-0.02, 0.04, -0.5, 0.25], [0.1, -0.05, 0.2, -0.1], [-0.9, 0.2, 0.3, -1.5]),
        ]
    }

    /// Each staged evaluation gives what the full, dense model gives: `M_bar`, `B`,
    /// `G_bar`, and `M_bar zeta_dot + C_bar zeta + G_bar` by the Slotine-Li recursion (a
    /// second formulation: no `C` matrix is formed), also under another gravity.
    #[test]
    fn staged_evaluations_equal_the_dense_object_model() {
        for model in [DualArmModel::paper().unwrap(), DualArmModel::paper().unwrap().with_gravity(3.7).unwrap()] {
            let mut full = ObjectModelData::new(&model);
            let mut staged = ObjectModelData::new(&model);
            for (xi, xi_dot, zeta, zeta_dot) in states() {
                object_model(&model, &mut full, &xi, &xi_dot).unwrap();
                let mut expected = [0.0; 4];
                for r in 0..4 {
                    expected[r] = full.g_bar[r];
                    for c in 0..4 {
                        expected[r] += full.m_bar[(r, c)] * zeta_dot[c] + full.c_bar[(r, c)] * zeta[c];
                    }
                }
                object_inertia(&model, &mut staged, &xi).unwrap();
                let scale = full.m_bar.abs().max();
                assert!((&staged.m_bar - &full.m_bar).abs().max() < 1e-12 * scale);
                assert_eq!(staged.b, full.b);
                object_gravity(&model, &mut staged);
                assert!((&staged.g_bar - &full.g_bar).abs().max() < 1e-12 * full.g_bar.abs().max().max(1.0));
                let mut got = [0.0; 4];
                object_force(&model, &mut staged, &xi_dot, &zeta, &zeta_dot, &mut got).unwrap();
                for r in 0..4 {
                    let tol = 1e-10 * (1.0 + expected.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
                    assert!((got[r] - expected[r]).abs() < tol, "g = {}: entry {r}: {} vs {}", model.gravity(), got[r], expected[r]);
                }
            }
        }
    }

    #[test]
    fn staged_evaluations_do_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut data = ObjectModelData::new(&model);
        let (xi, xi_dot, zeta, zeta_dot) = states()[1];
        let mut out = [0.0; 4];
        object_inertia(&model, &mut data, &xi).unwrap();
        let before = crate::alloc_counter::allocations();
        for _ in 0..3 {
            object_inertia(&model, &mut data, &xi).unwrap();
            object_gravity(&model, &mut data);
            object_force(&model, &mut data, &xi_dot, &zeta, &zeta_dot, &mut out).unwrap();
        }
        assert_eq!(crate::alloc_counter::allocations(), before, "object_inertia, object_gravity or object_force allocated");
        let rho = system_parameters(&model);
        let mut yt_s = vec![0.0; rho.len()];
        object_kinematics(&model, &mut data, &xi).unwrap();
        let before = crate::alloc_counter::allocations();
        for _ in 0..3 {
            object_kinematics(&model, &mut data, &xi).unwrap();
            regressor_products(&model, &mut data, &xi_dot, &zeta, &zeta_dot, &rho, &zeta_dot, &mut out, &mut yt_s).unwrap();
        }
        assert_eq!(crate::alloc_counter::allocations(), before);
        // Off the manifold by a plant's tolerance: Newton's steps by the block factors.
        let before = crate::alloc_counter::allocations();
        for s in [1e-9, -2e-9, 1e-9] {
            data.chain.q[0][1] += s;
            object_kinematics(&model, &mut data, &xi).unwrap();
            assert!(data.tangent.valid);
        }
        assert_eq!(crate::alloc_counter::allocations(), before);
    }

    /// Largest entry of `a - b` over the largest of `b`.
    /// (Absolute where `b` is zero.)
    fn misfit(a: &[f64], b: &[f64]) -> f64 {
        assert_eq!(a.len(), b.len());
        let scale = b.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
        let e = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        if scale > 0.0 {
            e / scale
        } else {
            e
        }
    }

    /// `Gamma` and `Gamma_dot` along `xi_dot` by closed_chain's dense LU of `[J; S]` (k
    /// solves each, `J_dot` as a matrix) at the pose of `chain`: the formulation the block
    /// factorisation replaced.
    fn dense_lu(model: &DualArmModel, chain: &DualArmData, xi_dot: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let mut c = chain.clone();
        closed_chain::system_jacobian(model, &mut c);
        closed_chain::tangent_map(model, &mut c).unwrap();
        let nq = model.joint_count();
        let v = &c.gamma * DVector::from_column_slice(xi_dot);
        let x0d = Vector6::from_fn(|r, _| v[nq + r]);
        closed_chain::system_jacobian_dot(model, &mut c, &v.as_slice()[..nq], &x0d);
        closed_chain::tangent_map_dot(model, &mut c);
        (c.gamma, c.gamma_dot)
    }

    /// Two PUMA 560 arms holding a bar (closed_chain's test system): 6-DOF arms, so all
    /// six object coordinates are free and no coordinate is dependent.
    use crate::closed_chain::tests::puma_pair;

    /// A PUMA 560 and the paper's 5-DOF arm holding the plate: five free object
    /// coordinates and one dependent (Gamma's columns padded beyond k, a 1 x 1 dependent
    /// system). Robot 2's base is placed so that its tool meets the grasp at the paper
    /// arm's reference joints.
    fn mixed_pair() -> DualArmModel {
        use crate::closed_chain::{pose_coordinates, tests::PUMA_PAIR_JOINTS, DualArmSpec};
        use crate::kinematics::ArmData;
        use crate::model::ArmModel;
        use crate::spatial::rot_from_rpy;
        let paper = DualArmModel::paper().unwrap();
        let (q1, q2) = (PUMA_PAIR_JOINTS[0], paper.reference_joints[0].clone());
        let arm1 = ArmModel::puma560();
        let g1 = Pose::new(rot_from_rpy(&Vec3::new(0.0, std::f64::consts::FRAC_PI_2, 0.0)), Vec3::new(-0.15, 0.0, 0.0));
        let g2 = paper.grasps[0];
        let mut d1 = ArmData::new(&arm1);
        kinematics::forward_kinematics(&arm1, &mut d1, &q1);
        let obj = d1.tool_world(&arm1).compose(&g1.inverse());
        let arm2_local = ArmModel::paper();
        let mut d2 = ArmData::new(&arm2_local);
        kinematics::forward_kinematics(&arm2_local, &mut d2, &q2);
        let base2 = obj.compose(&g2).compose(&d2.tool().inverse());
        let arm2 = arm2_local.with_base(base2).unwrap();
        let x0 = pose_coordinates(&obj);
        let m = DualArmModel::new(DualArmSpec {
            arms: [arm1, arm2],
            payload: crate::payload::Payload::paper(),
            grasps: [g1, g2],
            home: [q1.to_vec(), q2],
            reference_pose: [x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]],
        })
        .unwrap();
        assert_eq!((m.free.free.len(), m.free.dependent.len()), (5, 1));
        m
    }

    /// The plant's closed-chain evaluation (joint space, Lagrange multiplier, the plate in
    /// robot 1's last link, both arms' joint angles' trigonometry paired) against this
    /// object-space model's prediction `xi_ddot` for the same torques, on the PUMA pair
    /// (6 + 6 joints, every angle paired) and the mixed pair (6 + 5: robot 1's last joint
    /// alone), at states moving near the reference pose. (The mixed pair's dependent
    /// coordinate is a function of the free ones, and accelerates with them.)
    #[test]
    fn the_plant_of_other_pairs_moves_as_the_object_model_predicts() {
        use crate::constrained_dynamics::{object_acceleration, object_coordinates};
        use crate::plant::Plant;
        for model in [puma_pair(), mixed_pair()] {
            let nq = model.joint_count();
            let x0 = model.reference_pose;
            for s in [0.0, 2.0] {
                // From rest at the reference pose, moving after a few steps under torques
                // off the holding ones (two patterns).
                let mut plant = Plant::new(model.clone(), x0.as_slice(), &[0.0; 6], None).unwrap();
                let tau: Vec<f64> = (0..nq).map(|r| 0.3 * ((r as f64) * 1.3 + s).sin()).collect();
                for _ in 0..20 {
                    plant.step(&tau, 1e-3).unwrap();
                }
                plant.evaluate(&tau).unwrap();
                let (xp, xdp) = object_coordinates(&plant.data).unwrap();
                let xdd = object_acceleration(&plant.data).unwrap();
                let mut od = ObjectModelData::new(&model);
                let n1 = model.arms[0].dof();
                od.chain.q[0].copy_from_slice(&plant.state.q.as_slice()[..n1]);
                od.chain.q[1].copy_from_slice(&plant.state.q.as_slice()[n1..]);
                od.chain.x0 = xp;
                let xi: Vec<f64> = model.free.free.iter().map(|&i| xp[i]).collect();
                let xid: Vec<f64> = model.free.free.iter().map(|&i| xdp[i]).collect();
                object_model(&model, &mut od, &xi, &xid).unwrap();
                let pred = predicted_acceleration(&od, &xid, &tau).unwrap();
                for (j, &i) in model.free.free.iter().enumerate() {
                    assert!((pred[j] - xdd[i]).abs() < 1e-8 * (1.0 + xdd[i].abs()), "coordinate {i}: model {} plant {}", pred[j], xdd[i]);
                }
                assert!(xdd.norm() > 1e-3, "nothing moved: the check would pass on zeros");
            }
        }
    }

    /// States `(xi, xi_dot, zeta, zeta_dot)` of `model` near its reference pose.
    fn states_of(model: &DualArmModel) -> Vec<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
        if model.free.free.len() == 4 {
            return states().iter().map(|(a, b, c, d)| (a.to_vec(), b.to_vec(), c.to_vec(), d.to_vec())).collect();
        }
        let x0 = model.reference_pose;
        let k = model.free.free.len();
        let pattern = |s: f64, j: usize| s * [0.7, -0.4, 1.1, -0.9, 0.5, 0.3][j % 6];
        [0.0, 0.01, -0.02]
            .iter()
            .map(|&s| {
                let xi = model.free.free.iter().enumerate().map(|(j, &i)| x0[i] + pattern(s, j)).collect();
                let xi_dot = (0..k).map(|j| pattern(10.0 * s + 0.05, j + 1)).collect();
                let zeta = (0..k).map(|j| pattern(-8.0 * s + 0.04, j + 2)).collect();
                let zeta_dot = (0..k).map(|j| pattern(30.0 * s - 0.3, j + 3)).collect();
                (xi, xi_dot, zeta, zeta_dot)
            })
            .collect()
    }

    /// Newton's steps by the block factors reach the pose of `closed_chain::complete`, and
    /// the block factorisation of the tangent map gives the dense LU's `Gamma` (the unique
    /// solution of `J Gamma = 0`, `S Gamma = I`) and, column by column, its `Gamma_dot`,
    /// both after Newton's method (a new `xi`) and from the residual check alone (the same
    /// `xi` again, which must leave the pose bit for bit), for the paper pair (two
    /// dependent coordinates) and two 6-DOF arms (none); and `J Gamma = 0`.
    #[test]
    fn block_tangent_map_equals_the_dense_lu() {
        for model in [DualArmModel::paper().unwrap(), puma_pair(), mixed_pair()] {
            let mut fast = ObjectModelData::new(&model);
            for (xi, xi_dot, _, _) in states_of(&model) {
                let mut pose = None;
                // Newton's method of closed_chain::complete (12 x 12 LU) from the same start.
                let mut by_lu = fast.chain.clone();
                closed_chain::complete(&model, &mut by_lu, &xi).unwrap();
                for pass in 0..2 {
                    object_kinematics(&model, &mut fast, &xi).unwrap();
                    assert!((fast.chain.x0 - by_lu.x0).amax() < 1e-12, "pass {pass}: object pose");
                    for i in 0..2 {
                        assert!((&fast.chain.q[i] - &by_lu.q[i]).amax() < 1e-12, "pass {pass}: joints");
                    }
                    assert!(fast.tangent.valid, "pass {pass}: the block factorisation was not used");
                    let now = (fast.chain.x0, fast.chain.q.clone());
                    if let Some(p) = &pose {
                        assert_eq!(&now, p, "the residual check moved the pose");
                    }
                    pose = Some(now);
                    let (gamma, _) = dense_lu(&model, &fast.chain, &xi_dot);
                    let e = misfit(fast.chain.gamma.as_slice(), gamma.as_slice());
                    assert!(e < 1e-12, "{}: pass {pass}: Gamma off by {e:.2e}", model.arms[0].name);
                    let bt = gamma.rows(0, model.joint_count()).transpose();
                    assert!(misfit(fast.b.as_slice(), bt.as_slice()) < 1e-12);
                }
                let mut full = fast.clone();
                object_model(&model, &mut full, &xi, &xi_dot).unwrap();
                let (_, gamma_dot) = dense_lu(&model, &full.chain, &xi_dot);
                let e = misfit(full.chain.gamma_dot.as_slice(), gamma_dot.as_slice());
                assert!(e < 1e-12, "{}: Gamma_dot off by {e:.2e}", model.arms[0].name);
                closed_chain::system_jacobian(&model, &mut fast.chain);
                assert!((&fast.chain.system_jacobian * &fast.chain.gamma).abs().max() < 1e-12);
            }
        }
    }

    /// `Gamma xi_dot`, `Gamma zeta` and `Gamma zeta_dot + Gamma_dot zeta` from one solve
    /// with the sample's factors equal the dense LU's `Gamma` and `Gamma_dot` to 1e-12;
    /// so does the fallback that runs where the dense LU holds `Gamma` (no block factors).
    #[test]
    fn staged_reference_rates_equal_the_dense_gamma_dot() {
        for model in [DualArmModel::paper().unwrap(), puma_pair(), mixed_pair()] {
            let nn = model.joint_count() + 6;
            let mut fast = ObjectModelData::new(&model);
            for (xi, xi_dot, zeta, zeta_dot) in states_of(&model) {
                let mut out = vec![0.0; xi.len()];
                object_kinematics(&model, &mut fast, &xi).unwrap();
                let (g, gd) = dense_lu(&model, &fast.chain, &xi_dot);
                let dv = |v: &[f64]| DVector::from_column_slice(v);
                let vel = &g * dv(&xi_dot);
                let v_r = &g * dv(&zeta);
                let a_r = &g * dv(&zeta_dot) + &gd * dv(&zeta);
                let mut lu = fast.clone();
                object_force(&model, &mut fast, &xi_dot, &zeta, &zeta_dot, &mut out).unwrap();
                // What object_kinematics does where the block factors are refused.
                closed_chain::system_jacobian(&model, &mut lu.chain);
                closed_chain::tangent_map(&model, &mut lu.chain).unwrap();
                lu.tangent.valid = false;
                let mut again = vec![0.0; xi.len()];
                object_force(&model, &mut lu, &xi_dot, &zeta, &zeta_dot, &mut again).unwrap();
                for (what, got, want) in [
                    ("velocity", &fast.velocity, &vel),
                    ("reference velocity", &fast.reference_velocity, &v_r),
                    ("reference acceleration", &fast.reference_acceleration, &a_r),
                    ("fallback reference acceleration", &lu.reference_acceleration, &a_r),
                ] {
                    assert_eq!(got.len(), nn);
                    let e = misfit(got.as_slice(), want.as_slice());
                    assert!(e < 1e-12, "{}: {what} off by {e:.2e}", model.arms[0].name);
                }
                assert!(misfit(&out, &again) < 1e-12);
            }
        }
    }

    /// `M_bar` and the model force from the one fused pass per arm equal the dense
    /// object model's `M_bar` and `M_bar zeta_dot + C_bar zeta + G_bar`, under two
    /// gravities, for the paper pair, two PUMAs and the mixed pair, also where the dense
    /// tangent map holds `Gamma` (no block factors); and they allocate nothing.
    #[test]
    fn inertia_and_force_from_one_pass_equal_the_dense_object_model() {
        let models = [DualArmModel::paper().unwrap(), DualArmModel::paper().unwrap().with_gravity(3.7).unwrap(), puma_pair(), mixed_pair()];
        for model in models {
            let mut full = ObjectModelData::new(&model);
            let mut fast = ObjectModelData::new(&model);
            for (xi, xi_dot, zeta, zeta_dot) in states_of(&model) {
                let k = xi.len();
                object_model(&model, &mut full, &xi, &xi_dot).unwrap();
                let dv = |v: &[f64]| DVector::from_column_slice(v);
                let expected = &full.m_bar * dv(&zeta_dot) + &full.c_bar * dv(&zeta) + &full.g_bar;
                object_kinematics(&model, &mut fast, &xi).unwrap();
                let mut lu = fast.clone();
                closed_chain::system_jacobian(&model, &mut lu.chain);
                closed_chain::tangent_map(&model, &mut lu.chain).unwrap();
                lu.tangent.valid = false;
                for (path, data) in [("block factors", &mut fast), ("dense tangent map", &mut lu)] {
                    data.m_bar.fill(f64::NAN);
                    let mut out = vec![f64::NAN; k];
                    let before = crate::alloc_counter::allocations();
                    object_inertia_and_force(&model, data, &xi_dot, &zeta, &zeta_dot, &mut out).unwrap();
                    assert_eq!(crate::alloc_counter::allocations(), before, "object_inertia_and_force allocated");
                    assert!(out.iter().chain(data.m_bar.iter()).all(|v| v.is_finite()), "{path}: an entry was not written");
                    let e = misfit(data.m_bar.as_slice(), full.m_bar.as_slice());
                    assert!(e < 1e-12, "{} (g = {}), {path}: M_bar off by {e:.2e}", model.arms[0].name, model.gravity());
                    let e = misfit(&out, expected.as_slice());
                    assert!(e < 1e-10, "{} (g = {}), {path}: model force off by {e:.2e}", model.arms[0].name, model.gravity());
                }
            }
        }
    }

    /// `Y_bar rho` and `Y_bar^T s` by the recursions equal the products with the dense
    /// regressor (`dynamics::regressor` per arm, built column by column and mapped by
    /// `Gamma^T`), for the model's own parameters and for a parameter vector that is no
    /// rigid body (an adaptive estimate may drift there), under two gravities and for
    /// two 6-DOF arms.
    #[test]
    fn regressor_products_equal_the_dense_regressor() {
        let models = [DualArmModel::paper().unwrap(), DualArmModel::paper().unwrap().with_gravity(3.7).unwrap(), puma_pair(), mixed_pair()];
        for model in models {
            let mut full = ObjectModelData::new(&model);
            let mut fast = ObjectModelData::new(&model);
            let physical = system_parameters(&model);
            let p = physical.len();
            let wild: Vec<f64> = (0..p).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3).collect();
            for (xi, xi_dot, zeta, zeta_dot) in states_of(&model) {
                let k = xi.len();
                let s: Vec<f64> = (0..k).map(|j| 0.2 - 0.13 * j as f64).collect();
                object_model(&model, &mut full, &xi, &xi_dot).unwrap();
                regressor(&model, &mut full, &zeta, &zeta_dot).unwrap();
                object_kinematics(&model, &mut fast, &xi).unwrap();
                for rho in [&physical, &wild] {
                    let want_y_rho = &full.y_bar * DVector::from_column_slice(rho);
                    let want_yt_s = full.y_bar.transpose() * DVector::from_column_slice(&s);
                    let (mut y_rho, mut yt_s) = (vec![0.0; k], vec![0.0; p]);
                    regressor_products(&model, &mut fast, &xi_dot, &zeta, &zeta_dot, rho, &s, &mut y_rho, &mut yt_s).unwrap();
                    let (e1, e2) = (misfit(&y_rho, want_y_rho.as_slice()), misfit(&yt_s, want_yt_s.as_slice()));
                    assert!(e1 < 1e-12 && e2 < 1e-12, "{} (g = {}): Y rho off by {e1:.2e}, Y^T s by {e2:.2e}", model.arms[0].name, model.gravity());
                }
            }
        }
    }

    /// The arm kernels that run on the sample's kinematics equal the full kernels of
    /// `dynamics` (which run their own forward kinematics and RNEA passes): gravity from
    /// the first moments against RNEA at rest, the one-loop Slotine-Li against
    /// `slotine_li` (with and without gravity, and with the inertias given explicitly),
    /// and `Y^T u` by the adjoint pass against the dense regressor.
    #[test]
    fn arm_kernels_on_the_sample_kinematics_equal_the_full_kernels() {
        use crate::dynamics::{self, Gravity};
        use crate::kinematics::ArmData;
        use crate::model::ArmModel;
        let tilted = crate::spatial::Pose::new(crate::spatial::rot_from_rpy(&crate::spatial::Vec3::new(0.3, -0.2, 2.0)), crate::spatial::Vec3::new(0.5, 0.1, 0.2));
        for arm in [ArmModel::paper(), ArmModel::paper().with_base(tilted).unwrap(), ArmModel::puma560()] {
            let n = arm.dof();
            let (mut full, mut staged) = (ArmData::new(&arm), ArmData::new(&arm));
            for t in 0..5 {
                let f = |j: usize, s: f64| (s * (j as f64 + 1.3) + 0.7 * t as f64).sin() * (1.0 + s);
                let q: Vec<f64> = (0..n).map(|j| 2.0 * f(j, 1.1)).collect();
                let qd: Vec<f64> = (0..n).map(|j| f(j, 0.7)).collect();
                let qd_r: Vec<f64> = (0..n).map(|j| f(j, 0.4)).collect();
                let qdd_r: Vec<f64> = (0..n).map(|j| 3.0 * f(j, 0.9)).collect();
                let u: Vec<f64> = (0..n).map(|j| f(j, 1.7)).collect();
                kinematics::forward_kinematics(&arm, &mut staged, &q);
                dynamics::gravity(&arm, &mut full, &q);
                dynamics::gravity_after_kinematics(&arm, &mut staged);
                assert!(misfit(staged.gravity.as_slice(), full.gravity.as_slice()) < 1e-12, "{}: gravity", arm.name);
                for g in [Gravity::Included, Gravity::Excluded] {
                    dynamics::slotine_li(&arm, &mut full, &q, &qd, &qd_r, &qdd_r, g);
                    dynamics::slotine_li_after_kinematics(&arm, &mut staged, &qd, &qd_r, &qdd_r, g);
                    assert!(misfit(staged.tau.as_slice(), full.tau.as_slice()) < 1e-12, "{}: slotine-li {g:?}", arm.name);
                }
                dynamics::slotine_li(&arm, &mut full, &q, &qd, &qd_r, &qdd_r, Gravity::Included);
                dynamics::slotine_li_with_inertias_after_kinematics(&arm, &mut staged, &arm.inertia, &qd, &qd_r, &qdd_r);
                assert!(misfit(staged.tau.as_slice(), full.tau.as_slice()) < 1e-12, "{}: slotine-li, given inertias", arm.name);
                dynamics::regressor(&arm, &mut full, &q, &qd, &qd_r, &qdd_r);
                let want = full.regressor.transpose() * DVector::from_column_slice(&u);
                let mut got = vec![0.0; 10 * n];
                dynamics::regressor_transpose_after_slotine_li(&arm, &staged, &u, &mut got);
                assert!(misfit(&got, want.as_slice()) < 1e-12, "{}: Y^T u", arm.name);
                // The one-loop pass of both, for inertias that are no rigid body (Y rho
                // is linear in rho whatever rho is).
                let wild: Vec<f64> = (0..10 * n).map(|j| ((j * 37 % 11) as f64 - 5.0) * 0.3).collect();
                let inertias: Vec<_> = wild.chunks_exact(10).map(crate::spatial::SpatialInertia::from_parameters).collect();
                let y_rho = &full.regressor * DVector::from_column_slice(&wild);
                let mut fused = vec![f64::NAN; 10 * n];
                staged.tau.fill(f64::NAN);
                dynamics::slotine_li_and_regressor_transpose_after_kinematics(&arm, &mut staged, &inertias, &qd, &qd_r, &qdd_r, &u, &mut fused);
                assert!(fused.iter().chain(staged.tau.iter()).all(|v| v.is_finite()), "{}: an entry was not written", arm.name);
                assert!(misfit(&fused, want.as_slice()) < 1e-12, "{}: fused Y^T u", arm.name);
                assert!(misfit(staged.tau.as_slice(), y_rho.as_slice()) < 1e-12, "{}: fused Y rho", arm.name);
            }
        }
    }

    /// `M_bar` by blocks on the padded rows of `Gamma` equals the dense
    /// `Gamma^T M Gamma` of [`object_model`] (full N x N products), for the paper pair
    /// (k = 4), two 6-DOF arms (k = 6) and a 6- and a 5-DOF arm (k = 5, one padded
    /// column), both from the block factors and from the dense tangent map's `Gamma` (the
    /// fallback near a singularity); and it is symmetric to the last bit.
    #[test]
    fn inertia_by_blocks_equals_the_dense_projection() {
        for model in [DualArmModel::paper().unwrap(), puma_pair(), mixed_pair()] {
            let k = model.free.free.len();
            let mut full = ObjectModelData::new(&model);
            let mut staged = ObjectModelData::new(&model);
            for (xi, xi_dot, _, _) in states_of(&model) {
                object_model(&model, &mut full, &xi, &xi_dot).unwrap();
                object_inertia(&model, &mut staged, &xi).unwrap();
                assert!(staged.tangent.valid);
                for pass in ["block factors", "dense tangent map"] {
                    let e = misfit(staged.m_bar.as_slice(), full.m_bar.as_slice());
                    assert!(e < 1e-12, "{}, {pass}: M_bar off by {e:.2e}", model.arms[0].name);
                    assert_eq!(staged.m_bar, staged.m_bar.transpose(), "{pass}: M_bar not symmetric");
                    assert_eq!(staged.m_bar.shape(), (k, k));
                    closed_chain::system_jacobian(&model, &mut staged.chain);
                    closed_chain::tangent_map(&model, &mut staged.chain).unwrap();
                    fill_from_gamma(&model, &mut staged);
                    staged.m_bar.fill(f64::NAN);
                    inertia_after_kinematics(&model, &mut staged);
                }
            }
        }
    }

    /// Weighted distribution is eq. (36)'s least weighted norm solution, checked by its
    /// defining conditions and not by the code path: the torques produce `tau_bar`
    /// (`B tau = tau_bar`), and `W tau` has no part in the null space of `B` (from
    /// [`squeeze_directions`], an eigen-decomposition), which makes `tau^T W tau` least
    /// among all torques producing `tau_bar`; and they equal `W^-1/2 (B W^-1/2)^+ tau_bar`
    /// by nalgebra's SVD. Weights far from one, so a weight used as its reciprocal shows.
    /// Weights that are not positive, or of the wrong length, are refused.
    #[test]
    fn weighted_distribution_is_the_least_weighted_norm_solution() {
        for model in [DualArmModel::paper().unwrap(), puma_pair(), mixed_pair()] {
            let nq = model.joint_count();
            let mut data = ObjectModelData::new(&model);
            let w: Vec<f64> = (0..nq).map(|c| [0.2, 3.0, 1.0, 7.5, 0.5][c % 5] * (1.0 + 0.1 * c as f64)).collect();
            for (xi, _, zeta, _) in states_of(&model) {
                object_kinematics(&model, &mut data, &xi).unwrap();
                let tau_bar: Vec<f64> = zeta.iter().enumerate().map(|(j, z)| 10.0 * z + 0.3 * j as f64 - 0.5).collect();
                let mut tau = vec![0.0; nq];
                distribute(&mut data, &tau_bar, Some(&w), &mut tau).unwrap();
                let produced = &data.b * DVector::from_column_slice(&tau);
                assert!(misfit(produced.as_slice(), &tau_bar) < 1e-11, "{}: B tau != tau_bar", model.arms[0].name);
                let null = squeeze_directions(&data);
                assert_eq!(null.ncols(), nq - xi.len());
                let wt = DVector::from_iterator(nq, (0..nq).map(|c| w[c] * tau[c]));
                let along = null.transpose() * &wt;
                assert!(along.amax() < 1e-10 * wt.amax(), "{}: W tau has a null-space part {}", model.arms[0].name, along.amax());
                let s = DVector::from_iterator(nq, w.iter().map(|v| v.sqrt()));
                let bw = DMatrix::from_fn(xi.len(), nq, |r, c| data.b[(r, c)] / s[c]);
                let y = bw.pseudo_inverse(1e-12).unwrap() * DVector::from_column_slice(&tau_bar);
                let want: Vec<f64> = (0..nq).map(|c| y[c] / s[c]).collect();
                assert!(misfit(&tau, &want) < 1e-9, "{}: against the SVD", model.arms[0].name);
                // Unweighted: the same conditions with W = I.
                distribute(&mut data, &tau_bar, None, &mut tau).unwrap();
                let along = null.transpose() * DVector::from_column_slice(&tau);
                assert!(along.amax() < 1e-10 * tau.iter().fold(0.0_f64, |m, v| m.max(v.abs())));
                let produced = &data.b * DVector::from_column_slice(&tau);
                assert!(misfit(produced.as_slice(), &tau_bar) < 1e-11);
            }
            let tb = vec![1.0; data.b.nrows()];
            let mut out = vec![0.0; nq];
            let mut bad = w.clone();
            bad[nq - 1] = 0.0;
            assert!(distribute(&mut data, &tb, Some(&bad), &mut out).unwrap_err().to_string().contains("weights"));
            bad[nq - 1] = -1.0;
            assert!(distribute(&mut data, &tb, Some(&bad), &mut out).is_err());
            assert!(distribute(&mut data, &tb, Some(&w[..nq - 1]), &mut out).is_err());
            assert!(distribute(&mut data, &tb, None, &mut out[..nq - 1]).is_err());
        }
    }

    /// The unweighted distribution in fixed size equals the weighted path with unit
    /// weights (`linalg`'s Cholesky factorisation and substitutions on `DMatrix`), in the
    /// torques and in the factor it leaves for the squeeze regulation; and the torques
    /// produce `tau_bar` (`B tau = tau_bar`).
    #[test]
    fn fixed_size_distribution_equals_the_weighted_path() {
        for model in [DualArmModel::paper().unwrap(), puma_pair(), mixed_pair()] {
            let nq = model.joint_count();
            let mut data = ObjectModelData::new(&model);
            for (xi, _, zeta, _) in states_of(&model) {
                object_kinematics(&model, &mut data, &xi).unwrap();
                let k = xi.len();
                let (mut a, mut b) = (vec![0.0; nq], vec![0.0; nq]);
                distribute(&mut data, &zeta, None, &mut a).unwrap();
                let fixed = data.bbt.clone();
                distribute(&mut data, &zeta, Some(&vec![1.0; nq]), &mut b).unwrap();
                assert!(misfit(&a, &b) < 1e-13, "{}: torques", model.arms[0].name);
                for c in 0..k {
                    for r in c..k {
                        assert!((fixed[(r, c)] - data.bbt[(r, c)]).abs() < 1e-13 * data.bbt[(0, 0)].abs());
                    }
                }
                let produced = &data.b * DVector::from_column_slice(&a);
                assert!(misfit(produced.as_slice(), &zeta) < 1e-12);
            }
        }
    }
}
