//! Preset arms: the paper's RRRRR arm and a PUMA-560-like 6-DOF arm.

use std::f64::consts::FRAC_PI_2;

use super::arm::{ArmModel, ArmSpec, DhJoint, Link};
use crate::spatial::{Mat3, Pose, Vec3};

fn dh(d: f64, a: f64, alpha: f64) -> DhJoint {
    DhJoint {
        offset: 0.0,
        d,
        a,
        alpha,
    }
}

fn link(mass: f64, com: [f64; 3], diag: [f64; 3]) -> Link {
    Link {
        mass,
        com: Vec3::from(com),
        inertia: Mat3::from_diagonal(&Vec3::from(diag)),
    }
}

/// The paper's RRRRR arm: Table 1 (DH) and Table 2 (masses, principal inertias), read as
/// DESIGN.md §3.3 says: inertias as printed in kg m^2 with principal axes along DH frame
/// i, each centre of mass at the middle of the link's DH segment.
pub fn paper_arm_spec(name: &str, base: Pose) -> ArmSpec {
    ArmSpec {
        name: name.to_string(),
        joints: vec![
            dh(0.125, 0.0, -FRAC_PI_2),
            dh(0.0, 0.200, 0.0),
            dh(0.0, 0.200, 0.0),
            dh(0.0, 0.0, -FRAC_PI_2),
            dh(0.148, 0.0, 0.0),
        ],
        links: vec![
            link(1.9, [0.0, 0.0625, 0.0], [1.05, 0.722, 0.707]),
            link(1.6, [-0.100, 0.0, 0.0], [0.27, 4.4, 4.349]),
            link(1.3, [-0.100, 0.0, 0.0], [0.035, 0.619, 0.614]),
            link(0.6, [0.0, 0.0, 0.0], [0.0397, 0.0417, 0.008]),
            link(0.45, [0.0, 0.0, -0.074], [0.228, 0.222, 0.022]),
        ],
        limits: None,
        base,
    }
}

/// PUMA-560-like 6-DOF arm. Kinematics and link 2-6 inertial data from the standard-DH
/// PUMA 560 model of P. Corke's Robotics Toolbox (`mdl_puma560`, after Armstrong,
/// Khatib & Burdick 1986). That table gives link 1 zero mass and a degenerate inertia;
/// here link 1 gets 1 kg on its axis with an isotropic 0.35 kg m^2 so that it is a
/// valid rigid body, and link 3's Izz (0.0125 there, which no rigid body can have with
/// Ixx 0.066 and Iyy 0.086: the triangle inequality fails) is raised to 0.025. Used to test the closed chain of two 6-DOF arms.
pub fn puma560_spec(name: &str, base: Pose) -> ArmSpec {
    ArmSpec {
        name: name.to_string(),
        joints: vec![
            dh(0.0, 0.0, FRAC_PI_2),
            dh(0.0, 0.4318, 0.0),
            dh(0.15005, 0.0203, -FRAC_PI_2),
            dh(0.4318, 0.0, FRAC_PI_2),
            dh(0.0, 0.0, -FRAC_PI_2),
            dh(0.0, 0.0, 0.0),
        ],
        links: vec![
            link(1.0, [0.0, 0.0, 0.0], [0.35, 0.35, 0.35]),
            link(17.4, [-0.3638, 0.006, 0.2275], [0.13, 0.524, 0.539]),
            link(4.8, [-0.0203, -0.0141, 0.070], [0.066, 0.086, 0.025]),
            link(0.82, [0.0, 0.019, 0.0], [1.8e-3, 1.3e-3, 1.8e-3]),
            link(0.34, [0.0, 0.0, 0.0], [0.3e-3, 0.4e-3, 0.3e-3]),
            link(0.09, [0.0, 0.0, 0.032], [0.15e-3, 0.15e-3, 0.04e-3]),
        ],
        limits: None,
        base,
    }
}

impl ArmModel {
    /// The paper's arm with its base at the world origin.
    pub fn paper() -> ArmModel {
        // The preset is a compile-time constant table that satisfies every check.
        match ArmModel::new(paper_arm_spec("paper_rrrrr", Pose::identity())) {
            Ok(m) => m,
            Err(e) => unreachable!("paper preset invalid: {e}"),
        }
    }

    /// The PUMA-560-like arm with its base at the world origin.
    pub fn puma560() -> ArmModel {
        match ArmModel::new(puma560_spec("puma560", Pose::identity())) {
            Ok(m) => m,
            Err(e) => unreachable!("puma560 preset invalid: {e}"),
        }
    }
}
