//! PD control of the object with model-based gravity compensation:
//! `tau_bar = -K_p x_tilde - K_d x_tilde_dot + G_hat`.

use super::{check_gains, Controller, Measurement, ObjectSpace, Reference};
use crate::closed_chain::DualArmModel;
use crate::error::Result;

/// Gains per free coordinate (SI: N/m or N m/rad, and per rate).
#[derive(Debug, Clone, PartialEq)]
pub struct PdGains {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
    /// Add the controller model's `G_bar` (without it a PD loop sags under gravity).
    pub gravity_compensation: GravityCompensation,
}

/// Whether the PD law adds the model's gravity force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum GravityCompensation {
    #[default]
    Model,
    None,
}

impl PdGains {
    /// Gains that give each free coordinate a loop of natural frequency `omega` (rad/s)
    /// and damping ratio `zeta` on the diagonal of the controller model's `M_bar` at its
    /// reference pose: `K_p = M_ii omega^2`, `K_d = 2 zeta omega M_ii`. The plate's
    /// coordinates differ in inertia by four orders (roll is light, x and z carry the
    /// arms), so one number for all would be too soft for x or unstable for roll.
    pub fn from_model(model: &DualArmModel, omega: f64, zeta: f64) -> Result<PdGains> {
        let diag = reference_inertia_diagonal(model)?;
        Ok(PdGains {
            kp: diag.iter().map(|m| m * omega * omega).collect(),
            kd: diag.iter().map(|m| 2.0 * zeta * omega * m).collect(),
            gravity_compensation: GravityCompensation::Model,
        })
    }

    /// [`PdGains::from_model`] with 10 rad/s, critically damped: well inside the 1 kHz
    /// control loop's limit and fast against the paper's few-second paths.
    pub fn default_for(model: &DualArmModel) -> Result<PdGains> {
        PdGains::from_model(model, 10.0, 1.0)
    }
}

/// Diagonal of the model's `M_bar` at its reference pose, at rest (kg or kg m^2).
pub fn reference_inertia_diagonal(model: &DualArmModel) -> Result<Vec<f64>> {
    let mut data = crate::object_model::ObjectModelData::new(model);
    let xi: Vec<f64> = model.free.free.iter().map(|&i| model.reference_pose[i]).collect();
    let zero = vec![0.0; xi.len()];
    crate::object_model::object_model(model, &mut data, &xi, &zero)?;
    Ok((0..xi.len()).map(|i| data.m_bar[(i, i)]).collect())
}

/// The PD law.
#[derive(Debug, Clone)]
pub struct Pd {
    pub gains: PdGains,
    pub space: ObjectSpace,
}

impl Pd {
    pub fn new(model: DualArmModel, gains: PdGains) -> Result<Pd> {
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("kp", &gains.kp, k, false)?;
        check_gains("kd", &gains.kd, k, false)?;
        Ok(Pd { gains, space })
    }
}

impl Controller for Pd {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_pd(self, w)
    }

    fn name(&self) -> &'static str {
        "pd"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, _dt: f64, tau: &mut [f64]) -> Result<()> {
        // PD needs the pose, B and (with compensation) G_hat of its model, nothing more.
        self.space.update_kinematics(meas, reference)?;
        let s = &mut self.space;
        if self.gains.gravity_compensation == GravityCompensation::Model {
            crate::object_model::object_gravity(&s.model, &mut s.data);
        }
        for j in 0..s.k() {
            let g = match self.gains.gravity_compensation {
                GravityCompensation::Model => s.data.g_bar[j],
                GravityCompensation::None => 0.0,
            };
            s.tau_bar[j] = -self.gains.kp[j] * s.e[j] - self.gains.kd[j] * s.e_dot[j] + g;
        }
        s.distribute(tau)
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = Pd::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut Pd| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        vec![("kp", g.kp.clone()), ("kd", g.kd.clone())]
    }

    fn settings(&self) -> Vec<(&'static str, super::Setting)> {
        vec![("gravity_compensation", super::Setting::Flag(self.gains.gravity_compensation == GravityCompensation::Model))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::closed_chain::PAPER_INITIAL_POSE;
    use crate::plant::Plant;

    /// Runs `controller` on the paper plant at 1 kHz (control and plant step alike),
    /// holding the reference `xi_d` from a start offset by `offset`; returns the final
    /// error norm.
    pub(crate) fn regulate(controller: &mut dyn Controller, offset: [f64; 6], seconds: f64) -> f64 {
        let model = DualArmModel::paper().unwrap();
        let mut start = PAPER_INITIAL_POSE;
        for i in 0..6 {
            start[i] += offset[i];
        }
        let mut plant = Plant::new(model.clone(), &start, &[0.0; 6], None).unwrap();
        let free = model.free.free.clone();
        let xi_d: Vec<f64> = free.iter().map(|&i| PAPER_INITIAL_POSE[i]).collect();
        let zeros = vec![0.0; free.len()];
        let mut tau = vec![0.0; 10];
        let dt = 1e-3;
        let mut err = f64::INFINITY;
        for _ in 0..(seconds / dt) as usize {
            let (x0, xd) = plant.object_state().unwrap();
            let q = plant.state.q.clone();
            let qd = plant.state.qd.clone();
            let meas = Measurement {
                t: plant.state.t,
                x0: &x0,
                x0_dot: &xd,
                q: [&q.as_slice()[..5], &q.as_slice()[5..]],
                qd: [&qd.as_slice()[..5], &qd.as_slice()[5..]],
            };
            let r = Reference { xi: &xi_d, xi_dot: &zeros, xi_ddot: &zeros };
            controller.compute(&meas, &r, dt, &mut tau).unwrap();
            plant.step(&tau, dt).unwrap();
            err = free.iter().zip(&xi_d).map(|(&i, d)| (x0[i] - d).powi(2)).sum::<f64>().sqrt();
        }
        err
    }

    #[test]
    fn pd_with_gravity_compensation_regulates_the_plate() {
        let model = DualArmModel::paper().unwrap();
        let gains = PdGains::default_for(&model).unwrap();
        let mut pd = Pd::new(model, gains).unwrap();
        let e = regulate(&mut pd, [0.01, 0.0, -0.01, 0.02, 0.0, 0.0], 3.0);
        assert!(e < 1e-4, "final error {e:.3e}");
    }

    #[test]
    fn pd_without_gravity_compensation_sags() {
        let model = DualArmModel::paper().unwrap();
        let mut gains = PdGains::default_for(&model).unwrap();
        gains.gravity_compensation = GravityCompensation::None;
        let mut pd = Pd::new(model, gains).unwrap();
        let e = regulate(&mut pd, [0.0; 6], 3.0);
        assert!(e > 1e-3, "a PD loop without gravity compensation should sag, error {e:.3e}");
    }
}
