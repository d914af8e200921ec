//! The adaptive-robust law in a form that keeps its promises when sampled
//! (`preset = "discrete"`; DESIGN.md §3.9, §3.12; README "Does the adaptive-robust law
//! keep its promises?").
//!
//! The paper's law (eqs. 50, 53, 54, 57) is `tau_bar = -K_D sigma + u0` with
//! `u0 = -(eta_hat^2 / (eps + eta_hat ||sigma||)) sigma`, `eta_hat = S theta_hat`,
//! `theta_hat_dot = gamma S^T ||sigma||`, `eps -> 0`. Its continuous-time proof does not
//! survive a zero-order hold: as `eps -> 0` the gain grows without bound and passes the
//! sampled limit of the lightest coordinate, and nothing in it removes the steady error
//! of a constant load. This form keeps the paper's structure and its knowledge (no model
//! force `M_hat zeta_dot + C_hat zeta + G_hat`, bounds adapted from `theta_hat(0) = 0`)
//! and changes four things:
//!
//! 1. **Acceleration-level gains.** Every feedback term is shaped by the controller
//!    model's object inertia `M_hat = M_bar(xi)` (the one model quantity used beyond the
//!    paper's, which already needs the model's kinematics for `B`):
//!    `K_D = k_D M_hat` and `u0 = -k M_hat sigma`, so that with `M_hat = M` the sampled
//!    filtered error obeys `sigma+ = (1 - (k_D + k) dt) sigma` in every coordinate alike
//!    (no coupling through `M_bar`'s off-diagonal terms). The bound estimate `eta_hat`
//!    is then a bound on the *acceleration* disturbance `||M_hat^-1 w'||` (m/s^2 and
//!    rad/s^2 mixed as in the paper's norms), and `k = eta_hat^2 / (eps + eta_hat ||sigma||)`
//!    keeps eq. (50)'s form.
//! 2. **A gain cap derived from the control period.** The combined acceleration gain
//!    `lambda = k_D + k` is capped at `kappa / dt` with `kappa = 1/2`, half the deadbeat
//!    gain. Derivation (Franklin, Powell & Workman, *Digital Control of Dynamic Systems*,
//!    1998, discrete equivalents under ZOH; Gao, Wang & Homaifa, "Discrete-time variable
//!    structure control systems", IEEE Trans. Ind. Electron. 42(2), 1995, for the reaching
//!    law `s+ = (1 - q dt) s - ...` and its condition `q dt < 1`): the loop of item 3 is a
//!    discrete PI on `sigma` with the double pole `z = 1 - kappa/2`; with the plant's true
//!    inertia `M = M_hat / mu` the poles are `z = 1 - (kappa/2)(mu +- sqrt(mu^2 - mu))`:
//!    a complex pair with positive real part for `mu < 1`, real and positive for
//!    `1 <= mu <= 1 / (kappa - kappa^2/4) = 2.29` (neither alternates sign from sample
//!    to sample, i.e. no chattering), one negative past it, and inside the unit circle to
//!    `mu = 4 / (2 kappa - kappa^2/4) = 4.27` (Jury). Real positive poles at `mu = 2`
//!    need `kappa < 2/(2 + sqrt 2) = 0.59`: `kappa = 1/2` is the round value below it, so
//!    a controller model whose inertia is off by a factor two either way does not
//!    chatter. Saturating `k` at the cap is the discrete boundary layer (Slotine, "Sliding
//!    controller design for non-linear systems", Int. J. Control 40(2), 1984): inside it
//!    the robust term is linear with the largest gain the sample rate allows, the
//!    quasi-sliding band of a sampled sliding mode.
//! 3. **An adapted bias** `beta_hat` (k, acceleration units, from 0), so that
//!    `tau_bar = -M_hat (lambda sigma + beta_hat)`, `beta_hat+ = beta_hat + dt (lambda^2/4) sigma`:
//!    integral action on `sigma` (Slotine & Li, *Applied Nonlinear Control*, 1991, ch. 7,
//!    integral sliding control), the internal model of a constant load that the paper's
//!    bound adaptation lacks (it adapts magnitudes, never a direction). Its gain
//!    `lambda^2 / 4` makes the `sigma` loop critically damped at every `lambda`; at the cap
//!    both poles sit at `z = 0.75`. Under a constant load (gravity) the hold-phase error
//!    then tends to zero: promise (5), where a bounded robust term alone leaves
//!    `x_tilde = w / (lambda A)`.
//! 4. **Adaptation only where it acts.** `theta_hat` follows eq. (57) with the stable sign
//!    while `k` is below the cap, and is frozen while it is capped (conditional
//!    integration, the anti-windup of an estimate whose increase no longer changes the
//!    control; cf. the dead zone of Slotine & Coetsee, "Adaptive sliding controller
//!    synthesis for non-linear systems", Int. J. Control 43(6), 1986, and projection in
//!    Ioannou & Sun, *Robust Adaptive Control*, 1996). The bounds therefore stay finite
//!    under a persistent disturbance without an a-priori `theta_max` (promise 3).
//!
//! Per sample it needs `M_bar` and `B` of its model and the errors; not `C_bar`, `G_bar`,
//! `Gamma_dot`, nor a regressor (promise 1: [`crate::object_model::object_inertia`]).
//! `eps` decays as in the paper (`eps <- eps exp(-k_eps dt)`); with the cap it needs no
//! floor.

use super::{check_gains, check_period, check_scalar, Controller, Measurement, ObjectSpace, Reference};
use crate::closed_chain::DualArmModel;
use crate::error::{Error, Result};

/// Gains of the discrete adaptive-robust law. Units: acceleration-level (the model's
/// inertia multiplies every feedback term).
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteAdaptiveRobustGains {
    /// (k) diagonal of `A`, 1/s (as the paper's law).
    pub a: Vec<f64>,
    /// `k_D` of `K_D = k_D M_hat`, 1/s: 20/s as the other passivity laws' `20/s M_ii`.
    pub kd: f64,
    /// `gamma` of eq. (57) per entry of `theta = [delta0, delta1, delta2]`; `delta0` is in
    /// m/s^2, so `gamma[0]` is in 1/s.
    pub gamma: [f64; 3],
    /// `theta_hat(0)`: zero, nothing known a priori (promise 3).
    pub theta0: [f64; 3],
    /// `eps(0)` and its decay rate `k_eps` (1/s), as the paper's `eps_dot = -k_eps eps`.
    pub eps0: f64,
    pub k_eps: f64,
    /// `kappa`: the cap on the acceleration gain is `kappa / dt` (module docs: 1/2).
    pub kappa: f64,
    /// Whether the bias `beta_hat` is adapted (item 3 of the module docs); off, the law
    /// keeps a steady error under a constant load.
    pub bias: bool,
}

impl DiscreteAdaptiveRobustGains {
    /// The defaults: `A = 10/s`, `k_D = 20/s` (the paper preset's), `theta_hat(0) = 0`,
    /// `gamma = [200, 200, 200]` (the paper preset's numbers, here on an acceleration
    /// bound), `eps(0) = 1e-3`, `k_eps = 1/s`, `kappa = 1/2`, bias on. `gamma` sets how
    /// fast the bound grows from zero: at the 0.1 m/s of `||sigma||` that the paper's
    /// 5 mm / 20 mrad initial error gives, `delta0` grows by 20 m/s^2 per second, so the
    /// bound reaches a disturbance of tens of rad/s^2 on the light roll axis (a 1 N m
    /// joint torque on its 0.044 kg m^2) within a second or two; faster adaptation mainly
    /// raises the start's peak torque. `eps(0)` is small against `eta_hat^2 / (kappa/dt)`
    /// for bounds above about 1 m/s^2, so the cap, not `eps`, sets the boundary layer
    /// (`eps` still decays as the paper's).
    pub fn default_for(model: &DualArmModel) -> DiscreteAdaptiveRobustGains {
        let k = model.free.free.len();
        DiscreteAdaptiveRobustGains {
            a: vec![10.0; k],
            kd: 20.0,
            gamma: [200.0; 3],
            theta0: [0.0; 3],
            eps0: 1e-3,
            k_eps: 1.0,
            kappa: 0.5,
            bias: true,
        }
    }
}

/// The discrete adaptive-robust law (module docs).
#[derive(Debug, Clone)]
pub struct DiscreteAdaptiveRobust {
    pub gains: DiscreteAdaptiveRobustGains,
    pub space: ObjectSpace,
    /// `[theta_hat (3); eps; beta_hat (k)]`.
    pub state: Vec<f64>,
    /// Of the last sample: `[sigma (k); eta_hat; lambda; kappa/dt; u0 (k); eps; V_sigma; V_eps]`
    /// with `u0` the robust term's force, `V_sigma = 1/2 sigma^T M_hat sigma` and
    /// `V_eps = eps / k_eps` (the measurable parts of eq. 59).
    pub diagnostics: Vec<f64>,
    /// (k) scratch: `M_hat sigma`.
    m_sigma: Vec<f64>,
    m_beta: Vec<f64>,
}

impl DiscreteAdaptiveRobust {
    pub fn new(model: DualArmModel, gains: DiscreteAdaptiveRobustGains) -> Result<DiscreteAdaptiveRobust> {
        let space = ObjectSpace::new(model);
        let k = space.k();
        check_gains("a", &gains.a, k, true)?;
        check_scalar("kd", gains.kd, true)?;
        check_gains("gamma", &gains.gamma, 3, false)?;
        check_gains("theta0", &gains.theta0, 3, false)?;
        check_scalar("eps0", gains.eps0, true)?;
        check_scalar("k_eps", gains.k_eps, false)?;
        check_scalar("kappa", gains.kappa, true)?;
        if gains.kappa > 1.0 {
            return Err(Error::InvalidArgument {
                what: "kappa",
                reason: format!(
                    "is {}, must be at most 1 (the deadbeat gain 1/dt; above it the sampled loop alternates sign every sample)",
                    gains.kappa
                ),
            });
        }
        let t = gains.theta0;
        let mut state = vec![t[0], t[1], t[2], gains.eps0];
        state.extend(std::iter::repeat_n(0.0, k));
        Ok(DiscreteAdaptiveRobust {
            gains,
            space,
            state,
            diagnostics: vec![0.0; 2 * k + 6],
            m_sigma: vec![0.0; k],
            m_beta: vec![0.0; k],
        })
    }

    /// The cap `kappa / dt` on the acceleration gain `k_D + k`, 1/s.
    pub fn gain_limit(&self, dt: f64) -> f64 {
        self.gains.kappa / dt
    }
}

impl Controller for DiscreteAdaptiveRobust {
    fn encode(&self, w: &mut crate::codec::Writer) -> Result<()> {
        super::codec::encode_discrete_adaptive_robust(self, w)
    }

    fn name(&self) -> &'static str {
        "adaptive_robust"
    }

    fn check_control_period(&self, dt: f64) -> Result<()> {
        check_period(dt)?;
        let limit = self.gain_limit(dt);
        let kd = self.gains.kd;
        if kd >= limit {
            return Err(Error::InvalidArgument {
                what: "kd",
                reason: format!(
                    "k_D = {kd}/s alone reaches the sampled limit kappa/dt = {limit}/s at the control period {dt} s; lower kd or sample faster"
                ),
            });
        }
        Ok(())
    }

    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
        self.check_control_period(dt)?;
        let limit = self.gain_limit(dt);
        let kd = self.gains.kd;
        self.space.update_inertia(meas, reference)?;
        let s = &mut self.space;
        let k = s.k();
        let sigma_norm = s.filtered_error(&self.gains.a, reference);
        let e2: f64 = (0..k).map(|j| s.e[j] * s.e[j] + s.e_dot[j] * s.e_dot[j]).sum();
        let sv = [1.0, e2.sqrt(), e2];
        let th = &mut self.state;
        let eta = sv[0] * th[0] + sv[1] * th[1] + sv[2] * th[2];
        let eps = th[3];
        // eq. (50)'s gain, in acceleration units; eta = 0 gives no term.
        let raw = if eta > 0.0 { eta * eta / (eps + eta * sigma_norm) } else { 0.0 };
        let room = limit - kd;
        let capped = !(raw < room);
        let gain = if capped { room } else { raw };
        let lambda = kd + gain;
        let m = &s.data.m_bar;
        let mut v_sigma = 0.0;
        for r in 0..k {
            let (mut ms, mut mb) = (0.0, 0.0);
            for c in 0..k {
                ms += m[(r, c)] * s.sigma[c];
                mb += m[(r, c)] * th[4 + c];
            }
            self.m_sigma[r] = ms;
            self.m_beta[r] = mb;
            v_sigma += 0.5 * s.sigma[r] * ms;
        }
        for r in 0..k {
            s.tau_bar[r] = -lambda * self.m_sigma[r] - self.m_beta[r];
        }
        s.distribute(tau)?;
        let d = &mut self.diagnostics;
        d[..k].copy_from_slice(&s.sigma);
        d[k] = eta;
        d[k + 1] = lambda;
        d[k + 2] = limit;
        for r in 0..k {
            d[k + 3 + r] = -gain * self.m_sigma[r];
        }
        d[2 * k + 3] = eps;
        d[2 * k + 4] = v_sigma;
        d[2 * k + 5] = if self.gains.k_eps > 0.0 { eps / self.gains.k_eps } else { 0.0 };
        // Estimates over the period, after the torque of the sample (explicit Euler),
        // into a copy checked before it replaces the state.
        let mut next = [0.0; 4 + 6];
        let len = th.len();
        next[..len].copy_from_slice(th);
        let th = &mut next[..len];
        if !capped {
            for i in 0..3 {
                th[i] += dt * self.gains.gamma[i] * sv[i] * sigma_norm;
            }
        }
        th[3] = eps * (-self.gains.k_eps * dt).exp();
        if self.gains.bias {
            let rate = 0.25 * lambda * lambda;
            for j in 0..k {
                th[4 + j] += dt * rate * s.sigma[j];
            }
        }
        super::check_update("discrete adaptive-robust", "[theta_hat; eps; beta_hat]", th)?;
        self.state.copy_from_slice(th);
        Ok(())
    }

    fn estimates(&self) -> &[f64] {
        &self.state
    }

    fn diagnostics(&self) -> &[f64] {
        &self.diagnostics
    }

    fn diagnostic_names(&self) -> Vec<String> {
        super::adaptive_robust_diagnostic_names(self.space.k(), "accel_gain")
    }

    fn tau_bar(&self) -> &[f64] {
        &self.space.tau_bar
    }

    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        Some(&mut self.space)
    }

    fn reset(&mut self) -> Result<()> {
        let fresh = DiscreteAdaptiveRobust::new(self.space.model.clone(), self.gains.clone());
        super::rebuild(self, fresh, |l: &mut DiscreteAdaptiveRobust| &mut l.space)
    }

    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        let g = &self.gains;
        vec![("a", g.a.clone()), ("kd", vec![g.kd]), ("gamma", g.gamma.to_vec()), ("theta0", g.theta0.to_vec()), ("eps0", vec![g.eps0]), ("k_eps", vec![g.k_eps]), ("kappa", vec![g.kappa])]
    }

    fn settings(&self) -> Vec<(&'static str, super::Setting)> {
        // Its own law behind the adaptive-robust constructor's preset.
        vec![("preset", super::Setting::Choice("discrete")), ("bias", super::Setting::Flag(self.gains.bias))]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::testing::{self, Path};
    use crate::control::{AdaptiveRobust, AdaptiveRobustGains};
    use crate::sim::{scaled_model, InertialScale};

    /// Adds `amp sin(2 pi f t)` to robot 1's commanded joint torques and `step` from `at`
    /// on: an additive bounded input disturbance. (The same torque on both arms would be
    /// internal: the pair is a mirror image, so it would only squeeze the plate.)
    struct Additive<C: Controller> {
        inner: C,
        amp: f64,
        f: f64,
        step: f64,
        at: f64,
    }

    impl<C: Controller> Controller for Additive<C> {
        fn name(&self) -> &'static str {
            self.inner.name()
        }
        fn check_control_period(&self, dt: f64) -> Result<()> {
            self.inner.check_control_period(dt)
        }
        fn compute(&mut self, meas: &Measurement<'_>, r: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()> {
            self.inner.compute(meas, r, dt, tau)?;
            let d = self.amp * (2.0 * std::f64::consts::PI * self.f * meas.t).sin() + if meas.t >= self.at { self.step } else { 0.0 };
            tau[..5].iter_mut().for_each(|t| *t += d);
            Ok(())
        }
        fn estimates(&self) -> &[f64] {
            self.inner.estimates()
        }
        fn diagnostics(&self) -> &[f64] {
            self.inner.diagnostics()
        }
        fn tau_bar(&self) -> &[f64] {
            self.inner.tau_bar()
        }
    }

    /// Per sample (seen before the next one): time, roll rate, estimates, diagnostics.
    type History = Vec<(f64, f64, Vec<f64>, Vec<f64>)>;

    const OFFSET: [f64; 6] = [0.005, 0.0, 0.005, 0.02, 0.02, 0.0];

    fn run(belief: DualArmModel, gains: DiscreteAdaptiveRobustGains, amp: f64, dt: f64, seconds: f64) -> (testing::Log, History) {
        let truth = DualArmModel::paper().unwrap();
        let mut law = Additive { inner: DiscreteAdaptiveRobust::new(belief, gains).unwrap(), amp, f: 3.0, step: 0.5 * amp, at: 2.0 };
        let mut hist = Vec::new();
        let log = testing::track(&mut law, &truth, OFFSET, &Path::paper(3.0), seconds, dt, |p, c| {
            let (_, xd) = p.object_state().unwrap();
            hist.push((p.state.t, xd[3], c.estimates().to_vec(), c.diagnostics().to_vec()));
        })
        .unwrap();
        (log, hist)
    }

    fn roll_chatter(hist: &History, from: f64) -> f64 {
        let last: Vec<_> = hist.iter().filter(|h| h.0 >= from).collect();
        let flips = last.windows(3).filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0).count();
        flips as f64 / (last.len() - 2) as f64
    }

    fn gains() -> DiscreteAdaptiveRobustGains {
        DiscreteAdaptiveRobustGains::default_for(&DualArmModel::paper().unwrap())
    }

    /// Promise (5): with the exact model and no disturbance, from the 5 mm / 20 mrad
    /// initial error, the error 7 s into the hold (10 s run) is below 1 um / 1 urad in
    /// every coordinate, starting from `theta_hat(0) = 0` and a zero bias.
    #[test]
    fn tracks_asymptotically_with_the_exact_model() {
        let (log, hist) = run(DualArmModel::paper().unwrap(), gains(), 0.0, 1e-3, 10.0);
        assert_eq!(&hist[0].2[..3], &[0.0; 3]);
        let last = log.samples.last().unwrap();
        println!("final error {:?}", last.e);
        assert!(last.e.iter().all(|e| e.abs() < 1e-6), "final error {:?}", last.e);
        // and it was still falling: not a lucky crossing
        assert!(log.peak_error_after(9.0) < 1e-6);
    }

    /// The bias is what removes the steady error of a constant load (gravity) that a
    /// bounded robust term alone leaves: the same law without it sags in the hold.
    #[test]
    fn the_bias_removes_the_steady_error_of_gravity() {
        let belief = testing::uncertain_model();
        let (with, _) = run(belief.clone(), gains(), 0.0, 1e-3, 6.0);
        let mut g = gains();
        g.bias = false;
        let (without, _) = run(belief, g, 0.0, 1e-3, 6.0);
        let (a, b) = (with.final_error(), without.final_error());
        println!("final error with the bias {a:.3e}, without {b:.3e}");
        assert!(b > 1e-5, "without the bias the law should sag: {b:.3e}");
        assert!(a < 1e-3 * b, "the bias should remove the sag: {a:.3e} against {b:.3e}");
    }

    /// The cap holds by construction at every control rate, the gain reaches it (so the
    /// cap, not the adaptation, sets the stiffness), the cap is a quarter of the sampled
    /// stability limit 2/dt, and the loop does not chatter; under the paper model's
    /// uncertainty and an additive 2 N m, 3 Hz disturbance with a 1 N m step.
    #[test]
    fn the_gain_stays_under_its_cap_at_every_rate() {
        let belief = testing::uncertain_model();
        let k = 4;
        for dt in [2e-3, 1e-3, 5e-4, 2e-4] {
            let (log, hist) = run(belief.clone(), gains(), 2.0, dt, 3.0);
            let (gain, limit) = (k + 1, k + 2);
            let mut reached = false;
            for h in hist.iter().skip(1) {
                assert!(h.3[gain] <= h.3[limit] * (1.0 + 1e-12), "dt {dt}: gain {} above its cap {}", h.3[gain], h.3[limit]);
                assert!((h.3[limit] - 0.5 / dt).abs() < 1e-9 / dt && h.3[limit] < 2.0 / dt);
                reached |= h.3[gain] >= h.3[limit] * (1.0 - 1e-12);
            }
            assert!(reached, "dt {dt}: the gain never reached its cap");
            assert!(roll_chatter(&hist, 1.0) < 0.1, "dt {dt}: roll chatters ({})", roll_chatter(&hist, 1.0));
            println!("dt {dt}: peak error after 1 s {:.3e}, chatter {:.3}", log.peak_error_after(1.0), roll_chatter(&hist, 1.0));
            // Bounded under a disturbance of ~45 rad/s^2 on the 0.044 kg m^2 roll axis.
            assert!(log.peak_error_after(1.0) < 0.05, "dt {dt}: error {:.3e}", log.peak_error_after(1.0));
        }
    }

    /// The derivation of `kappa = 1/2` (module docs): a controller model whose inertia
    /// is off by a factor two either way (every mass and inertia x2 or x0.5) still
    /// converges without chattering, while one five times too heavy puts a pole of the
    /// sampled sigma loop outside the unit circle (`mu kappa = 2.5`: `z = -1.37`), and the
    /// loop then alternates sign every sample (or fails).
    #[test]
    fn an_inertia_off_by_two_does_not_chatter_and_five_times_does() {
        let truth = DualArmModel::paper().unwrap();
        for s in [2.0, 0.5, 5.0] {
            let scale = InertialScale { payload_mass: s, payload_inertia: s, link_mass: s, link_inertia: s };
            let belief = scaled_model(&truth, &scale).unwrap();
            let mut law = DiscreteAdaptiveRobust::new(belief, gains()).unwrap();
            let mut hist: History = Vec::new();
            let r = testing::track(&mut law, &truth, OFFSET, &Path::paper(3.0), 5.0, 1e-3, |p, c| {
                let (_, xd) = p.object_state().unwrap();
                hist.push((p.state.t, xd[3], c.estimates().to_vec(), c.diagnostics().to_vec()));
            });
            let chatter = roll_chatter(&hist, 0.5);
            println!("model inertia x{s}: chatter {chatter:.3}, {}", if r.is_ok() { "completed" } else { "failed" });
            if s == 5.0 {
                assert!(r.is_err() || chatter > 0.5, "x5: the loop should alternate (chatter {chatter:.3})");
            } else {
                assert!(chatter < 0.1, "x{s}: roll chatters ({chatter:.3})");
                assert!(r.unwrap().final_error() < 1e-5, "x{s}: no convergence");
            }
        }
    }

    /// Promise (3) without a-priori bounds: from zero, the bounds grow while the gain is
    /// below its cap and stop once it is capped, so under a persistent disturbance they
    /// settle instead of running away (the printed law's grow without end).
    #[test]
    fn the_bounds_settle_under_a_persistent_disturbance() {
        let belief = testing::uncertain_model();
        let (_, hist) = run(belief, gains(), 2.0, 1e-3, 12.0);
        let at = |t: f64| hist.iter().find(|h| h.0 >= t).unwrap().2[0];
        let (a, b, c) = (at(1.0), at(6.0), at(11.99));
        println!("delta0_hat: 1 s {a:.4}, 6 s {b:.4}, 12 s {c:.4}");
        assert!(b > 0.0 && a > 0.0);
        assert!(c - b < 0.01 * b, "the bound kept growing: {b:.4} -> {c:.4}");
        assert!(hist.windows(2).all(|w| (0..3).all(|i| w[1].2[i] >= w[0].2[i])), "a bound decreased");
    }

    /// The printed law under the same conditions, for contrast (its failure at 1 kHz is
    /// shown in adaptive_robust.rs): its scalar gain crosses roll's sampled limit.
    #[test]
    fn the_printed_law_crosses_its_sampled_limit_where_the_discrete_one_is_capped() {
        let truth = DualArmModel::paper().unwrap();
        let belief = testing::uncertain_model();
        let mut law = AdaptiveRobust::new(belief.clone(), AdaptiveRobustGains::paper(&belief).unwrap()).unwrap();
        let k = 4;
        let mut crossed = None;
        let _ = testing::track(&mut law, &truth, OFFSET, &Path::paper(3.0), 5.0, 1e-3, |p, c| {
            let d = c.diagnostics();
            if crossed.is_none() && p.state.t > 0.0 && d[k + 1] > d[k + 2] {
                crossed = Some(p.state.t);
            }
        });
        let t = crossed.expect("the printed law's gain never crossed its sampled limit");
        println!("the printed law's robust gain crossed 2 M_ii/dt - K_D,ii at {t:.3} s");
        assert!(t > 0.5 && t < 4.0);
    }

    #[test]
    fn bad_gains_and_reference_are_errors() {
        let model = DualArmModel::paper().unwrap();
        let base = gains();
        let cases: Vec<(&str, Box<dyn Fn(&mut DiscreteAdaptiveRobustGains)>)> = vec![
            ("a", Box::new(|g| g.a = vec![1.0; 3])),
            ("kd", Box::new(|g| g.kd = 0.0)),
            ("gamma", Box::new(|g| g.gamma[1] = f64::INFINITY)),
            ("theta0", Box::new(|g| g.theta0[2] = -1.0)),
            ("eps0", Box::new(|g| g.eps0 = 0.0)),
            ("k_eps", Box::new(|g| g.k_eps = f64::NAN)),
            ("kappa", Box::new(|g| g.kappa = 1.5)),
            ("kappa", Box::new(|g| g.kappa = 0.0)),
        ];
        for (what, f) in cases {
            let mut g = base.clone();
            f(&mut g);
            let e = DiscreteAdaptiveRobust::new(model.clone(), g).unwrap_err().to_string();
            assert!(e.starts_with(what), "{what}: {e}");
        }
        let mut law = DiscreteAdaptiveRobust::new(model.clone(), base).unwrap();
        testing::wrong_reference_is_an_error(&mut law);
        // K_D alone at the cap: a 40 ms period leaves kappa/dt = 12.5/s < k_D = 20/s.
        let (x0, xd) = (model.reference_pose, nalgebra::Vector6::zeros());
        let mut q = model.reference_joints[0].clone();
        q.extend_from_slice(&model.reference_joints[1]);
        let qd = [0.0; 10];
        let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
        let xi = [0.12, 0.2, 0.15, 0.0];
        let z = [0.0; 4];
        let r = Reference { xi: &xi, xi_dot: &z, xi_ddot: &z };
        let e = law.compute(&meas, &r, 0.04, &mut [0.0; 10]).unwrap_err().to_string();
        assert!(e.starts_with("kd") && e.contains("sampled limit"), "{e}");
    }

    /// One sample against the law written out from the module docs, with an independent
    /// object model: `sigma`, `S`, `eta_hat`, eq. (50)'s gain in acceleration units and
    /// its cap `kappa/dt - k_D`, `tau_bar = -M_hat (lambda sigma + beta_hat)` (and that
    /// the joint torques produce it, `B tau = tau_bar`), every diagnostic, and the update:
    /// `theta_hat += dt gamma S ||sigma||` only below the cap, `eps e^(-k_eps dt)`,
    /// `beta_hat += dt lambda^2/4 sigma` with the bias on. Below and at the cap, with no
    /// bound (`eta_hat = 0`), without the bias, with `k_eps = 0`, from a nonzero bias.
    #[test]
    fn one_sample_equals_the_law_written_out() {
        use crate::object_model::{object_model, ObjectModelData};
        let model = DualArmModel::paper().unwrap();
        let case = testing::SampleCase::at_reference(&model);
        let mut data = ObjectModelData::new(&model);
        object_model(&model, &mut data, &case.xi, &case.xi_dot).unwrap();
        let k = 4;
        let base = DiscreteAdaptiveRobustGains {
            a: vec![10.0, 8.0, 12.0, 9.0],
            kd: 20.0,
            gamma: [200.0, 150.0, 1000.0],
            theta0: [2.0, 10.0, 50.0],
            eps0: 0.05,
            k_eps: 2.0,
            kappa: 0.5,
            bias: true,
        };
        let cases = vec![
            (base.clone(), false),
            (DiscreteAdaptiveRobustGains { theta0: [1e4, 0.0, 0.0], ..base.clone() }, true),
            (DiscreteAdaptiveRobustGains { theta0: [0.0; 3], ..base.clone() }, false),
            (DiscreteAdaptiveRobustGains { bias: false, ..base.clone() }, false),
            (DiscreteAdaptiveRobustGains { k_eps: 0.0, kappa: 0.4, ..base.clone() }, false),
        ];
        let beta0 = [0.3, -0.2, 5.0, -1.0];
        for (g, capped) in cases {
            for dt in [1e-3, 1e-2] {
                let mut law = DiscreteAdaptiveRobust::new(model.clone(), g.clone()).unwrap();
                law.state[4..].copy_from_slice(&beta0);
                let (meas, r) = case.inputs();
                let mut tau = [0.0; 10];
                law.compute(&meas, &r, dt, &mut tau).unwrap();
                let (e, ed, en) = case.errors();
                let sigma = nalgebra::DVector::from_iterator(k, (0..k).map(|j| ed[j] + g.a[j] * e[j]));
                let sn = sigma.norm();
                let sv = [1.0, en, en * en];
                let th = g.theta0;
                let eta = th[0] + en * th[1] + en * en * th[2];
                let eps = g.eps0;
                let limit = g.kappa / dt;
                let raw = if eta == 0.0 { 0.0 } else { eta * eta / (eps + eta * sn) };
                assert_eq!(raw >= limit - g.kd, capped, "the case is not where it was meant to be: raw {raw}, limit {limit}");
                let gain = raw.min(limit - g.kd);
                let lambda = g.kd + gain;
                let beta = nalgebra::DVector::from_column_slice(&beta0);
                let m_sigma = &data.m_bar * &sigma;
                let want_tau_bar = -(&data.m_bar * (lambda * &sigma + &beta));
                let what = format!("{g:?} dt {dt}");
                let close = |a: f64, b: f64, scale: f64, name: &str| {
                    assert!((a - b).abs() <= 1e-10 * scale.abs().max(b.abs()), "{what}: {name} {a} vs {b}");
                };
                let tb = law.tau_bar().to_vec();
                let b_tau = &data.b * nalgebra::DVector::from_column_slice(&tau);
                for j in 0..k {
                    close(tb[j], want_tau_bar[j], 1.0, "tau_bar");
                    close(b_tau[j], tb[j], 1.0, "B tau");
                }
                let d = law.diagnostics().to_vec();
                for j in 0..k {
                    close(d[j], sigma[j], 0.0, "sigma");
                    close(d[k + 3 + j], -gain * m_sigma[j], 0.0, "u0");
                }
                close(d[k], eta, 0.0, "eta_hat");
                close(d[k + 1], lambda, 0.0, "lambda");
                close(d[k + 2], limit, 0.0, "limit");
                close(law.gain_limit(dt), limit, 0.0, "gain_limit");
                close(d[2 * k + 3], eps, 0.0, "eps");
                close(d[2 * k + 4], 0.5 * sigma.dot(&m_sigma), 0.0, "V_sigma");
                close(d[2 * k + 5], if g.k_eps > 0.0 { eps / g.k_eps } else { 0.0 }, 0.0, "V_eps");
                let est = law.estimates();
                for i in 0..3 {
                    let want = if capped { th[i] } else { th[i] + dt * g.gamma[i] * sv[i] * sn };
                    close(est[i], want, 0.0, "theta_hat");
                }
                close(est[3], eps * (-g.k_eps * dt).exp(), 0.0, "eps next");
                for j in 0..k {
                    let want = if g.bias { beta0[j] + dt * 0.25 * lambda * lambda * sigma[j] } else { beta0[j] };
                    close(est[4 + j], want, 0.0, "beta_hat");
                }
            }
        }
    }

    #[test]
    fn compute_does_not_allocate() {
        let model = DualArmModel::paper().unwrap();
        let mut law = DiscreteAdaptiveRobust::new(model.clone(), gains()).unwrap();
        testing::assert_compute_does_not_allocate(&mut law);
    }

    #[test]
    fn diagnostics_are_named_and_consistent() {
        let model = DualArmModel::paper().unwrap();
        let (_, hist) = run(model.clone(), gains(), 0.0, 1e-3, 0.3);
        let law = DiscreteAdaptiveRobust::new(model, gains()).unwrap();
        let names = law.diagnostic_names();
        assert_eq!(names.len(), law.diagnostics().len());
        let k = 4;
        for h in hist.iter().skip(1) {
            let d = &h.3;
            // u0 = -(lambda - k_D) M_hat sigma, so sigma^T u0 <= 0 (dissipative), and
            // V_sigma = 1/2 sigma^T M_hat sigma >= 0.
            let dot: f64 = (0..k).map(|j| d[j] * d[k + 3 + j]).sum();
            assert!(dot <= 1e-15 && d[2 * k + 4] >= 0.0);
            assert_eq!(names[k + 1], "accel_gain");
        }
    }
}
