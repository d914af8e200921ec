//! The paper's adaptive-robust law (eqs. 50, 53, 54, 57; DESIGN.md §3.4, §3.9):
//! `tau_bar = -K_D sigma + u0`, `u0 = -(eta_hat^2 / (eps + eta_hat ||sigma||)) sigma`,
//! `eta_hat = S theta_hat`, `S = [1, ||e||, ||e||^2]` with `e = [x_tilde; x_tilde_dot]`,
//! `theta_hat_dot = +gamma S^T ||sigma||` (the stable sign: eq. 57 prints a minus that the
//! Lyapunov argument of eqs. 59-68 contradicts; bounds only grow), `eps_dot = -k_eps eps`.
//!
//! The proof is for continuous time. Sampled at `dt`, the law breaks (DESIGN.md §3.9):
//! as `eps -> 0` the gain `eta_hat^2 / (eps + eta_hat ||sigma||)` grows without bound,
//! passes `2 M_ii / dt` of the lightest coordinate (roll) first, that coordinate
//! chatters, the chattering feeds `||sigma||` and `theta_hat` grows without end. Each of
//! the following, off by default (the paper law), is a documented remedy:
//! - `eps_min`: a floor on `eps`, so the gain stays below `eta_hat^2 / eps_min`;
//! - [`BoundModification`]: sigma-modification (leakage) or projection of `theta_hat`,
//!   so the bound (and with it the gain) stays bounded;
//! - [`RobustWeighting::Inertia`]: the robust term weighted by the model's inertia, so
//!   every coordinate sees the same acceleration gain;
//! - `gravity`: the model's `G_hat` fed forward (beyond the paper), so the bound need
//!   not grow to `||G_bar||` before the plate is held up.
//!
//! Estimates are integrated over the control period after the torque of the sample:
//! `theta_hat`'s growth by explicit Euler (its rate is held over the period), a leak and
//! `eps` exactly (`theta_hat <- theta_hat e^(-rate dt) + growth (1 - e^(-rate dt)) / rate`,
//! `eps <- eps exp(-k_eps dt)`): both stay positive at any rate and period.

use super::pd::{reference_inertia_diagonal, GravityCompensation};
use super::{check_period, check_gains, check_scalar, Controller, Measurement, ObjectSpace, Reference, RobustTerm, RobustWeighting};
use crate::closed_chain::DualArmModel;
use crate::error::{Error, Result};

/// How the bound estimate is kept bounded (none in the paper).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum BoundModification {
    /// The paper: `theta_hat_dot = gamma S^T ||sigma||`.
    #[default]
    None,
    /// Leakage: `theta_hat_dot = gamma S^T ||sigma|| - rate theta_hat` (1/s). The bounds
    /// settle where the growth balances the leak, at the price of a residual error.
    SigmaModification { rate: f64 },
    /// Projection onto `theta_hat <= theta_max` entry by entry after each update.
    Projection { theta_max: [f64; 3] },
}

impl BoundModification {
    /// The name the constructor's `modification` keyword takes.
    pub fn name(&self) -> &'static str {
        match self {
            BoundModification::None => "none",
            BoundModification::SigmaModification { .. } => "sigma",
            BoundModification::Projection { .. } => "projection",
        }
    }
}

/// Gains and options of the adaptive-robust law.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveRobustGains {
    /// (k) diagonal of `A`, 1/s.
    pub a: Vec<f64>,
    /// (k) diagonal of `K_D` (N s/m, N m s/rad).
    pub kd: Vec<f64>,
    /// Diagonal of `gamma` of eq. (57), per entry of `theta = [delta0, delta1, delta2]`.
    pub gamma: [f64; 3],
    /// Initial bound estimate `theta_hat(0)`.
    pub theta0: [f64; 3],
    /// `eps(0)` and its decay rate `k_eps` (1/s).
    pub eps0: f64,
    pub k_eps: f64,
    /// Floor on `eps` (0: the paper, `eps -> 0`).
    pub eps_min: f64,
    pub modification: BoundModification,
    pub weighting: RobustWeighting,
    /// Model gravity feed-forward `+ G_hat` (beyond the paper; `None` is the paper).
    pub gravity: GravityCompensation,
}

impl AdaptiveRobustGains {
    /// The paper's law as printed, with this project's numbers: `A = 10/s`,
    /// `K_D = 20/s M_ii` (as the other passivity laws); `theta_hat(0) = [0, 0, 0]`
    /// (nothing known a priori); `gamma = [200, 200, 200]`, which takes the bound to the
    /// plate system's gravity force (`||G_bar||` 32 N at the paper path's start, 59 N at
    /// its end) within a fraction of a
    /// second at the centimetre-per-second `||sigma||` of a start from rest with a sag;
    /// `eps(0) = 1`, `k_eps = 1/s` (eps shrinks e-fold per second, as in the paper's
    /// "stable and convergent" eps); no floor, no modification, scalar term, no gravity.
    pub fn paper(model: &DualArmModel) -> Result<AdaptiveRobustGains> {
        let diag = reference_inertia_diagonal(model)?;
        Ok(AdaptiveRobustGains {
            a: vec![10.0; diag.len()],
            kd: diag.iter().map(|m| 20.0 * m).collect(),
            gamma: [200.0; 3],
            theta0: [0.0; 3],
            eps0: 1.0,
            k_eps: 1.0,
            eps_min: 0.0,
            modification: BoundModification::None,
            weighting: RobustWeighting::Scalar,
            gravity: GravityCompensation::None,
        })
    }

    /// The default is the paper's law ([`AdaptiveRobustGains::paper`]).
    pub fn default_for(model: &DualArmModel) -> Result<AdaptiveRobustGains> {
        AdaptiveRobustGains::paper(model)
    }

    /// The paper's law with the sampled-loop remedies on: inertia weighting, `eps_min =
    /// 0.1` and projection onto `theta_max = [100, 1000, 10000]`: for `delta0`, 1.7 to 3
    /// times the plate system's `||G_bar||` (59 N at the paper path's end, 32 N at its
    /// start: room to carry gravity). With every bound at its cap the gain
    /// `eta_hat^2 / eps_min` is 1e5 at `||e|| = 0` and reaches the weighted term's
    /// sampled limit `2 mean(M_ii) / dt` (~2.8e5 at 1 kHz) at `||e||` ~ 0.05
    /// (`eta_hat = 100 + 1000 ||e|| + 10000 ||e||^2`): the caps are for the hold, an
    /// error of centimetres there is already far outside the path's.
    pub fn sampled(model: &DualArmModel) -> Result<AdaptiveRobustGains> {
        let mut g = AdaptiveRobustGains::paper(model)?;
        g.eps_min = 0.1;
        g.weighting = RobustWeighting::Inertia;
        g.modification = BoundModification::Projection {
            theta_max: [100.0, 1000.0, 10000.0],
        };
        Ok(g)
    }
}

/// The adaptive-robust law.
#[derive(Debug, Clone)]
pub struct AdaptiveRobust {
    pub gains: AdaptiveRobustGains,
    pub space: ObjectSpace,
    /// `[theta_hat (3); eps]`.
    pub state: [f64; 4],
    /// `eta_hat` and the scalar robust gain of the last sample.
    pub eta_hat: f64,
    pub robust_gain: f64,
    /// Of the last sample: `[sigma (k); eta_hat; g; g_limit; u0 (k); eps; V_sigma; V_eps]`:
    /// `g` the scalar robust gain of eq. (50) (N s/m), `g_limit = min_j (2 M_hat_jj / dt -
    /// K_D,jj) / w_j` the sampled limit of its most fragile coordinate (DESIGN.md §3.12),
    /// `u0` the robust force, `V_sigma = 1/2 sigma^T M_hat sigma`, `V_eps = eps / k_eps`
    /// (the parts of eq. 59 that do not need the unknown true bound `theta`).
    pub diagnostics: Vec<f64>,
}

impl AdaptiveRobust {
    pub fn new(model: DualArmModel, gains: AdaptiveRobustGains) -> Result<AdaptiveRobust> {
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("a", &gains.a, k, true)?;
        check_gains("kd", &gains.kd, k, true)?;
        check_gains("gamma", &gains.gamma, 3, false)?;
        check_gains("theta0", &gains.theta0, 3, false)?;
        check_scalar("eps0", gains.eps0, true)?;
        check_scalar("k_eps", gains.k_eps, false)?;
        check_scalar("eps_min", gains.eps_min, false)?;
        if gains.eps_min > gains.eps0 {
            return Err(Error::InvalidArgument {
                what: "eps_min",
                reason: format!("the floor {} exceeds eps0 = {}", gains.eps_min, gains.eps0),
            });
        }
        match gains.modification {
            BoundModification::None => {}
            BoundModification::SigmaModification { rate } => check_scalar("sigma_mod", rate, true)?,
            BoundModification::Projection { theta_max } => {
                check_gains("theta_max", &theta_max, 3, false)?;
                if let Some(i) = (0..3).find(|&i| gains.theta0[i] > theta_max[i]) {
                    return Err(Error::InvalidArgument {
                        what: "theta_max",
                        reason: format!("entry {i} ({}) is below theta0 ({})", theta_max[i], gains.theta0[i]),
                    });
                }
            }
        }
        let t = gains.theta0;
        let state = [t[0], t[1], t[2], gains.eps0];
        Ok(AdaptiveRobust {
            gains,
            space,
            state,
            eta_hat: 0.0,
            robust_gain: 0.0,
            diagnostics: vec![0.0; 2 * k + 6],
        })
    }
}

impl Controller for AdaptiveRobust {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_adaptive_robust(self, w)
    }

    fn name(&self) -> &'static str {
        "adaptive_robust"
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
        check_period(dt)?;
        // M_bar for the weights, the sampled limit and V; G_bar only with the feed-forward.
        self.space.update_inertia(meas, reference)?;
        if self.gains.gravity == GravityCompensation::Model {
            crate::object_model::object_gravity(&self.space.model, &mut self.space.data);
        }
        let s = &mut self.space;
        let sigma_norm = s.filtered_error(&self.gains.a, reference);
        let e2: f64 = (0..s.k()).map(|j| s.e[j] * s.e[j] + s.e_dot[j] * s.e_dot[j]).sum();
        let en = e2.sqrt();
        let sv = [1.0, en, e2];
        let th = &mut self.state;
        self.eta_hat = sv[0] * th[0] + sv[1] * th[1] + sv[2] * th[2];
        for j in 0..s.k() {
            let g = match self.gains.gravity {
                GravityCompensation::Model => s.data.g_bar[j],
                GravityCompensation::None => 0.0,
            };
            s.tau_bar[j] = -self.gains.kd[j] * s.sigma[j] + g;
        }
        s.robust_weights(self.gains.weighting);
        self.robust_gain = s.add_robust_term(RobustTerm::Saturating, self.eta_hat, th[3], sigma_norm);
        s.distribute(tau)?;
        let k = s.k();
        let d = &mut self.diagnostics;
        d[..k].copy_from_slice(&s.sigma);
        d[k] = self.eta_hat;
        d[k + 1] = self.robust_gain;
        d[k + 2] = (0..k)
            .map(|j| (2.0 * s.data.m_bar[(j, j)] / dt - self.gains.kd[j]) / s.weights[j])
            .fold(f64::INFINITY, f64::min);
        let mut v_sigma = 0.0;
        for r in 0..k {
            d[k + 3 + r] = -s.weights[r] * self.robust_gain * s.sigma[r];
            for c in 0..k {
                v_sigma += 0.5 * s.sigma[r] * s.data.m_bar[(r, c)] * s.sigma[c];
            }
        }
        d[2 * k + 3] = th[3];
        d[2 * k + 4] = v_sigma;
        d[2 * k + 5] = if self.gains.k_eps > 0.0 { th[3] / self.gains.k_eps } else { 0.0 };
        // The update into a copy, checked before it replaces the state.
        let th = &mut th.clone();
        for i in 0..3 {
            let growth = self.gains.gamma[i] * sv[i] * sigma_norm;
            th[i] = match self.gains.modification {
                // theta_dot = growth - leak theta with the growth held over the period,
                // solved exactly: explicit Euler flips theta's sign once leak dt > 1
                // and diverges past 2, turning the robust term against sigma.
                BoundModification::SigmaModification { rate: leak } if leak > 0.0 => {
                    let decay_m1 = (-leak * dt).exp_m1();
                    th[i] + decay_m1 * th[i] - growth * decay_m1 / leak
                }
                _ => th[i] + dt * growth,
            };
            if let BoundModification::Projection { theta_max } = self.gains.modification {
                th[i] = th[i].min(theta_max[i]);
            }
        }
        th[3] = (th[3] * (-self.gains.k_eps * dt).exp()).max(self.gains.eps_min);
        super::check_update("adaptive-robust", "[theta_hat; eps]", th)?;
        self.state = *th;
        Ok(())
    }

    fn estimates(&self) -> &[f64] {
        &self.state
    }

    fn diagnostics(&self) -> &[f64] {
        &self.diagnostics
    }

    fn diagnostic_names(&self) -> Vec<String> {
        super::adaptive_robust_diagnostic_names(self.space.k(), "robust_gain")
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = AdaptiveRobust::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut AdaptiveRobust| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        let mut v = vec![
            ("a", g.a.clone()),
            ("kd", g.kd.clone()),
            ("gamma", g.gamma.to_vec()),
            ("theta0", g.theta0.to_vec()),
            ("eps0", vec![g.eps0]),
            ("k_eps", vec![g.k_eps]),
            ("eps_min", vec![g.eps_min]),
        ];
        match g.modification {
            BoundModification::None => {}
            BoundModification::SigmaModification { rate } => v.push(("sigma_mod", vec![rate])),
            BoundModification::Projection { theta_max } => v.push(("theta_max", theta_max.to_vec())),
        }
        v
    }

    fn settings(&self) -> Vec<(&'static str, crate::control::Setting)> {
        use crate::control::Setting::{Choice, Flag};
        let g = &self.gains;
        vec![
            ("modification", Choice(g.modification.name())),
            ("weighting", Choice(g.weighting.name())),
            ("gravity_feedforward", Flag(g.gravity == GravityCompensation::Model)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testing::{self, Path};

    /// Per sample: time, measured roll rate, `[theta_hat; eps]`.
    type History = Vec<(f64, f64, Vec<f64>)>;

    /// The paper path (3 s, then a hold) under the uncertain model (payload x2, links
    /// x1.2), at control period `dt`.
    fn run(gains: AdaptiveRobustGains, dt: f64, seconds: f64) -> (Result<testing::Log>, History) {
        run_with(testing::uncertain_model(), gains, dt, seconds)
    }

    fn run_with(belief: DualArmModel, gains: AdaptiveRobustGains, dt: f64, seconds: f64) -> (Result<testing::Log>, History) {
        let truth = DualArmModel::paper().unwrap();
        let mut law = AdaptiveRobust::new(belief, gains).unwrap();
        let mut hist = Vec::new();
        let r = testing::track(&mut law, &truth, [0.0; 6], &Path::paper(3.0), seconds, dt, |p, c| {
            let (_, xd) = p.object_state().unwrap();
            hist.push((p.state.t, xd[3], c.estimates().to_vec()));
        });
        (r, hist)
    }

    /// Fraction of the last `n` samples at which the roll rate reverses: 1 is a
    /// period-two oscillation at the sample rate (chattering), a smooth motion ~0.
    fn roll_chatter(hist: &History, n: usize) -> f64 {
        let last = &hist[hist.len().saturating_sub(n)..];
        let flips = last.windows(3).filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0).count();
        flips as f64 / (last.len() - 2) as f64
    }

    fn theta_never_decreases(hist: &History) -> bool {
        hist.windows(2).all(|w| (0..3).all(|i| w[1].2[i] >= w[0].2[i]))
    }

    /// `||G_bar||` of the plant at the path's start (N, mixed units).
    fn gravity_norm() -> f64 {
        let truth = DualArmModel::paper().unwrap();
        let mut data = crate::object_model::ObjectModelData::new(&truth);
        let xi = [0.12, 0.2, 0.15, 0.0];
        crate::object_model::object_model(&truth, &mut data, &xi, &[0.0; 4]).unwrap();
        data.g_bar.norm()
    }

    /// Where the paper's law as printed holds and where it breaks. At 1 kHz with the
    /// scalar term and `eps -> 0` it tracks while `eps` is large (the first two seconds),
    /// then the gain passes the roll loop's sampled limit `2 M_roll / dt` (about 90 at
    /// 1 kHz: `M_roll` is 0.044 kg m^2): the roll rate flips sign every sample,
    /// `theta_hat`, fed by the chattering, runs away, and the run fails. The bounds never
    /// decrease along the way (the stable sign of eq. 57).
    #[test]
    fn paper_law_at_1_khz_tracks_then_chatters_in_roll_and_the_bound_runs_away() {
        let (r, hist) = run(AdaptiveRobustGains::paper(&DualArmModel::paper().unwrap()).unwrap(), 1e-3, 5.0);
        assert!(theta_never_decreases(&hist), "theta_hat decreased");
        let theta_at = |t: f64| hist.iter().find(|h| h.0 >= t).map(|h| h.2[0]).unwrap();
        let end = hist.last().unwrap();
        println!("paper law at 1 kHz: stopped at {:.3} s, theta_hat0 {:.2} at 2 s -> {:.2}", end.0, theta_at(2.0), end.2[0]);
        assert!(r.is_err(), "the paper's law at 1 kHz was expected to fail");
        assert!(roll_chatter(&hist, 100) > 0.9, "roll does not chatter: {}", roll_chatter(&hist, 100));
        assert!(end.2[0] > 5.0 * theta_at(2.0), "theta_hat did not run away");
        assert!(end.2[0] > gravity_norm(), "the bound passed ||G_bar|| = {:.1}", gravity_norm());
        // Before that, with eps still large, the law tracked smoothly.
        let early: History = hist.iter().filter(|h| h.0 < 2.0).cloned().collect();
        assert!(roll_chatter(&early, 500) < 0.1);
    }

    /// The same law sampled ten times faster raises the roll limit tenfold: over the same
    /// run it completes, and tracks to the stiffness bound of the test below.
    #[test]
    fn paper_law_holds_at_10_khz_over_the_same_run() {
        let (r, hist) = run(AdaptiveRobustGains::paper(&DualArmModel::paper().unwrap()).unwrap(), 1e-4, 4.0);
        let log = r.unwrap();
        assert!(theta_never_decreases(&hist));
        assert!(log.peak_error() < 5e-3, "peak error {:.3e}", log.peak_error());
        assert!(hist.last().unwrap().2[0] < gravity_norm());
    }

    /// The remedies for the sampled loop: a floor on eps and the inertia-weighted term
    /// (no cap on theta_hat). Over a long hold the run completes, roll does not chatter,
    /// the bound stays below ||G_bar|| and its growth slows. It does not stop: with the
    /// floor, `||sigma||` cannot reach zero while the bound carries gravity, so the paper's
    /// update keeps creeping (about 1.4/s here); the weighted loop loses stability only
    /// once `eta_hat^2 / eps_min` passes `2 mean(M_ii) / dt`, at `eta_hat ~ 120` (a minute
    /// or more at this rate): a cap ([`BoundModification`]) makes it permanent. The law
    /// tracks: below 5 mm / 5 mrad, the order of the sag `||G_bar|| / (K_D A)` of the
    /// `K_D` loop alone (32 N / (20 * 237 * 10) N/m = 0.7 mm in z) plus the transient of
    /// the quintic's 0.07 m/s^2 peak acceleration, and better at the end than the same
    /// law with frozen bounds (gamma = 0, eta = 0).
    #[test]
    fn eps_floor_and_inertia_weighting_keep_the_bound_bounded_and_track() {
        let model = DualArmModel::paper().unwrap();
        let mut g = AdaptiveRobustGains::paper(&model).unwrap();
        g.eps_min = 0.05;
        g.weighting = RobustWeighting::Inertia;
        let (r, hist) = run(g.clone(), 1e-3, 6.0);
        let log = r.unwrap();
        assert!(theta_never_decreases(&hist));
        assert!(roll_chatter(&hist, 300) < 0.1, "roll chatters: {}", roll_chatter(&hist, 300));
        let th = |t: f64| hist.iter().find(|h| h.0 >= t).map(|h| h.2[0]).unwrap();
        println!("theta_hat0: 3 s {:.2}, 5 s {:.2}, 6 s {:.2}; final error {:.3e}", th(3.0), th(5.0), th(5.99), log.final_error());
        assert!(th(5.99) < gravity_norm());
        let (late, early) = (th(5.99) - th(5.0), 0.5 * (th(5.0) - th(3.0)));
        assert!(late < early, "theta_hat0 growth did not slow: {late:.3}/s after {early:.3}/s");
        let mean_m = (306.3 + 236.5 + 0.044 + 12.8) / 4.0;
        assert!(th(5.99).powi(2) / 0.05 < 2.0 * mean_m / 1e-3, "the gain bound passed the sampled limit");
        assert!(log.peak_error() < 5e-3, "peak error {:.3e}", log.peak_error());
        let mut frozen = g.clone();
        frozen.gamma = [0.0; 3];
        let (rf, _) = run(frozen, 1e-3, 6.0);
        let ef = rf.unwrap().final_error();
        assert!(log.final_error() < 0.8 * ef, "adaptive-robust {:.3e} against frozen {ef:.3e}", log.final_error());
    }

    /// Sigma-modification (with the floor and the weighting) settles the bound: it stops
    /// growing where the leak balances the growth, and stays below the paper law's.
    #[test]
    fn sigma_modification_settles_the_bound() {
        let model = DualArmModel::paper().unwrap();
        let mut g = AdaptiveRobustGains::paper(&model).unwrap();
        g.eps_min = 0.05;
        g.weighting = RobustWeighting::Inertia;
        g.modification = BoundModification::SigmaModification { rate: 1.0 };
        let (r, hist) = run(g, 1e-3, 6.0);
        let log = r.unwrap();
        let th = |t: f64| hist.iter().find(|h| h.0 >= t).map(|h| h.2[0]).unwrap();
        println!("sigma-mod theta_hat0: 3 s {:.3}, 5 s {:.3}, 6 s {:.3}", th(3.0), th(5.0), th(5.99));
        let peak = hist.iter().map(|h| h.2[0]).fold(0.0, f64::max);
        // Settling: it moves by under 10 % in the last second, and came down from its peak
        // once the path stopped (the leak, not the growth, dominates at rest).
        assert!(((th(5.99) - th(5.0)) / th(5.0)).abs() < 0.1);
        assert!(th(5.99) < peak && peak < 10.0, "peak {peak:.3}");
        assert!(!theta_never_decreases(&hist));
        assert!(log.peak_error() < 5e-3);
    }

    /// Projection caps the bound exactly, even where the chattering paper law (scalar
    /// term, eps -> 0) would run away; and the sampled preset tracks.
    #[test]
    fn projection_caps_the_bound() {
        let model = DualArmModel::paper().unwrap();
        let mut g = AdaptiveRobustGains::paper(&model).unwrap();
        g.modification = BoundModification::Projection { theta_max: [5.0, 50.0, 500.0] };
        let (_, hist) = run(g, 1e-3, 3.0);
        assert!(hist.iter().all(|h| h.2[0] <= 5.0 && h.2[1] <= 50.0 && h.2[2] <= 500.0));
        assert!(hist.iter().any(|h| h.2[0] == 5.0), "the cap was never reached");
        let (r, hist) = run(AdaptiveRobustGains::sampled(&model).unwrap(), 1e-3, 5.0);
        assert!(r.unwrap().peak_error() < 5e-3);
        assert!(roll_chatter(&hist, 300) < 0.1);
    }

    /// The model gravity feed-forward (beyond the paper) removes the sag the bound
    /// otherwise has to grow to cover: with the exact model the error 1.5 s into the hold
    /// drops several-fold (what remains is the path's transient, not gravity), with the
    /// uncertain one it still drops.
    #[test]
    fn gravity_feed_forward_reduces_the_error() {
        let model = DualArmModel::paper().unwrap();
        let base = AdaptiveRobustGains::sampled(&model).unwrap();
        let mut with_g = base.clone();
        with_g.gravity = GravityCompensation::Model;
        let (a, _) = run_with(model.clone(), base.clone(), 1e-3, 4.5);
        let (b, _) = run_with(model.clone(), with_g.clone(), 1e-3, 4.5);
        let (ea, eb) = (a.unwrap().final_error(), b.unwrap().final_error());
        println!("exact model: final error without G_hat {ea:.3e}, with {eb:.3e}");
        assert!(eb < 0.3 * ea);
        let (a, _) = run(base, 1e-3, 4.5);
        let (b, _) = run(with_g, 1e-3, 4.5);
        assert!(b.unwrap().final_error() < a.unwrap().final_error());
    }

    #[test]
    fn bad_gains_and_reference_are_errors() {
        let model = DualArmModel::paper().unwrap();
        let base = AdaptiveRobustGains::paper(&model).unwrap();
        let cases: Vec<(&str, Box<dyn Fn(&mut AdaptiveRobustGains)>)> = vec![
            ("kd", Box::new(|g| g.kd[1] = -2.0)),
            ("a", Box::new(|g| g.a = vec![1.0; 5])),
            ("gamma", Box::new(|g| g.gamma[2] = f64::NAN)),
            ("theta0", Box::new(|g| g.theta0[0] = -1.0)),
            ("eps0", Box::new(|g| g.eps0 = 0.0)),
            ("k_eps", Box::new(|g| g.k_eps = -1.0)),
            ("eps_min", Box::new(|g| g.eps_min = 2.0)),
            ("sigma_mod", Box::new(|g| g.modification = BoundModification::SigmaModification { rate: 0.0 })),
            ("theta_max", Box::new(|g| g.modification = BoundModification::Projection { theta_max: [1.0, -1.0, 1.0] })),
        ];
        for (what, f) in cases {
            let mut g = base.clone();
            f(&mut g);
            let e = AdaptiveRobust::new(model.clone(), g).unwrap_err().to_string();
            assert!(e.starts_with(what), "{what}: {e}");
        }
        let mut law = AdaptiveRobust::new(model, base).unwrap();
        testing::wrong_reference_is_an_error(&mut law);
    }

    /// One sample against the law written out from its equations (50, 53, 54, 57 and
    /// the module docs), evaluated here from an independent object model: `sigma`,
    /// `S = [1, ||e||, ||e||^2]`, `eta_hat`, the gain, the weights, `tau_bar` (and that
    /// the joint torques produce it, `B tau = tau_bar`), every diagnostic, and the update
    /// of `[theta_hat; eps]` in closed form (Euler for the held growth, the exact
    /// solution of the leak's linear ODE, the cap, the floor on `eps`). Over every
    /// option: scalar and inertia weighting, gravity feed-forward, each modification.
    #[test]
    fn one_sample_equals_the_law_written_out() {
        use crate::object_model::{object_model, ObjectModelData};
        let model = DualArmModel::paper().unwrap();
        let case = testing::SampleCase::at_reference(&model);
        let mut data = ObjectModelData::new(&model);
        object_model(&model, &mut data, &case.xi, &case.xi_dot).unwrap();
        let k = 4;
        let base = AdaptiveRobustGains {
            a: vec![10.0, 8.0, 12.0, 9.0],
            kd: vec![5000.0, 4000.0, 1.5, 300.0],
            gamma: [200.0, 150.0, 1000.0],
            theta0: [0.5, 20.0, 300.0],
            eps0: 0.1,
            k_eps: 2.0,
            eps_min: 0.0,
            modification: BoundModification::None,
            weighting: RobustWeighting::Scalar,
            gravity: GravityCompensation::None,
        };
        let mut cases = Vec::new();
        for weighting in [RobustWeighting::Scalar, RobustWeighting::Inertia] {
            for gravity in [GravityCompensation::None, GravityCompensation::Model] {
                cases.push(AdaptiveRobustGains { weighting, gravity, ..base.clone() });
            }
        }
        // eps0 e^(-k_eps dt) falls below the floor: the floor is taken.
        cases.push(AdaptiveRobustGains { eps_min: 0.09999, ..base.clone() });
        // k_eps = 0: eps stays, V_eps is reported as 0.
        cases.push(AdaptiveRobustGains { k_eps: 0.0, ..base.clone() });
        // A leak with leak dt = 2, where explicit Euler would flip theta_hat's sign.
        cases.push(AdaptiveRobustGains { modification: BoundModification::SigmaModification { rate: 200.0 }, ..base.clone() });
        // The first entry capped (it starts at its cap and grows), the others free.
        cases.push(AdaptiveRobustGains { modification: BoundModification::Projection { theta_max: [0.5, 1e6, 1e6] }, ..base.clone() });
        for g in cases {
            for dt in [1e-3, 1e-2] {
                let mut law = AdaptiveRobust::new(model.clone(), g.clone()).unwrap();
                let (meas, r) = case.inputs();
                let mut tau = [0.0; 10];
                law.compute(&meas, &r, dt, &mut tau).unwrap();
                let (e, ed, en) = case.errors();
                let sigma: Vec<f64> = (0..k).map(|j| ed[j] + g.a[j] * e[j]).collect();
                let sn = sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
                let sv = [1.0, en, en * en];
                let th = g.theta0;
                let eta = th[0] + en * th[1] + en * en * th[2];
                let eps = g.eps0;
                let gain = eta * eta / (eps + eta * sn);
                let trace: f64 = (0..k).map(|j| data.m_bar[(j, j)]).sum();
                let w: Vec<f64> = match g.weighting {
                    RobustWeighting::Scalar => vec![1.0; k],
                    RobustWeighting::Inertia => (0..k).map(|j| k as f64 * data.m_bar[(j, j)] / trace).collect(),
                };
                let what = format!("{:?} {:?} {:?} eps_min {} k_eps {} dt {dt}", g.weighting, g.gravity, g.modification, g.eps_min, g.k_eps);
                let close = |a: f64, b: f64, scale: f64, name: &str| {
                    assert!((a - b).abs() <= 1e-10 * scale.abs().max(b.abs()), "{what}: {name} {a} vs {b}");
                };
                let gbar_on = g.gravity == GravityCompensation::Model;
                let tb = law.tau_bar().to_vec();
                for j in 0..k {
                    let grav = if gbar_on { data.g_bar[j] } else { 0.0 };
                    let u0 = -w[j] * gain * sigma[j];
                    close(tb[j], -g.kd[j] * sigma[j] + grav + u0, 1.0, "tau_bar");
                }
                let b_tau = &data.b * nalgebra::DVector::from_column_slice(&tau);
                for j in 0..k {
                    close(b_tau[j], tb[j], 1.0, "B tau");
                }
                let d = law.diagnostics().to_vec();
                let s = nalgebra::DVector::from_column_slice(&sigma);
                let v_sigma = 0.5 * (s.transpose() * &data.m_bar * &s)[(0, 0)];
                let limit = (0..k).map(|j| (2.0 * data.m_bar[(j, j)] / dt - g.kd[j]) / w[j]).fold(f64::INFINITY, f64::min);
                for j in 0..k {
                    close(d[j], sigma[j], 0.0, "sigma");
                    close(d[k + 3 + j], -w[j] * gain * sigma[j], 0.0, "u0");
                }
                close(d[k], eta, 0.0, "eta_hat");
                close(law.eta_hat, eta, 0.0, "eta_hat field");
                close(d[k + 1], gain, 0.0, "gain");
                close(law.robust_gain, gain, 0.0, "gain field");
                close(d[k + 2], limit, 0.0, "g_limit");
                close(d[2 * k + 3], eps, 0.0, "eps");
                close(d[2 * k + 4], v_sigma, 0.0, "V_sigma");
                close(d[2 * k + 5], if g.k_eps > 0.0 { eps / g.k_eps } else { 0.0 }, 0.0, "V_eps");
                let est = law.estimates();
                for i in 0..3 {
                    let growth = g.gamma[i] * sv[i] * sn;
                    let want = match g.modification {
                        BoundModification::None => th[i] + dt * growth,
                        BoundModification::SigmaModification { rate } => {
                            let x = (-rate * dt).exp();
                            th[i] * x + growth * (1.0 - x) / rate
                        }
                        BoundModification::Projection { theta_max } => (th[i] + dt * growth).min(theta_max[i]),
                    };
                    close(est[i], want, 0.0, "theta_hat");
                    assert!(est[i] >= th[i] || matches!(g.modification, BoundModification::SigmaModification { .. }));
                }
                close(est[3], (eps * (-g.k_eps * dt).exp()).max(g.eps_min), 0.0, "eps next");
            }
        }
    }

    #[test]
    fn compute_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut law = AdaptiveRobust::new(model.clone(), AdaptiveRobustGains::sampled(&model).unwrap()).unwrap();
        testing::assert_compute_does_not_allocate(&mut law);
    }
}
