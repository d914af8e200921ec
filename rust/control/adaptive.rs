//! Adaptive control of the object (Slotine & Li), on the object-space regressor of
//! eqs. (39)-(40):
//! `tau_bar = Y_bar(xi, xi_dot, zeta, zeta_dot) rho_hat - K_D sigma`,
//! `rho_hat_dot = -Gamma Y_bar^T sigma`.
//!
//! With `V = 1/2 sigma^T M_bar sigma + 1/2 rho_tilde^T Gamma^-1 rho_tilde` and
//! `M_bar_dot - 2 C_bar` skew, `V_dot = -sigma^T K_D sigma` in continuous time (tested on
//! the exact plant below). All `10 n1 + 10 n2 + 10` (110 for the paper pair) standard
//! parameters are adapted; only about 29 per arm are identifiable, the others drift in
//! the regressor's null space without changing the torque.
//!
//! The estimate is integrated by explicit Euler over the control period `dt`, with the
//! regressor of the current sample, after the torque of the sample has been computed
//! with the previous estimate (the torque of a sample never depends on itself).

use super::pd::reference_inertia_diagonal;
use super::{check_period, check_gains, Controller, Measurement, ObjectSpace, Reference};
use crate::closed_chain::DualArmModel;
use crate::error::Result;
use crate::object_model::{regressor_products, system_parameters};

/// Gains of the adaptive law.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveGains {
    /// (k) diagonal of `A`, 1/s.
    pub a: Vec<f64>,
    /// (k) diagonal of `K_D` (N s/m, N m s/rad).
    pub kd: Vec<f64>,
    /// (P) diagonal of the adaptation gain `Gamma`; a zero freezes that parameter.
    pub gamma: Vec<f64>,
}

impl AdaptiveGains {
    /// `A = a_rate`, `K_D = kd_rate M_ii` (as [`super::RobustGains::from_model`]) and
    /// `Gamma = gamma I`.
    pub fn from_model(model: &DualArmModel, a_rate: f64, kd_rate: f64, gamma: f64) -> Result<AdaptiveGains> {
        let diag = reference_inertia_diagonal(model)?;
        let p = system_parameters(model).len();
        Ok(AdaptiveGains {
            a: vec![a_rate; diag.len()],
            kd: diag.iter().map(|m| kd_rate * m).collect(),
            gamma: vec![gamma; p],
        })
    }

    /// `A = 10/s`, `K_D = 20/s M_ii`, `Gamma = 2 I`: a mass parameter's regressor column is
    /// about g = 9.81 m/s^2 times a lever of order one, so a 1 cm/s filtered error moves
    /// it by 0.2 kg/s: a 20 % mass error of the paper's 1-2 kg links is learnt in about a
    /// second, while the learning loop stays slower than the 20/s of `K_D`.
    pub fn default_for(model: &DualArmModel) -> Result<AdaptiveGains> {
        AdaptiveGains::from_model(model, 10.0, 20.0, 2.0)
    }
}

/// The adaptive law.
#[derive(Debug, Clone)]
pub struct Adaptive {
    pub gains: AdaptiveGains,
    pub space: ObjectSpace,
    /// (P) parameter estimate `rho_hat`, starting at the controller model's own
    /// parameters (so an uncertain model starts wrong).
    pub rho_hat: Vec<f64>,
    /// (P) `Y_bar^T sigma` of the sample, then the updated estimates before they
    /// replace `rho_hat` ([`super::check_update`]).
    yt_sigma: Vec<f64>,
}

impl Adaptive {
    pub fn new(model: DualArmModel, gains: AdaptiveGains) -> Result<Adaptive> {
        let rho_hat = system_parameters(&model);
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("a", &gains.a, k, true)?;
        check_gains("kd", &gains.kd, k, true)?;
        check_gains("gamma", &gains.gamma, rho_hat.len(), false)?;
        let yt_sigma = vec![0.0; rho_hat.len()];
        Ok(Adaptive { gains, space, rho_hat, yt_sigma })
    }
}

impl Controller for Adaptive {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_adaptive(self, w)
    }

    fn name(&self) -> &'static str {
        "adaptive"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
        check_period(dt)?;
        // Y_bar rho_hat and Y_bar^T sigma by O(n) recursions: neither Y_bar nor the dense
        // M_bar, C_bar is formed.
        self.space.update_kinematics(meas, reference)?;
        let s = &mut self.space;
        s.filtered_error(&self.gains.a, reference);
        regressor_products(&s.model, &mut s.data, &s.xi_dot, &s.zeta, &s.zeta_dot, &self.rho_hat, &s.sigma, &mut s.tau_bar, &mut self.yt_sigma)?;
        for r in 0..s.k() {
            s.tau_bar[r] -= self.gains.kd[r] * s.sigma[r];
        }
        s.distribute(tau)?;
        for ((rho, g), ys) in self.rho_hat.iter().zip(&self.gains.gamma).zip(&mut self.yt_sigma) {
            *ys = rho - dt * g * *ys;
        }
        super::check_update("adaptive", "rho_hat", &self.yt_sigma)?;
        // The checked estimates become rho_hat; the old ones the next sample's scratch.
        std::mem::swap(&mut self.rho_hat, &mut self.yt_sigma);
        Ok(())
    }

    fn estimates(&self) -> &[f64] {
        &self.rho_hat
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = Adaptive::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut Adaptive| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        vec![("a", g.a.clone()), ("kd", g.kd.clone()), ("gamma", g.gamma.clone())]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testing::{self, Path};
    use crate::object_model::{object_model, ObjectModelData};

    /// Holding at the path's end, a fixed wrong model leaves a steady error (its weight
    /// error over `K_D A`); adaptation removes it. Compared against the same law with
    /// `Gamma = 0`, which is a fixed-model passivity law.
    #[test]
    fn uncertain_model_error_converges_where_the_frozen_law_sags() {
        let truth = DualArmModel::paper().unwrap();
        let belief = testing::uncertain_model();
        let run = |gamma: f64| {
            let mut g = AdaptiveGains::default_for(&belief).unwrap();
            g.gamma.fill(gamma);
            let mut law = Adaptive::new(belief.clone(), g).unwrap();
            testing::track(&mut law, &truth, [0.0; 6], &Path::paper(2.0), 6.0, 1e-3, |_, _| {}).unwrap()
        };
        let frozen = run(0.0);
        let adaptive = run(AdaptiveGains::default_for(&belief).unwrap().gamma[0]);
        let (ef, ea) = (frozen.final_error(), adaptive.final_error());
        println!("final error: frozen {ef:.3e}, adaptive {ea:.3e}; peak adaptive {:.3e}", adaptive.peak_error());
        // Frozen: the z weight error (~20 % of G_z = 32 N) over K_D A (20/s * ~280 kg *
        // 10/s) is ~1e-4 m; adaptation acts like an integral and removes it.
        assert!(ef > 1e-4, "the frozen wrong model should sag: {ef:.3e}");
        assert!(ea < 0.02 * ef, "adaptation should remove most of it: {ea:.3e} against {ef:.3e}");
        // and the error keeps falling in the hold phase
        assert!(ea < adaptive.peak_error_after(3.0) + 1e-12);
    }

    /// `V = 1/2 sigma^T M_bar sigma + 1/2 rho_tilde^T Gamma^-1 rho_tilde` with the plant's
    /// own `M_bar` and parameters is non-increasing, and more: `V(t) - V(0)` equals
    /// `-int sigma^T K_D sigma dt` to the integration error (a wrong adaptation sign or a
    /// missing term breaks the balance by O(1)). 5 kHz sampling keeps the zero-order-hold
    /// and Euler errors small.
    #[test]
    fn lyapunov_function_is_non_increasing_and_balances_the_dissipation() {
        let truth = DualArmModel::paper().unwrap();
        let belief = testing::uncertain_model();
        let gains = AdaptiveGains::default_for(&belief).unwrap();
        let a = gains.a.clone();
        let kd = gains.kd.clone();
        let gamma = gains.gamma.clone();
        let rho = system_parameters(&truth);
        let mut law = Adaptive::new(belief, gains).unwrap();
        let mut data = ObjectModelData::new(&truth);
        let path = Path::paper(2.0);
        let free = truth.free.free.clone();
        let mut v_hist: Vec<(f64, f64, f64)> = Vec::new(); // t, V, sigma^T K_D sigma
        let dt = 2e-4;
        testing::track(&mut law, &truth, [0.005, 0.0, -0.005, 0.02, 0.01, 0.0], &path, 1.5, dt, |plant, c| {
            let (x0, xd) = plant.object_state().unwrap();
            let t = plant.state.t;
            let (mut r, mut rd, mut rdd) = (vec![0.0; 4], vec![0.0; 4], vec![0.0; 4]);
            path.at(t, &mut r, &mut rd, &mut rdd);
            let xi: Vec<f64> = free.iter().map(|&i| x0[i]).collect();
            let xi_dot: Vec<f64> = free.iter().map(|&i| xd[i]).collect();
            for i in 0..2 {
                data.chain.q[i].copy_from_slice(&plant.state.q.as_slice()[5 * i..5 * i + 5]);
            }
            data.chain.x0 = x0;
            object_model(&truth, &mut data, &xi, &xi_dot).unwrap();
            let sigma: Vec<f64> = (0..4).map(|j| (xi_dot[j] - rd[j]) + a[j] * (xi[j] - r[j])).collect();
            let mut v = 0.0;
            let mut diss = 0.0;
            for i in 0..4 {
                diss += kd[i] * sigma[i] * sigma[i];
                for j in 0..4 {
                    v += 0.5 * sigma[i] * data.m_bar[(i, j)] * sigma[j];
                }
            }
            let est = c.estimates();
            for p in 0..rho.len() {
                let d = est[p] - rho[p];
                v += 0.5 * d * d / gamma[p];
            }
            v_hist.push((t, v, diss));
        })
        .unwrap();
        let v0 = v_hist[0].1;
        let mut integral = 0.0;
        let mut worst_rise: f64 = 0.0;
        let mut worst_balance: f64 = 0.0;
        for w in v_hist.windows(2) {
            integral += 0.5 * (w[0].2 + w[1].2) * dt;
            worst_rise = worst_rise.max(w[1].1 - w[0].1);
            worst_balance = worst_balance.max((w[1].1 - v0 + integral).abs());
        }
        let v_end = v_hist.last().unwrap().1;
        println!("V(0) = {v0:.4e}, V(end) = {v_end:.4e}, dissipated {integral:.4e}, worst rise {worst_rise:.3e}, worst balance {worst_balance:.3e}");
        assert!(v_end < v0, "V must decrease: {v0:.4e} -> {v_end:.4e}");
        assert!(worst_rise < 1e-4 * v0, "V rose by {worst_rise:.3e} in one sample (V0 = {v0:.3e})");
        assert!(integral > 0.1 * (v0 - v_end), "the dissipation must account for the decrease");
        assert!(worst_balance < 0.02 * (v0 - v_end), "V(t) - V(0) + int sigma K_D sigma drifted by {worst_balance:.3e}");
    }

    /// One sample equals the law written with the dense regressor (the dense object model
    /// and `Y_bar` built column by column, then multiplied): `tau_bar = Y_bar rho_hat -
    /// K_D sigma` and `rho_hat - dt Gamma Y_bar^T sigma`, to 1e-12, for the model's own
    /// parameters and for an estimate that has drifted away from any rigid body.
    #[test]
    fn one_sample_equals_the_dense_regressor_law() {
        use crate::object_model::regressor;
        let model = DualArmModel::paper().unwrap();
        let gains = AdaptiveGains::default_for(&model).unwrap();
        let mut law = Adaptive::new(model.clone(), gains.clone()).unwrap();
        let testing::SampleCase { q, qd, x0, x0_dot, xi_d, xi_d_dot, xi_d_ddot, xi, xi_dot } = testing::SampleCase::at_reference(&model);
        let dt = 1e-3;
        let p = law.rho_hat.len();
        for (trial, rho) in [system_parameters(&model), (0..p).map(|i| ((i * 37 % 11) as f64 - 5.0) * 0.3).collect::<Vec<f64>>()].into_iter().enumerate() {
            law.rho_hat = rho.clone();
            let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &x0_dot, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
            let r = Reference { xi: &xi_d, xi_dot: &xi_d_dot, xi_ddot: &xi_d_ddot };
            let mut tau = [0.0; 10];
            law.compute(&meas, &r, dt, &mut tau).unwrap();
            let mut data = ObjectModelData::new(&model);
            object_model(&model, &mut data, &xi, &xi_dot).unwrap();
            let zeta: Vec<f64> = (0..4).map(|j| xi_d_dot[j] - gains.a[j] * (xi[j] - xi_d[j])).collect();
            let zeta_dot: Vec<f64> = (0..4).map(|j| xi_d_ddot[j] - gains.a[j] * (xi_dot[j] - xi_d_dot[j])).collect();
            let sigma: Vec<f64> = (0..4).map(|j| xi_dot[j] - zeta[j]).collect();
            regressor(&model, &mut data, &zeta, &zeta_dot).unwrap();
            let y_rho = &data.y_bar * nalgebra::DVector::from_column_slice(&rho);
            let yt_s = data.y_bar.transpose() * nalgebra::DVector::from_column_slice(&sigma);
            let scale = y_rho.amax();
            for j in 0..4 {
                let want = y_rho[j] - gains.kd[j] * sigma[j];
                assert!((law.tau_bar()[j] - want).abs() < 1e-12 * scale, "trial {trial}: tau_bar[{j}] {} vs {want}", law.tau_bar()[j]);
            }
            // The increments (the subtraction of rho costs ~1e-16 |rho| each).
            let step = yt_s.amax() * dt * gains.gamma[0];
            assert!(step > 1e-6);
            for c in 0..p {
                let want = -dt * gains.gamma[c] * yt_s[c];
                assert!((law.rho_hat[c] - rho[c] - want).abs() < 1e-10 * step, "trial {trial}: rho_hat[{c}]");
            }
        }
    }

    /// `from_model` is what its docs say: `A = a_rate`, `K_D = kd_rate M_ii` with `M_ii`
    /// the diagonal of `M_bar` at the reference pose (evaluated here), `Gamma = gamma I`
    /// over all `10 n1 + 10 n2 + 10` parameters; `default_for` is (10, 20, 2).
    #[test]
    fn gains_follow_their_documented_numbers() {
        let model = testing::uncertain_model();
        let mut data = ObjectModelData::new(&model);
        let xi: Vec<f64> = model.free.free.iter().map(|&i| model.reference_pose[i]).collect();
        object_model(&model, &mut data, &xi, &[0.0; 4]).unwrap();
        let g = AdaptiveGains::from_model(&model, 7.0, 13.0, 0.5).unwrap();
        for j in 0..4 {
            assert!((g.kd[j] / data.m_bar[(j, j)] - 13.0).abs() < 1e-12, "kd[{j}] = {} for M_jj = {}", g.kd[j], data.m_bar[(j, j)]);
        }
        assert_eq!(g.a, vec![7.0; 4]);
        assert_eq!(g.gamma, vec![0.5; 10 * 5 + 10 * 5 + 10]);
        assert_eq!(AdaptiveGains::default_for(&model).unwrap(), AdaptiveGains::from_model(&model, 10.0, 20.0, 2.0).unwrap());
    }

    #[test]
    fn estimates_start_at_the_model_parameters() {
        let belief = testing::uncertain_model();
        let law = Adaptive::new(belief.clone(), AdaptiveGains::default_for(&belief).unwrap()).unwrap();
        assert_eq!(law.estimates(), system_parameters(&belief).as_slice());
        assert_eq!(law.estimates().len(), 110);
    }

    #[test]
    fn bad_gains_and_reference_are_errors() {
        let model = DualArmModel::paper().unwrap();
        let base = AdaptiveGains::default_for(&model).unwrap();
        let mut g = base.clone();
        g.gamma.truncate(10);
        let e = Adaptive::new(model.clone(), g).unwrap_err().to_string();
        assert!(e.starts_with("gamma") && e.contains("length 110"), "{e}");
        let mut g = base.clone();
        g.gamma[7] = -1.0;
        assert!(Adaptive::new(model.clone(), g).unwrap_err().to_string().starts_with("gamma"));
        let mut g = base.clone();
        g.kd[3] = f64::INFINITY;
        assert!(Adaptive::new(model.clone(), g).unwrap_err().to_string().starts_with("kd"));
        let mut g = base.clone();
        g.a[0] = -1.0;
        assert!(Adaptive::new(model.clone(), g).unwrap_err().to_string().starts_with("a:"));
        let mut law = Adaptive::new(model, base).unwrap();
        testing::wrong_reference_is_an_error(&mut law);
    }

    #[test]
    fn compute_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut law = Adaptive::new(model.clone(), AdaptiveGains::default_for(&model).unwrap()).unwrap();
        testing::assert_compute_does_not_allocate(&mut law);
    }
}
