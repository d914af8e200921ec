//! The model of one serial arm of revolute joints in standard DH form.

use crate::error::{Error, Result};
use crate::spatial::{Mat3, Pose, SpatialInertia, Vec3, GRAVITY};

/// One standard DH row, `T_i = Rz(theta_i) Tz(d) Tx(a) Rx(alpha)` with
/// `theta_i = q_i + offset`. Lengths in m, angles in rad.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DhJoint {
    pub offset: f64,
    pub d: f64,
    pub a: f64,
    pub alpha: f64,
}

/// Inertial data of link i, in DH frame i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// kg
    pub mass: f64,
    /// Centre of mass in frame i, m.
    pub com: Vec3,
    /// Symmetric inertia about the centre of mass, axes of frame i, kg m^2.
    pub inertia: Mat3,
}

/// Joint range, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimit {
    pub lower: f64,
    pub upper: f64,
}

/// What a user gives to build an arm.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmSpec {
    pub name: String,
    pub joints: Vec<DhJoint>,
    pub links: Vec<Link>,
    pub limits: Option<Vec<JointLimit>>,
    /// Pose of the arm base (DH frame 0) in the world.
    pub base: Pose,
}

/// A validated arm. Immutable; algorithms fill an [`crate::kinematics::ArmData`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArmModel {
    pub name: String,
    pub joints: Vec<DhJoint>,
    pub links: Vec<Link>,
    pub limits: Option<Vec<JointLimit>>,
    pub base: Pose,
    /// (n) spatial inertia of link i about the origin of frame i, in frame i.
    pub inertia: Vec<SpatialInertia>,
    /// Gravity along world -z, m/s^2: the one value every algorithm reads, through
    /// `gravity_base`; [`spatial::GRAVITY`](crate::spatial::GRAVITY) unless
    /// [`ArmModel::with_gravity`] chose another, kept by every `with_*` copy.
    pub gravity: f64,
    /// Derived from `gravity` and `base`: the gravity acceleration in the base frame,
    /// m/s^2 (world -z rotated into the base).
    pub gravity_base: Vec3,
    /// (n) `(sin alpha_i, cos alpha_i)`, constant, so forward kinematics does not redo them.
    pub alpha_sin_cos: Vec<(f64, f64)>,
}

impl ArmModel {
    pub fn new(spec: ArmSpec) -> Result<ArmModel> {
        let name = spec.name.clone();
        let n = spec.joints.len();
        let invalid_model = |field: &'static str, reason: String| Error::InvalidModel {
            model: name.clone(),
            field,
            reason,
        };
        if n == 0 {
            return Err(invalid_model("joints", "an arm needs at least one joint".into()));
        }
        if spec.links.len() != n {
            return Err(invalid_model(
                "links",
                format!("{} links given for {} joints", spec.links.len(), n),
            ));
        }
        for (i, j) in spec.joints.iter().enumerate() {
            check_dh_row(j.d, j.a, j.alpha, j.offset).map_err(|(field, reason)| Error::InvalidLink {
                model: name.clone(),
                link: i + 1,
                field,
                reason,
            })?;
        }
        for (i, l) in spec.links.iter().enumerate() {
            validate_link(&name, i + 1, l)?;
        }
        if let Some(lim) = &spec.limits {
            if lim.len() != n {
                return Err(invalid_model(
                    "limits",
                    format!("{} limits given for {} joints", lim.len(), n),
                ));
            }
            for (i, l) in lim.iter().enumerate() {
                if !(l.lower.is_finite() && l.upper.is_finite() && l.lower < l.upper) {
                    return Err(Error::InvalidLink {
                        model: name.clone(),
                        link: i + 1,
                        field: "limits",
                        reason: format!(
                            "need finite lower < upper, got [{}, {}]",
                            l.lower, l.upper
                        ),
                    });
                }
            }
        }
        let b = &spec.base;
        if b.rot.iter().chain(b.pos.iter()).any(|v| !v.is_finite()) {
            return Err(invalid_model("base", "must be finite".into()));
        }
        let ortho = (b.rot.transpose() * b.rot - Mat3::identity()).abs().max();
        if ortho > 1e-9 || b.rot.determinant() < 0.0 {
            return Err(invalid_model(
                "base",
                format!("rotation is not proper (|R^T R - I| = {ortho:.3e})"),
            ));
        }
        let inertia = spec
            .links
            .iter()
            .map(|l| SpatialInertia::from_com(l.mass, &l.com, &l.inertia))
            .collect();
        let gravity_base = b.rot.transpose() * Vec3::new(0.0, 0.0, -GRAVITY);
        let alpha_sin_cos = spec.joints.iter().map(|j| j.alpha.sin_cos()).collect();
        Ok(ArmModel {
            name: spec.name,
            joints: spec.joints,
            links: spec.links,
            limits: spec.limits,
            base: spec.base,
            inertia,
            gravity: GRAVITY,
            gravity_base,
            alpha_sin_cos,
        })
    }

    /// Number of joints.
    #[inline]
    pub fn dof(&self) -> usize {
        self.joints.len()
    }

    /// The same arm with another base pose (validated like a new one), gravity kept.
    pub fn with_base(&self, base: Pose) -> Result<ArmModel> {
        ArmModel::new(ArmSpec {
            name: self.name.clone(),
            joints: self.joints.clone(),
            links: self.links.clone(),
            limits: self.limits.clone(),
            base,
        })?
        .with_gravity(self.gravity)
    }

    /// The same arm under gravity `g` m/s^2 along world -z (0 switches gravity off).
    pub fn with_gravity(&self, g: f64) -> Result<ArmModel> {
        // A magnitude: a signed z-component (-9.81) would silently turn the world upside
        // down, the plate accelerating upward.
        if !(g.is_finite() && (0.0..=MAX_GRAVITY).contains(&g)) {
            return Err(Error::InvalidModel {
                model: self.name.clone(),
                field: "gravity",
                reason: format!(
                    "is the magnitude of g along world -z, from 0 to {MAX_GRAVITY:e} m/s^2 (9.81 on Earth), got {g}"
                ),
            });
        }
        let mut m = self.clone();
        m.gravity = g;
        m.gravity_base = self.base.rot.transpose() * Vec3::new(0.0, 0.0, -g);
        Ok(m)
    }

    /// Gravity acceleration magnitude along world -z, m/s^2 (non-negative).
    pub fn gravity(&self) -> f64 {
        self.gravity
    }

    /// The same arm with other link inertial data (e.g. an uncertain controller model),
    /// gravity kept.
    pub fn with_links(&self, links: Vec<Link>) -> Result<ArmModel> {
        ArmModel::new(ArmSpec {
            name: self.name.clone(),
            joints: self.joints.clone(),
            links,
            limits: self.limits.clone(),
            base: self.base,
        })?
        .with_gravity(self.gravity)
    }

    /// The ten inertial parameters of every link, `(10 n)`:
    /// per link `[m, m c (3), I about the frame origin (Ixx Ixy Ixz Iyy Iyz Izz)]`.
    pub fn parameters(&self) -> Vec<f64> {
        self.inertia.iter().flat_map(|i| i.to_parameters()).collect()
    }

    /// Whether `q` is inside the joint limits (always true without limits).
    pub fn within_limits(&self, q: &[f64]) -> bool {
        match &self.limits {
            None => true,
            Some(l) => q
                .iter()
                .zip(l)
                .all(|(v, lim)| *v >= lim.lower - 1e-12 && *v <= lim.upper + 1e-12),
        }
    }
}

fn validate_link(model: &str, link: usize, l: &Link) -> Result<()> {
    check_rigid_body(l.mass, &l.com, &l.inertia).map_err(|(field, reason)| Error::InvalidLink {
        model: model.to_string(),
        link,
        field,
        reason,
    })
}

/// Largest mass (kg) and inertia entry (kg m^2) of one body.
pub const MAX_BODY_MASS: f64 = 1e30;
/// Largest centre-of-mass offset, m.
pub const MAX_BODY_LENGTH: f64 = 1e6;
/// Largest DH angle (`alpha`, `offset`) in magnitude, rad: far beyond any angle written
/// for an arm, and below where its reduction to a turn loses the digits of its sine.
pub const MAX_DH_ANGLE: f64 = 1e6;
/// Largest gravity magnitude, m/s^2 (10^5 g).
pub const MAX_GRAVITY: f64 = 1e6;

/// The checks of one DH row: finite values, and lengths `d`, `a` within
/// [`MAX_BODY_LENGTH`] (a 1e300 m link overflows the dynamics, as a centre of mass that
/// far would). On failure: the field name and the reason.
pub fn check_dh_row(d: f64, a: f64, alpha: f64, offset: f64) -> std::result::Result<(), (&'static str, String)> {
    for (field, v) in [("offset", offset), ("d", d), ("a", a), ("alpha", alpha)] {
        if !v.is_finite() {
            return Err((field, format!("must be finite, got {v}")));
        }
    }
    for (field, v) in [("d", d), ("a", a)] {
        if v.abs() > MAX_BODY_LENGTH {
            return Err((field, format!("{v:e} m is beyond {MAX_BODY_LENGTH:e} m, where the dynamics overflow double precision")));
        }
    }
    for (field, v) in [("alpha", alpha), ("offset", offset)] {
        if v.abs() > MAX_DH_ANGLE {
            return Err((field, format!("{v:e} rad is beyond {MAX_DH_ANGLE:e} rad; give the angle within a turn (a typed-in angle that large is a slip, and its sine keeps no digits)")));
        }
    }
    Ok(())
}

/// The physical-consistency checks of one rigid body shared by arm links and payloads:
/// positive finite mass, finite centre of mass, an inertia about the centre of mass that
/// is finite, symmetric, positive definite and satisfies the triangle inequality.
/// On failure: the field name (`mass`, `com`, `inertia`) and the reason.
pub fn check_rigid_body(mass: f64, com: &Vec3, inertia: &Mat3) -> std::result::Result<(), (&'static str, String)> {
    if !mass.is_finite() || mass <= 0.0 {
        return Err(("mass", format!("must be positive and finite, got {mass}")));
    }
    // Products of masses, inertias, lever arms and squared rates must stay finite.
    if mass > MAX_BODY_MASS {
        return Err(("mass", format!("{mass:e} kg is above {MAX_BODY_MASS:e} kg, beyond which the dynamics overflow double precision")));
    }
    if com.iter().any(|v| v.abs() > MAX_BODY_LENGTH) {
        return Err(("com", format!("must be within {MAX_BODY_LENGTH:e} m of the frame origin")));
    }
    if inertia.iter().any(|v| v.abs() > MAX_BODY_MASS) {
        return Err(("inertia", format!("entries above {MAX_BODY_MASS:e} kg m^2 overflow the dynamics")));
    }
    if com.iter().any(|v| !v.is_finite()) {
        return Err(("com", "must be finite".into()));
    }
    let i = inertia;
    if i.iter().any(|v| !v.is_finite()) {
        return Err(("inertia", "must be finite".into()));
    }
    let scale = i.abs().max().max(1e-300);
    if (i - i.transpose()).abs().max() > 1e-12 * scale {
        return Err(("inertia", "must be symmetric".into()));
    }
    let eig = i.symmetric_eigenvalues();
    let (e0, e1, e2) = (eig[0], eig[1], eig[2]);
    if eig.min() <= 0.0 {
        return Err((
            "inertia",
            format!("must be positive definite, principal moments {e0:.6e}, {e1:.6e}, {e2:.6e}"),
        ));
    }
    let tol = 1e-12 * scale;
    if e0 > e1 + e2 + tol || e1 > e0 + e2 + tol || e2 > e0 + e1 + tol {
        return Err((
            "inertia",
            format!(
                "principal moments {e0:.6e}, {e1:.6e}, {e2:.6e} violate the triangle inequality (no rigid body has them)"
            ),
        ));
    }
    Ok(())
}
