//! The rigid payload (the paper's plate): its model and its dynamics in object-pose
//! coordinates, paper eqs. (16)-(25), with the Slotine-Li regressor of the object.
//!
//! Generalised coordinates are `x0 = [x, y, z, roll, pitch, yaw]` of the object frame,
//! `R = Rz(yaw) Ry(pitch) Rx(roll)`, world angular velocity `omega = E(rpy) rpy_dot`
//! (DESIGN.md §2). The paper puts the object-frame origin at the centre of mass; here
//! `com` may be anywhere, so that a grasp-centred frame or an uncertain model also fits.
//! The generalised force dual to `x0_dot` is `Q = [F; E^T n]`, with `F` the net applied
//! force and `n` the applied moment about the object-frame origin, both in the world.
//!
//! Derivation (one formulation for every function below): the body Jacobian
//! `J_b = blockdiag(R^T, R^T E)` maps `x0_dot` to the body twist `V_b = [R^T p_dot; R^T omega]`
//! of the object-frame origin; the spatial inertia `I_b` about that origin is constant in
//! body axes, so `H_o = J_b^T I_b J_b` (the paper's `T^T M T`, eq. 23, with `M` about the
//! origin). Newton-Euler in body axes is `f_b = I_b V_b_dot + V_b x* I_b V_b`, and
//! `Q = J_b^T f_b`. For the Slotine-Li form with reference `xd_r, xdd_r`:
//! `a_r = J_b xdd_r + Jdot_b xd_r + V_b x (J_b xd_r)` and
//! `Q_r = J_b^T [I_b a_r + B(I_b, V_b, J_b xd_r)]`, with `B` of [`coriolis_wrench`]. Since
//! `I_b` is constant, `Hdot - 2 B_o = (Jdot^T I J - J^T I Jdot) - 2 J^T (I [V]x + B(V)) J`,
//! and both brackets are skew (`w^T I (V x w) = (V x w)^T I w` cancels the non-skew part of
//! `B`), which is why the `V_b x (J_b xd_r)` term is there. With `xd_r = x0_dot` it vanishes
//! and `B(V, V) = V x* I V`, the Newton-Euler bias.
//!
//! Everything is fixed size (`Matrix6`, `Vector6`, `SMatrix<6, 10>`): nothing allocates.
//! At `pitch = +-pi/2` the RPY chart is singular (`E` loses rank): `H_o` is then singular
//! and `H_o^-1` does not exist; callers keep away from it.

use nalgebra::{Matrix6, SMatrix, Vector6};

use crate::error::{Error, Result};
use crate::spatial::{
    coriolis_wrench, rot_from_rpy, rpy_rate_matrix, skew, Force, Mat3, Motion, RpyTrig,
    SpatialInertia, Vec3, GRAVITY,
};

/// The ten standard inertial parameters of one rigid body (DESIGN.md §3.10).
pub const N_PARAMETERS: usize = 10;

/// A validated rigid payload. Immutable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Payload {
    /// kg
    pub mass: f64,
    /// Centre of mass in the object frame, m.
    pub com: Vec3,
    /// Symmetric inertia about the centre of mass, object-frame axes, kg m^2.
    pub inertia: Mat3,
    /// Spatial inertia about the object-frame origin in object-frame axes (derived from
    /// the three fields above; the body-frame `I_b` of the module docs).
    pub spatial: SpatialInertia,
}

const MODEL: &str = "payload";

fn invalid(field: &'static str, reason: String) -> Error {
    Error::InvalidModel {
        model: MODEL.to_string(),
        field,
        reason,
    }
}

impl Payload {
    /// A payload of `mass` (kg) with centre of mass `com` (m, object frame) and inertia
    /// `inertia` about the centre of mass (kg m^2). Refuses a non-positive or non-finite
    /// mass, a non-finite `com`, and an inertia that is not finite, symmetric, positive
    /// definite, or whose principal moments break the triangle inequality.
    pub fn new(mass: f64, com: Vec3, inertia: Mat3) -> Result<Payload> {
        crate::model::arm::check_rigid_body(mass, &com, &inertia).map_err(|(field, reason)| invalid(field, reason))?;
        Ok(Self::unchecked(mass, com, inertia))
    }

    fn unchecked(mass: f64, com: Vec3, inertia: Mat3) -> Payload {
        Payload {
            mass,
            com,
            inertia,
            spatial: SpatialInertia::from_com(mass, &com, &inertia),
        }
    }

    /// A uniform box of `length_x` x `width_y` x `thickness_z` (m) and `mass` (kg), centre
    /// of mass at the object-frame origin, axes along its edges:
    /// `Ixx = m/12 (b^2 + c^2)`, `Iyy = m/12 (a^2 + c^2)`, `Izz = m/12 (a^2 + b^2)`.
    pub fn cuboid(length_x: f64, width_y: f64, thickness_z: f64, mass: f64) -> Result<Payload> {
        for (field, v) in [("length", length_x), ("width", width_y), ("thickness", thickness_z)] {
            if !v.is_finite() || v <= 0.0 {
                return Err(invalid(field, format!("must be positive and finite, got {v} m")));
            }
        }
        let (a2, b2, c2) = (length_x * length_x, width_y * width_y, thickness_z * thickness_z);
        let k = mass / 12.0;
        Payload::new(
            mass,
            Vec3::zeros(),
            Mat3::from_diagonal(&Vec3::new(k * (b2 + c2), k * (a2 + c2), k * (a2 + b2))),
        )
    }

    /// The paper's plate (section 5): 0.16 m along x (between the grasps), 0.10 m along y,
    /// 0.25 kg, centre of mass at the origin. The paper gives no thickness; 0.005 m makes
    /// 0.25 kg / (0.16 x 0.10 x 0.005 m^3) = 3125 kg/m^3, about the density of aluminium
    /// (2700 kg/m^3), so a plausible plate.
    pub fn paper() -> Payload {
        let (a, b, c, m) = (0.16_f64, 0.10_f64, 0.005_f64, 0.25_f64);
        let k = m / 12.0;
        // Built unchecked: a uniform box with positive sides is always a valid body.
        Self::unchecked(
            m,
            Vec3::zeros(),
            Mat3::from_diagonal(&Vec3::new(
                k * (b * b + c * c),
                k * (a * a + c * c),
                k * (a * a + b * b),
            )),
        )
    }

    /// From the ten parameters `[m, m c, I about the origin (Ixx Ixy Ixz Iyy Iyz Izz)]`
    /// (e.g. an adaptive estimate), validated like [`Payload::new`].
    pub fn from_parameters(rho: &[f64; N_PARAMETERS]) -> Result<Payload> {
        if let Some(k) = rho.iter().position(|v| !v.is_finite()) {
            return Err(invalid("parameters", format!("entry {k} is not finite ({})", rho[k])));
        }
        let s = SpatialInertia::from_parameters(rho);
        if s.mass <= 0.0 {
            return Err(invalid("mass", format!("must be positive and finite, got {}", s.mass)));
        }
        let com = s.h / s.mass;
        let sc = skew(&com);
        // Inverse parallel-axis theorem: I_C = I_O + m [c]x^2.
        Payload::new(s.mass, com, s.i_o + sc * sc * s.mass)
    }
}

/// `J_b = blockdiag(R^T, R^T E)`: `x0_dot` to the body twist of the object-frame origin.
#[inline]
fn body_jacobian(rot: &Mat3, e: &Mat3) -> Matrix6<f64> {
    let rt = rot.transpose();
    let mut j = Matrix6::zeros();
    j.fixed_view_mut::<3, 3>(0, 0).copy_from(&rt);
    j.fixed_view_mut::<3, 3>(3, 3).copy_from(&(rt * e));
    j
}

/// Rotation, `E`, body Jacobian and its rate at `(x0, x0_dot)`; one evaluation of the
/// trigonometry shared by every function.
struct Kin {
    rot: Mat3,
    e: Mat3,
    /// `V_b = J_b x0_dot`.
    v: Motion,
    /// `Rdot^T = -R^T [omega]x`.
    rot_t_dot: Mat3,
    /// `d/dt (R^T E) = Rdot^T E + R^T Edot`.
    rte_dot: Mat3,
}

#[inline]
fn lin(x: &Vector6<f64>) -> Vec3 {
    Vec3::new(x[0], x[1], x[2])
}

#[inline]
fn ang(x: &Vector6<f64>) -> Vec3 {
    Vec3::new(x[3], x[4], x[5])
}

/// The trigonometry of a pose moving at `x0_dot`: its rotation, `E(rpy)` and
/// `d/dt E(rpy)`, for callers that hold them already ([`slotine_li_at`]).
#[derive(Debug, Clone, Copy)]
pub struct PoseRates {
    pub rot: Mat3,
    pub e: Mat3,
    pub e_dot: Mat3,
}

impl PoseRates {
    pub fn new(x0: &Vector6<f64>, x0_dot: &Vector6<f64>) -> PoseRates {
        let trig = RpyTrig::new(&ang(x0));
        PoseRates {
            rot: trig.rot(),
            e: trig.rate(),
            e_dot: trig.rate_dot(&ang(x0_dot)),
        }
    }
}

impl Kin {
    #[inline]
    fn new(x0: &Vector6<f64>, x0_dot: &Vector6<f64>) -> Kin {
        Kin::at(&PoseRates::new(x0, x0_dot), x0_dot)
    }

    #[inline]
    fn at(pose: &PoseRates, x0_dot: &Vector6<f64>) -> Kin {
        let (rot, e) = (pose.rot, pose.e);
        let omega = e * ang(x0_dot);
        let rt = rot.transpose();
        let rot_t_dot = -(rt * skew(&omega));
        let rte_dot = rot_t_dot * e + rt * pose.e_dot;
        Kin {
            rot,
            e,
            v: Motion::new(rt * lin(x0_dot), rt * omega),
            rot_t_dot,
            rte_dot,
        }
    }

    /// `J_b u`.
    #[inline]
    fn jac(&self, u: &Vector6<f64>) -> Motion {
        let rt = self.rot.transpose();
        Motion::new(rt * lin(u), rt * (self.e * ang(u)))
    }

    /// `Jdot_b u`.
    #[inline]
    fn jac_dot(&self, u: &Vector6<f64>) -> Motion {
        Motion::new(self.rot_t_dot * lin(u), self.rte_dot * ang(u))
    }

    /// `J_b^T f`: the generalised force `[F_world; E^T n_world]` of a body-axes wrench.
    #[inline]
    fn jac_t(&self, f: &Force) -> Vector6<f64> {
        let force = self.rot * f.lin;
        let moment = self.e.transpose() * (self.rot * f.ang);
        Vector6::new(force.x, force.y, force.z, moment.x, moment.y, moment.z)
    }

    /// Body-axes gravity term of the reference acceleration: `[-R^T g_world; 0]`.
    #[inline]
    fn gravity_accel(&self) -> Motion {
        Motion::new(self.rot.transpose() * Vec3::new(0.0, 0.0, GRAVITY), Vec3::zeros())
    }

    /// `I a_r + B(I, V_b, V_r)` with `V_r = J_b xd_r`, `a_r = J_b xdd_r + Jdot_b xd_r + V_b x V_r`
    /// (plus gravity if asked): the body wrench of the Slotine-Li form.
    #[inline]
    fn reference(&self, xd_r: &Vector6<f64>, xdd_r: &Vector6<f64>, with_gravity: bool) -> (Motion, Motion) {
        let v_r = self.jac(xd_r);
        let mut a_r = self.jac(xdd_r) + self.jac_dot(xd_r) + self.v.cross(&v_r);
        if with_gravity {
            a_r = a_r + self.gravity_accel();
        }
        (v_r, a_r)
    }
}

#[inline]
fn body_wrench(i_b: &SpatialInertia, v: &Motion, v_r: &Motion, a_r: &Motion) -> Force {
    i_b.mul(a_r) + coriolis_wrench(i_b, v, v_r)
}

/// `H_o(x0) = T^T M_w T`, eq. (23), with `T = blockdiag(I, E)` and the world-frame spatial
/// inertia about the object-frame origin `M_w = [m I, -m [Rc]x; m [Rc]x, R I_O R^T]` (eq. 24
/// when `c = 0`); equal to `J_b^T I_b J_b`. Symmetric, positive definite away from
/// `pitch = +-pi/2`.
pub fn mass_matrix(p: &Payload, x0: &Vector6<f64>) -> Matrix6<f64> {
    mass_matrix_at(p, &rot_from_rpy(&ang(x0)), &rpy_rate_matrix(&ang(x0)))
}

/// [`mass_matrix`] from the rotation `rot` and the rate matrix `e = E(rpy)` of the pose
/// (for callers that hold them already: the trigonometry is most of its cost).
pub fn mass_matrix_at(p: &Payload, rot: &Mat3, e: &Mat3) -> Matrix6<f64> {
    let (rot, e) = (*rot, *e);
    let h12 = -(skew(&(rot * p.spatial.h)) * e);
    let h22 = e.transpose() * (rot * p.spatial.i_o * rot.transpose()) * e;
    let mut h = Matrix6::zeros();
    h.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Mat3::identity() * p.mass));
    h.fixed_view_mut::<3, 3>(0, 3).copy_from(&h12);
    h.fixed_view_mut::<3, 3>(3, 0).copy_from(&h12.transpose());
    // Symmetrised so that H is symmetric to the last bit (Cholesky callers rely on it).
    h.fixed_view_mut::<3, 3>(3, 3).copy_from(&((h22 + h22.transpose()) * 0.5));
    h
}

/// `B_o(x0, x0_dot)` of eq. (22), the factorisation for which `Hdot_o - 2 B_o` is skew
/// (Niemeyer & Slotine 1991); `B_o x0_dot` is the Coriolis and centrifugal force.
/// In matrix form `B_o = J_b^T (I_b Jdot_b + 1/2 (crf(V) I_b + I_b crm(V) + X(I_b V)) J_b)`,
/// the same map as the vector form of [`slotine_li`] (`X(f) w = w x* f`).
pub fn coriolis_matrix(p: &Payload, x0: &Vector6<f64>, x0_dot: &Vector6<f64>) -> Matrix6<f64> {
    let k = Kin::new(x0, x0_dot);
    let j = body_jacobian(&k.rot, &k.e);
    let mut j_dot = Matrix6::zeros();
    j_dot.fixed_view_mut::<3, 3>(0, 0).copy_from(&k.rot_t_dot);
    j_dot.fixed_view_mut::<3, 3>(3, 3).copy_from(&k.rte_dot);
    let i_b = p.spatial.to_matrix();
    let (sw, sv) = (skew(&k.v.ang), skew(&k.v.lin));
    // crm(V): motion cross product V x; crf(V) = -crm(V)^T.
    let mut crm = Matrix6::zeros();
    crm.fixed_view_mut::<3, 3>(0, 0).copy_from(&sw);
    crm.fixed_view_mut::<3, 3>(0, 3).copy_from(&sv);
    crm.fixed_view_mut::<3, 3>(3, 3).copy_from(&sw);
    let crf = -crm.transpose();
    let iv = p.spatial.mul(&k.v);
    let (sfl, sfa) = (skew(&iv.lin), skew(&iv.ang));
    let mut x = Matrix6::zeros();
    x.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-sfl));
    x.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-sfl));
    x.fixed_view_mut::<3, 3>(3, 3).copy_from(&(-sfa));
    let mid = i_b * j_dot + (crf * i_b + i_b * crm + x) * j * 0.5;
    j.transpose() * mid
}

/// `g_o(x0)`: the generalised gravity force (eq. 25 for `com = 0`; with an offset centre of
/// mass it also has the moment `E^T (R m c x m g e_z)`).
pub fn gravity(p: &Payload, x0: &Vector6<f64>) -> Vector6<f64> {
    let k = Kin::new(x0, &Vector6::zeros());
    k.jac_t(&p.spatial.mul(&k.gravity_accel()))
}

/// `H_o x0_ddot + B_o x0_dot + g_o`: the generalised force `[F; E^T n]` the grasps must
/// apply for the motion `(x0, x0_dot, x0_ddot)`.
pub fn inverse_dynamics(
    p: &Payload,
    x0: &Vector6<f64>,
    x0_dot: &Vector6<f64>,
    x0_ddot: &Vector6<f64>,
) -> Vector6<f64> {
    slotine_li(p, x0, x0_dot, x0_dot, x0_ddot)
}

/// Slotine-Li form `H_o xdd_r + B_o(x0, x0_dot) xd_r + g_o` for reference rates `xd_r`,
/// `xdd_r`.
pub fn slotine_li(
    p: &Payload,
    x0: &Vector6<f64>,
    x0_dot: &Vector6<f64>,
    xd_r: &Vector6<f64>,
    xdd_r: &Vector6<f64>,
) -> Vector6<f64> {
    slotine_li_of(p, &Kin::new(x0, x0_dot), xd_r, xdd_r)
}

/// [`slotine_li`] with the pose's trigonometry given.
pub fn slotine_li_at(p: &Payload, pose: &PoseRates, x0_dot: &Vector6<f64>, xd_r: &Vector6<f64>, xdd_r: &Vector6<f64>) -> Vector6<f64> {
    slotine_li_of(p, &Kin::at(pose, x0_dot), xd_r, xdd_r)
}

#[inline]
fn slotine_li_of(p: &Payload, k: &Kin, xd_r: &Vector6<f64>, xdd_r: &Vector6<f64>) -> Vector6<f64> {
    let (v_r, a_r) = k.reference(xd_r, xdd_r, true);
    k.jac_t(&body_wrench(&p.spatial, &k.v, &v_r, &a_r))
}

/// Kinetic energy `1/2 m |p_c_dot|^2 + 1/2 omega^T I_w omega` (eq. 16), J.
pub fn kinetic_energy(p: &Payload, x0: &Vector6<f64>, x0_dot: &Vector6<f64>) -> f64 {
    let k = Kin::new(x0, x0_dot);
    p.spatial.kinetic_energy(&k.v)
}

/// Potential energy `m g z_c` of the centre of mass (eq. 17), J, zero at `z = 0`.
pub fn potential_energy(p: &Payload, x0: &Vector6<f64>) -> f64 {
    let rot = rot_from_rpy(&ang(x0));
    p.mass * GRAVITY * (x0[2] + (rot * p.com).z)
}

/// `rho_o = [m, m c (3), I about the object-frame origin (Ixx Ixy Ixz Iyy Iyz Izz)]`.
pub fn parameters(p: &Payload) -> [f64; N_PARAMETERS] {
    p.spatial.to_parameters()
}

/// Slotine-Li regressor `Y_o` with `Y_o rho_o == slotine_li(p, x0, x0_dot, xd_r, xdd_r)` for
/// every payload `p`: the body regressor of `spatial::body_regressor` mapped by `J_b^T`.
pub fn regressor(
    x0: &Vector6<f64>,
    x0_dot: &Vector6<f64>,
    xd_r: &Vector6<f64>,
    xdd_r: &Vector6<f64>,
) -> SMatrix<f64, 6, N_PARAMETERS> {
    let k = Kin::new(x0, x0_dot);
    let (v_r, a_r) = k.reference(xd_r, xdd_r, true);
    let cols = crate::spatial::body_regressor(&k.v, &v_r, &a_r);
    let mut y = SMatrix::<f64, 6, N_PARAMETERS>::zeros();
    for (j, c) in cols.iter().enumerate() {
        y.set_column(j, &k.jac_t(c));
    }
    y
}

/// [`slotine_li`] for the body-frame spatial inertia `i_b` (e.g. an adaptive estimate,
/// which need not be a physical body), and with it `Y_o^T u` (10) of [`regressor`] for
/// generalised weights `u` (6): `(J_b u) . Phi e_k`, the pairing of
/// [`crate::dynamics::body_regressor_transpose`], without forming `Y_o`, at a pose whose
/// trigonometry the caller holds (the adaptive law needs both at the sample's state).
pub fn slotine_li_and_regressor_transpose(
    i_b: &SpatialInertia,
    pose: &PoseRates,
    x0_dot: &Vector6<f64>,
    xd_r: &Vector6<f64>,
    xdd_r: &Vector6<f64>,
    u: &Vector6<f64>,
) -> (Vector6<f64>, [f64; N_PARAMETERS]) {
    let k = Kin::at(pose, x0_dot);
    let (v_r, a_r) = k.reference(xd_r, xdd_r, true);
    let force = k.jac_t(&body_wrench(i_b, &k.v, &v_r, &a_r));
    let yt_u = crate::dynamics::body_regressor_transpose(&k.v, &v_r, &a_r, &k.jac(u));
    (force, yt_u)
}

#[cfg(test)]
mod tests {
    //! Every check below is against a formulation that shares nothing with the body-Jacobian
    //! derivation above: world-frame Newton-Euler about the centre of mass, Euler-Lagrange
    //! by finite differences, closed-form box inertias, a composite body, and energy
    //! conservation of a free flight.
    use super::*;

    /// xorshift64*: reproducible pseudo-random numbers without a dependency.
    struct Rng(u64);
    impl Rng {
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            let u = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
            lo + (hi - lo) * u
        }
        fn vec6(&mut self, scale: f64) -> Vector6<f64> {
            Vector6::from_fn(|_, _| self.uniform(-scale, scale))
        }
        /// A pose with pitch well away from +-pi/2.
        fn pose(&mut self) -> Vector6<f64> {
            Vector6::new(
                self.uniform(-0.5, 0.5),
                self.uniform(-0.5, 0.5),
                self.uniform(-0.5, 0.5),
                self.uniform(-3.0, 3.0),
                self.uniform(-1.2, 1.2),
                self.uniform(-3.0, 3.0),
            )
        }
        /// A payload with an offset centre of mass and a full inertia (a box's principal
        /// moments, rotated).
        fn payload(&mut self) -> Payload {
            let (a, b, c) = (self.uniform(0.05, 0.3), self.uniform(0.05, 0.3), self.uniform(0.01, 0.1));
            let m = self.uniform(0.1, 2.0);
            let k = m / 12.0;
            let d = Mat3::from_diagonal(&Vec3::new(k * (b * b + c * c), k * (a * a + c * c), k * (a * a + b * b)));
            let q = rot_from_rpy(&Vec3::new(self.uniform(-3.0, 3.0), self.uniform(-1.5, 1.5), self.uniform(-3.0, 3.0)));
            let i = q * d * q.transpose();
            let i = (i + i.transpose()) * 0.5;
            let com = Vec3::new(self.uniform(-0.1, 0.1), self.uniform(-0.1, 0.1), self.uniform(-0.1, 0.1));
            Payload::new(m, com, i).unwrap()
        }
    }

    fn rel_err(a: &Vector6<f64>, b: &Vector6<f64>) -> f64 {
        (a - b).norm() / (1.0 + b.norm())
    }

    fn omega_of(x: &Vector6<f64>, xd: &Vector6<f64>) -> Vec3 {
        rpy_rate_matrix(&ang(x)) * ang(xd)
    }

    /// World-frame energies from eqs. (16)-(17), written out independently.
    fn kinetic_world(p: &Payload, x: &Vector6<f64>, xd: &Vector6<f64>) -> f64 {
        let r = rot_from_rpy(&ang(x));
        let w = omega_of(x, xd);
        let vc = lin(xd) + w.cross(&(r * p.com));
        let iw = r * p.inertia * r.transpose();
        0.5 * p.mass * vc.norm_squared() + 0.5 * w.dot(&(iw * w))
    }

    fn potential_world(p: &Payload, x: &Vector6<f64>) -> f64 {
        let r = rot_from_rpy(&ang(x));
        p.mass * 9.81 * (lin(x) + r * p.com).z
    }

    /// Newton-Euler about the centre of mass in the world frame, mapped to `[F; E^T n_O]`.
    fn newton_euler_world(p: &Payload, x: &Vector6<f64>, xd: &Vector6<f64>, xdd: &Vector6<f64>) -> Vector6<f64> {
        let r = rot_from_rpy(&ang(x));
        let w = omega_of(x, xd);
        // Angular acceleration by central differences of omega along the motion.
        let h = 1e-6;
        let alpha = (omega_of(&(x + xd * h + xdd * (0.5 * h * h)), &(xd + xdd * h))
            - omega_of(&(x - xd * h + xdd * (0.5 * h * h)), &(xd - xdd * h)))
            / (2.0 * h);
        let rc = r * p.com;
        let a_c = lin(xdd) + alpha.cross(&rc) + w.cross(&w.cross(&rc));
        let force = (a_c - Vec3::new(0.0, 0.0, -9.81)) * p.mass;
        let iw = r * p.inertia * r.transpose();
        let n_c = iw * alpha + w.cross(&(iw * w));
        let n_o = n_c + rc.cross(&force);
        let m = rpy_rate_matrix(&ang(x)).transpose() * n_o;
        Vector6::new(force.x, force.y, force.z, m.x, m.y, m.z)
    }

    #[test]
    fn mass_matrix_is_spd_and_matches_the_world_kinetic_energy() {
        let mut rng = Rng(0x1234_5678_9abc_def1);
        for _ in 0..50 {
            let p = rng.payload();
            let x = rng.pose();
            let xd = rng.vec6(2.0);
            let h = mass_matrix(&p, &x);
            assert!((h - h.transpose()).abs().max() < 1e-14 * h.abs().max());
            let eig = h.symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "eigenvalues {eig}");
            let t = kinetic_world(&p, &x, &xd);
            assert!((0.5 * xd.dot(&(h * xd)) - t).abs() < 1e-12 * (1.0 + t));
            assert!((kinetic_energy(&p, &x, &xd) - t).abs() < 1e-12 * (1.0 + t));
            let u = potential_world(&p, &x);
            assert!((potential_energy(&p, &x) - u).abs() < 1e-12 * (1.0 + u.abs()));
        }
    }

    #[test]
    fn hdot_minus_2b_is_skew() {
        let mut rng = Rng(0x0dd_ba11_cafe_f00d);
        for _ in 0..50 {
            let p = rng.payload();
            let x = rng.pose();
            let xd = rng.vec6(2.0);
            let h = 1e-6;
            let hdot = (mass_matrix(&p, &(x + xd * h)) - mass_matrix(&p, &(x - xd * h))) / (2.0 * h);
            let n = hdot - coriolis_matrix(&p, &x, &xd) * 2.0;
            let scale = hdot.abs().max() + 1e-3;
            assert!((n + n.transpose()).abs().max() < 1e-7 * scale, "Hdot - 2B not skew: {n}");
        }
    }

    #[test]
    fn inverse_dynamics_equals_world_newton_euler_and_the_matrix_form() {
        let mut rng = Rng(0xfeed_beef_1357_9bdf);
        for _ in 0..50 {
            let p = rng.payload();
            let (x, xd, xdd) = (rng.pose(), rng.vec6(2.0), rng.vec6(5.0));
            let q = inverse_dynamics(&p, &x, &xd, &xdd);
            let ne = newton_euler_world(&p, &x, &xd, &xdd);
            assert!(rel_err(&q, &ne) < 1e-8, "id {q} vs newton-euler {ne}");
            let mat = mass_matrix(&p, &x) * xdd + coriolis_matrix(&p, &x, &xd) * xd + gravity(&p, &x);
            assert!(rel_err(&q, &mat) < 1e-12);
            let g = gravity(&p, &x);
            let g_ne = newton_euler_world(&p, &x, &Vector6::zeros(), &Vector6::zeros());
            assert!(rel_err(&g, &g_ne) < 1e-12);
        }
    }

    #[test]
    fn inverse_dynamics_equals_euler_lagrange_of_the_energies() {
        let mut rng = Rng(0x2468_ace0_1357_9bdf);
        for _ in 0..30 {
            let p = rng.payload();
            let (x, xd, xdd) = (rng.pose(), rng.vec6(2.0), rng.vec6(5.0));
            // Momentum dT/dxd: T is quadratic in xd, so a unit central difference is exact.
            let momentum = |x: &Vector6<f64>, xd: &Vector6<f64>| {
                Vector6::from_fn(|i, _| {
                    let e = Vector6::ith(i, 1.0);
                    (kinetic_energy(&p, x, &(xd + e)) - kinetic_energy(&p, x, &(xd - e))) / 2.0
                })
            };
            let ht = 1e-5;
            let dp_dt = (momentum(&(x + xd * ht + xdd * (0.5 * ht * ht)), &(xd + xdd * ht))
                - momentum(&(x - xd * ht + xdd * (0.5 * ht * ht)), &(xd - xdd * ht)))
                / (2.0 * ht);
            let hq = 1e-6;
            let dl_dq = Vector6::from_fn(|i, _| {
                let e = Vector6::ith(i, hq);
                let l = |x: &Vector6<f64>| kinetic_energy(&p, x, &xd) - potential_energy(&p, x);
                (l(&(x + e)) - l(&(x - e))) / (2.0 * hq)
            });
            let el = dp_dt - dl_dq;
            let q = inverse_dynamics(&p, &x, &xd, &xdd);
            assert!(rel_err(&q, &el) < 1e-6, "id {q} vs euler-lagrange {el}");
        }
    }

    #[test]
    fn regressor_times_parameters_is_slotine_li_and_linear_in_the_body() {
        let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
        for _ in 0..50 {
            let (p1, p2) = (rng.payload(), rng.payload());
            let (x, xd, xd_r, xdd_r) = (rng.pose(), rng.vec6(2.0), rng.vec6(2.0), rng.vec6(5.0));
            let y = regressor(&x, &xd, &xd_r, &xdd_r);
            let rho = SMatrix::<f64, N_PARAMETERS, 1>::from_row_slice(&parameters(&p1));
            let s1 = slotine_li(&p1, &x, &xd, &xd_r, &xdd_r);
            assert!((y * rho - s1).norm() < 1e-10 * (1.0 + s1.norm()));
            let mat = mass_matrix(&p1, &x) * xdd_r + coriolis_matrix(&p1, &x, &xd) * xd_r + gravity(&p1, &x);
            assert!(rel_err(&s1, &mat) < 1e-12);
            // The composite of two bodies rigidly joined, built from masses, centres and
            // parallel axes, must have the sum of the two forces.
            let m = p1.mass + p2.mass;
            let c = (p1.com * p1.mass + p2.com * p2.mass) / m;
            let shift = |pk: &Payload| {
                let d = pk.com - c;
                pk.inertia + (Mat3::identity() * d.norm_squared() - d * d.transpose()) * pk.mass
            };
            let both = Payload::new(m, c, shift(&p1) + shift(&p2)).unwrap();
            let s12 = slotine_li(&both, &x, &xd, &xd_r, &xdd_r);
            let s2 = slotine_li(&p2, &x, &xd, &xd_r, &xdd_r);
            assert!(rel_err(&s12, &(s1 + s2)) < 1e-12);
        }
    }

    #[test]
    fn free_flight_conserves_energy_to_rk4_order() {
        let p = Payload::new(
            0.25,
            Vec3::new(0.03, -0.02, 0.01),
            Mat3::new(6e-4, 4e-5, -2e-5, 4e-5, 3e-4, 3e-5, -2e-5, 3e-5, 8e-4),
        )
        .unwrap();
        let accel = |x: &Vector6<f64>, xd: &Vector6<f64>| -> Vector6<f64> {
            let rhs = -(coriolis_matrix(&p, x, xd) * xd) - gravity(&p, x);
            mass_matrix(&p, x).cholesky().unwrap().solve(&rhs)
        };
        let energy = |x: &Vector6<f64>, xd: &Vector6<f64>| kinetic_energy(&p, x, xd) + potential_energy(&p, x);
        let run = |dt: f64| -> (f64, f64) {
            let mut x = Vector6::new(0.1, 0.0, 0.3, 0.1, -0.2, 0.3);
            let mut xd = Vector6::new(0.2, -0.1, 1.5, 0.5, -0.4, 8.0);
            let e0 = energy(&x, &xd);
            let (mut drift, mut max_pitch) = (0.0_f64, 0.0_f64);
            let steps = (1.0 / dt).round() as usize;
            for _ in 0..steps {
                let (k1x, k1v) = (xd, accel(&x, &xd));
                let (k2x, k2v) = (xd + k1v * (dt / 2.0), accel(&(x + k1x * (dt / 2.0)), &(xd + k1v * (dt / 2.0))));
                let (k3x, k3v) = (xd + k2v * (dt / 2.0), accel(&(x + k2x * (dt / 2.0)), &(xd + k2v * (dt / 2.0))));
                let (k4x, k4v) = (xd + k3v * dt, accel(&(x + k3x * dt), &(xd + k3v * dt)));
                x += (k1x + k2x * 2.0 + k3x * 2.0 + k4x) * (dt / 6.0);
                xd += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
                drift = drift.max((energy(&x, &xd) - e0).abs());
                max_pitch = max_pitch.max(x[4].abs());
            }
            (drift, max_pitch)
        };
        let (d1, pitch) = run(0.01);
        let (d2, _) = run(0.005);
        assert!(pitch < 1.2, "the flight came near the RPY singularity (pitch {pitch})");
        assert!(d1 > 1e-12, "drift {d1} too small to measure the order");
        let ratio = d1 / d2;
        assert!((10.0..26.0).contains(&ratio), "halving dt cut the drift by {ratio} ({d1:.3e} -> {d2:.3e})");
    }

    #[test]
    fn cuboid_and_paper_plate_have_the_box_inertia() {
        let p = Payload::cuboid(0.4, 0.2, 0.1, 3.0).unwrap();
        let expect = Vec3::new(3.0 / 12.0 * (0.04 + 0.01), 3.0 / 12.0 * (0.16 + 0.01), 3.0 / 12.0 * (0.16 + 0.04));
        assert!((p.inertia - Mat3::from_diagonal(&expect)).abs().max() < 1e-15);
        assert_eq!(p.com, Vec3::zeros());
        let plate = Payload::paper();
        let same = Payload::cuboid(0.16, 0.10, 0.005, 0.25).unwrap();
        assert!((plate.inertia - same.inertia).abs().max() < 1e-18);
        assert_eq!(plate.mass, 0.25);
        // Izz = m/12 (l^2 + w^2) for the plate.
        assert!((plate.inertia[(2, 2)] - 0.25 / 12.0 * (0.0256 + 0.01)).abs() < 1e-15);
    }

    #[test]
    fn parameters_round_trip_through_from_parameters() {
        let mut rng = Rng(42);
        let p = rng.payload();
        let back = Payload::from_parameters(&parameters(&p)).unwrap();
        assert!((back.com - p.com).norm() < 1e-14);
        assert!((back.inertia - p.inertia).abs().max() < 1e-14);
        assert!(Payload::from_parameters(&[0.0; 10]).is_err());
    }

    #[test]
    fn invalid_payloads_are_refused_naming_the_field() {
        let good = Mat3::from_diagonal(&Vec3::new(1.0, 1.0, 1.0));
        let field = |r: Result<Payload>| match r {
            Err(Error::InvalidModel { field, .. }) => field,
            other => panic!("expected InvalidModel, got {other:?}"),
        };
        assert_eq!(field(Payload::new(0.0, Vec3::zeros(), good)), "mass");
        assert_eq!(field(Payload::new(f64::NAN, Vec3::zeros(), good)), "mass");
        assert_eq!(field(Payload::new(1.0, Vec3::new(f64::INFINITY, 0.0, 0.0), good)), "com");
        let mut asym = good;
        asym[(0, 1)] = 0.1;
        assert_eq!(field(Payload::new(1.0, Vec3::zeros(), asym)), "inertia");
        let indefinite = Mat3::from_diagonal(&Vec3::new(1.0, 1.0, -0.1));
        assert_eq!(field(Payload::new(1.0, Vec3::zeros(), indefinite)), "inertia");
        let no_body = Mat3::from_diagonal(&Vec3::new(1.0, 1.0, 3.0));
        assert_eq!(field(Payload::new(1.0, Vec3::zeros(), no_body)), "inertia");
        let mut nan = good;
        nan[(2, 2)] = f64::NAN;
        assert_eq!(field(Payload::new(1.0, Vec3::zeros(), nan)), "inertia");
        assert_eq!(field(Payload::cuboid(0.1, -0.1, 0.1, 1.0)), "width");
        assert_eq!(field(Payload::cuboid(0.1, 0.1, 0.1, 0.0)), "mass");
        // A flat plate (zero thickness) is still a body: Izz = Ixx + Iyy exactly.
        assert!(Payload::cuboid(0.16, 0.10, 1e-9, 0.25).is_ok());
    }
}
