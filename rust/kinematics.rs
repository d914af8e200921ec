//! Forward kinematics, the geometric Jacobian and its time derivative of a DH arm.
//!
//! All quantities are in the arm's base frame (DH frame 0); twists are
//! `[v of the tool origin; omega]`. Callers that need the world frame rotate by
//! `model.base.rot` (see [`ArmData::world_jacobian`]).

use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};

use crate::error::{check_vector, Result};
use crate::model::ArmModel;
use crate::pair::{Lane, Pair};
use crate::spatial::{Force, Motion, Pose, SpatialInertia, Vec3};

/// Workspace of one arm: every algorithm of `kinematics` and `dynamics` writes here.
/// Built once per model by [`ArmData::new`]; no algorithm allocates.
#[derive(Debug, Clone)]
pub struct ArmData {
    // ---- computed by kinematics::forward_kinematics ----
    /// (n) the pose of DH frame i in frame i-1 by its DH factors (the link-frame
    /// recursions change frames by them; [`ArmData::joint_pose`] as a `Pose`).
    pub joint_dh: Vec<DhStep>,
    /// (n+1) pose of DH frame i in the base; `frame[0]` is the identity, `frame[n]` the tool.
    pub frame: Vec<Pose>,

    // ---- computed by kinematics::jacobian ----
    /// (6 x n) geometric Jacobian of the tool in the base frame, rows `[v; omega]`.
    pub jacobian: Matrix6xX<f64>,

    // ---- computed by kinematics::jacobian_dot ----
    /// (n+1) twist of DH frame i in the base frame: velocity of its origin, angular velocity.
    pub frame_twist: Vec<Motion>,
    /// (6 x n) time derivative of `jacobian` along `qd`.
    pub jacobian_dot: Matrix6xX<f64>,

    // ---- computed by the dynamics algorithms (dynamics.rs) ----
    /// (n) twist of link i in frame i (RNEA forward pass).
    pub v: Vec<Motion>,
    /// (n) reference twist of link i in frame i (Slotine-Li reference velocity).
    pub v_r: Vec<Motion>,
    /// (n) spatial (reference) acceleration of link i in frame i.
    pub a: Vec<Motion>,
    /// (n) wrench transmitted across joint i onto link i, in frame i.
    pub f: Vec<Force>,
    /// (n) joint torques of dynamics::rnea / dynamics::slotine_li.
    pub tau: DVector<f64>,
    /// (n x n) joint-space inertia of dynamics::crba.
    pub mass_matrix: DMatrix<f64>,
    /// (n x n) lower Cholesky factor of `mass_matrix`, by dynamics::forward_dynamics.
    pub mass_chol: DMatrix<f64>,
    /// (n) `1 / L_ii` of `mass_chol`, by dynamics::forward_dynamics.
    pub mass_chol_inv_diag: DVector<f64>,
    /// (n x n) Coriolis matrix with `Mdot - 2C` skew, by dynamics::coriolis_matrix.
    pub coriolis: DMatrix<f64>,
    /// (n) gravity torques of dynamics::gravity.
    pub gravity: DVector<f64>,
    /// (n) joint accelerations of dynamics::forward_dynamics.
    pub qdd: DVector<f64>,
    /// (n x 10 n) Slotine-Li regressor of dynamics::regressor.
    pub regressor: DMatrix<f64>,
    /// (n) scratch vector.
    pub scratch: DVector<f64>,
    /// (n) composite inertia of the subtree at link i, in frame i (the CRBA and the
    /// link-frame mass passes).
    pub composite: Vec<crate::spatial::SpatialInertia>,
}

impl ArmData {
    /// The pose of DH frame i in frame i-1 (after forward kinematics), from its factors.
    #[inline]
    pub fn joint_pose(&self, i: usize) -> Pose {
        self.joint_dh[i].pose()
    }

    pub fn new(model: &ArmModel) -> ArmData {
        let n = model.dof();
        ArmData {
            joint_dh: vec![DhStep::IDENTITY; n],
            frame: vec![Pose::identity(); n + 1],
            jacobian: Matrix6xX::zeros(n),
            frame_twist: vec![Motion::ZERO; n + 1],
            jacobian_dot: Matrix6xX::zeros(n),
            v: vec![Motion::ZERO; n],
            v_r: vec![Motion::ZERO; n],
            a: vec![Motion::ZERO; n],
            f: vec![Force::ZERO; n],
            tau: DVector::zeros(n),
            mass_matrix: DMatrix::zeros(n, n),
            mass_chol: DMatrix::zeros(n, n),
            mass_chol_inv_diag: DVector::zeros(n),
            coriolis: DMatrix::zeros(n, n),
            gravity: DVector::zeros(n),
            qdd: DVector::zeros(n),
            regressor: DMatrix::zeros(n, 10 * n),
            scratch: DVector::zeros(n),
            composite: model.inertia.clone(),
        }
    }

    /// Tool pose (DH frame n) in the base frame, after `forward_kinematics`.
    #[inline]
    pub fn tool(&self) -> &Pose {
        &self.frame[self.frame.len() - 1]
    }

    /// Tool pose in the world, after `forward_kinematics`.
    #[inline]
    pub fn tool_world(&self, model: &ArmModel) -> Pose {
        model.base.compose(self.tool())
    }

    /// Writes the world-frame Jacobian (base rotation applied to both rows) into `out`.
    pub fn world_jacobian(&self, model: &ArmModel, out: &mut Matrix6xX<f64>) {
        rotate_rows(&model.base.rot, &self.jacobian, out);
    }

    /// Writes the world-frame Jacobian derivative into `out`.
    pub fn world_jacobian_dot(&self, model: &ArmModel, out: &mut Matrix6xX<f64>) {
        rotate_rows(&model.base.rot, &self.jacobian_dot, out);
    }
}

fn rotate_rows(r: &crate::spatial::Mat3, j: &Matrix6xX<f64>, out: &mut Matrix6xX<f64>) {
    // A base at the world's orientation (robot 1 of the paper) needs no rotation.
    if *r == crate::spatial::Mat3::identity() {
        out.copy_from(j);
        return;
    }
    // Column by column on the contiguous 6-vectors (no index checks per entry).
    for (col, o) in j.as_slice().chunks_exact(6).zip(out.as_mut_slice().chunks_exact_mut(6)) {
        let lin = r * Vec3::new(col[0], col[1], col[2]);
        let ang = r * Vec3::new(col[3], col[4], col[5]);
        o[..3].copy_from_slice(lin.as_slice());
        o[3..].copy_from_slice(ang.as_slice());
    }
}

/// The pose of a DH frame in its parent, `Rz(theta) Tz(d) Tx(a) Rx(alpha)`, kept as its
/// factors: changing a spatial vector's frame by two rotations about coordinate axes and
/// an offset `(a, 0, d)` between them costs about two thirds of the 3 x 3 products of
/// [`Motion::to_child`] and [`Force::to_parent`], and a joint with `alpha = 0` skips its
/// second rotation. What the link-frame recursions (RNEA, CRBA, Slotine-Li, the
/// regressor's adjoint) change frames by, once per link and pass. Of `f64`, or of
/// [`crate::pair::Pair`]s: two arms' joint i at once, for the recursions that run on
/// both arms together ([`DhStep::pair`]). Build it with [`DhStep::new`], which decides
/// `twisted` and `shifted` from the factors (the transforms trust both).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DhStep<T: nalgebra::Scalar = f64> {
    pub ct: T,
    pub st: T,
    pub ca: T,
    pub sa: T,
    pub a: T,
    pub d: T,
    /// `alpha != 0` (not `sa == 0 && ca == 1`) in some lane, decided once here instead of
    /// at each of the dozen frame changes a pass makes across the joint. An untwisted
    /// lane of a twisted pair is rotated by the identity (`1 y + 0 z`): exactly `y`.
    pub twisted: bool,
    /// `a != 0 || d != 0` in some lane (the shift of [`DhStep::inertia_to_parent`]; adding
    /// its terms for a lane without offset adds exact zeros).
    pub shifted: bool,
}

impl DhStep {
    pub const IDENTITY: DhStep = DhStep { ct: 1.0, st: 0.0, ca: 1.0, sa: 0.0, a: 0.0, d: 0.0, twisted: false, shifted: false };

    /// As a [`Pose`] (what [`dh_pose`] returns).
    #[inline]
    pub fn pose(&self) -> Pose {
        let (ct, st, ca, sa) = (self.ct, self.st, self.ca, self.sa);
        Pose {
            rot: crate::spatial::Mat3::new(ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca),
            pos: Vec3::new(self.a * ct, self.a * st, self.d),
        }
    }
}

impl DhStep<Pair> {
    /// Joint i of two arms side by side: `s[0]` in lane 0, `s[1]` in lane 1.
    #[inline(always)]
    pub fn pair(s: [&DhStep; 2]) -> DhStep<Pair> {
        let p = |f: fn(&DhStep) -> f64| Pair::new(f(s[0]), f(s[1]));
        DhStep {
            ct: p(|s| s.ct),
            st: p(|s| s.st),
            ca: p(|s| s.ca),
            sa: p(|s| s.sa),
            a: p(|s| s.a),
            d: p(|s| s.d),
            twisted: s[0].twisted || s[1].twisted,
            shifted: s[0].shifted || s[1].shifted,
        }
    }
}

impl<T: Lane> DhStep<T> {
    /// The step of `cos`/`sin` of the joint angle `theta` and twist `alpha`, offsets `a`, `d`.
    #[inline(always)]
    pub fn new(ct: T, st: T, ca: T, sa: T, a: T, d: T) -> DhStep<T> {
        let twisted = !(sa.all_eq(0.0) && ca.all_eq(1.0));
        let shifted = !(a.all_eq(0.0) && d.all_eq(0.0));
        DhStep { ct, st, ca, sa, a, d, twisted, shifted }
    }

    #[inline(always)]
    fn rz_t(&self, u: &Vector3<T>) -> Vector3<T> {
        Vector3::new(self.ct * u.x + self.st * u.y, self.ct * u.y - self.st * u.x, u.z)
    }

    #[inline(always)]
    fn rz(&self, u: &Vector3<T>) -> Vector3<T> {
        Vector3::new(self.ct * u.x - self.st * u.y, self.st * u.x + self.ct * u.y, u.z)
    }

    #[inline(always)]
    fn no_twist(&self) -> bool {
        !self.twisted
    }

    #[inline(always)]
    fn rx_t(&self, u: &Vector3<T>) -> Vector3<T> {
        Vector3::new(u.x, self.ca * u.y + self.sa * u.z, self.ca * u.z - self.sa * u.y)
    }

    #[inline(always)]
    fn rx(&self, u: &Vector3<T>) -> Vector3<T> {
        Vector3::new(u.x, self.ca * u.y - self.sa * u.z, self.sa * u.y + self.ca * u.z)
    }

    /// [`Motion::to_child`] by this transform: with `R = Rz Rx` and `p = Rz (a, 0, d)`,
    /// `R^T (v + w x p) = Rx^T (Rz^T v + (Rz^T w) x (a, 0, d))`.
    #[inline(always)]
    pub fn motion_to_child(&self, m: &Motion<T>) -> Motion<T> {
        let (u, w) = (self.rz_t(&m.lin), self.rz_t(&m.ang));
        // w x (a, 0, d)
        let lin = Vector3::new(u.x + w.y * self.d, u.y + (w.z * self.a - w.x * self.d), u.z - w.y * self.a);
        if self.no_twist() {
            Motion::new(lin, w)
        } else {
            Motion::new(self.rx_t(&lin), self.rx_t(&w))
        }
    }

    /// [`Force::to_parent`] by this transform: `[R f; R n + p x R f]` as
    /// `Rz [Rx f; Rx n + (a, 0, d) x Rx f]`.
    #[inline(always)]
    pub fn force_to_parent(&self, f: &Force<T>) -> Force<T> {
        let (l, n) = if self.no_twist() { (f.lin, f.ang) } else { (self.rx(&f.lin), self.rx(&f.ang)) };
        // (a, 0, d) x l
        let ang = Vector3::new(n.x - self.d * l.y, n.y + (self.d * l.x - self.a * l.z), n.z + self.a * l.y);
        Force::new(self.rz(&l), self.rz(&ang))
    }

    /// The z component of the moment of [`DhStep::force_to_parent`] (what joint i's
    /// torque is read from), without the rest of the transform: the last change of frame
    /// of a chain of them, at the base joint, needs only this.
    #[inline(always)]
    pub fn moment_z_in_parent(&self, f: &Force<T>) -> T {
        // Rz leaves z alone; (a, 0, d) x l adds a l_y.
        if self.no_twist() {
            f.ang.z + self.a * f.lin.y
        } else {
            (self.sa * f.ang.y + self.ca * f.ang.z) + self.a * (self.ca * f.lin.y - self.sa * f.lin.z)
        }
    }

    /// The `zz` entry of [`DhStep::inertia_to_parent`]'s rotational inertia (the mass
    /// matrix's entry of the base joint) without the rest of the transform.
    #[inline(always)]
    pub fn inertia_zz_in_parent(&self, inertia: &SpatialInertia<T>) -> T {
        let i = &inertia.i_o;
        let two = T::splat(2.0);
        let zz = if self.no_twist() {
            i[(2, 2)]
        } else {
            let (c, s) = (self.ca, self.sa);
            s * s * i[(1, 1)] + c * c * i[(2, 2)] + two * c * s * i[(2, 1)]
        };
        // The shift by (a, 0, d) and Rz (which leaves zz alone); Rx leaves h.x alone.
        zz + self.a * (two * inertia.h.x + inertia.mass * self.a)
    }

    /// `dynamics::inertia_to_parent` by this transform (the CRBA's composite
    /// inertia moved across joint i, its cost): `X^T I X` as the rotation about x, the
    /// shift of the origin by `(a, 0, d)`, the rotation about z, each in closed form on the
    /// symmetric `i_o` (a rotation about a coordinate axis mixes two of its rows and
    /// columns, the shift has one zero coordinate): about two thirds of the flops of the
    /// general `R I R^T` and parallel-axis terms.
    #[inline(always)]
    pub fn inertia_to_parent(&self, inertia: &SpatialInertia<T>) -> SpatialInertia<T> {
        let m = inertia.mass;
        let two = T::splat(2.0);
        let i = &inertia.i_o;
        // The lower triangle, [xx, yx, zx, yy, zy, zz].
        let (mut xx, mut yx, mut zx, mut yy, mut zy, mut zz) =
            (i[(0, 0)], i[(1, 0)], i[(2, 0)], i[(1, 1)], i[(2, 1)], i[(2, 2)]);
        let mut h = inertia.h;
        if !self.no_twist() {
            // Rx S Rx^T: rows and columns y, z rotate.
            let (c, s) = (self.ca, self.sa);
            let (cc, ss, cs) = (c * c, s * s, c * s);
            let two_cs_zy = two * cs * zy;
            let (y2, z2) = (cc * yy + ss * zz - two_cs_zy, ss * yy + cc * zz + two_cs_zy);
            zy = cs * (yy - zz) + (cc - ss) * zy;
            (yy, zz) = (y2, z2);
            (yx, zx) = (c * yx - s * zx, s * yx + c * zx);
            h = self.rx(&h);
        }
        // About the point the child's origin is (a, 0, d) from (parallel axes):
        // I + 2 (h.o) 1 - h o^T - o h^T + m (|o|^2 1 - o o^T) with o = (a, 0, d).
        let (a, d) = (self.a, self.d);
        if self.shifted {
            let diag = two * (h.x * a + h.z * d) + m * (a * a + d * d);
            xx += diag - two * h.x * a - m * a * a;
            yy += diag;
            zz += diag - two * h.z * d - m * d * d;
            yx -= a * h.y;
            zx -= h.x * d + a * h.z + m * a * d;
            zy -= h.y * d;
            h = Vector3::new(h.x + m * a, h.y, h.z + m * d);
        }
        // Rz S Rz^T: rows and columns x, y rotate.
        let (c, s) = (self.ct, self.st);
        let (cc, ss, cs) = (c * c, s * s, c * s);
        let two_cs_yx = two * cs * yx;
        let (x2, y2) = (cc * xx + ss * yy - two_cs_yx, ss * xx + cc * yy + two_cs_yx);
        let yx2 = cs * (xx - yy) + (cc - ss) * yx;
        let (zx2, zy2) = (c * zx - s * zy, s * zx + c * zy);
        SpatialInertia {
            mass: m,
            h: self.rz(&h),
            i_o: Matrix3::new(x2, yx2, zx2, yx2, y2, zy2, zx2, zy2, zz),
        }
    }
}

/// Pose of DH frame i in frame i-1 for joint value `q`: `Rz(q+offset) Tz(d) Tx(a) Rx(alpha)`.
#[inline]
pub fn dh_pose(j: &crate::model::DhJoint, q: f64) -> Pose {
    let ((sa, ca), (st, ct)) = (j.alpha.sin_cos(), crate::trig::sin_cos(q + j.offset));
    DhStep::new(ct, st, ca, sa, j.a, j.d).pose()
}

/// Fills `data.joint_dh` and `data.frame` for joint angles `q` (n).
/// `q` is trusted to have length n; public callers use [`forward_kinematics_checked`].
pub fn forward_kinematics(model: &ArmModel, data: &mut ArmData, q: &[f64]) {
    frames_pass(model, data, q, &Pose::identity());
}

/// [`forward_kinematics`] in other coordinates: `data.frame[0] = origin` (the base's pose
/// in them) and every frame after it in them; `data.joint_dh` does not depend on it. With
/// `origin = model.base` the frames, the [`jacobian`], the tool and [`bias_acceleration`]
/// are in the world: no world Jacobian to rotate, no tool pose to compose; world frames
/// for the Jacobians, DH factors for the link-frame dynamics
/// (`dynamics::mass_and_bias_in_link_frames`). The plant's evaluator runs the same from
/// both arms' angles at once ([`forward_kinematics_from_trig`]).
pub fn forward_kinematics_from(model: &ArmModel, data: &mut ArmData, q: &[f64], origin: &Pose) {
    frames_pass(model, data, q, origin);
}

fn frames_pass(model: &ArmModel, data: &mut ArmData, q: &[f64], origin: &Pose) {
    let q = &q[..model.dof()];
    let trig = |i: usize, j: &crate::model::DhJoint| crate::trig::sin_cos(q[i] + j.offset);
    // The body for each joint count as a literal: its loop unrolled.
    crate::linalg::for_small_sizes!(frames_body, model.dof(), model, data, trig, origin)
}

/// `trig[k][i] = (sin, cos)` of arm k's `q[k][i] + offset_i`, joint i of both arms side
/// by side ([`crate::trig::sin_cos_pair`], bit for bit the single calls; an unpaired
/// joint of the longer arm alone): what [`forward_kinematics_from_trig`] takes, for the
/// two arms of a closed chain at about two thirds of the cost.
pub fn joint_trig_of_both(models: [&ArmModel; 2], q: [&[f64]; 2], trig: &mut [Vec<(f64, f64)>; 2]) {
    let (n1, n2) = (models[0].dof(), models[1].dof());
    let [t1, t2] = trig;
    let (j1, j2) = (&models[0].joints[..n1], &models[1].joints[..n2]);
    let (t1, t2, q1, q2) = (&mut t1[..n1], &mut t2[..n2], &q[0][..n1], &q[1][..n2]);
    let both = n1.min(n2);
    for i in 0..both {
        [t1[i], t2[i]] = crate::trig::sin_cos_pair([q1[i] + j1[i].offset, q2[i] + j2[i].offset]);
    }
    for i in both..n1 {
        t1[i] = crate::trig::sin_cos(q1[i] + j1[i].offset);
    }
    for i in both..n2 {
        t2[i] = crate::trig::sin_cos(q2[i] + j2[i].offset);
    }
}

/// [`forward_kinematics_from`] with the joint angles given as `trig[i] = (sin, cos)` of
/// `q_i + offset_i` (n), computed by the caller: the plant computes both arms' at once
/// ([`crate::trig::sin_cos_pair`]).
pub fn forward_kinematics_from_trig(model: &ArmModel, data: &mut ArmData, trig: &[(f64, f64)], origin: &Pose) {
    let trig = &trig[..model.dof()];
    crate::linalg::for_small_sizes!(frames_body, model.dof(), model, data, |i: usize, _: &crate::model::DhJoint| trig[i], origin)
}

#[inline(always)]
fn frames_body(
    model: &ArmModel,
    data: &mut ArmData,
    trig: impl Fn(usize, &crate::model::DhJoint) -> (f64, f64),
    origin: &Pose,
    n: usize,
) {
    let (joints, alpha_sin_cos) = (&model.joints[..n], &model.alpha_sin_cos[..n]);
    let (frames, steps) = (&mut data.frame[..n + 1], &mut data.joint_dh[..n]);
    frames[0] = *origin;
    for (i, j) in joints.iter().enumerate() {
        let (sa, ca) = alpha_sin_cos[i];
        let (st, ct) = trig(i, j);
        steps[i] = DhStep::new(ct, st, ca, sa, j.a, j.d);
        // frame_{i+1} = frame_i Rz(theta) Tz(d) Tx(a) Rx(alpha) by columns: the two
        // rotations about coordinate axes each mix two columns, 24 flops instead of a
        // 3 x 3 product's 45 (FK runs ten times per closed-chain evaluation).
        // The DH constants that are exactly 0 (alpha, a, d: most of them in the presets)
        // are skipped: products by zero are not folded in floating point, and adding or
        // multiplying by them would only reproduce the same numbers.
        let f = &frames[i];
        let (c0, c1, c2) = (f.rot.column(0), f.rot.column(1), f.rot.column(2));
        let x = c0 * ct + c1 * st;
        let y = c1 * ct - c0 * st;
        let mut pos = f.pos;
        if j.a != 0.0 {
            pos += x * j.a;
        }
        if j.d != 0.0 {
            pos += c2 * j.d;
        }
        let rot = if sa == 0.0 && ca == 1.0 {
            crate::spatial::Mat3::from_columns(&[x, y, c2.into_owned()])
        } else {
            crate::spatial::Mat3::from_columns(&[x, y * ca + c2 * sa, c2 * ca - y * sa])
        };
        frames[i + 1] = Pose { rot, pos };
    }
}

/// [`forward_kinematics`] after checking that `q` has n finite entries.
pub fn forward_kinematics_checked(model: &ArmModel, data: &mut ArmData, q: &[f64]) -> Result<()> {
    check_vector("q", q, model.dof())?;
    forward_kinematics(model, data, q);
    Ok(())
}

/// Fills `data.jacobian` (base frame) from `data.frame`; call after `forward_kinematics`.
pub fn jacobian(model: &ArmModel, data: &mut ArmData) {
    crate::linalg::for_small_sizes!(jacobian_body, model.dof(), data)
}

#[inline(always)]
fn jacobian_body(data: &mut ArmData, n: usize) {
    let frames = &data.frame[..n + 1];
    let p_tool = frames[n].pos;
    for (f, col) in frames[..n].iter().zip(data.jacobian.as_mut_slice()[..6 * n].chunks_exact_mut(6)) {
        let z = f.rot.column(2).into_owned();
        let lin = z.cross(&(p_tool - f.pos));
        col[..3].copy_from_slice(lin.as_slice());
        col[3..].copy_from_slice(z.as_slice());
    }
}

/// Fills `data.frame_twist` and `data.jacobian_dot` (base frame) for joint rates `qd`;
/// call after `forward_kinematics`.
pub fn jacobian_dot(model: &ArmModel, data: &mut ArmData, qd: &[f64]) {
    let n = model.dof();
    let (frames, twists, qd) = (&data.frame[..n + 1], &mut data.frame_twist[..n + 1], &qd[..n]);
    twists[0] = Motion::ZERO;
    for i in 1..=n {
        let z = frames[i - 1].rot.column(2).into_owned();
        let prev = twists[i - 1];
        let w = prev.ang + z * qd[i - 1];
        let v = prev.lin + w.cross(&(frames[i].pos - frames[i - 1].pos));
        twists[i] = Motion::new(v, w);
    }
    let p_tool = frames[n].pos;
    let v_tool = twists[n].lin;
    let cols = data.jacobian_dot.as_mut_slice().chunks_exact_mut(6);
    for ((f, tw), col) in frames[..n].iter().zip(twists[..n].iter()).zip(cols) {
        let z = f.rot.column(2).into_owned();
        let zd = tw.ang.cross(&z);
        let lin = zd.cross(&(p_tool - f.pos)) + z.cross(&(v_tool - tw.lin));
        col[..3].copy_from_slice(lin.as_slice());
        col[3..].copy_from_slice(zd.as_slice());
    }
}

/// Acceleration bias `Jdot qd` of the tool (base frame), by an O(n) recursion over the
/// frames instead of the full `jacobian_dot` matrix: with `qdd = 0`,
/// `alpha_i = alpha_{i-1} + omega_{i-1} x z_{i-1} qd_i` and
/// `a_i = a_{i-1} + alpha_i x r_i + omega_i x (omega_i x r_i)`, `r_i = p_i - p_{i-1}`.
/// Call after `forward_kinematics`; writes `data.frame_twist`.
pub fn bias_acceleration(model: &ArmModel, data: &mut ArmData, qd: &[f64]) -> Motion {
    let n = model.dof();
    data.frame_twist[0] = Motion::ZERO;
    let mut acc = Motion::ZERO;
    for i in 1..=n {
        let z = data.frame[i - 1].rot.column(2).into_owned();
        let prev = data.frame_twist[i - 1];
        let w = prev.ang + z * qd[i - 1];
        let r = data.frame[i].pos - data.frame[i - 1].pos;
        let alpha = acc.ang + prev.ang.cross(&(z * qd[i - 1]));
        acc = Motion::new(acc.lin + alpha.cross(&r) + w.cross(&w.cross(&r)), alpha);
        data.frame_twist[i] = Motion::new(prev.lin + w.cross(&r), w);
    }
    acc
}

/// Tool twist in the base frame `J qd` (after `jacobian`).
pub fn tool_twist(data: &ArmData, qd: &[f64]) -> Motion {
    let mut out = [0.0; 6];
    for (c, qdc) in qd.iter().enumerate() {
        for (k, o) in out.iter_mut().enumerate() {
            *o += data.jacobian[(k, c)] * qdc;
        }
    }
    Motion::from_slice(&out)
}

/// `Jdot(q, qd) u` (base frame) for any joint vector `u` (n), without forming
/// `jacobian_dot`: with column i of `Jdot` being `[zd_i x (p_n - p_i) + z_i x (v_n - v_i); zd_i]`
/// (`zd_i = omega_i x z_i`, frame i's origin velocity `v_i`), the sums
/// `A = sum u_i zd_i`, `B = sum u_i z_i`, `C = sum u_i (zd_i x p_i + z_i x v_i)` give
/// `[A x p_n + B x v_n - C; A]` in one pass over the frames. Call after
/// `forward_kinematics`; writes `data.frame_twist` (as `jacobian_dot` does).
pub fn jacobian_dot_times(model: &ArmModel, data: &mut ArmData, qd: &[f64], u: &[f64]) -> Motion {
    let n = model.dof();
    let (frames, twists, qd, u) = (&data.frame[..n + 1], &mut data.frame_twist[..n + 1], &qd[..n], &u[..n]);
    twists[0] = Motion::ZERO;
    let (mut a, mut b, mut c) = (Vec3::zeros(), Vec3::zeros(), Vec3::zeros());
    for i in 0..n {
        let z = frames[i].rot.column(2).into_owned();
        let prev = twists[i];
        let w = prev.ang + z * qd[i];
        twists[i + 1] = Motion::new(prev.lin + w.cross(&(frames[i + 1].pos - frames[i].pos)), w);
        // Frame i's own twist is `prev` (joint i turns the frames beyond it).
        let zd = prev.ang.cross(&z) * u[i];
        let zu = z * u[i];
        a += zd;
        b += zu;
        c += zd.cross(&frames[i].pos) + zu.cross(&prev.lin);
    }
    Motion::new(a.cross(&frames[n].pos) + b.cross(&twists[n].lin) - c, a)
}

/// Acceleration bias `Jdot qd` in the base frame (after `jacobian_dot`).
pub fn jacobian_dot_qd(data: &ArmData, qd: &[f64]) -> Motion {
    let mut out = [0.0; 6];
    for (c, qdc) in qd.iter().enumerate() {
        for (k, o) in out.iter_mut().enumerate() {
            *o += data.jacobian_dot[(k, c)] * qdc;
        }
    }
    Motion::from_slice(&out)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::spatial::{rotation_vector, Mat3};

    /// Small deterministic generator for test inputs (xorshift64*).
    pub struct Rng(pub u64);
    impl Rng {
        pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let u = (self.0.wrapping_mul(0x2545F4914F6CDD1D) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * u
        }
        pub fn vec(&mut self, n: usize, lo: f64, hi: f64) -> Vec<f64> {
            (0..n).map(|_| self.uniform(lo, hi)).collect()
        }
    }

    #[test]
    fn paper_zero_configuration_puts_the_tool_below_the_shoulder_pointing_down() {
        let m = ArmModel::paper();
        let mut d = ArmData::new(&m);
        forward_kinematics(&m, &mut d, &[0.0; 5]);
        let t = d.tool();
        assert!((t.pos - Vec3::new(0.4, 0.0, -0.023)).norm() < 1e-15);
        assert!((t.rot.column(2) - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-15);
    }

    /// FK's column-wise product against the 4 x 4 homogeneous DH matrices
    /// `Rz(theta) Tz(d) Tx(a) Rx(alpha)` multiplied out one by one (nalgebra's general
    /// product, no shared code with FK), and the rotation orthonormal.
    #[test]
    fn forward_kinematics_is_the_product_of_the_dh_matrices() {
        let mut rng = Rng(0x5eed_f00d);
        for m in [ArmModel::paper(), ArmModel::puma560()] {
            let mut d = ArmData::new(&m);
            for _ in 0..200 {
                let q = rng.vec(m.dof(), -4.0, 4.0);
                forward_kinematics(&m, &mut d, &q);
                let mut t = nalgebra::Matrix4::<f64>::identity();
                for (j, &qi) in m.joints.iter().zip(&q) {
                    let th = qi + j.offset;
                    let rz = nalgebra::Matrix4::new_rotation(Vec3::z() * th);
                    let tz = nalgebra::Matrix4::new_translation(&Vec3::new(0.0, 0.0, j.d));
                    let tx = nalgebra::Matrix4::new_translation(&Vec3::new(j.a, 0.0, 0.0));
                    let rx = nalgebra::Matrix4::new_rotation(Vec3::x() * j.alpha);
                    t = t * rz * tz * tx * rx;
                }
                let tool = &d.frame[m.dof()];
                let rot = t.fixed_view::<3, 3>(0, 0);
                let pos = t.fixed_view::<3, 1>(0, 3);
                assert!((tool.rot - rot).norm() < 1e-14, "{}: {q:?}", m.name);
                assert!((tool.pos - pos).norm() < 1e-14, "{}: {q:?}", m.name);
                assert!((tool.rot.transpose() * tool.rot - crate::spatial::Mat3::identity()).norm() < 1e-14);
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences_of_fk() {
        for model in [ArmModel::paper(), ArmModel::puma560()] {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut dp = ArmData::new(&model);
            let mut dm = ArmData::new(&model);
            let mut rng = Rng(7);
            for _ in 0..20 {
                let q = rng.vec(n, -3.0, 3.0);
                forward_kinematics(&model, &mut d, &q);
                jacobian(&model, &mut d);
                let h = 1e-6;
                for j in 0..n {
                    let mut qp = q.clone();
                    let mut qm = q.clone();
                    qp[j] += h;
                    qm[j] -= h;
                    forward_kinematics(&model, &mut dp, &qp);
                    forward_kinematics(&model, &mut dm, &qm);
                    let v = (dp.tool().pos - dm.tool().pos) / (2.0 * h);
                    // omega from the relative rotation R(q+h) R(q-h)^T.
                    let w = rotation_vector(&(dp.tool().rot * dm.tool().rot.transpose())) / (2.0 * h);
                    for k in 0..3 {
                        assert!((d.jacobian[(k, j)] - v[k]).abs() < 1e-8, "lin {k},{j}");
                        assert!((d.jacobian[(k + 3, j)] - w[k]).abs() < 1e-8, "ang {k},{j}");
                    }
                }
            }
        }
    }

    /// The DH factors change a motion's and a force's frame as the joint's pose does
    /// (twisted and untwisted joints, offsets a and d zero or not, both presets).
    #[test]
    fn dh_steps_transform_as_the_joint_poses() {
        let mut rng = Rng(29);
        for model in [ArmModel::paper(), ArmModel::puma560()] {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            for _ in 0..10 {
                let q = rng.vec(n, -3.0, 3.0);
                forward_kinematics(&model, &mut d, &q);
                for i in 0..n {
                    // The joint's pose as the product of its four DH matrices.
                    let j = &model.joints[i];
                    let t = nalgebra::Matrix4::new_rotation(Vec3::z() * (q[i] + j.offset))
                        * nalgebra::Matrix4::new_translation(&Vec3::new(j.a, 0.0, j.d))
                        * nalgebra::Matrix4::new_rotation(Vec3::x() * j.alpha);
                    let pose = &Pose::new(t.fixed_view::<3, 3>(0, 0).into_owned(), t.fixed_view::<3, 1>(0, 3).into_owned());
                    let step = &d.joint_dh[i];
                    let p = d.joint_pose(i);
                    assert!((p.rot - pose.rot).norm() < 1e-14 && (p.pos - pose.pos).norm() < 1e-14, "{} joint {i}: pose", model.name);
                    let v = rng.vec(6, -2.0, 2.0);
                    let m = Motion::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]));
                    let f = Force::new(Vec3::new(v[3], v[5], v[1]), Vec3::new(v[0], v[4], v[2]));
                    let e1 = (step.motion_to_child(&m) - m.to_child(pose)).to_vector().norm();
                    let e2 = (step.force_to_parent(&f).to_vector() - f.to_parent(pose).to_vector()).norm();
                    assert!(e1 < 1e-14 && e2 < 1e-14, "{} joint {i}: motion off by {e1:.1e}, force by {e2:.1e}", model.name);
                    // An inertia moved to the parent gives the wrench `X^T I X v`: the
                    // child's wrench at the child's motion, moved back (by the pose, not
                    // the factors). A composite-like inertia, centre of mass off every axis.
                    let c = rng.vec(3, -0.3, 0.3);
                    let body = SpatialInertia::from_com(
                        1.0 + c[0].abs(),
                        &Vec3::new(c[0], c[1], c[2]),
                        &Mat3::new(0.3, 0.02, -0.01, 0.02, 0.25, 0.03, -0.01, 0.03, 0.2),
                    );
                    let moved = step.inertia_to_parent(&body);
                    let via_child = body.mul(&m.to_child(pose)).to_parent(pose);
                    let e3 = (moved.mul(&m) - via_child).to_vector().norm();
                    let sym = (moved.i_o - moved.i_o.transpose()).norm();
                    assert!(e3 < 1e-13 && sym == 0.0 && moved.mass == body.mass, "{} joint {i}: inertia off by {e3:.1e}", model.name);
                }
            }
        }
    }

    /// Case k of the DH-factor tests: a random angle, and the twist, `a` and `d` each
    /// exactly 0 in half of the cases (alternating so that every combination occurs);
    /// returns the step and `[theta, alpha, a, d]`.
    fn random_step(rng: &mut Rng, k: usize) -> (DhStep, [f64; 4]) {
        let (theta, alpha) = (rng.vec(1, -3.0, 3.0)[0], if k % 2 == 0 { 0.0 } else { rng.vec(1, -3.0, 3.0)[0] });
        let a = if k % 4 < 2 { 0.0 } else { rng.vec(1, -0.5, 0.5)[0] };
        let d = if k % 8 < 4 { 0.0 } else { rng.vec(1, -0.5, 0.5)[0] };
        (DhStep::new(theta.cos(), theta.sin(), alpha.cos(), alpha.sin(), a, d), [theta, alpha, a, d])
    }

    /// The base joint's shortcuts against the whole transforms they are parts of, at
    /// random angles and twists (half of them zero, which takes the untwisted branch),
    /// with and without the offsets.
    #[test]
    fn dh_base_joint_shortcuts_are_parts_of_the_whole_transforms() {
        let mut rng = Rng(43);
        for k in 0..64 {
            let (step, [_, alpha, _, _]) = random_step(&mut rng, k);
            assert_eq!(step.twisted, alpha != 0.0);
            let x = rng.vec(9, -1.0, 1.0);
            let f = Force::new(Vec3::new(x[0], x[1], x[2]), Vec3::new(x[3], x[4], x[5]));
            let full = f.to_parent(&step.pose());
            assert!((step.moment_z_in_parent(&f) - full.ang.z).abs() < 1e-14, "moment z, case {k}");
            let body = SpatialInertia::from_com(
                0.5 + x[6].abs(),
                &Vec3::new(x[6], x[7], x[8]),
                &Mat3::new(0.3, 0.02, -0.01, 0.02, 0.25, 0.03, -0.01, 0.03, 0.2),
            );
            let zz = crate::dynamics::inertia_to_parent(&body, &step.pose()).i_o[(2, 2)];
            assert!((step.inertia_zz_in_parent(&body) - zz).abs() < 1e-14, "inertia zz, case {k}");
        }
    }

    /// The inertia transform by DH factors at twists other than the presets' (0 and
    /// +-pi/2, where `cos alpha sin alpha` is 0 or 6e-17 and hides half of the rotation
    /// about x), with `a`, `d` and `alpha` each exactly 0 or not: against the general
    /// transform by the step's pose.
    #[test]
    fn dh_inertia_transform_at_any_twist() {
        let mut rng = Rng(41);
        for k in 0..64 {
            let (step, [theta, alpha, a, d]) = random_step(&mut rng, k);
            let c = rng.vec(3, -0.3, 0.3);
            let body = SpatialInertia::from_com(
                0.5 + c[0].abs(),
                &Vec3::new(c[0], c[1], c[2]),
                &Mat3::new(0.3, 0.02, -0.01, 0.02, 0.25, 0.03, -0.01, 0.03, 0.2),
            );
            let general = crate::dynamics::inertia_to_parent(&body, &step.pose());
            let by_factors = step.inertia_to_parent(&body);
            let e = by_factors.to_parameters().iter().zip(general.to_parameters()).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
            assert!(e < 1e-14, "theta {theta}, alpha {alpha}, a {a}, d {d}: off by {e:.1e}");
        }
    }

    #[test]
    fn jacobian_dot_matches_central_differences_of_the_jacobian() {
        for model in [ArmModel::paper(), ArmModel::puma560()] {
            let n = model.dof();
            let mut d = ArmData::new(&model);
            let mut dp = ArmData::new(&model);
            let mut dm = ArmData::new(&model);
            let mut rng = Rng(11);
            for _ in 0..20 {
                let q = rng.vec(n, -3.0, 3.0);
                let qd = rng.vec(n, -2.0, 2.0);
                forward_kinematics(&model, &mut d, &q);
                jacobian(&model, &mut d);
                jacobian_dot(&model, &mut d, &qd);
                let h = 1e-6;
                let qp: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a + h * b).collect();
                let qm: Vec<f64> = q.iter().zip(&qd).map(|(a, b)| a - h * b).collect();
                forward_kinematics(&model, &mut dp, &qp);
                jacobian(&model, &mut dp);
                forward_kinematics(&model, &mut dm, &qm);
                jacobian(&model, &mut dm);
                let jd = (&dp.jacobian - &dm.jacobian) / (2.0 * h);
                assert!((&jd - &d.jacobian_dot).abs().max() < 1e-7);
                // The O(n) bias recursion equals Jdot qd.
                let mut dq = d.clone();
                let b2 = bias_acceleration(&model, &mut dq, &qd);
                let jdqd = jacobian_dot_qd(&d, &qd);
                assert!((b2 - jdqd).to_vector().norm() < 1e-12, "bias recursion differs from Jdot qd");
                // Jdot u for another vector by the one-pass sums, against the
                // differenced Jacobian times u.
                let u = rng.vec(n, -1.5, 1.5);
                let mut du = d.clone();
                let got = jacobian_dot_times(&model, &mut du, &qd, &u);
                let by_matrix = jacobian_dot_qd(&d, &u);
                let by_differences = &jd * nalgebra::DVector::from_column_slice(&u);
                assert!((got - by_matrix).to_vector().norm() < 1e-12, "Jdot u differs from the matrix's");
                assert!((got.to_vector() - by_differences).norm() < 1e-6, "Jdot u differs from central differences");
                // The tool twist of the recursion equals J qd.
                let tw = tool_twist(&d, &qd);
                assert!((tw - d.frame_twist[n]).to_vector().norm() < 1e-12);
            }
        }
    }
}
