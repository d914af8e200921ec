//! Preset dual-arm systems and their options: `DualArm.paper(...)` and a scenario's
//! `[system]` table.
//!
//! A preset (`paper`, `puma560`) fixes an arm and a geometry known to work: the two base
//! poses, the grasps, the plate, the branch reference `home` and the `reference_pose`
//! at which the free coordinates are computed. Every part can be replaced; a custom arm
//! (a DH table) takes the paper's bases and grasps unless given, and needs `home` and
//! `reference_pose`, which no preset can guess for it.

use nalgebra::Matrix3;

use crate::closed_chain::{object_pose, DualArmModel, DualArmSpec, PAPER_HOME_1, PAPER_HOME_2, PAPER_INITIAL_POSE};
use crate::error::{Error, Result};
use crate::model::presets::{paper_arm_spec, puma560_spec};
use crate::model::ArmModel;
use crate::payload::Payload;
use crate::spatial::{Mat3, Pose, Vec3};

/// The arm presets a system can be built of, by name.
pub const ARM_PRESETS: [&str; 2] = ["paper", "puma560"];

/// Which arm both robots are.
#[derive(Debug, Clone)]
pub enum ArmChoice {
    /// A named preset of [`ARM_PRESETS`].
    Preset(String),
    /// An arm given by its DH table and links (its own base is replaced by the base
    /// option, or the paper's bases).
    Custom(ArmModel),
}

/// Options of a preset system; `None` keeps the preset's value.
#[derive(Debug, Clone)]
pub struct SystemOptions {
    pub arm: ArmChoice,
    /// Robot 2's arm where it differs from robot 1's (`None`: both are `arm`). Two
    /// different arms take `home` and `reference_pose` as a custom arm does; the bases,
    /// grasps and plate default to `arm`'s preset (or the paper's).
    pub arm2: Option<ArmChoice>,
    /// The whole payload (excludes the `plate_*` options).
    pub payload: Option<Payload>,
    /// kg: a uniform cuboid of `plate_size` (or the preset's size) of this mass.
    pub plate_mass: Option<f64>,
    /// m, (length along object x, width along y, thickness along z).
    pub plate_size: Option<[f64; 3]>,
    /// kg m^2, inertia about the centre of mass in object axes (replaces the cuboid's).
    pub plate_inertia: Option<Mat3>,
    /// Base pose of each robot in the world.
    pub bases: [Option<Pose>; 2],
    /// Tool frame of each robot in the object frame.
    pub grasps: [Option<Pose>; 2],
    /// Branch reference of each robot (joint vectors).
    pub home: [Option<Vec<f64>>; 2],
    /// Feasible object pose at which the free coordinates are computed.
    pub reference_pose: Option<[f64; 6]>,
}

impl Default for SystemOptions {
    fn default() -> Self {
        SystemOptions {
            arm: ArmChoice::Preset("paper".into()),
            arm2: None,
            payload: None,
            plate_mass: None,
            plate_size: None,
            plate_inertia: None,
            bases: [None, None],
            grasps: [None, None],
            home: [None, None],
            reference_pose: None,
        }
    }
}

/// Robot 2's base in the PUMA-560 pair: 1.2 m along world x, turned by pi about z, so
/// that the two arms face each other across the plate.
pub const PUMA_BASE_2_X: f64 = 1.2;
/// Branch reference of either PUMA (the pair is mirror-symmetric: the same joints hold
/// the plate at the reference pose): shoulder turned 0.3 rad towards the plate (it
/// cancels the 0.15 m shoulder offset `d3`), upper arm raised 0.65 rad, elbow at 2.85
/// rad (forearm reaching forward and down, "elbow up"), wrist 0.3, 1.25, 3.0 rad. At
/// the reference pose the arm's Jacobian has singular values 0.26 to 1.8 (condition
/// 7.0): far from the wrist, elbow and shoulder singularities.
pub const PUMA_HOME: [f64; 6] = [0.3, 0.65, 2.85, 0.3, 1.25, 3.0];
/// Reference pose of the PUMA pair: plate level, its centre 0.6 m ahead of robot 1's
/// shoulder (half-way to robot 2) and 0.15 m below it; each wrist centre 0.5 m from its
/// shoulder horizontally, mid-range of the 0.86 m reach.
pub const PUMA_REFERENCE_POSE: [f64; 6] = [0.6, 0.0, -0.15, 0.0, 0.0, 0.0];
/// The PUMA pair's default plate: 0.20 m x 0.15 m x 0.012 m, 1 kg (about aluminium).
pub const PUMA_PLATE: ([f64; 3], f64) = ([0.20, 0.15, 0.012], 1.0);
/// The paper's plate: 0.16 m x 0.10 m x 0.005 m (thickness assumed), 0.25 kg.
pub const PAPER_PLATE: ([f64; 3], f64) = ([0.16, 0.10, 0.005], 0.25);

fn turned(x: f64) -> Pose {
    Pose::new(Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0), Vec3::new(x, 0.0, 0.0))
}

/// Grasps at `(-+half, 0, 0)` of the plate, approach axes (tool z) along the plate's x
/// axis pointing at its centre, tool x axes along the plate's z axis (the paper's).
fn end_grasps(half: f64) -> [Pose; 2] {
    [
        Pose::new(Matrix3::new(0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 1.0, 0.0, 0.0), Vec3::new(-half, 0.0, 0.0)),
        Pose::new(Matrix3::new(0.0, 0.0, -1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0), Vec3::new(half, 0.0, 0.0)),
    ]
}

fn bad(what: &'static str, reason: String) -> Error {
    Error::InvalidArgument { what, reason }
}

/// The payload the options describe.
fn payload(o: &SystemOptions, preset: ([f64; 3], f64)) -> Result<Payload> {
    if let Some(p) = &o.payload {
        if o.plate_mass.is_some() || o.plate_size.is_some() || o.plate_inertia.is_some() {
            return Err(bad("payload", "give either payload or plate_mass / plate_size / plate_inertia, not both".into()));
        }
        return Ok(*p);
    }
    if o.plate_size.is_some() && o.plate_inertia.is_some() {
        // The size only makes a uniform cuboid's inertia: with an inertia it would be unused.
        return Err(bad("plate_inertia", "give plate_size (a uniform cuboid) or plate_inertia, not both".into()));
    }
    let mass = o.plate_mass.unwrap_or(preset.1);
    if !(mass.is_finite() && mass > 0.0) {
        return Err(bad("plate_mass", format!("must be a positive mass in kg, got {mass}")));
    }
    let size = o.plate_size.unwrap_or(preset.0);
    for (i, s) in size.iter().enumerate() {
        if !(s.is_finite() && *s > 0.0) {
            return Err(bad("plate_size", format!("entry {i} must be a positive length in m, got {s}")));
        }
    }
    // The payload's own checks, blamed on the argument that gave the value refused.
    let blame = |shape: &'static str| {
        move |e: Error| match &e {
            Error::InvalidModel { field: "mass", .. } => bad("plate_mass", e.to_string()),
            _ => bad(shape, e.to_string()),
        }
    };
    match &o.plate_inertia {
        Some(i) => Payload::new(mass, Vec3::zeros(), *i).map_err(blame("plate_inertia")),
        None => Payload::cuboid(size[0], size[1], size[2], mass).map_err(blame("plate_size")),
    }
}

/// The preset an arm choice names (`None` for an arm of one's own), checked.
fn preset_of<'a>(choice: &'a ArmChoice, what: &'static str) -> Result<Option<&'a str>> {
    match choice {
        ArmChoice::Preset(n) => match n.as_str() {
            "paper" | "puma560" => Ok(Some(n.as_str())),
            other => Err(bad(
                what,
                format!("unknown arm preset {other:?} (known: {}; or give an Arm / a DH table)", ARM_PRESETS.join(", ")),
            )),
        },
        ArmChoice::Custom(_) => Ok(None),
    }
}

/// Builds the system the options describe (validated like `DualArmModel::new`).
pub fn build(o: &SystemOptions) -> Result<DualArmModel> {
    let preset = preset_of(&o.arm, "arm")?;
    // Robot 2's arm: the same as robot 1's unless given; the same preset given twice is
    // still the preset pair (its home and reference pose apply).
    let second = o.arm2.as_ref().unwrap_or(&o.arm);
    let preset2 = preset_of(second, "arm2")?;
    let pair_preset = match (o.arm2.is_some(), preset, preset2) {
        (false, p, _) => p,
        (true, Some(a), Some(b)) if a == b => Some(a),
        _ => None,
    };
    let (bases, grasps, home, reference, plate): ([Pose; 2], [Pose; 2], Option<[Vec<f64>; 2]>, Option<[f64; 6]>, _) = match preset {
        Some("puma560") => (
            [Pose::identity(), turned(PUMA_BASE_2_X)],
            end_grasps(0.1),
            Some([PUMA_HOME.to_vec(), PUMA_HOME.to_vec()]),
            Some(PUMA_REFERENCE_POSE),
            PUMA_PLATE,
        ),
        Some(_) => (
            [Pose::identity(), turned(0.5)],
            end_grasps(0.08),
            Some([PAPER_HOME_1.to_vec(), PAPER_HOME_2.to_vec()]),
            Some(PAPER_INITIAL_POSE),
            PAPER_PLATE,
        ),
        None => ([Pose::identity(), turned(0.5)], end_grasps(0.08), None, None, PAPER_PLATE),
    };
    // Two different arms: the branch references and the reference pose are the user's.
    let (home, reference) = if pair_preset.is_some() || o.arm2.is_none() { (home, reference) } else { (None, None) };
    let pick = |i: usize, o: &Option<Pose>, d: &[Pose; 2]| o.unwrap_or(d[i]);
    let bases = [pick(0, &o.bases[0], &bases), pick(1, &o.bases[1], &bases)];
    let grasps = [pick(0, &o.grasps[0], &grasps), pick(1, &o.grasps[1], &grasps)];
    let name = ["robot1", "robot2"];
    let mut arms: Vec<ArmModel> = Vec::with_capacity(2);
    for (i, (choice, preset)) in [(&o.arm, preset), (second, preset2)].into_iter().enumerate() {
        let arm = match (choice, preset) {
            (ArmChoice::Custom(a), _) => {
                let mut a = a.with_base(bases[i])?;
                a.name = name[i].to_string();
                a
            }
            (_, Some("puma560")) => ArmModel::new(puma560_spec(name[i], bases[i]))?,
            _ => ArmModel::new(paper_arm_spec(name[i], bases[i]))?,
        };
        arms.push(arm);
    }
    let home = match (&o.home, home) {
        ([Some(a), Some(b)], _) => [a.clone(), b.clone()],
        ([a, b], Some(d)) => [a.clone().unwrap_or_else(|| d[0].clone()), b.clone().unwrap_or_else(|| d[1].clone())],
        _ => {
            return Err(bad(
                "home",
                "is required with a custom arm or two different arms: one joint vector per robot near the branch it should hold the plate on (e.g. the joints of a sketch of the set-up)".into(),
            ))
        }
    };
    let reference_pose = o.reference_pose.or(reference).ok_or_else(|| {
        bad("reference_pose", "is required with a custom arm or two different arms: an object pose both robots can hold from their home branches".into())
    })?;
    let [a1, a2]: [ArmModel; 2] = match arms.try_into() {
        Ok(a) => a,
        Err(_) => return Err(bad("arm", "internal: two arms expected".into())),
    };
    DualArmModel::new(DualArmSpec {
        arms: [a1, a2],
        payload: payload(o, plate)?,
        grasps,
        home,
        reference_pose,
    })
}

/// The pose `[x, y, z, roll, pitch, yaw]` (m, rad, `R = Rz(yaw) Ry(pitch) Rx(roll)`) as
/// a rigid transform: how a scenario file writes base poses and grasps.
pub fn pose_from_coordinates(x: &[f64; 6]) -> Pose {
    object_pose(&nalgebra::Vector6::from_row_slice(x))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::DualArmData;

    #[test]
    fn paper_defaults_are_the_paper_system() {
        let a = build(&SystemOptions::default()).unwrap();
        let b = DualArmModel::paper().unwrap();
        assert_eq!(a.arms, b.arms);
        assert_eq!(a.payload.mass, b.payload.mass);
        assert_eq!(a.payload.inertia, b.payload.inertia);
        assert_eq!(a.grasps[0].to_matrix(), b.grasps[0].to_matrix());
        assert_eq!(a.grasps[1].to_matrix(), b.grasps[1].to_matrix());
        assert_eq!(a.reference_joints, b.reference_joints);
        assert_eq!(a.free, b.free);
    }

    #[test]
    fn puma_pair_has_six_free_coordinates_and_holds_the_plate_exactly() {
        let o = SystemOptions {
            arm: ArmChoice::Preset("puma560".into()),
            ..Default::default()
        };
        let m = build(&o).unwrap();
        assert_eq!(m.free.free, vec![0, 1, 2, 3, 4, 5]);
        assert!((m.payload.mass - 1.0).abs() < 1e-15);
        // Independent check: each tool's world pose from forward kinematics equals the
        // object pose composed with the grasp.
        let mut d = DualArmData::new(&m);
        for i in 0..2 {
            let arm = &m.arms[i];
            crate::kinematics::forward_kinematics(arm, &mut d.arm[i], &m.reference_joints[i]);
            let tool = d.arm[i].tool_world(arm).to_matrix();
            let want = object_pose(&m.reference_pose).compose(&m.grasps[i]).to_matrix();
            assert!((tool - want).abs().max() < 1e-9, "robot {}", i + 1);
            // The preset's home is the branch (the solution is near it).
            for (q, h) in m.reference_joints[i].iter().zip(PUMA_HOME.iter()) {
                assert!((q - h).abs() < 0.1, "{q} vs {h}");
            }
            // Far from singular.
            crate::kinematics::jacobian(arm, &mut d.arm[i]);
            let s = d.arm[i].jacobian.clone().singular_values();
            assert!(s.min() > 0.1, "robot {}: sigma_min {}", i + 1, s.min());
        }
        // Mirror symmetry: both arms take the same joints.
        for (a, b) in m.reference_joints[0].iter().zip(&m.reference_joints[1]) {
            assert!((a - b).abs() < 1e-8);
        }
    }

    #[test]
    fn plate_options_build_a_cuboid_or_take_an_inertia() {
        let o = SystemOptions {
            plate_mass: Some(1.0),
            plate_size: Some([0.3, 0.2, 0.01]),
            ..Default::default()
        };
        let m = build(&o).unwrap();
        // Uniform box: Izz = m (a^2 + b^2) / 12.
        assert!((m.payload.inertia[(2, 2)] - (0.09 + 0.04) / 12.0).abs() < 1e-15);
        let i = Mat3::from_diagonal(&Vec3::new(0.01, 0.02, 0.025));
        let m = build(&SystemOptions {
            plate_inertia: Some(i),
            ..Default::default()
        })
        .unwrap();
        assert_eq!(m.payload.inertia, i);
        assert!((m.payload.mass - 0.25).abs() < 1e-15);
    }

    #[test]
    fn errors_name_the_option() {
        let e = build(&SystemOptions {
            arm: ArmChoice::Preset("ur5".into()),
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("arm:") && e.contains("puma560"), "{e}");
        let e = build(&SystemOptions {
            plate_mass: Some(-1.0),
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("plate_mass:"), "{e}");
        let e = build(&SystemOptions {
            arm: ArmChoice::Custom(ArmModel::paper()),
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("home:"), "{e}");
    }
}
