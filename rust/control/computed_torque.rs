//! Computed torque (inverse dynamics) control of the object, the paper's ref. \[10\]:
//! `tau_bar = M_hat (xi_d_ddot - K_d x_tilde_dot - K_p x_tilde) + C_hat xi_dot + G_hat`.
//!
//! With an exact model the loop is linear and decoupled,
//! `x_tilde_ddot + K_d x_tilde_dot + K_p x_tilde = 0`, so the gains are accelerations per
//! unit error (1/s^2, 1/s) and need no inertia scaling.

use super::{check_gains, Controller, Measurement, ObjectSpace, Reference};
use crate::closed_chain::DualArmModel;
use crate::error::Result;

/// Gains per free coordinate: `kp` in 1/s^2, `kd` in 1/s.
#[derive(Debug, Clone, PartialEq)]
pub struct ComputedTorqueGains {
    pub kp: Vec<f64>,
    pub kd: Vec<f64>,
}

impl ComputedTorqueGains {
    /// The error dynamics of natural frequency `omega` (rad/s) and damping ratio `zeta` on
    /// each of `k` coordinates: `kp = omega^2`, `kd = 2 zeta omega`.
    pub fn from_bandwidth(k: usize, omega: f64, zeta: f64) -> ComputedTorqueGains {
        ComputedTorqueGains {
            kp: vec![omega * omega; k],
            kd: vec![2.0 * zeta * omega; k],
        }
    }

    /// 10 rad/s, critically damped (as [`super::PdGains::default_for`]): fast against the
    /// paper's few-second paths, and far below the 1 kHz loop's limit.
    pub fn default_for(model: &DualArmModel) -> ComputedTorqueGains {
        ComputedTorqueGains::from_bandwidth(model.free.free.len(), 10.0, 1.0)
    }
}

/// The computed-torque law.
#[derive(Debug, Clone)]
pub struct ComputedTorque {
    pub gains: ComputedTorqueGains,
    pub space: ObjectSpace,
    /// (k) commanded object acceleration `xi_d_ddot - K_d x_tilde_dot - K_p x_tilde`.
    pub acceleration: Vec<f64>,
}

impl ComputedTorque {
    pub fn new(model: DualArmModel, gains: ComputedTorqueGains) -> Result<ComputedTorque> {
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("kp", &gains.kp, k, false)?;
        check_gains("kd", &gains.kd, k, false)?;
        Ok(ComputedTorque {
            gains,
            space,
            acceleration: vec![0.0; k],
        })
    }
}

impl Controller for ComputedTorque {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_computed_torque(self, w)
    }

    fn name(&self) -> &'static str {
        "computed_torque"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, _dt: f64, tau: &mut [f64]) -> Result<()> {
        // M_hat a + C_hat xi_dot + G_hat by the Slotine-Li recursion: no M_bar or C_bar formed.
        self.space.update_kinematics(meas, reference)?;
        let s = &mut self.space;
        for j in 0..s.k() {
            self.acceleration[j] = reference.xi_ddot[j] - self.gains.kd[j] * s.e_dot[j] - self.gains.kp[j] * s.e[j];
        }
        crate::object_model::object_force(&s.model, &mut s.data, &s.xi_dot, &s.xi_dot, &self.acceleration, &mut s.tau_bar)?;
        s.distribute(tau)
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = ComputedTorque::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut ComputedTorque| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        vec![("kp", g.kp.clone()), ("kd", g.kd.clone())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testing::{self, Path};

    /// With the exact model the error obeys `e'' + kd e' + kp e = 0`; from a known
    /// initial error `e0` at rest (the path starts at rest) the critically damped
    /// solution is `e(t) = e0 (1 + w t) exp(-w t)`. The loop is sampled at 5 kHz (zero
    /// order hold), so the match is to O(w dt).
    #[test]
    fn exact_model_error_follows_the_closed_form_of_the_pd_dynamics() {
        let model = DualArmModel::paper().unwrap();
        let w = 8.0;
        let gains = ComputedTorqueGains::from_bandwidth(4, w, 1.0);
        let mut ct = ComputedTorque::new(model.clone(), gains).unwrap();
        let offset = [0.004, 0.0, -0.003, 0.02, -0.01, 0.0];
        let e0 = [offset[0], offset[2], offset[3], offset[4]];
        let path = Path::paper(3.0);
        let dt = 2e-4;
        let log = testing::track(&mut ct, &model, offset, &path, 1.5, dt, |_, _| {}).unwrap();
        let mut worst: f64 = 0.0;
        for s in &log.samples {
            let t = s.t;
            for j in 0..4 {
                let closed = e0[j] * (1.0 + w * t) * (-w * t).exp();
                worst = worst.max((s.e[j] - closed).abs() / e0[j].abs());
            }
        }
        // A wrong sign, gain or missing term gives O(1) misfits; 1 % is ~25 w dt.
        assert!(worst < 0.01, "largest error misfit {:.3e} of the initial error", worst);
        // and the error has really decayed (not trivially near the closed form's zero).
        let last = log.samples.last().unwrap();
        let closed_end = (1.0 + w * last.t) * (-w * last.t).exp();
        assert!(closed_end < 0.01);
    }

    #[test]
    fn uncertain_model_still_tracks_but_not_exactly() {
        let truth = DualArmModel::paper().unwrap();
        let belief = testing::uncertain_model();
        let mut ct = ComputedTorque::new(belief, ComputedTorqueGains::default_for(&truth)).unwrap();
        let log = testing::track(&mut ct, &truth, [0.0; 6], &Path::paper(3.0), 3.0, 1e-3, |_, _| {}).unwrap();
        let peak = log.peak_error();
        // The model error is a force disturbance d filtered by 1/(s^2 + kd s + kp): some
        // mm, never the 0.1 m of the path.
        assert!(peak > 1e-5 && peak < 0.02, "peak error {peak:.3e}");
    }

    #[test]
    fn bad_gains_and_reference_are_errors() {
        let model = DualArmModel::paper().unwrap();
        let mut g = ComputedTorqueGains::default_for(&model);
        g.kp[2] = -1.0;
        let e = ComputedTorque::new(model.clone(), g).unwrap_err().to_string();
        assert!(e.contains("kp") && e.contains("entry 2"), "{e}");
        let mut g = ComputedTorqueGains::default_for(&model);
        g.kd.pop();
        let e = ComputedTorque::new(model.clone(), g).unwrap_err().to_string();
        assert!(e.contains("kd") && e.contains("length 4"), "{e}");
        let mut g = ComputedTorqueGains::default_for(&model);
        g.kd[0] = f64::NAN;
        assert!(ComputedTorque::new(model.clone(), g).unwrap_err().to_string().contains("kd"));
        let mut ct = ComputedTorque::new(model.clone(), ComputedTorqueGains::default_for(&model)).unwrap();
        testing::wrong_reference_is_an_error(&mut ct);
    }

    #[test]
    fn compute_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut ct = ComputedTorque::new(model.clone(), ComputedTorqueGains::default_for(&model)).unwrap();
        testing::assert_compute_does_not_allocate(&mut ct);
    }
}
