//! Robust passivity-based control of the object, eq. (43):
//! `tau_bar = M_hat zeta_dot + C_hat zeta + G_hat - K_D sigma + u0`, with the robust term
//! `u0 = -(eta^2 / eps) sigma` (eq. 49, high gain) or
//! `u0 = -(eta^2 / (eps + eta ||sigma||)) sigma` (eq. 50, saturating), for a fixed bound
//! `eta` on the model error `||w_tilde||` of eq. (51) and a fixed `eps`.
//!
//! Eq. (49)'s gain does not depend on the error, so a large initial error meets the full
//! `eta^2 / eps` at once: its peak torques are far larger than eq. (50)'s, whose term is
//! bounded by `eta` (DESIGN.md §3.9; tested below).

use super::pd::reference_inertia_diagonal;
use super::{check_gains, check_scalar, Controller, Measurement, ObjectSpace, Reference, RobustWeighting};
use crate::closed_chain::DualArmModel;
use crate::error::{Error, Result};

/// Which robust term `u0` the law adds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobustTerm {
    /// Eq. (49): `u0 = -(eta^2 / eps) sigma`.
    HighGain,
    /// Eq. (50): `u0 = -(eta^2 / (eps + eta ||sigma||)) sigma`, `||u0|| < eta`.
    #[default]
    Saturating,
}

impl RobustTerm {
    pub const ALL: [RobustTerm; 2] = [RobustTerm::Saturating, RobustTerm::HighGain];

    /// The name the constructor's `term` keyword takes.
    pub fn name(self) -> &'static str {
        match self {
            RobustTerm::HighGain => "high_gain",
            RobustTerm::Saturating => "saturating",
        }
    }
}

/// Gains of the robust passivity law.
#[derive(Debug, Clone, PartialEq)]
pub struct RobustGains {
    /// (k) the diagonal of `A` in `sigma = x_tilde_dot + A x_tilde`, 1/s.
    pub a: Vec<f64>,
    /// (k) the diagonal of `K_D`, N s/m or N m s/rad.
    pub kd: Vec<f64>,
    /// Bound on `||w_tilde||` (eq. 51), in the mixed force units of `tau_bar`.
    pub eta: f64,
    /// The boundary-layer width `eps` of eqs. (49)-(50) (N m/s, mixed).
    pub eps: f64,
    pub term: RobustTerm,
    pub weighting: RobustWeighting,
}

impl RobustGains {
    /// `A = a_rate` on every coordinate and `K_D = kd_rate M_ii` with `M_ii` the model's
    /// `M_bar` diagonal at its reference pose, so `sigma` of every coordinate decays at
    /// about `kd_rate` (1/s) whatever its inertia.
    pub fn from_model(model: &DualArmModel, a_rate: f64, kd_rate: f64, eta: f64, eps: f64) -> Result<RobustGains> {
        let diag = reference_inertia_diagonal(model)?;
        Ok(RobustGains {
            a: vec![a_rate; diag.len()],
            kd: diag.iter().map(|m| kd_rate * m).collect(),
            eta,
            eps,
            term: RobustTerm::Saturating,
            weighting: RobustWeighting::Scalar,
        })
    }

    /// `A = 10/s`, `K_D = 20/s M_ii` (`s^2 + 30 s + 200` per coordinate with an exact
    /// model: poles at 10 and 20/s, as fast as the PD default), `eta = 10` (a sixth to a
    /// third of the plate system's `||G_bar||`, 59 N at the paper path's end and 32 N
    /// at its start: a margin for a model off by tens of per cent), `eps = 0.1`, the saturating term, inertia-weighted: the gain stays below
    /// `eta^2 / eps = 1000`, far inside the weighted term's sampled limit
    /// `2 mean(M_ii) / dt` ~ 2.8e5 at 1 kHz. (The scalar term would put up to 1000 on
    /// roll, whose limit is `2 M_roll / dt` ~ 90: it would chatter.)
    pub fn default_for(model: &DualArmModel) -> Result<RobustGains> {
        let mut g = RobustGains::from_model(model, 10.0, 20.0, 10.0, 0.1)?;
        g.weighting = RobustWeighting::Inertia;
        Ok(g)
    }
}

/// The robust passivity-based law.
#[derive(Debug, Clone)]
pub struct Robust {
    pub gains: RobustGains,
    pub space: ObjectSpace,
    /// The scalar gain of `u0` at the last sample (`eta^2/eps` or
    /// `eta^2/(eps + eta ||sigma||)`).
    pub robust_gain: f64,
}

impl Robust {
    pub fn new(model: DualArmModel, gains: RobustGains) -> Result<Robust> {
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("a", &gains.a, k, true)?;
        check_gains("kd", &gains.kd, k, true)?;
        check_scalar("eta", gains.eta, false)?;
        check_scalar("eps", gains.eps, true)?;
        // The term's largest gain eta^2/eps must be a number: an overflow (eta = 1e155,
        // eps = 1e-310) would otherwise turn into a zero or NaN gain at run time.
        let peak = gains.eta * gains.eta / gains.eps;
        if !peak.is_finite() {
            return Err(Error::InvalidArgument {
                what: "eta",
                reason: format!(
                    "the robust gain eta^2/eps = {:e}^2/{:e} overflows double precision; use a smaller eta or a larger eps",
                    gains.eta, gains.eps
                ),
            });
        }
        Ok(Robust {
            gains,
            space,
            robust_gain: 0.0,
        })
    }
}

impl Controller for Robust {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_robust(self, w)
    }

    fn name(&self) -> &'static str {
        "robust"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, _dt: f64, tau: &mut [f64]) -> Result<()> {
        // M_bar only for the inertia weights, from the same pass as the model force.
        self.space.update_kinematics(meas, reference)?;
        let s = &mut self.space;
        let sigma_norm = s.filtered_error(&self.gains.a, reference);
        let force = match self.gains.weighting {
            RobustWeighting::Inertia => crate::object_model::object_inertia_and_force,
            RobustWeighting::Scalar => crate::object_model::object_force,
        };
        force(&s.model, &mut s.data, &s.xi_dot, &s.zeta, &s.zeta_dot, &mut s.tau_bar)?;
        for j in 0..s.k() {
            s.tau_bar[j] -= self.gains.kd[j] * s.sigma[j];
        }
        s.robust_weights(self.gains.weighting);
        self.robust_gain = s.add_robust_term(self.gains.term, self.gains.eta, self.gains.eps, sigma_norm);
        s.distribute(tau)
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = Robust::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut Robust| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        vec![("a", g.a.clone()), ("kd", g.kd.clone()), ("eta", vec![g.eta]), ("eps", vec![g.eps])]
    }

    fn settings(&self) -> Vec<(&'static str, super::Setting)> {
        vec![("term", super::Setting::Choice(self.gains.term.name())), ("weighting", super::Setting::Choice(self.gains.weighting.name()))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testing::{self, Path};

    fn uncertain_run(term: RobustTerm, eta: f64, eps: f64, offset: [f64; 6]) -> testing::Log {
        let truth = DualArmModel::paper().unwrap();
        let belief = testing::uncertain_model();
        let mut g = RobustGains::default_for(&belief).unwrap();
        g.term = term;
        g.eta = eta;
        g.eps = eps;
        g.weighting = RobustWeighting::Inertia;
        let mut law = Robust::new(belief, g).unwrap();
        testing::track(&mut law, &truth, offset, &Path::paper(3.0), 3.5, 1e-3, |_, _| {}).unwrap()
    }

    /// The model error `w_tilde` of the uncertain model (payload x2, links x1.2) is mostly
    /// the excess weight the model believes in: `K_D A` turns a force `d` into an error
    /// `d / (K_D A)`. With `K_D A = 200 M_ii` per coordinate, a weight error of 20 % of
    /// the gravity force `G_ii ~ M_ii g` at most (arms x1.2, the plate's 0.25 kg is small)
    /// gives `0.2 * 9.81 / 200 = 0.01` (m or rad) per coordinate; the bound below is that
    /// with margin, and the path moves 0.1 m and 0.15 rad.
    #[test]
    fn uncertain_model_tracking_error_stays_bounded() {
        for term in [RobustTerm::Saturating, RobustTerm::HighGain] {
            let log = uncertain_run(term, 20.0, 1.0, [0.0; 6]);
            let peak = log.peak_error();
            assert!(peak < 0.02, "{term:?}: peak error {peak:.3e}");
            assert!(log.samples.iter().all(|s| s.e.iter().all(|v| v.is_finite())));
        }
    }

    /// Eq. (50) keeps the term below eta; eq. (49) multiplies the initial filtered error
    /// by eta^2/eps at once: from a 1 cm / 0.05 rad initial error its peak joint torque
    /// is several times eq. (50)'s.
    #[test]
    fn high_gain_term_has_much_larger_peak_torques_than_the_saturating_one() {
        let offset = [0.01, 0.0, -0.01, 0.05, 0.03, 0.0];
        // eta^2/eps = 2e4: below the sampled limit 2 mean(M_ii)/dt ~ 2.8e5 of the
        // inertia-weighted term, so both loops are stable and differ only in the term.
        let sat = uncertain_run(RobustTerm::Saturating, 20.0, 0.02, offset);
        let high = uncertain_run(RobustTerm::HighGain, 20.0, 0.02, offset);
        let (ps, ph) = (sat.peak_torque(), high.peak_torque());
        println!("peak joint torque: eq. 50 {ps:.2} N m, eq. 49 {ph:.2} N m");
        assert!(ph > 5.0 * ps, "eq. 49 peak {ph:.3} N m against eq. 50 {ps:.3} N m");
        // Both still track once the transient is gone.
        assert!(sat.peak_error_after(2.0) < 0.02 && high.peak_error_after(2.0) < 0.02);
    }

    #[test]
    fn exact_model_without_robust_term_converges_like_the_passivity_loop() {
        // eta = 0: M (sigma' ) + (C + K_D) sigma = 0 exactly; sigma decays and x_tilde
        // follows, so the final error is tiny whatever the initial offset.
        let model = DualArmModel::paper().unwrap();
        let mut g = RobustGains::default_for(&model).unwrap();
        g.eta = 0.0;
        let mut law = Robust::new(model.clone(), g).unwrap();
        let log = testing::track(&mut law, &model, [0.01, 0.0, 0.01, 0.03, 0.0, 0.0], &Path::paper(2.0), 3.0, 1e-3, |_, _| {}).unwrap();
        assert!(log.final_error() < 1e-5, "final error {:.3e}", log.final_error());
    }

    #[test]
    fn bad_gains_and_reference_are_errors() {
        let model = DualArmModel::paper().unwrap();
        let base = RobustGains::default_for(&model).unwrap();
        let cases: Vec<(&str, Box<dyn Fn(&mut RobustGains)>)> = vec![
            ("kd", Box::new(|g| g.kd[1] = -2.0)),
            ("a", Box::new(|g| g.a = vec![1.0; 3])),
            ("a", Box::new(|g| g.a[0] = 0.0)),
            ("eta", Box::new(|g| g.eta = f64::NAN)),
            ("eta", Box::new(|g| g.eta = -1.0)),
            ("eps", Box::new(|g| g.eps = 0.0)),
        ];
        for (what, f) in cases {
            let mut g = base.clone();
            f(&mut g);
            let e = Robust::new(model.clone(), g).unwrap_err().to_string();
            assert!(e.starts_with(what), "{what}: {e}");
        }
        let mut law = Robust::new(model, base).unwrap();
        testing::wrong_reference_is_an_error(&mut law);
    }

    #[test]
    fn compute_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut g = RobustGains::default_for(&model).unwrap();
        g.weighting = RobustWeighting::Inertia;
        let mut law = Robust::new(model, g).unwrap();
        testing::assert_compute_does_not_allocate(&mut law);
    }
}
