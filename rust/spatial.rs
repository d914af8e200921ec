//! Spatial algebra in one ordering, `[linear; angular]`, everywhere.
//!
//! A [`Motion`] (twist) holds the velocity of the point at the frame origin and the
//! angular velocity; a [`Force`] (wrench) holds the force and the moment about the frame
//! origin. Both are expressed in whatever frame the caller says; the transforms below
//! move them between a parent frame and a child frame whose [`Pose`] in the parent is
//! known. Rotations use `R = Rz(yaw) Ry(pitch) Rx(roll)`.

use nalgebra::{Matrix3, Matrix4, Matrix6, Vector3, Vector6};

use crate::pair::Lane;

pub type Vec3 = Vector3<f64>;
pub type Mat3 = Matrix3<f64>;

/// Standard gravity, m/s^2, along -z of the world (DESIGN.md §2).
pub const GRAVITY: f64 = 9.81;

/// Skew-symmetric cross-product matrix: `skew(a) b == a x b`.
#[inline]
pub fn skew(a: &Vec3) -> Mat3 {
    Mat3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rigid transform: the rotation and origin of a child frame in its parent frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub rot: Mat3,
    pub pos: Vec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::identity()
    }
}

impl Pose {
    pub fn identity() -> Self {
        Pose {
            rot: Mat3::identity(),
            pos: Vec3::zeros(),
        }
    }

    pub fn new(rot: Mat3, pos: Vec3) -> Self {
        Pose { rot, pos }
    }

    /// `self * other`: the pose of a grandchild frame in the grandparent.
    #[inline]
    pub fn compose(&self, other: &Pose) -> Pose {
        Pose {
            rot: self.rot * other.rot,
            pos: self.pos + self.rot * other.pos,
        }
    }

    #[inline]
    pub fn inverse(&self) -> Pose {
        let rt = self.rot.transpose();
        Pose {
            rot: rt,
            pos: -(rt * self.pos),
        }
    }

    #[inline]
    pub fn transform_point(&self, p: &Vec3) -> Vec3 {
        self.pos + self.rot * p
    }

    pub fn to_matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0).copy_from(&self.rot);
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.pos);
        m
    }

    /// Reads a homogeneous transform, checking it is one: finite, bottom row
    /// `[0 0 0 1]`, rotation orthonormal with determinant +1 (to `tol`).
    pub fn from_matrix(what: &'static str, m: &Matrix4<f64>, tol: f64) -> crate::Result<Pose> {
        crate::error::check_finite(what, m.as_slice())?;
        let bottom = [m[(3, 0)], m[(3, 1)], m[(3, 2)], m[(3, 3)] - 1.0];
        if bottom.iter().any(|v| v.abs() > tol) {
            return Err(crate::Error::InvalidArgument {
                what,
                reason: "the bottom row of a homogeneous transform must be [0, 0, 0, 1]".into(),
            });
        }
        let rot: Mat3 = m.fixed_view::<3, 3>(0, 0).into_owned();
        let ortho = (rot.transpose() * rot - Mat3::identity()).abs().max();
        if ortho > tol || rot.determinant() < 0.0 {
            return Err(crate::Error::InvalidArgument {
                what,
                reason: format!(
                    "the rotation block is not a proper rotation (|R^T R - I| = {ortho:.3e}, det = {:.6})",
                    rot.determinant()
                ),
            });
        }
        Ok(Pose {
            rot,
            pos: m.fixed_view::<3, 1>(0, 3).into_owned(),
        })
    }
}

/// Twist `[linear; angular]`: velocity of the frame origin and angular velocity. Of
/// `f64` everywhere but in the link-frame recursions, which also run on
/// [`crate::pair::Pair`]s (two arms at once).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion<T: nalgebra::Scalar = f64> {
    pub lin: Vector3<T>,
    pub ang: Vector3<T>,
}

/// Wrench `[force; moment about the frame origin]` (of `f64` or, like [`Motion`], of
/// pairs).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Force<T: nalgebra::Scalar = f64> {
    pub lin: Vector3<T>,
    pub ang: Vector3<T>,
}

impl<T: Lane> Motion<T> {
    #[inline]
    pub fn new(lin: Vector3<T>, ang: Vector3<T>) -> Self {
        Motion { lin, ang }
    }

    /// The zero twist.
    #[inline]
    pub fn zero() -> Self {
        Motion { lin: Vector3::zeros(), ang: Vector3::zeros() }
    }

    /// `self + [0; 0, 0, x]`: a revolute joint's motion about its own z axis at rate `x`
    /// added (the recursions' `v + s qd` in the joint's frame), without the five zero sums.
    #[inline]
    pub fn plus_joint(&self, x: T) -> Motion<T> {
        Motion {
            lin: self.lin,
            ang: Vector3::new(self.ang.x, self.ang.y, self.ang.z + x),
        }
    }

    /// `self x [0; 0, 0, x]` ([`Motion::cross`] with a z-axis joint's motion at rate `x`):
    /// four products instead of eighteen (floating-point products by zero are not folded).
    #[inline]
    pub fn cross_joint(&self, x: T) -> Motion<T> {
        Motion {
            lin: Vector3::new(self.lin.y * x, -(self.lin.x * x), T::zero()),
            ang: Vector3::new(self.ang.y * x, -(self.ang.x * x), T::zero()),
        }
    }

    /// Motion cross product `self x m` (Featherstone's `crm`).
    #[inline]
    pub fn cross(&self, m: &Motion<T>) -> Motion<T> {
        Motion {
            lin: self.ang.cross(&m.lin) + self.lin.cross(&m.ang),
            ang: self.ang.cross(&m.ang),
        }
    }

    /// Force cross product `self x* f` (Featherstone's `crf`).
    #[inline]
    pub fn cross_force(&self, f: &Force<T>) -> Force<T> {
        Force {
            lin: self.ang.cross(&f.lin),
            ang: self.ang.cross(&f.ang) + self.lin.cross(&f.lin),
        }
    }
}

impl Motion {
    pub const ZERO: Motion = Motion {
        lin: Vec3::new(0.0, 0.0, 0.0),
        ang: Vec3::new(0.0, 0.0, 0.0),
    };

    /// Power `m . f`.
    #[inline]
    pub fn dot(&self, f: &Force) -> f64 {
        self.lin.dot(&f.lin) + self.ang.dot(&f.ang)
    }

    /// This motion, given in a parent frame, expressed in the child frame at `pose`.
    #[inline]
    pub fn to_child(&self, pose: &Pose) -> Motion {
        let rt = pose.rot.transpose();
        Motion {
            lin: rt * (self.lin + self.ang.cross(&pose.pos)),
            ang: rt * self.ang,
        }
    }

    /// This motion, given in the child frame at `pose`, expressed in the parent frame.
    #[inline]
    pub fn to_parent(&self, pose: &Pose) -> Motion {
        let ang = pose.rot * self.ang;
        Motion {
            lin: pose.rot * self.lin - ang.cross(&pose.pos),
            ang,
        }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }

    pub fn from_slice(s: &[f64]) -> Motion {
        Motion {
            lin: Vec3::new(s[0], s[1], s[2]),
            ang: Vec3::new(s[3], s[4], s[5]),
        }
    }
}

impl<T: Lane> std::ops::Add for Motion<T> {
    type Output = Motion<T>;
    #[inline]
    fn add(self, o: Motion<T>) -> Motion<T> {
        Motion {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl<T: Lane> std::ops::Sub for Motion<T> {
    type Output = Motion<T>;
    #[inline]
    fn sub(self, o: Motion<T>) -> Motion<T> {
        Motion {
            lin: self.lin - o.lin,
            ang: self.ang - o.ang,
        }
    }
}

impl<T: Lane> std::ops::Mul<T> for Motion<T> {
    type Output = Motion<T>;
    #[inline]
    fn mul(self, s: T) -> Motion<T> {
        Motion {
            lin: self.lin * s,
            ang: self.ang * s,
        }
    }
}

impl<T: Lane> Force<T> {
    #[inline]
    pub fn new(lin: Vector3<T>, ang: Vector3<T>) -> Self {
        Force { lin, ang }
    }

    /// The zero wrench.
    #[inline]
    pub fn zero() -> Self {
        Force { lin: Vector3::zeros(), ang: Vector3::zeros() }
    }
}

impl Force {
    pub const ZERO: Force = Force {
        lin: Vec3::new(0.0, 0.0, 0.0),
        ang: Vec3::new(0.0, 0.0, 0.0),
    };

    /// This wrench, given in the child frame at `pose`, expressed in the parent frame
    /// (moment taken about the parent origin).
    #[inline]
    pub fn to_parent(&self, pose: &Pose) -> Force {
        let lin = pose.rot * self.lin;
        Force {
            lin,
            ang: pose.rot * self.ang + pose.pos.cross(&lin),
        }
    }

    /// This wrench, given in a parent frame, expressed in the child frame at `pose`.
    #[inline]
    pub fn to_child(&self, pose: &Pose) -> Force {
        let rt = pose.rot.transpose();
        Force {
            lin: rt * self.lin,
            ang: rt * (self.ang - pose.pos.cross(&self.lin)),
        }
    }

    pub fn to_vector(&self) -> Vector6<f64> {
        Vector6::new(
            self.lin.x, self.lin.y, self.lin.z, self.ang.x, self.ang.y, self.ang.z,
        )
    }

    pub fn from_slice(s: &[f64]) -> Force {
        Force {
            lin: Vec3::new(s[0], s[1], s[2]),
            ang: Vec3::new(s[3], s[4], s[5]),
        }
    }
}

impl<T: Lane> std::ops::Add for Force<T> {
    type Output = Force<T>;
    #[inline]
    fn add(self, o: Force<T>) -> Force<T> {
        Force {
            lin: self.lin + o.lin,
            ang: self.ang + o.ang,
        }
    }
}

impl<T: Lane> std::ops::Sub for Force<T> {
    type Output = Force<T>;
    #[inline]
    fn sub(self, o: Force<T>) -> Force<T> {
        Force {
            lin: self.lin - o.lin,
            ang: self.ang - o.ang,
        }
    }
}

impl<T: Lane> std::ops::AddAssign for Force<T> {
    #[inline]
    fn add_assign(&mut self, o: Force<T>) {
        self.lin += o.lin;
        self.ang += o.ang;
    }
}

impl<T: Lane> std::ops::Mul<T> for Force<T> {
    type Output = Force<T>;
    #[inline]
    fn mul(self, s: T) -> Force<T> {
        Force {
            lin: self.lin * s,
            ang: self.ang * s,
        }
    }
}

/// Spatial inertia of a rigid body about a frame origin, in that frame:
/// mass `m`, first moment `h = m c` and rotational inertia `i_o` about the origin.
/// These are the ten standard inertial parameters, DESIGN.md §3.10. Of `f64`, or of
/// pairs in the link-frame recursions (like [`Motion`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SpatialInertia<T: nalgebra::Scalar = f64> {
    pub mass: T,
    pub h: Vector3<T>,
    pub i_o: Matrix3<T>,
}

impl<T: Lane> SpatialInertia<T> {
    /// The inertia of two bodies rigidly joined, both given about the same frame.
    #[inline]
    pub fn plus(&self, other: &SpatialInertia<T>) -> SpatialInertia<T> {
        SpatialInertia {
            mass: self.mass + other.mass,
            h: self.h + other.h,
            i_o: self.i_o + other.i_o,
        }
    }

    /// Momentum `I v`.
    #[inline]
    pub fn mul(&self, v: &Motion<T>) -> Force<T> {
        Force {
            lin: v.lin * self.mass - self.h.cross(&v.ang),
            ang: self.h.cross(&v.lin) + self.i_o * v.ang,
        }
    }

    /// The zero inertia (no body).
    #[inline]
    pub fn zero() -> Self {
        SpatialInertia { mass: T::zero(), h: Vector3::zeros(), i_o: Matrix3::zeros() }
    }
}

impl SpatialInertia {
    /// From mass, centre of mass `com` and inertia `i_c` about the centre of mass
    /// (parallel-axis theorem: `I_O = I_C - m [c]x^2`).
    pub fn from_com(mass: f64, com: &Vec3, i_c: &Mat3) -> Self {
        let s = skew(com);
        SpatialInertia {
            mass,
            h: com * mass,
            i_o: i_c - s * s * mass,
        }
    }

    /// `[m, mcx, mcy, mcz, Ixx, Ixy, Ixz, Iyy, Iyz, Izz]`, inertia about the origin.
    pub fn to_parameters(&self) -> [f64; 10] {
        let i = &self.i_o;
        [
            self.mass, self.h.x, self.h.y, self.h.z, i[(0, 0)], i[(0, 1)], i[(0, 2)], i[(1, 1)],
            i[(1, 2)], i[(2, 2)],
        ]
    }

    pub fn from_parameters(p: &[f64]) -> Self {
        SpatialInertia {
            mass: p[0],
            h: Vec3::new(p[1], p[2], p[3]),
            i_o: Mat3::new(p[4], p[5], p[6], p[5], p[7], p[8], p[6], p[8], p[9]),
        }
    }

    /// Kinetic energy `1/2 v^T I v`.
    #[inline]
    pub fn kinetic_energy(&self, v: &Motion) -> f64 {
        0.5 * v.dot(&self.mul(v))
    }

    /// The 6x6 matrix in `[linear; angular]` ordering.
    pub fn to_matrix(&self) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&(Mat3::identity() * self.mass));
        let hs = skew(&self.h);
        m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-hs));
        m.fixed_view_mut::<3, 3>(3, 0).copy_from(&hs);
        m.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.i_o);
        m
    }
}

/// The Coriolis-factorisation wrench of one body for which `Mdot - 2C` is skew
/// (Echeandia & Wensing 2021, eq. for `B(I, v)`):
/// `B(v) w = 1/2 [ v x* (I w) - I (v x w) + w x* (I v) ]`.
/// With `w = v` this is `v x* I v`, the usual bias wrench.
#[inline]
pub fn coriolis_wrench(inertia: &SpatialInertia, v: &Motion, w: &Motion) -> Force {
    let iw = inertia.mul(w);
    let ivw = inertia.mul(&v.cross(w));
    let iv = inertia.mul(v);
    (v.cross_force(&iw) - ivw + w.cross_force(&iv)) * 0.5
}

/// The 6x10 map `K(m)` with `I m = K(m) rho`, `rho = [m, h, Ixx Ixy Ixz Iyy Iyz Izz]`
/// ([`SpatialInertia::mul`] is linear in `(m, h, I_O)`), as ten wrench columns.
#[inline(always)]
pub fn inertia_map(m: &Motion) -> [Force; 10] {
    let (l, w) = (&m.lin, &m.ang);
    let z = Vec3::zeros();
    [
        Force::new(*l, z),
        // -h x w = w x h: the columns of [w]x (lin); h x l = -[l]x h (ang).
        Force::new(Vec3::new(0.0, w.z, -w.y), Vec3::new(0.0, -l.z, l.y)),
        Force::new(Vec3::new(-w.z, 0.0, w.x), Vec3::new(l.z, 0.0, -l.x)),
        Force::new(Vec3::new(w.y, -w.x, 0.0), Vec3::new(-l.y, l.x, 0.0)),
        Force::new(z, Vec3::new(w.x, 0.0, 0.0)),
        Force::new(z, Vec3::new(w.y, w.x, 0.0)),
        Force::new(z, Vec3::new(w.z, 0.0, w.x)),
        Force::new(z, Vec3::new(0.0, w.y, 0.0)),
        Force::new(z, Vec3::new(0.0, w.z, w.y)),
        Force::new(z, Vec3::new(0.0, 0.0, w.z)),
    ]
}

/// The body wrench `I a + B(v) w` of [`coriolis_wrench`] as ten wrench columns, linear in
/// the ten parameters `rho` of `I`: `Phi = K(a - 1/2 v x w) + 1/2 (v x* K(w) + w x* K(v))`,
/// so that `sum_k Phi_k rho_k = I a + B(v) w`. The regressor of one rigid body.
#[inline(always)]
pub fn body_regressor(v: &Motion, w: &Motion, a: &Motion) -> [Force; 10] {
    let mut cols = inertia_map(&(*a - v.cross(w) * 0.5));
    let kw = inertia_map(w);
    let kv = inertia_map(v);
    for k in 0..10 {
        cols[k] += (v.cross_force(&kw[k]) + w.cross_force(&kv[k])) * 0.5;
    }
    cols
}

/// Rotation `Rz(yaw) Ry(pitch) Rx(roll)`.
pub fn rot_from_rpy(rpy: &Vec3) -> Mat3 {
    rot_from_sin_cos(crate::trig::sin_cos(rpy.x), crate::trig::sin_cos(rpy.y), crate::trig::sin_cos(rpy.z))
}

/// The sines and cosines of roll, pitch and yaw: one evaluation of the trigonometry for
/// [`rot_from_rpy`], [`rpy_rate_matrix`] and [`rpy_rate_matrix_dot`] at the same angles
/// (the same operations, so the same bits). All of them take [`crate::trig::sin_cos`]
/// (an object's angles are sampled with every control step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RpyTrig {
    roll: (f64, f64),
    pitch: (f64, f64),
    yaw: (f64, f64),
}

impl RpyTrig {
    /// `cos pitch`.
    #[inline]
    pub fn cos_pitch(&self) -> f64 {
        self.pitch.1
    }

    pub fn new(rpy: &Vec3) -> RpyTrig {
        RpyTrig {
            roll: crate::trig::sin_cos(rpy.x),
            pitch: crate::trig::sin_cos(rpy.y),
            yaw: crate::trig::sin_cos(rpy.z),
        }
    }

    pub fn rot(&self) -> Mat3 {
        rot_from_sin_cos(self.roll, self.pitch, self.yaw)
    }

    pub fn rate(&self) -> Mat3 {
        rate_from_sin_cos(self.pitch, self.yaw)
    }

    pub fn rate_dot(&self, rpy_dot: &Vec3) -> Mat3 {
        rate_dot_from_sin_cos(self.pitch, self.yaw, rpy_dot)
    }
}

#[inline]
fn rot_from_sin_cos((sr, cr): (f64, f64), (sp, cp): (f64, f64), (sy, cy): (f64, f64)) -> Mat3 {
    Mat3::new(
        cy * cp,
        cy * sp * sr - sy * cr,
        cy * sp * cr + sy * sr,
        sy * cp,
        sy * sp * sr + cy * cr,
        sy * sp * cr - cy * sr,
        -sp,
        cp * sr,
        cp * cr,
    )
}

/// Roll, pitch, yaw of a rotation, pitch in `[-pi/2, pi/2]`. Pitch by `atan2` of `-r20`
/// over the norm of the column's first two entries (`cos pitch`): `asin(-r20)` loses
/// half the digits near pitch = +-pi/2, where its derivative grows without bound.
pub fn rpy_from_rot(r: &Mat3) -> Vec3 {
    // (Entries of a rotation are at most 1: no hypot needed against overflow.)
    let pitch = (-r[(2, 0)]).atan2((r[(0, 0)] * r[(0, 0)] + r[(1, 0)] * r[(1, 0)]).sqrt());
    let roll = r[(2, 1)].atan2(r[(2, 2)]);
    let yaw = r[(1, 0)].atan2(r[(0, 0)]);
    Vec3::new(roll, pitch, yaw)
}

/// `E(rpy)` with `omega = E(rpy) rpy_dot` (world-frame angular velocity), DESIGN.md §2.
pub fn rpy_rate_matrix(rpy: &Vec3) -> Mat3 {
    rate_from_sin_cos(crate::trig::sin_cos(rpy.y), crate::trig::sin_cos(rpy.z))
}

#[inline]
fn rate_from_sin_cos((sp, cp): (f64, f64), (sy, cy): (f64, f64)) -> Mat3 {
    Mat3::new(cy * cp, -sy, 0.0, sy * cp, cy, 0.0, -sp, 0.0, 1.0)
}

/// `|cos pitch|` below which roll-pitch-yaw rates are refused (gimbal lock): `E^-1`
/// grows as `1/|cos pitch|`, so at this bound the rates still keep about 10 of their 16
/// digits, and nearer they become roundoff (at `pitch = pi/2` in floating point,
/// `cos pitch` is 6e-17, not 0, and an exact-zero test never fires).
pub const RPY_MIN_COS_PITCH: f64 = 1e-6;

/// Whether roll-pitch-yaw rates are defined at `pitch` (with its cosine `cos_pitch`):
/// a [`crate::error::Error::Singular`] naming `during` within [`RPY_MIN_COS_PITCH`] of
/// gimbal lock, or for a NaN pitch.
#[inline]
pub fn check_rpy_rates(pitch: f64, cos_pitch: f64, during: &'static str) -> crate::error::Result<()> {
    if cos_pitch.abs() >= RPY_MIN_COS_PITCH {
        return Ok(());
    }
    Err(crate::error::Error::Singular {
        during,
        detail: format!(
            "roll-pitch-yaw rates are undefined at pitch = +-pi/2 (pitch = {}, |cos pitch| = {} < {RPY_MIN_COS_PITCH:e})",
            crate::error::Num(pitch),
            crate::error::Num(cos_pitch.abs())
        ),
    })
}

/// `E(rpy)^-1` (`rpy_dot = E^-1 omega`), or a [`crate::error::Error::Singular`] naming
/// `during` within [`RPY_MIN_COS_PITCH`] of gimbal lock.
pub fn rpy_rate_matrix_inverse(rpy: &Vec3, during: &'static str) -> crate::error::Result<Mat3> {
    let (sp, cp) = crate::trig::sin_cos(rpy.y);
    check_rpy_rates(rpy.y, cp, during)?;
    let (sy, cy) = crate::trig::sin_cos(rpy.z);
    // The closed form of the inverse of `rate_from_sin_cos`.
    let (tp, ic) = (sp / cp, 1.0 / cp);
    Ok(Mat3::new(cy * ic, sy * ic, 0.0, -sy, cy, 0.0, cy * tp, sy * tp, 1.0))
}

/// `d/dt E(rpy)` along `rpy_dot`.
pub fn rpy_rate_matrix_dot(rpy: &Vec3, rpy_dot: &Vec3) -> Mat3 {
    rate_dot_from_sin_cos(crate::trig::sin_cos(rpy.y), crate::trig::sin_cos(rpy.z), rpy_dot)
}

#[inline]
fn rate_dot_from_sin_cos((sp, cp): (f64, f64), (sy, cy): (f64, f64), rpy_dot: &Vec3) -> Mat3 {
    let (pd, yd) = (rpy_dot.y, rpy_dot.z);
    Mat3::new(
        -sy * yd * cp - cy * sp * pd,
        -cy * yd,
        0.0,
        cy * yd * cp - sy * sp * pd,
        -sy * yd,
        0.0,
        -cp * pd,
        0.0,
        0.0,
    )
}

/// Rotation vector (axis times angle) of `r`, accurate for small angles (where the
/// trace-based `acos` loses half the digits) and robust near pi.
pub fn rotation_vector(r: &Mat3) -> Vec3 {
    let w = Vec3::new(
        r[(2, 1)] - r[(1, 2)],
        r[(0, 2)] - r[(2, 0)],
        r[(1, 0)] - r[(0, 1)],
    ) * 0.5;
    let s = w.norm();
    let c = 0.5 * (r.trace() - 1.0);
    // Below 1e-8 with c > 1/2, theta < 2e-8 and the factor 1 + theta^2/6 below rounds to
    // 1 exactly: the result is w, without the arc tangent (the grasp residual's check of a
    // pose on the manifold, at every control sample).
    if s < 1e-8 && c > 0.5 {
        return w;
    }
    let theta = s.atan2(c);
    if c > -0.99 {
        // theta / sin(theta) is smooth here; its series covers s -> 0.
        let k = if s < 1e-8 { 1.0 + theta * theta / 6.0 } else { theta / s };
        return w * k;
    }
    // Near pi: the axis from the symmetric part (R + R^T)/2 = c I + (1 - c) a a^T.
    let b = (r + r.transpose()) * 0.5 - Mat3::identity() * c;
    let mut k = 0;
    for i in 1..3 {
        if b[(i, i)] > b[(k, k)] {
            k = i;
        }
    }
    let mut axis: Vec3 = b.column(k).into_owned();
    axis /= axis.norm();
    if axis.dot(&w) < 0.0 {
        axis = -axis;
    }
    axis * theta
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The joint-motion shortcuts equal the general sum and cross product with
    /// `[0; 0, 0, x]` to the last bit (values; a zero's sign may differ).
    #[test]
    fn joint_motion_shortcuts_equal_the_general_operations() {
        let m = Motion::new(Vec3::new(0.3, -1.7, 2.2), Vec3::new(-0.8, 0.45, 1.3));
        for x in [0.0, 1.0, -2.75, 1e-9, 3.1e7] {
            let s = Motion::new(Vec3::zeros(), Vec3::new(0.0, 0.0, x));
            assert_eq!((m + s).to_vector(), m.plus_joint(x).to_vector());
            assert_eq!(m.cross(&s).to_vector(), m.cross_joint(x).to_vector());
        }
    }

    /// `rotation_vector` inverts Rodrigues' formula `R = I + sin(t) [a] + (1 - cos(t)) [a]^2`
    /// from 1e-12 rad (where it returns the skew part of R without the arc tangent) through
    /// the series, the general branch and the branch near pi; and `RpyTrig` gives
    /// `rot_from_rpy`, `rpy_rate_matrix` and `rpy_rate_matrix_dot` to the last bit.
    #[test]
    fn rotation_vector_inverts_rodrigues_at_every_angle() {
        let axes = [Vec3::new(0.3, -0.5, 0.8), Vec3::new(-1.0, 0.2, 0.1), Vec3::new(0.0, 0.0, 1.0)];
        for a in axes.map(|a| a.normalize()) {
            for t in [1e-12_f64, 3e-9, 9.9e-9, 2e-8, 1e-5, 0.3, 2.0, 3.0, 3.14] {
                let k = skew(&a);
                let r = Mat3::identity() + k * t.sin() + k * k * (1.0 - t.cos());
                let v = rotation_vector(&r);
                // R's entries carry rounding of 1e-16; near pi the axis of the symmetric part.
                let tol = if t > 3.0 { 1e-7 } else { 1e-15 * (1.0 + t) };
                assert!((v - a * t).norm() < tol, "angle {t}: {v:?} for {:?}", a * t);
            }
        }
        let (rpy, rpy_dot) = (Vec3::new(0.3, -0.4, 1.1), Vec3::new(-0.2, 0.7, 0.5));
        let trig = RpyTrig::new(&rpy);
        assert_eq!((trig.rot(), trig.rate()), (rot_from_rpy(&rpy), rpy_rate_matrix(&rpy)));
        assert_eq!(trig.rate_dot(&rpy_dot), rpy_rate_matrix_dot(&rpy, &rpy_dot));
    }

    #[test]
    fn rpy_round_trip_and_rate_matrix_matches_finite_differences() {
        let rpy = Vec3::new(0.3, -0.4, 1.1);
        let back = rpy_from_rot(&rot_from_rpy(&rpy));
        assert!((back - rpy).norm() < 1e-14);
        // omega from R_dot R^T, with R_dot by central differences.
        let rd = Vec3::new(0.7, -0.2, 0.5);
        let h = 1e-6;
        let rdot = (rot_from_rpy(&(rpy + rd * h)) - rot_from_rpy(&(rpy - rd * h))) / (2.0 * h);
        let w = rdot * rot_from_rpy(&rpy).transpose();
        let omega = Vec3::new(w[(2, 1)], w[(0, 2)], w[(1, 0)]);
        assert!((omega - rpy_rate_matrix(&rpy) * rd).norm() < 1e-9);
        let edot = (rpy_rate_matrix(&(rpy + rd * h)) - rpy_rate_matrix(&(rpy - rd * h))) / (2.0 * h);
        assert!((edot - rpy_rate_matrix_dot(&rpy, &rd)).norm() < 1e-9);
    }

    #[test]
    fn transforms_preserve_power_and_invert() {
        let pose = Pose::new(rot_from_rpy(&Vec3::new(0.2, 0.5, -0.9)), Vec3::new(0.1, -0.3, 0.7));
        let m = Motion::new(Vec3::new(1.0, 2.0, -1.0), Vec3::new(0.3, -0.2, 0.9));
        let f = Force::new(Vec3::new(-0.5, 0.1, 2.0), Vec3::new(0.4, 0.8, -0.6));
        let mc = m.to_child(&pose);
        let fc = f.to_child(&pose);
        assert!((m.dot(&f) - mc.dot(&fc)).abs() < 1e-12);
        assert!((mc.to_parent(&pose) - m).to_vector().norm() < 1e-12);
        assert!((fc.to_parent(&pose) - f).to_vector().norm() < 1e-12);
    }

    #[test]
    fn body_regressor_times_parameters_is_the_body_wrench() {
        let inertia = SpatialInertia::from_com(
            0.7,
            &Vec3::new(-0.2, 0.1, 0.05),
            &Mat3::new(0.2, 0.02, -0.01, 0.02, 0.3, 0.03, -0.01, 0.03, 0.25),
        );
        let v = Motion::new(Vec3::new(0.4, -0.1, 0.3), Vec3::new(1.0, 0.5, -0.7));
        let w = Motion::new(Vec3::new(-0.2, 0.6, 0.1), Vec3::new(0.3, -0.8, 0.2));
        let a = Motion::new(Vec3::new(0.1, 0.9, -9.8), Vec3::new(-0.4, 0.2, 0.6));
        let cols = body_regressor(&v, &w, &a);
        let rho = inertia.to_parameters();
        let mut sum = Force::ZERO;
        for k in 0..10 {
            sum += cols[k] * rho[k];
        }
        let want = inertia.mul(&a) + coriolis_wrench(&inertia, &v, &w);
        assert!((sum - want).to_vector().norm() < 1e-12);
    }

    #[test]
    fn coriolis_wrench_is_skew_in_w_after_adding_the_inertia_rate() {
        // d/dt I (world frame) = v x* I - I v x; Idot - 2B must be skew in w.
        let inertia = SpatialInertia::from_com(
            1.3,
            &Vec3::new(0.1, -0.05, 0.2),
            &Mat3::new(0.3, 0.01, 0.02, 0.01, 0.2, -0.03, 0.02, -0.03, 0.25),
        );
        let v = Motion::new(Vec3::new(0.4, -0.1, 0.3), Vec3::new(1.0, 0.5, -0.7));
        let w = Motion::new(Vec3::new(-0.2, 0.6, 0.1), Vec3::new(0.3, -0.8, 0.2));
        let idot_w = v.cross_force(&inertia.mul(&w)) - inertia.mul(&v.cross(&w));
        let q = idot_w - coriolis_wrench(&inertia, &v, &w) * 2.0;
        assert!(w.dot(&q).abs() < 1e-12);
        let b = coriolis_wrench(&inertia, &v, &v);
        let bias = v.cross_force(&inertia.mul(&v));
        assert!((b - bias).to_vector().norm() < 1e-12);
    }

    /// The closed-form `E^-1` times `E` is the identity across pitch up to the gimbal-lock
    /// bound (its error grows as 1/cos pitch), and within the bound, or for a NaN, it is a
    /// `Singular` error that gives the pitch.
    #[test]
    fn rpy_rate_inverse_inverts_e_and_refuses_gimbal_lock() {
        for p in [0.0, 0.4, -1.2, 1.5, 1.57, -1.5707, std::f64::consts::FRAC_PI_2 - 2e-6] {
            for (r, y) in [(0.3, -2.0), (-1.1, 0.7), (3.0, 3.1)] {
                let rpy = Vec3::new(r, p, y);
                let inv = rpy_rate_matrix_inverse(&rpy, "test").unwrap();
                let err = (inv * rpy_rate_matrix(&rpy) - Mat3::identity()).abs().max();
                assert!(err < 1e-15 / p.cos().abs(), "pitch {p}: {err:e}");
            }
        }
        for p in [std::f64::consts::FRAC_PI_2, -std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2 + 5e-7, f64::NAN] {
            let e = rpy_rate_matrix_inverse(&Vec3::new(0.1, p, 0.2), "object velocity").unwrap_err();
            assert!(matches!(e, crate::error::Error::Singular { during: "object velocity", .. }), "{e}");
            assert!(e.to_string().contains("roll-pitch-yaw rates are undefined at pitch = +-pi/2"), "{e}");
        }
    }

    /// `rpy_from_rot` inverts `rot_from_rpy` to roundoff at every pitch, gimbal lock's
    /// neighbourhood included (`asin` kept only 8 digits of pitch at pi/2).
    #[test]
    fn rpy_from_rot_recovers_the_pitch_near_gimbal_lock() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        for p in [0.0, 0.3, -1.2, half_pi - 1e-3, half_pi - 1e-6, half_pi - 1e-9, half_pi, -half_pi + 1e-7] {
            let back = rpy_from_rot(&rot_from_rpy(&Vec3::new(0.2, p, -0.4)));
            assert!((back.y - p).abs() < 4e-16, "pitch {p}: {:e}", back.y - p);
        }
    }
}
