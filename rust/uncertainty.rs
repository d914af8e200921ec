//! The controller's model when it differs from the plant's: factors on the inertial
//! parameters of a system (DESIGN.md §4, uncertainty).

use crate::closed_chain::DualArmModel;
use crate::error::Result;
use crate::model::Link;
use crate::payload::Payload;
use crate::sim::positive;

/// Factors on the inertial parameters of a system: the controller's belief when it
/// differs from the plant (DESIGN.md §4, uncertainty). Masses and inertias about the
/// centres of mass scale separately; centres of mass stay. All 1 by default (exact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InertialScale {
    pub payload_mass: f64,
    pub payload_inertia: f64,
    pub link_mass: f64,
    pub link_inertia: f64,
}

impl Default for InertialScale {
    fn default() -> Self {
        InertialScale {
            payload_mass: 1.0,
            payload_inertia: 1.0,
            link_mass: 1.0,
            link_inertia: 1.0,
        }
    }
}

/// `model` with its payload's and both arms' links' masses and inertias scaled by
/// `scale` (e.g. `payload_mass = 0.8`: the controller believes the 0.25 kg plate is
/// 0.2 kg). Kinematics, grasps, free coordinates and gravity are unchanged.
pub fn scaled_model(model: &DualArmModel, scale: &InertialScale) -> Result<DualArmModel> {
    for (what, v) in [
        ("payload_mass scale", scale.payload_mass),
        ("payload_inertia scale", scale.payload_inertia),
        ("link_mass scale", scale.link_mass),
        ("link_inertia scale", scale.link_inertia),
    ] {
        positive(what, v)?;
    }
    let mut m = model.clone();
    for i in 0..2 {
        let links: Vec<Link> = model.arms[i]
            .links
            .iter()
            .map(|l| Link {
                mass: l.mass * scale.link_mass,
                com: l.com,
                inertia: l.inertia * scale.link_inertia,
            })
            .collect();
        m.arms[i] = model.arms[i].with_links(links)?;
    }
    let p = &model.payload;
    m.payload = Payload::new(p.mass * scale.payload_mass, p.com, p.inertia * scale.payload_inertia)?;
    Ok(m)
}
