//! What disturbs the closed loop: input disturbances on the joint torques
//! ([`Disturbance`], a sum of [`DisturbanceTerm`]s), measurement noise on what the
//! controller sees ([`MeasurementNoise`]), and the small seeded Gaussian generator both
//! draw from ([`Gaussian`]). DESIGN.md §3.7 (the paper's disturbance); issue 7 §2 (the
//! benchmark's additive disturbances and noise).
//!
//! A disturbance is a description (immutable, part of `SimConfig`); the per-run state
//! (noise filters and generators) lives in a [`DisturbanceState`] built once at the
//! start of each run, so every run starts from its seeds and the loop does not allocate.

use std::borrow::Cow;
use std::f64::consts::PI;

use crate::error::{Error, Result};

/// A per-joint value: one for every joint, or one each (N joint torques).
#[derive(Debug, Clone, PartialEq)]
pub enum JointValues {
    All(f64),
    Each(Vec<f64>),
}

impl JointValues {
    /// Entry of joint `j` (an `Each` of the wrong length is refused by `validate`).
    pub fn get(&self, j: usize) -> f64 {
        match self {
            JointValues::All(v) => *v,
            JointValues::Each(v) => v.get(j).copied().unwrap_or(f64::NAN),
        }
    }

    fn validate(&self, what: &'static str, joints: Option<usize>) -> Result<()> {
        let values: &[f64] = match self {
            JointValues::All(v) => std::slice::from_ref(v),
            JointValues::Each(v) => v,
        };
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite {
                what,
                index,
                value: values[index],
            });
        }
        if let JointValues::Each(v) = self {
            let ok = match joints {
                Some(n) => v.len() == n || v.len() == 1,
                None => !v.is_empty(),
            };
            if !ok {
                return Err(Error::Shape {
                    what,
                    expected: match joints {
                        Some(n) => format!("one value or {n} (one per joint torque)"),
                        None => "one value or one per joint torque".into(),
                    },
                    got: format!("{} values", v.len()),
                });
            }
        }
        Ok(())
    }
}

impl From<f64> for JointValues {
    fn from(v: f64) -> Self {
        JointValues::All(v)
    }
}

impl From<Vec<f64>> for JointValues {
    fn from(v: Vec<f64>) -> Self {
        if v.len() == 1 {
            JointValues::All(v[0])
        } else {
            JointValues::Each(v)
        }
    }
}

/// One term of a [`Disturbance`]. `t` is the time since the start of the run (s), `T`
/// its duration, `tau` the commanded joint torques (N m).
#[derive(Debug, Clone, PartialEq)]
pub enum DisturbanceTerm {
    /// Multiplicative, the paper's "0.1 sin(pi t / T) tau added to the elements of tau"
    /// (section 5, DESIGN.md §3.7): the torque is multiplied by `1 + amplitude sin(pi t / T)`.
    /// The paper's amplitude is 0.1.
    Paper { amplitude: f64 },
    /// Additive `amplitude_j sin(2 pi frequency t + phase)` N m on joint j (frequency in Hz,
    /// phase in rad).
    Sinusoid { amplitude: JointValues, frequency: f64, phase: f64 },
    /// Additive `amplitude_j` N m on joint j for `t >= at` (s), 0 before.
    Step { amplitude: JointValues, at: f64 },
    /// Additive band-limited Gaussian noise, independent per joint: white noise through a
    /// first-order low-pass (an Ornstein-Uhlenbeck process) of corner `bandwidth` Hz with
    /// stationary standard deviation `std_j` N m. Discretised exactly per plant step `h`:
    /// `x+ = a x + sqrt(1 - a^2) std w`, `a = exp(-2 pi bandwidth h)`, `w` standard
    /// normal; `x` starts from the stationary law (so the noise is stationary from
    /// `t = 0`). Reproducible from `seed`.
    Noise { std: JointValues, bandwidth: f64, seed: u64 },
}

impl DisturbanceTerm {
    /// Checks every field, naming it; `joints` (N) checks per-joint lengths too.
    pub fn validate(&self, joints: Option<usize>) -> Result<()> {
        let finite = |what: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(Error::InvalidArgument {
                    what,
                    reason: format!("must be finite, got {v}"),
                })
            }
        };
        match self {
            DisturbanceTerm::Paper { amplitude } => finite("disturbance paper amplitude", *amplitude),
            DisturbanceTerm::Sinusoid { amplitude, frequency, phase } => {
                amplitude.validate("disturbance sinusoid amplitude", joints)?;
                finite("disturbance sinusoid frequency", *frequency)?;
                if *frequency < 0.0 {
                    return Err(Error::InvalidArgument {
                        what: "disturbance sinusoid frequency",
                        reason: format!("must be >= 0 Hz, got {frequency}"),
                    });
                }
                finite("disturbance sinusoid phase", *phase)
            }
            DisturbanceTerm::Step { amplitude, at } => {
                amplitude.validate("disturbance step amplitude", joints)?;
                finite("disturbance step at", *at)
            }
            DisturbanceTerm::Noise { std, bandwidth, .. } => {
                std.validate("disturbance noise std", joints)?;
                let negative = match std {
                    JointValues::All(v) => *v < 0.0,
                    JointValues::Each(v) => v.iter().any(|x| *x < 0.0),
                };
                if negative {
                    return Err(Error::InvalidArgument {
                        what: "disturbance noise std",
                        reason: "must be >= 0 N m".into(),
                    });
                }
                if !(bandwidth.is_finite() && *bandwidth > 0.0) {
                    return Err(Error::InvalidArgument {
                        what: "disturbance noise bandwidth",
                        reason: format!("must be positive and finite (Hz), got {bandwidth}"),
                    });
                }
                Ok(())
            }
        }
    }

    fn fmt_values(v: &JointValues) -> String {
        match v {
            JointValues::All(x) => format!("{x:?}"),
            JointValues::Each(x) => format!("{x:?}"),
        }
    }

    /// The Python spelling of the term, e.g. `Disturbance.step(1.0, at=2.5)`.
    pub fn repr(&self) -> String {
        match self {
            DisturbanceTerm::Paper { amplitude } => format!("Disturbance.paper({amplitude:?})"),
            DisturbanceTerm::Sinusoid { amplitude, frequency, phase } => {
                format!("Disturbance.sinusoid({}, {frequency:?}, phase={phase:?})", Self::fmt_values(amplitude))
            }
            DisturbanceTerm::Step { amplitude, at } => format!("Disturbance.step({}, at={at:?})", Self::fmt_values(amplitude)),
            DisturbanceTerm::Noise { std, bandwidth, seed } => {
                format!("Disturbance.noise({}, {bandwidth:?}, seed={seed})", Self::fmt_values(std))
            }
        }
    }
}

/// An input disturbance on the joint torques: a sum of terms. The plant receives
/// `tau_applied_j = prod_paper(1 + a sin(pi t / T)) tau_j + sum_additive d_j(t)`:
/// multiplicative terms multiply the commanded torque (one after the other), additive
/// terms are added. No term: no disturbance. Combine with `+`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Disturbance {
    terms: Cow<'static, [DisturbanceTerm]>,
}

impl Disturbance {
    /// No disturbance.
    #[allow(non_upper_case_globals)]
    pub const None: Disturbance = Disturbance { terms: Cow::Borrowed(&[]) };

    /// The paper's disturbance, amplitude 0.1 (section 5).
    pub const PAPER: Disturbance = Disturbance {
        terms: Cow::Borrowed(&[DisturbanceTerm::Paper { amplitude: 0.1 }]),
    };

    /// The sum of `terms` (validated without the joint count; `SimConfig::schedule`
    /// checks per-joint lengths against the plant).
    pub fn new(terms: Vec<DisturbanceTerm>) -> Result<Disturbance> {
        for t in &terms {
            t.validate(None)?;
        }
        Ok(Disturbance { terms: Cow::Owned(terms) })
    }

    /// `(1 + amplitude sin(pi t / T)) tau`.
    pub fn paper(amplitude: f64) -> Result<Disturbance> {
        Disturbance::new(vec![DisturbanceTerm::Paper { amplitude }])
    }

    /// `+ amplitude_j sin(2 pi frequency t + phase)` N m.
    pub fn sinusoid(amplitude: impl Into<JointValues>, frequency: f64, phase: f64) -> Result<Disturbance> {
        Disturbance::new(vec![DisturbanceTerm::Sinusoid {
            amplitude: amplitude.into(),
            frequency,
            phase,
        }])
    }

    /// `+ amplitude_j` N m from `t = at` s on.
    pub fn step(amplitude: impl Into<JointValues>, at: f64) -> Result<Disturbance> {
        Disturbance::new(vec![DisturbanceTerm::Step { amplitude: amplitude.into(), at }])
    }

    /// `+` band-limited Gaussian noise of stationary std `std` N m, corner `bandwidth` Hz.
    pub fn noise(std: impl Into<JointValues>, bandwidth: f64, seed: u64) -> Result<Disturbance> {
        Disturbance::new(vec![DisturbanceTerm::Noise {
            std: std.into(),
            bandwidth,
            seed,
        }])
    }

    pub fn terms(&self) -> &[DisturbanceTerm] {
        &self.terms
    }

    pub fn is_none(&self) -> bool {
        self.terms.is_empty()
    }

    /// Checks every term against `joints` torques (N).
    pub fn validate(&self, joints: usize) -> Result<()> {
        self.terms.iter().try_for_each(|t| t.validate(Some(joints)))
    }

    /// The multiplicative factor on the commanded torque at `t` of a run of `duration` s.
    pub fn factor(&self, t: f64, duration: f64) -> f64 {
        self.terms.iter().fold(1.0, |f, term| match term {
            DisturbanceTerm::Paper { amplitude } => f * (1.0 + amplitude * (PI * t / duration).sin()),
            _ => f,
        })
    }

    /// Sum of the paper terms' amplitudes (0 without); what `SimResult.config` reports
    /// as `disturbance_amplitude`.
    pub fn paper_amplitude(&self) -> f64 {
        self.terms
            .iter()
            .map(|t| match t {
                DisturbanceTerm::Paper { amplitude } => *amplitude,
                _ => 0.0,
            })
            .sum()
    }

    /// `Disturbance.none()` or the terms joined by ` + ` (Python spelling).
    pub fn repr(&self) -> String {
        if self.terms.is_empty() {
            return "Disturbance.none()".into();
        }
        self.terms.iter().map(DisturbanceTerm::repr).collect::<Vec<_>>().join(" + ")
    }
}

impl std::ops::Add for Disturbance {
    type Output = Disturbance;
    fn add(self, other: Disturbance) -> Disturbance {
        let mut terms = self.terms.into_owned();
        terms.extend(other.terms.iter().cloned());
        Disturbance { terms: Cow::Owned(terms) }
    }
}

/// SplitMix64 (Steele, Lea, Flood 2014): seeds the main generator from one `u64`.
fn splitmix64(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Standard normal deviates from xoshiro256** (Blackman and Vigna 2018) through the
/// Box-Muller transform (both deviates of a pair are used). Small, seeded, allocation
/// free, bit-reproducible across platforms (only IEEE arithmetic, `ln`, `sqrt`,
/// `sin_cos`).
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    s: [u64; 4],
    spare: Option<f64>,
}

impl Gaussian {
    pub fn new(seed: u64) -> Gaussian {
        let mut sm = seed;
        let s = [splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm), splitmix64(&mut sm)];
        Gaussian { s, spare: None }
    }

    /// Next raw 64-bit output of xoshiro256**.
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// Uniform in (0, 1] (53 bits; never 0, so `ln` is finite).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// One standard normal deviate.
    pub fn sample(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let r = (-2.0 * self.uniform().ln()).sqrt();
        let (s, c) = (2.0 * PI * self.uniform()).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

/// The exact discretisation of one Ornstein-Uhlenbeck channel per joint (see
/// [`DisturbanceTerm::Noise`]).
#[derive(Debug, Clone)]
pub struct NoiseProcess {
    a: f64,
    b: f64,
    std: Vec<f64>,
    x: Vec<f64>,
    rng: Gaussian,
}

impl NoiseProcess {
    /// `joints` channels of stationary std `std`, corner `bandwidth` Hz, sampled every
    /// `h` s; the state is drawn from the stationary law.
    pub fn new(std: &JointValues, bandwidth: f64, seed: u64, joints: usize, h: f64) -> NoiseProcess {
        let a = (-2.0 * PI * bandwidth * h).exp();
        let std: Vec<f64> = (0..joints).map(|j| std.get(j)).collect();
        let mut rng = Gaussian::new(seed);
        let x = std.iter().map(|s| s * rng.sample()).collect();
        NoiseProcess {
            a,
            b: (1.0 - a * a).max(0.0).sqrt(),
            std,
            x,
            rng,
        }
    }

    /// The current value of every channel, N m.
    pub fn value(&self) -> &[f64] {
        &self.x
    }

    /// Advances every channel by one step `h`.
    pub fn advance(&mut self) {
        for (x, s) in self.x.iter_mut().zip(&self.std) {
            *x = self.a * *x + self.b * s * self.rng.sample();
        }
    }

    /// The per-step correlation `a = exp(-2 pi bandwidth h)`.
    pub fn correlation(&self) -> f64 {
        self.a
    }
}

/// The per-run state of a [`Disturbance`] on N joints with plant step `h`: built once
/// per run (the only allocation), then [`DisturbanceState::apply`] and
/// [`DisturbanceState::advance`] at every plant step.
#[derive(Debug, Clone)]
pub struct DisturbanceState {
    noise: Vec<NoiseProcess>,
}

impl DisturbanceState {
    pub fn new(d: &Disturbance, joints: usize, h: f64) -> DisturbanceState {
        let noise = d
            .terms()
            .iter()
            .filter_map(|t| match t {
                DisturbanceTerm::Noise { std, bandwidth, seed } => Some(NoiseProcess::new(std, *bandwidth, *seed, joints, h)),
                _ => None,
            })
            .collect();
        DisturbanceState { noise }
    }

    /// Writes the torque the plant receives at `t` (s, run of `duration` s) for the
    /// commanded `tau` into `applied`. No allocation.
    pub fn apply(&self, d: &Disturbance, t: f64, duration: f64, tau: &[f64], applied: &mut [f64]) {
        let f = d.factor(t, duration);
        for (a, c) in applied.iter_mut().zip(tau) {
            *a = f * c;
        }
        for term in d.terms() {
            match term {
                DisturbanceTerm::Sinusoid { amplitude, frequency, phase } => {
                    let s = (2.0 * PI * frequency * t + phase).sin();
                    for (j, a) in applied.iter_mut().enumerate() {
                        *a += amplitude.get(j) * s;
                    }
                }
                DisturbanceTerm::Step { amplitude, at } => {
                    if t >= *at {
                        for (j, a) in applied.iter_mut().enumerate() {
                            *a += amplitude.get(j);
                        }
                    }
                }
                DisturbanceTerm::Paper { .. } | DisturbanceTerm::Noise { .. } => {}
            }
        }
        for n in &self.noise {
            for (a, x) in applied.iter_mut().zip(n.value()) {
                *a += x;
            }
        }
    }

    /// Moves the noise on by one plant step.
    pub fn advance(&mut self) {
        for n in &mut self.noise {
            n.advance();
        }
    }
}

/// White Gaussian noise on everything the controller measures, drawn independently at
/// every control sample: standard deviation `position` (m or rad) on the object pose
/// `x0` (all 6) and the joints `q1`, `q2`; `velocity` (m/s or rad/s) on `x0_dot`,
/// `qd1`, `qd2`. Reproducible from `seed`, restarted every run. The controller sees the
/// noisy values; logs and metrics stay on the true state. Zero (the default): none.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MeasurementNoise {
    pub position: f64,
    pub velocity: f64,
    pub seed: u64,
}

impl MeasurementNoise {
    pub fn validate(&self) -> Result<()> {
        for (what, v) in [
            ("measurement_noise position", self.position),
            ("measurement_noise velocity", self.velocity),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::InvalidArgument {
                    what,
                    reason: format!("must be a finite standard deviation >= 0, got {v}"),
                });
            }
        }
        Ok(())
    }

    pub fn is_none(&self) -> bool {
        self.position == 0.0 && self.velocity == 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_generator_is_standard_normal_and_reproducible() {
        let mut g = Gaussian::new(7);
        let n = 200_000;
        let xs: Vec<f64> = (0..n).map(|_| g.sample()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let kurt = xs.iter().map(|x| (x - mean).powi(4)).sum::<f64>() / n as f64 / (var * var);
        // Standard errors: mean 1/sqrt(n) = 2.2e-3, variance sqrt(2/n) = 3.2e-3,
        // kurtosis sqrt(24/n) = 1.1e-2; the bounds are about 5 of them.
        assert!(mean.abs() < 0.011, "mean {mean}");
        assert!((var - 1.0).abs() < 0.016, "variance {var}");
        assert!((kurt - 3.0).abs() < 0.06, "kurtosis {kurt}");
        // Tail mass beyond 2 sigma: 2 (1 - Phi(2)) = 0.0455.
        let tail = xs.iter().filter(|x| x.abs() > 2.0).count() as f64 / n as f64;
        assert!((tail - 0.0455).abs() < 0.003, "tail {tail}");
        let mut again = Gaussian::new(7);
        assert!(xs[..100].iter().all(|x| *x == again.sample()));
        let mut other = Gaussian::new(8);
        assert!(xs[..100].iter().filter(|x| **x == other.sample()).count() == 0);
    }

    #[test]
    fn xoshiro_matches_its_reference_output() {
        // Reference: xoshiro256** from state [1, 2, 3, 4] (Vigna's C code) gives
        // 11520, 0, 1509978240, 1215971899390074240 as its first outputs.
        let mut g = Gaussian { s: [1, 2, 3, 4], spare: None };
        let got: Vec<u64> = (0..4).map(|_| g.next_u64()).collect();
        assert_eq!(got, vec![11520, 0, 1509978240, 1215971899390074240]);
    }

    #[test]
    fn noise_has_the_ou_standard_deviation_and_lag_one_correlation() {
        let (std, bw, h) = (0.7, 20.0, 1e-3);
        let mut p = NoiseProcess::new(&JointValues::Each(vec![std, 2.0 * std]), bw, 3, 2, h);
        let a = (-2.0 * PI * bw * h).exp();
        assert_eq!(p.correlation(), a);
        let n = 400_000;
        let mut xs = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for _ in 0..n {
            xs[0].push(p.value()[0]);
            xs[1].push(p.value()[1]);
            p.advance();
        }
        for (c, want_std) in [(0, std), (1, 2.0 * std)] {
            let x = &xs[c];
            let mean = x.iter().sum::<f64>() / n as f64;
            let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
            let cov1 = x.windows(2).map(|w| (w[0] - mean) * (w[1] - mean)).sum::<f64>() / (n - 1) as f64;
            let rho = cov1 / var;
            // Effective sample size n (1 - a) / (1 + a) = 48000: std of the sample std
            // about 0.3 %, of the mean 0.5 % of std, of rho (1 - a^2) / sqrt(n) = 3.6e-4.
            assert!((var.sqrt() / want_std - 1.0).abs() < 0.02, "channel {c}: std {} vs {want_std}", var.sqrt());
            assert!(mean.abs() < 0.03 * want_std, "channel {c}: mean {mean}");
            assert!((rho - a).abs() < 3e-3, "channel {c}: lag-1 correlation {rho} vs {a}");
        }
        // The channels are independent.
        let cross = xs[0].iter().zip(&xs[1]).map(|(u, v)| u * v).sum::<f64>() / n as f64 / (2.0 * std * std);
        assert!(cross.abs() < 0.03, "cross-correlation {cross}");
    }

    #[test]
    fn terms_combine_and_apply_their_closed_forms() {
        let d = Disturbance::paper(0.2).unwrap()
            + Disturbance::sinusoid(vec![1.0, -2.0], 3.0, 0.5).unwrap()
            + Disturbance::step(0.25, 1.5).unwrap()
            + Disturbance::paper(-0.1).unwrap();
        assert_eq!(d.terms().len(), 4);
        d.validate(2).unwrap();
        let st = DisturbanceState::new(&d, 2, 1e-3);
        let tau = [2.0, -3.0];
        let mut out = [0.0; 2];
        for &t in &[0.0, 0.7, 1.5, 2.9] {
            st.apply(&d, t, 4.0, &tau, &mut out);
            let f = (1.0 + 0.2 * (PI * t / 4.0).sin()) * (1.0 - 0.1 * (PI * t / 4.0).sin());
            let s = (6.0 * PI * t + 0.5).sin();
            let step = if t >= 1.5 { 0.25 } else { 0.0 };
            assert!((out[0] - (f * 2.0 + s + step)).abs() < 1e-14);
            assert!((out[1] - (-3.0 * f - 2.0 * s + step)).abs() < 1e-14);
        }
        assert_eq!(
            d.repr(),
            "Disturbance.paper(0.2) + Disturbance.sinusoid([1.0, -2.0], 3.0, phase=0.5) + Disturbance.step(0.25, at=1.5) + Disturbance.paper(-0.1)"
        );
        assert_eq!(Disturbance::None.repr(), "Disturbance.none()");
        assert_eq!(Disturbance::PAPER, Disturbance::paper(0.1).unwrap());
        assert!((d.paper_amplitude() - 0.1).abs() < 1e-15);
    }

    #[test]
    fn bad_terms_are_refused_naming_the_field() {
        let cases: Vec<(Result<Disturbance>, &str)> = vec![
            (Disturbance::paper(f64::NAN), "disturbance paper amplitude"),
            (Disturbance::sinusoid(f64::INFINITY, 1.0, 0.0), "disturbance sinusoid amplitude"),
            (Disturbance::sinusoid(1.0, -1.0, 0.0), "disturbance sinusoid frequency"),
            (Disturbance::sinusoid(1.0, 1.0, f64::NAN), "disturbance sinusoid phase"),
            (Disturbance::step(vec![], 1.0), "disturbance step amplitude"),
            (Disturbance::step(1.0, f64::NAN), "disturbance step at"),
            (Disturbance::noise(-1.0, 1.0, 0), "disturbance noise std"),
            (Disturbance::noise(1.0, 0.0, 0), "disturbance noise bandwidth"),
        ];
        for (r, field) in cases {
            let e = r.unwrap_err();
            assert!(e.to_string().starts_with(field), "{field}: {e}");
        }
        let d = Disturbance::sinusoid(vec![1.0, 2.0, 3.0], 1.0, 0.0).unwrap();
        let e = d.validate(10).unwrap_err();
        assert!(e.to_string().contains("disturbance sinusoid amplitude") && e.to_string().contains("10"), "{e}");
        assert!(MeasurementNoise { position: -1.0, ..Default::default() }.validate().unwrap_err().to_string().starts_with("measurement_noise position"));
        assert!(MeasurementNoise { velocity: f64::NAN, ..Default::default() }.validate().unwrap_err().to_string().starts_with("measurement_noise velocity"));
    }
}
