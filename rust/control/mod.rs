//! Controllers of the object motion (paper section 4; DESIGN.md §3.9, §4).
//!
//! A controller sees only measured positions and velocities ([`Measurement`]) and the
//! desired object trajectory on the free coordinates ([`Reference`]); it runs at its own
//! fixed period and uses its *own* model of the system (a [`DualArmModel`] whose
//! parameters may differ from the plant's: uncertainty). Each law computes the
//! generalised object force `tau_bar` on the free coordinates and distributes it to the
//! ten joint torques with the minimum-norm right inverse of `B` (eq. 36).
//!
//! Adding a controller touches one file (its law) and the registry ([`ControllerKind`]).

use nalgebra::Vector6;

use crate::closed_chain::DualArmModel;
use crate::error::{check_vector, Error, Result};
use crate::object_model::{self, ObjectModelData};
use crate::plant::PlantData;

pub mod adaptive;
pub mod adaptive_robust;
pub mod codec;
pub mod computed_torque;
pub mod discrete_adaptive_robust;
pub mod pd;
pub mod robust;

pub use adaptive::{Adaptive, AdaptiveGains};
pub use adaptive_robust::{AdaptiveRobust, AdaptiveRobustGains, BoundModification};
pub use computed_torque::{ComputedTorque, ComputedTorqueGains};
pub use discrete_adaptive_robust::{DiscreteAdaptiveRobust, DiscreteAdaptiveRobustGains};
pub use pd::{Pd, PdGains};
pub use robust::{Robust, RobustGains, RobustTerm};

/// What the controller measures at one sample (no accelerations, no forces).
#[derive(Debug, Clone, Copy)]
pub struct Measurement<'a> {
    /// s
    pub t: f64,
    /// Object pose `[x y z roll pitch yaw]` and its rate.
    pub x0: &'a Vector6<f64>,
    pub x0_dot: &'a Vector6<f64>,
    /// Joints and joint rates of both arms (n1, n2).
    pub q: [&'a [f64]; 2],
    pub qd: [&'a [f64]; 2],
}

/// Desired object motion on the free coordinates (k each).
#[derive(Debug, Clone, Copy)]
pub struct Reference<'a> {
    pub xi: &'a [f64],
    pub xi_dot: &'a [f64],
    pub xi_ddot: &'a [f64],
}

/// A control law. `compute` writes the joint torques `tau` (n1 + n2) for one sample;
/// `dt` is the control period (s), which adaptive laws integrate their estimates over.
pub trait Controller: Send {
    /// Short name for reports ("pd", "adaptive_robust", ...).
    fn name(&self) -> &'static str;
    fn compute(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>, dt: f64, tau: &mut [f64]) -> Result<()>;
    /// Whether the law can run at the control period `dt` (s): what `compute` would refuse
    /// at every sample, asked once before a run so that a bad pairing of gains and period
    /// is an invalid set-up, not a run that fails at its first sample. By default a
    /// positive, finite period.
    fn check_control_period(&self, dt: f64) -> Result<()> {
        check_period(dt)
    }
    /// Adaptive state for logging (parameter or bound estimates); empty for static laws.
    fn estimates(&self) -> &[f64] {
        &[]
    }
    /// Per-sample internals of the last sample for logging (e.g. the adaptive-robust
    /// laws' `sigma`, `eta_hat`, robust gains, `u0`, `eps` and Lyapunov function `V`);
    /// empty by default. Same length at every sample; named by [`Controller::diagnostic_names`].
    fn diagnostics(&self) -> &[f64] {
        &[]
    }
    /// Names of the entries of [`Controller::diagnostics`] (called once per run, not on
    /// the hot path).
    fn diagnostic_names(&self) -> Vec<String> {
        Vec::new()
    }
    /// The last generalised object force `tau_bar` (k) the law demanded.
    fn tau_bar(&self) -> &[f64];
    /// The law's object-space state, for options every object-space law shares (e.g.
    /// [`InternalForce`]); `None` for a law that is not built on [`ObjectSpace`].
    fn object_space(&mut self) -> Option<&mut ObjectSpace> {
        None
    }
    /// Returns the law to the state it was built in (adaptive estimates, `eps`, biases,
    /// the last sample's outputs), keeping its gains and its internal-force setting, so
    /// that a second run from the same plant state repeats the first bit for bit. Not on
    /// the hot path (may allocate).
    fn reset(&mut self) -> Result<()> {
        Ok(())
    }
    /// The resolved gains, by name, in the units the constructor's keyword of that name
    /// takes (one convention: a number passed is used as it is, and the defaults are
    /// these numbers). Not on the hot path.
    fn gains(&self) -> Vec<(&'static str, Vec<f64>)> {
        Vec::new()
    }
    /// The law's choices of form that are not numbers, by the constructor's keyword of
    /// that name (the robust term, the weighting, a preset that is its own law, whether a
    /// bias or the gravity force is added): with [`Controller::gains`], everything needed
    /// to build the same law again, but for the internal-force setting of an object-space
    /// law ([`ObjectSpace::internal`], set apart). Not on the hot path.
    fn settings(&self) -> Vec<(&'static str, Setting)> {
        Vec::new()
    }
    /// Writes the law's serialised form (its model, gains, internal-force setting and
    /// state; [`codec::decode_controller`] reads it back). Not on the hot path.
    fn encode(&self, _w: &mut crate::codec::Writer) -> Result<()> {
        Err(Error::Unsupported {
            what: "serialisation",
            model: self.name().to_string(),
            reason: "this law has no serialised form".into(),
        })
    }
}

/// Rebuilds `law` from `fresh` (its model and gains) keeping the internal-force setting:
/// the common body of [`Controller::reset`] for the object-space laws.
pub(crate) fn rebuild<L>(law: &mut L, fresh: Result<L>, space: impl Fn(&mut L) -> &mut ObjectSpace) -> Result<()> {
    let internal = space(law).internal;
    let mut fresh = fresh?;
    space(&mut fresh).set_internal_force(internal)?;
    *law = fresh;
    Ok(())
}

/// How the torques in the null space of `B` are chosen. They move nothing and only load
/// the grasps (DESIGN.md §3.11): with 10 joint torques and 4 object freedoms, 6 torque
/// directions are internal.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum InternalForce {
    /// The paper's eq. (36): the minimum-norm torques; the squeeze is whatever follows.
    #[default]
    MinimumNorm,
    /// Beyond the paper: add the smallest null-space torque that makes the squeeze force
    /// (N, positive when the arms press the plate together, `plant::internal_wrench`)
    /// equal `target` in the controller's own model, without changing the motion.
    Squeeze { target: f64 },
}

/// Workspace of [`InternalForce::Squeeze`]: the constrained dynamics of the controller's
/// model at the measured state.
#[derive(Debug, Clone)]
pub struct SqueezeWork {
    pub plant: PlantData,
    /// (N) measured joints and rates, written by [`ObjectSpace::update`].
    pub q: Vec<f64>,
    pub qd: Vec<f64>,
    /// (N) `d squeeze / d tau` (the squeeze is affine in the torques at a fixed state).
    pub gradient: Vec<f64>,
    /// (N) the gradient projected onto the null space of `B`.
    pub projected: Vec<f64>,
    unit: Vec<f64>,
    bg: Vec<f64>,
}

/// Shared state of the object-space laws: the controller's own model, its workspace,
/// and the tracking errors of the current sample.
#[derive(Debug, Clone)]
pub struct ObjectSpace {
    /// The controller's belief of the system (may differ from the plant: uncertainty).
    pub model: DualArmModel,
    pub data: ObjectModelData,
    /// (k) measured free coordinates and rates.
    pub xi: Vec<f64>,
    pub xi_dot: Vec<f64>,
    /// (k) position and velocity tracking errors `x_tilde = xi - xi_d`, `x_tilde_dot`.
    pub e: Vec<f64>,
    pub e_dot: Vec<f64>,
    /// (k) the generalised object force of this sample.
    pub tau_bar: Vec<f64>,
    /// (k) reference velocity `zeta = xi_d_dot - A x_tilde` (eq. 44 corrected, DESIGN.md
    /// §3.8), its rate `zeta_dot = xi_d_ddot - A x_tilde_dot`, and the filtered error
    /// `sigma = xi_dot - zeta = x_tilde_dot + A x_tilde` (eq. 45 corrected). Written by
    /// [`ObjectSpace::filtered_error`].
    pub zeta: Vec<f64>,
    pub zeta_dot: Vec<f64>,
    pub sigma: Vec<f64>,
    /// (k) per-coordinate weights of a robust term (see [`RobustWeighting`]).
    pub weights: Vec<f64>,
    /// How the null-space torques are chosen, and its workspace (set by
    /// [`ObjectSpace::set_internal_force`]).
    pub internal: InternalForce,
    pub squeeze: Option<Box<SqueezeWork>>,
}

impl ObjectSpace {
    pub fn new(model: DualArmModel) -> ObjectSpace {
        let k = model.free.free.len();
        let data = ObjectModelData::new(&model);
        ObjectSpace {
            model,
            data,
            xi: vec![0.0; k],
            xi_dot: vec![0.0; k],
            e: vec![0.0; k],
            e_dot: vec![0.0; k],
            tau_bar: vec![0.0; k],
            zeta: vec![0.0; k],
            zeta_dot: vec![0.0; k],
            sigma: vec![0.0; k],
            weights: vec![1.0; k],
            internal: InternalForce::MinimumNorm,
            squeeze: None,
        }
    }

    /// Chooses how the null-space torques are set; allocates the squeeze workspace once.
    pub fn set_internal_force(&mut self, internal: InternalForce) -> Result<()> {
        if let InternalForce::Squeeze { target } = internal {
            if !target.is_finite() {
                return Err(Error::InvalidArgument {
                    what: "squeeze",
                    reason: format!("the target squeeze force must be finite, got {target} N"),
                });
            }
            if self.squeeze.is_none() {
                let n = self.model.joint_count();
                self.squeeze = Some(Box::new(SqueezeWork {
                    plant: PlantData::new(&self.model),
                    q: vec![0.0; n],
                    qd: vec![0.0; n],
                    gradient: vec![0.0; n],
                    projected: vec![0.0; n],
                    unit: vec![0.0; n],
                    bg: vec![0.0; self.k()],
                }));
            }
        }
        self.internal = internal;
        Ok(())
    }

    /// After [`ObjectSpace::update`]: fills `zeta`, `zeta_dot`, `sigma` for the diagonal
    /// `a` (k, the paper's `A`, 1/s) and returns `||sigma||`.
    pub fn filtered_error(&mut self, a: &[f64], reference: &Reference<'_>) -> f64 {
        let mut n2 = 0.0;
        for j in 0..self.k() {
            self.zeta[j] = reference.xi_dot[j] - a[j] * self.e[j];
            self.zeta_dot[j] = reference.xi_ddot[j] - a[j] * self.e_dot[j];
            self.sigma[j] = self.xi_dot[j] - self.zeta[j];
            n2 += self.sigma[j] * self.sigma[j];
        }
        n2.sqrt()
    }

    /// Fills `weights` for `weighting` at the evaluated model (see [`RobustWeighting`]).
    pub fn robust_weights(&mut self, weighting: RobustWeighting) {
        let k = self.k();
        match weighting {
            RobustWeighting::Scalar => self.weights.fill(1.0),
            RobustWeighting::Inertia => {
                let mean = (0..k).map(|j| self.data.m_bar[(j, j)]).sum::<f64>() / k as f64;
                for j in 0..k {
                    self.weights[j] = self.data.m_bar[(j, j)] / mean;
                }
            }
        }
    }

    /// Adds the robust term `u0 = -W g sigma` to `tau_bar`, with the scalar gain
    /// `g = eta^2 / eps` (eq. 49) or `g = eta^2 / (eps + eta ||sigma||)` (eq. 50) and
    /// `W = diag(weights)`; call [`ObjectSpace::robust_weights`] first. Returns `g`.
    pub fn add_robust_term(&mut self, term: RobustTerm, eta: f64, eps: f64, sigma_norm: f64) -> f64 {
        let g = match term {
            RobustTerm::HighGain => eta * eta / eps,
            RobustTerm::Saturating => eta * eta / (eps + eta * sigma_norm),
        };
        // eta = 0 and eps = 0 with sigma = 0 is 0/0: no bound, no term.
        let g = if g.is_finite() { g } else { 0.0 };
        for j in 0..self.k() {
            self.tau_bar[j] -= self.weights[j] * g * self.sigma[j];
        }
        g
    }

    /// Number of free coordinates k.
    pub fn k(&self) -> usize {
        self.xi.len()
    }

    /// Reads the measurement and the reference: fills `xi`, `xi_dot`, `e`, `e_dot`, and
    /// evaluates the controller's object-space model at the measured state (the measured
    /// joints seed the pose completion so the model is on the plant's branch).
    pub fn update(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>) -> Result<()> {
        self.read(meas, reference)?;
        object_model::object_model(&self.model, &mut self.data, &self.xi, &self.xi_dot)
    }

    /// [`ObjectSpace::update`] for a law that needs only `M_bar` and `B` of its model
    /// ([`object_model::object_inertia`]): `c_bar` and `g_bar` are not evaluated.
    pub fn update_inertia(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>) -> Result<()> {
        self.read(meas, reference)?;
        object_model::object_inertia(&self.model, &mut self.data, &self.xi)
    }

    /// [`ObjectSpace::update`] for a law that needs only the pose, `Gamma` and `B`
    /// ([`object_model::object_kinematics`]); it then asks for `G_bar`
    /// ([`object_model::object_gravity`]) or the model force
    /// ([`object_model::object_force`]) as it needs them.
    pub fn update_kinematics(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>) -> Result<()> {
        self.read(meas, reference)?;
        object_model::object_kinematics(&self.model, &mut self.data, &self.xi)
    }


    /// The measurement part of [`ObjectSpace::update`]: errors and the completion seeds.
    fn read(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>) -> Result<()> {
        let k = self.k();
        check_vector("reference xi", reference.xi, k)?;
        check_vector("reference xi_dot", reference.xi_dot, k)?;
        check_vector("reference xi_ddot", reference.xi_ddot, k)?;
        for (j, &i) in self.model.free.free.iter().enumerate() {
            self.xi[j] = meas.x0[i];
            self.xi_dot[j] = meas.x0_dot[i];
            self.e[j] = self.xi[j] - reference.xi[j];
            self.e_dot[j] = self.xi_dot[j] - reference.xi_dot[j];
        }
        for i in 0..2 {
            if meas.q[i].len() != self.data.chain.q[i].len() {
                return Err(Error::Shape {
                    what: "measured joints",
                    expected: format!("length {}", self.data.chain.q[i].len()),
                    got: format!("length {}", meas.q[i].len()),
                });
            }
            self.data.chain.q[i].copy_from_slice(meas.q[i]);
        }
        if let Some(w) = self.squeeze.as_deref_mut() {
            let n1 = meas.q[0].len();
            w.q[..n1].copy_from_slice(meas.q[0]);
            w.q[n1..].copy_from_slice(meas.q[1]);
            w.qd[..n1].copy_from_slice(meas.qd[0]);
            w.qd[n1..].copy_from_slice(meas.qd[1]);
        }
        self.data.chain.x0 = *meas.x0;
        Ok(())
    }

    /// Distributes `self.tau_bar` to the joint torques `tau` (eq. 36, minimum norm).
    pub fn distribute(&mut self, tau: &mut [f64]) -> Result<()> {
        object_model::distribute(&mut self.data, &self.tau_bar, None, tau)?;
        match self.internal {
            InternalForce::MinimumNorm => Ok(()),
            InternalForce::Squeeze { target } => self.regulate_squeeze(target, tau),
        }
    }

    /// Adds to `tau` the least null-space torque that sets the squeeze to `target` in the
    /// controller's model. At a fixed state the grasp wrenches are affine in the torques,
    /// so `squeeze(tau) = s0 + g . tau` with `g_j = squeeze(e_j) - s0` exactly; with
    /// `P = I - B^+ B`, `tau += P g (target - squeeze(tau)) / (g^T P g)` leaves `B tau`
    /// unchanged. Costs N + 1 closed-chain evaluations; no allocation.
    fn regulate_squeeze(&mut self, target: f64, tau: &mut [f64]) -> Result<()> {
        let w = match self.squeeze.as_deref_mut() {
            Some(w) => w,
            None => return Ok(()),
        };
        let n = tau.len();
        let squeeze_at = |w: &mut SqueezeWork, model: &DualArmModel| -> Result<f64> {
            crate::plant::evaluate(model, &mut w.plant, &w.q, &w.qd, &w.unit)?;
            let f = crate::plant::grasp_wrenches(model, &w.plant);
            Ok(crate::plant::internal_wrench(&w.plant, &f).0)
        };
        w.unit.fill(0.0);
        let s0 = squeeze_at(w, &self.model)?;
        for j in 0..n {
            w.unit[j] = 1.0;
            w.gradient[j] = squeeze_at(w, &self.model)? - s0;
            w.unit[j] = 0.0;
        }
        // P g = g - B^T (B B^T)^-1 B g; distribute() left the Cholesky factor of B B^T.
        let b = &self.data.b;
        let k = b.nrows();
        for r in 0..k {
            w.bg[r] = (0..n).map(|c| b[(r, c)] * w.gradient[c]).sum();
        }
        crate::linalg::cholesky_solve_in_place(self.data.bbt_factor(), &mut w.bg);
        for c in 0..n {
            w.projected[c] = w.gradient[c] - (0..k).map(|r| b[(r, c)] * w.bg[r]).sum::<f64>();
        }
        let gpg: f64 = w.gradient.iter().zip(&w.projected).map(|(a, b)| a * b).sum();
        let gg: f64 = w.gradient.iter().map(|a| a * a).sum();
        if !(gpg > 1e-12 * gg) {
            return Err(Error::Singular {
                during: "squeeze regulation",
                detail: "no torque in the null space of B changes the squeeze here".into(),
            });
        }
        let now = s0 + w.gradient.iter().zip(tau.iter()).map(|(g, t)| g * t).sum::<f64>();
        let step = (target - now) / gpg;
        for (t, p) in tau.iter_mut().zip(&w.projected) {
            *t += p * step;
        }
        Ok(())
    }
}

/// A choice of a law's form that is not a number ([`Controller::settings`]): a flag, or
/// one of a few named alternatives (the name the constructor's keyword takes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    Flag(bool),
    Choice(&'static str),
}

/// How a robust term `u0` spreads its one scalar gain over the free coordinates
/// (DESIGN.md §3.9).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobustWeighting {
    /// The paper: `u0 = -g sigma`, the same gain on every coordinate. The plate's
    /// coordinates differ in inertia by four orders, so a loop sampled at `dt` loses the
    /// light ones (roll, pitch) once `g` passes about `2 M_ii / dt`.
    #[default]
    Scalar,
    /// `u0_i = -(M_hat_ii / mean_j M_hat_jj) g sigma_i`, with the controller model's
    /// `M_bar` diagonal at the measured state: every coordinate sees the same
    /// acceleration gain `g / mean(M_hat_jj)`, so the sampled limit becomes
    /// `g < 2 mean(M_hat_jj) / dt` for all of them alike. The weights average one, so `g`
    /// keeps its meaning for a system of equal inertias; `sigma^T W sigma >= 0` keeps the
    /// term dissipative, but the bound argument of eqs. (63)-(66) then holds on the
    /// weighted norm, not the printed one (beyond the paper).
    Inertia,
}

impl RobustWeighting {
    pub const ALL: [RobustWeighting; 2] = [RobustWeighting::Scalar, RobustWeighting::Inertia];

    /// The name the constructors' `weighting` keyword takes.
    pub fn name(self) -> &'static str {
        match self {
            RobustWeighting::Scalar => "scalar",
            RobustWeighting::Inertia => "inertia",
        }
    }
}

/// The control laws, by name (the registry: adding a law adds a variant here).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ControllerKind {
    Pd,
    ComputedTorque,
    Robust,
    Adaptive,
    AdaptiveRobust,
}

impl ControllerKind {
    pub const ALL: [ControllerKind; 5] = [
        ControllerKind::Pd,
        ControllerKind::ComputedTorque,
        ControllerKind::Robust,
        ControllerKind::Adaptive,
        ControllerKind::AdaptiveRobust,
    ];

    /// The name `FromStr` reads and `Controller::name` reports.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Pd => "pd",
            ControllerKind::ComputedTorque => "computed_torque",
            ControllerKind::Robust => "robust",
            ControllerKind::Adaptive => "adaptive",
            ControllerKind::AdaptiveRobust => "adaptive_robust",
        }
    }

    /// The law with its default gains for `model` (the controller's own model).
    pub fn build(self, model: DualArmModel) -> Result<Box<dyn Controller>> {
        Ok(match self {
            ControllerKind::Pd => {
                let g = PdGains::default_for(&model)?;
                Box::new(Pd::new(model, g)?)
            }
            ControllerKind::ComputedTorque => {
                let g = ComputedTorqueGains::default_for(&model);
                Box::new(ComputedTorque::new(model, g)?)
            }
            ControllerKind::Robust => {
                let g = RobustGains::default_for(&model)?;
                Box::new(Robust::new(model, g)?)
            }
            ControllerKind::Adaptive => {
                let g = AdaptiveGains::default_for(&model)?;
                Box::new(Adaptive::new(model, g)?)
            }
            ControllerKind::AdaptiveRobust => {
                let g = AdaptiveRobustGains::default_for(&model)?;
                Box::new(AdaptiveRobust::new(model, g)?)
            }
        })
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<ControllerKind> {
        ControllerKind::ALL.into_iter().find(|k| k.name() == s).ok_or_else(|| Error::InvalidArgument {
            what: "controller",
            reason: format!(
                "unknown law {s:?}; expected one of {}",
                ControllerKind::ALL.map(|k| k.name()).join(", ")
            ),
        })
    }
}

/// Names of the per-sample diagnostics both adaptive-robust laws log, `k` free
/// coordinates: `[sigma (k); eta_hat; gain; gain_limit; u0 (k); eps; V_sigma; V_eps]`,
/// with `gain` the name of each law's robust gain (`robust_gain`, `accel_gain`).
pub fn adaptive_robust_diagnostic_names(k: usize, gain: &str) -> Vec<String> {
    let mut n: Vec<String> = (0..k).map(|j| format!("sigma_{j}")).collect();
    n.extend(["eta_hat".to_string(), gain.to_string(), format!("{gain}_limit")]);
    n.extend((0..k).map(|j| format!("u0_{j}")));
    n.extend(["eps".to_string(), "V_sigma".into(), "V_eps".into()]);
    n
}

/// Checks a scalar gain: finite and positive (or non-negative).
pub fn check_scalar(what: &'static str, v: f64, positive: bool) -> Result<()> {
    if !v.is_finite() {
        return Err(Error::NonFinite { what, index: 0, value: v });
    }
    if (positive && v <= 0.0) || v < 0.0 {
        return Err(Error::InvalidArgument {
            what,
            reason: format!("is {v}, must be {}", if positive { "positive" } else { "non-negative" }),
        });
    }
    Ok(())
}

/// Checks the control period `dt` (s) that adaptive laws integrate their estimates over.
pub fn check_period(dt: f64) -> Result<()> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(Error::InvalidArgument {
            what: "dt",
            reason: format!("the control period must be positive and finite, got {dt} s"),
        });
    }
    Ok(())
}

/// Checks the estimates `next` a sample's update would leave, before they replace the
/// law's: gains too large for the sample's errors overflow them, and a NaN kept there
/// would fail the next sample with an internal name. The law keeps its estimates as
/// they were.
pub fn check_update(law: &'static str, what: &'static str, next: &[f64]) -> Result<()> {
    // One pass without early exit (it vectorises); the entry is looked for only on failure.
    if !next.iter().fold(false, |bad, v| bad | !v.is_finite()) {
        return Ok(());
    }
    match next.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::InvalidArgument {
            what: "gains",
            reason: format!(
                "the {law} law's update at this sample makes {what}[{i}] = {}: its gains are too large for the sample's errors (the estimates are kept as they were)",
                next[i]
            ),
        }),
        None => Ok(()),
    }
}

/// Checks a gain vector: k finite, non-negative (or positive) entries.
pub fn check_gains(what: &'static str, g: &[f64], k: usize, positive: bool) -> Result<()> {
    check_vector(what, g, k)?;
    if let Some(i) = g.iter().position(|v| if positive { !(*v > 0.0) } else { !(*v >= 0.0) }) {
        return Err(Error::InvalidArgument {
            what,
            reason: format!(
                "entry {i} is {}, must be {}",
                g[i],
                if positive { "positive" } else { "non-negative" }
            ),
        });
    }
    Ok(())
}

/// Closed-loop helpers for the laws' tests: a smooth path, an uncertain model and a run
/// of a law on the exact plant.
#[cfg(test)]
pub(crate) mod testing {
    use super::*;
    use crate::closed_chain::{PAPER_FINAL_POSE, PAPER_INITIAL_POSE};
    use crate::model::arm::Link;
    use crate::payload::Payload;
    use crate::plant::Plant;

    /// One control sample's inputs for the laws' written-out checks: the plant at the
    /// model's reference joints, at rest in the joints but with the object moving
    /// (`x0_dot`), and a desired state a little off it; `xi`, `xi_dot` are the measured
    /// free coordinates.
    pub struct SampleCase {
        pub q: Vec<f64>,
        pub qd: [f64; 10],
        pub x0: nalgebra::Vector6<f64>,
        pub x0_dot: nalgebra::Vector6<f64>,
        pub xi_d: [f64; 4],
        pub xi_d_dot: [f64; 4],
        pub xi_d_ddot: [f64; 4],
        pub xi: Vec<f64>,
        pub xi_dot: Vec<f64>,
    }

    impl SampleCase {
        /// The case at `model`'s reference pose (a pair of 5-joint arms, 4 free coordinates).
        pub fn at_reference(model: &DualArmModel) -> SampleCase {
            let mut q = model.reference_joints[0].clone();
            q.extend_from_slice(&model.reference_joints[1]);
            let x0 = model.reference_pose;
            let x0_dot = nalgebra::Vector6::new(0.01, 0.0, -0.02, 0.05, 0.01, 0.0);
            let free = &model.free.free;
            SampleCase {
                q,
                qd: [0.0; 10],
                x0,
                x0_dot,
                xi_d: [0.121, 0.199, 0.16, 0.01],
                xi_d_dot: [0.01, -0.02, 0.03, 0.0],
                xi_d_ddot: [0.1, 0.0, -0.1, 0.2],
                xi: free.iter().map(|&i| x0[i]).collect(),
                xi_dot: free.iter().map(|&i| x0_dot[i]).collect(),
            }
        }

        /// The sample's measurement (exact) and reference.
        pub fn inputs(&self) -> (Measurement<'_>, Reference<'_>) {
            let (q, qd) = (&self.q, &self.qd);
            (
                Measurement { t: 0.0, x0: &self.x0, x0_dot: &self.x0_dot, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] },
                Reference { xi: &self.xi_d, xi_dot: &self.xi_d_dot, xi_ddot: &self.xi_d_ddot },
            )
        }

        /// The tracking errors `e = xi - xi_d`, `e_dot` and the norm `||(e, e_dot)||` the
        /// adaptive-robust laws' regressor `S = [1, ||e||, ||e||^2]` is built on.
        pub fn errors(&self) -> (Vec<f64>, Vec<f64>, f64) {
            let e: Vec<f64> = (0..4).map(|j| self.xi[j] - self.xi_d[j]).collect();
            let ed: Vec<f64> = (0..4).map(|j| self.xi_dot[j] - self.xi_d_dot[j]).collect();
            let en = e.iter().chain(&ed).map(|v| v * v).sum::<f64>().sqrt();
            (e, ed, en)
        }
    }

    /// A quintic rest-to-rest path on the free coordinates, held at its end afterwards.
    pub struct Path {
        pub start: Vec<f64>,
        pub end: Vec<f64>,
        pub duration: f64,
    }

    impl Path {
        /// The paper's path (section 5) on (x, z, roll, pitch) over `duration` s.
        pub fn paper(duration: f64) -> Path {
            let model_free = [0usize, 2, 3, 4];
            Path {
                start: model_free.iter().map(|&i| PAPER_INITIAL_POSE[i]).collect(),
                end: model_free.iter().map(|&i| PAPER_FINAL_POSE[i]).collect(),
                duration,
            }
        }

        /// `s(u) = 10u^3 - 15u^4 + 6u^5`, u = t/T, and its derivatives by hand.
        pub fn at(&self, t: f64, xi: &mut [f64], xi_dot: &mut [f64], xi_ddot: &mut [f64]) {
            let tt = self.duration;
            let u = (t / tt).clamp(0.0, 1.0);
            let (s, sd, sdd) = if t >= tt {
                (1.0, 0.0, 0.0)
            } else {
                (
                    10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5),
                    (30.0 * u.powi(2) - 60.0 * u.powi(3) + 30.0 * u.powi(4)) / tt,
                    (60.0 * u - 180.0 * u.powi(2) + 120.0 * u.powi(3)) / (tt * tt),
                )
            };
            for j in 0..xi.len() {
                let d = self.end[j] - self.start[j];
                xi[j] = self.start[j] + s * d;
                xi_dot[j] = sd * d;
                xi_ddot[j] = sdd * d;
            }
        }
    }

    /// The paper system as an uncertain controller believes it: payload mass x2 and every
    /// link mass x1.2 (centres of mass and inertias about them unchanged).
    pub fn uncertain_model() -> DualArmModel {
        let mut m = DualArmModel::paper().unwrap();
        for i in 0..2 {
            let links: Vec<Link> = m.arms[i].links.iter().map(|l| Link { mass: 1.2 * l.mass, ..*l }).collect();
            m.arms[i] = m.arms[i].with_links(links).unwrap();
        }
        let p = m.payload;
        m.payload = Payload::new(2.0 * p.mass, p.com, p.inertia).unwrap();
        m
    }

    /// One sample of a run (at the sample time, before the step).
    #[derive(Debug, Clone)]
    pub struct Sample {
        pub t: f64,
        /// (k) x_tilde.
        pub e: Vec<f64>,
        /// Largest |joint torque| of this sample, N m.
        pub tau_peak: f64,
    }

    pub struct Log {
        pub samples: Vec<Sample>,
    }

    fn norm(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>().sqrt()
    }

    impl Log {
        pub fn peak_error(&self) -> f64 {
            self.samples.iter().map(|s| norm(&s.e)).fold(0.0, f64::max)
        }
        pub fn final_error(&self) -> f64 {
            self.samples.last().map_or(f64::NAN, |s| norm(&s.e))
        }
        /// Largest error norm from time `t0` on.
        pub fn peak_error_after(&self, t0: f64) -> f64 {
            self.samples.iter().filter(|s| s.t >= t0).map(|s| norm(&s.e)).fold(0.0, f64::max)
        }
        pub fn peak_torque(&self) -> f64 {
            self.samples.iter().map(|s| s.tau_peak).fold(0.0, f64::max)
        }
    }

    /// Runs `controller` on the exact plant of `plant_model` at the control period `dt`
    /// (the plant steps with the same `dt` under zero-order hold), from the path's start
    /// offset by `offset` (at rest), along `path` for `seconds`. `observe(plant,
    /// controller)` sees each sample before the law computes it. Stops at the first error.
    pub fn track(
        controller: &mut dyn Controller,
        plant_model: &DualArmModel,
        offset: [f64; 6],
        path: &Path,
        seconds: f64,
        dt: f64,
        mut observe: impl FnMut(&mut Plant, &dyn Controller),
    ) -> Result<Log> {
        let free = plant_model.free.free.clone();
        let k = free.len();
        let mut start = [0.0; 6];
        let (mut xi, mut xid, mut xidd) = (vec![0.0; k], vec![0.0; k], vec![0.0; k]);
        path.at(0.0, &mut xi, &mut xid, &mut xidd);
        for i in 0..6 {
            start[i] = PAPER_INITIAL_POSE[i] + offset[i];
        }
        for (j, &i) in free.iter().enumerate() {
            start[i] = xi[j] + offset[i];
        }
        let mut plant = Plant::new(plant_model.clone(), &start, &[0.0; 6], None)?;
        let n = plant_model.joint_count();
        let n1 = plant_model.arms[0].dof();
        let mut tau = vec![0.0; n];
        let mut samples = Vec::new();
        let steps = (seconds / dt).round() as usize;
        for _ in 0..steps {
            let t = plant.state.t;
            path.at(t, &mut xi, &mut xid, &mut xidd);
            observe(&mut plant, &*controller);
            let (x0, xd) = plant.object_state()?;
            let q = plant.state.q.clone();
            let qd = plant.state.qd.clone();
            let meas = Measurement {
                t,
                x0: &x0,
                x0_dot: &xd,
                q: [&q.as_slice()[..n1], &q.as_slice()[n1..]],
                qd: [&qd.as_slice()[..n1], &qd.as_slice()[n1..]],
            };
            let r = Reference { xi: &xi, xi_dot: &xid, xi_ddot: &xidd };
            controller.compute(&meas, &r, dt, &mut tau)?;
            samples.push(Sample {
                t,
                e: free.iter().zip(&xi).map(|(&i, d)| x0[i] - d).collect(),
                tau_peak: tau.iter().fold(0.0, |m: f64, v| m.max(v.abs())),
            });
            plant.step(&tau, dt)?;
        }
        Ok(Log { samples })
    }

    /// A measurement of the paper system at its reference pose, at rest.
    fn paper_measurement() -> (Vector6<f64>, Vector6<f64>, Vec<f64>, Vec<f64>) {
        let m = DualArmModel::paper().unwrap();
        let mut q = m.reference_joints[0].clone();
        q.extend_from_slice(&m.reference_joints[1]);
        (m.reference_pose, Vector6::zeros(), q, vec![0.0; 10])
    }

    pub fn wrong_reference_is_an_error(controller: &mut dyn Controller) {
        let (x0, xd, q, qd) = paper_measurement();
        let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
        let good = [0.12, 0.2, 0.15, 0.0];
        let short = [0.12, 0.2, 0.15];
        let zeros = [0.0; 4];
        let mut tau = vec![0.0; 10];
        let r = Reference { xi: &short, xi_dot: &zeros, xi_ddot: &zeros };
        let e = controller.compute(&meas, &r, 1e-3, &mut tau).unwrap_err().to_string();
        assert!(e.contains("reference xi") && e.contains("length 4"), "{e}");
        let nan = [0.12, f64::NAN, 0.15, 0.0];
        let r = Reference { xi: &good, xi_dot: &nan, xi_ddot: &zeros };
        let e = controller.compute(&meas, &r, 1e-3, &mut tau).unwrap_err().to_string();
        assert!(e.contains("xi_dot") && e.contains("not finite"), "{e}");
        let r = Reference { xi: &good, xi_dot: &zeros, xi_ddot: &zeros };
        let mut short_tau = vec![0.0; 9];
        assert!(controller.compute(&meas, &r, 1e-3, &mut short_tau).is_err());
        controller.compute(&meas, &r, 1e-3, &mut tau).unwrap();
        assert!(tau.iter().all(|v| v.is_finite()));
    }

    pub fn assert_compute_does_not_allocate(controller: &mut dyn Controller) {
        let (x0, mut xd, q, qd) = paper_measurement();
        let xi = [0.121, 0.199, 0.16, 0.01];
        let xi_dot = [0.01, -0.02, 0.03, 0.0];
        let xi_ddot = [0.1, 0.0, -0.1, 0.2];
        let mut tau = vec![0.0; 10];
        let r = Reference { xi: &xi, xi_dot: &xi_dot, xi_ddot: &xi_ddot };
        {
            let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
            controller.compute(&meas, &r, 1e-3, &mut tau).unwrap();
        }
        xd[0] = 1e-3;
        let meas = Measurement { t: 1e-3, x0: &x0, x0_dot: &xd, q: [&q[..5], &q[5..]], qd: [&qd[..5], &qd[5..]] };
        let before = crate::alloc_counter::allocations();
        for _ in 0..5 {
            controller.compute(&meas, &r, 1e-3, &mut tau).unwrap();
        }
        let n = crate::alloc_counter::allocations() - before;
        assert_eq!(n, 0, "{} allocated {n} times in 5 samples", controller.name());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registry_round_trips_names_and_builds_every_law() {
        let model = DualArmModel::paper().unwrap();
        for kind in ControllerKind::ALL {
            let parsed: ControllerKind = kind.name().parse().unwrap();
            assert_eq!(parsed, kind);
            let law = kind.build(model.clone()).unwrap();
            assert_eq!(law.name(), kind.name());
            assert_eq!(kind.to_string(), kind.name());
        }
        let e = "lqr".parse::<ControllerKind>().unwrap_err().to_string();
        assert!(e.contains("lqr") && e.contains("adaptive_robust"), "{e}");
    }

    /// Squeeze regulation: at a state of the exact plant, the controller's torques give
    /// the target squeeze in the plant (an independent evaluation of the constrained
    /// dynamics), the same object acceleration as the minimum-norm torques, and no
    /// allocation; in closed loop the squeeze stays at the target while tracking holds.
    #[test]
    fn squeeze_regulation_sets_the_squeeze_and_leaves_the_motion() {
        use crate::closed_chain::PAPER_INITIAL_POSE;
        use crate::plant::{self, Plant};
        let model = DualArmModel::paper().unwrap();
        let mut plant = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &[0.02, 0.0, -0.01, 0.1, 0.05, 0.0], None).unwrap();
        let gains = PdGains::default_for(&model).unwrap();
        let mut free_law = Pd::new(model.clone(), gains.clone()).unwrap();
        let mut law = Pd::new(model.clone(), gains).unwrap();
        law.object_space().unwrap().set_internal_force(InternalForce::Squeeze { target: 4.0 }).unwrap();
        let xi_d: Vec<f64> = model.free.free.iter().map(|&i| PAPER_INITIAL_POSE[i] + 0.003).collect();
        let zero = vec![0.0; xi_d.len()];
        let reference = Reference { xi: &xi_d, xi_dot: &zero, xi_ddot: &zero };
        let (mut t0, mut t1) = (vec![0.0; 10], vec![0.0; 10]);
        for step in 0..400 {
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
            free_law.compute(&meas, &reference, 1e-3, &mut t0).unwrap();
            let before = crate::alloc_counter::allocations();
            law.compute(&meas, &reference, 1e-3, &mut t1).unwrap();
            if step > 0 {
                assert_eq!(crate::alloc_counter::allocations(), before, "squeeze regulation allocated");
            }
            let f_free = plant.grasp_wrenches_under(&t0).unwrap();
            let a_free = plant::object_acceleration(&plant.data).unwrap();
            let (s_free, _) = plant::internal_wrench(&plant.data, &f_free);
            let f = plant.grasp_wrenches_under(&t1).unwrap();
            let a = plant::object_acceleration(&plant.data).unwrap();
            let (s, _) = plant::internal_wrench(&plant.data, &f);
            assert!((s - 4.0).abs() < 1e-8, "step {step}: squeeze {s} N, target 4 N");
            assert!((a - a_free).norm() < 1e-8, "step {step}: the squeeze torques moved the plate");
            if step == 0 {
                assert!((s_free - 4.0).abs() > 0.5, "the minimum-norm squeeze is already the target ({s_free})");
            }
            plant.step(&t1, 1e-3).unwrap();
        }
        let (x0, _) = plant.object_state().unwrap();
        let err = model.free.free.iter().zip(&xi_d).map(|(&i, d)| (x0[i] - d).powi(2)).sum::<f64>().sqrt();
        // The default PD loop is critically damped at 10 rad/s: after 0.4 s the error is
        // (1 + 4) e^-4 = 9 % of the initial 6 mm (as without squeeze regulation, since
        // the accelerations were equal at every step).
        let err0 = (xi_d.len() as f64).sqrt() * 0.003;
        assert!(err < 0.15 * err0, "tracking with squeeze regulation: error {err:.3e} of {err0:.3e}");
        assert!(law.object_space().unwrap().set_internal_force(InternalForce::Squeeze { target: f64::NAN }).is_err());
    }

    /// Every law of the registry, and the discrete adaptive-robust one, is built on
    /// [`ObjectSpace`] and exposes it: squeeze regulation set through `object_space()`
    /// gives the target squeeze in the plant (an independent evaluation of the constrained
    /// dynamics) where the same law's minimum-norm torques do not, and survives `reset`.
    #[test]
    fn every_object_space_law_regulates_the_squeeze() {
        use crate::closed_chain::PAPER_INITIAL_POSE;
        use crate::plant::{self, Plant};
        let model = DualArmModel::paper().unwrap();
        let mut plant = Plant::new(model.clone(), &PAPER_INITIAL_POSE, &[0.02, 0.0, -0.01, 0.1, 0.05, 0.0], None).unwrap();
        let (x0, xd) = plant.object_state().unwrap();
        let q = plant.state.q.clone();
        let qd = plant.state.qd.clone();
        let meas = Measurement { t: 0.0, x0: &x0, x0_dot: &xd, q: [&q.as_slice()[..5], &q.as_slice()[5..]], qd: [&qd.as_slice()[..5], &qd.as_slice()[5..]] };
        let xi_d: Vec<f64> = model.free.free.iter().map(|&i| PAPER_INITIAL_POSE[i] + 0.003).collect();
        let zero = vec![0.0; xi_d.len()];
        let reference = Reference { xi: &xi_d, xi_dot: &zero, xi_ddot: &zero };
        let mut laws: Vec<Box<dyn Controller>> = ControllerKind::ALL.iter().map(|k| k.build(model.clone()).unwrap()).collect();
        laws.push(Box::new(DiscreteAdaptiveRobust::new(model.clone(), DiscreteAdaptiveRobustGains::default_for(&model)).unwrap()));
        for law in laws.iter_mut() {
            let name = law.name();
            let mut tau = vec![0.0; 10];
            law.compute(&meas, &reference, 1e-3, &mut tau).unwrap();
            let f = plant.grasp_wrenches_under(&tau).unwrap();
            let (s_free, _) = plant::internal_wrench(&plant.data, &f);
            assert!((s_free - 4.0).abs() > 0.5, "{name}: the minimum-norm squeeze is already the target ({s_free})");
            law.object_space().unwrap_or_else(|| panic!("{name} hides its object space")).set_internal_force(InternalForce::Squeeze { target: 4.0 }).unwrap();
            for round in 0..2 {
                law.compute(&meas, &reference, 1e-3, &mut tau).unwrap();
                let f = plant.grasp_wrenches_under(&tau).unwrap();
                let (s, _) = plant::internal_wrench(&plant.data, &f);
                assert!((s - 4.0).abs() < 1e-8, "{name}, round {round}: squeeze {s} N, target 4 N");
                law.reset().unwrap();
            }
        }
    }

    #[test]
    fn scalar_checks_name_the_gain() {
        assert!(check_scalar("eta", 0.0, false).is_ok());
        assert!(check_scalar("eta", 0.0, true).unwrap_err().to_string().starts_with("eta: is 0"));
        assert!(check_scalar("eps", -1.0, false).unwrap_err().to_string().contains("non-negative"));
        assert!(check_scalar("eps", f64::NAN, false).unwrap_err().to_string().starts_with("eps"));
    }

    /// The inertia weights average one and follow the diagonal of M_hat; the robust
    /// term is dissipative (`sigma^T u0 <= 0`) and eq. (50)'s stays below eta in norm
    /// for the scalar weighting.
    #[test]
    fn robust_term_weights_and_saturation() {
        let model = DualArmModel::paper().unwrap();
        let mut s = ObjectSpace::new(model);
        let xi = [0.12, 0.2, 0.15, 0.0];
        object_model::object_model(&s.model, &mut s.data, &xi, &[0.0; 4]).unwrap();
        s.robust_weights(RobustWeighting::Inertia);
        let mean: f64 = s.weights.iter().sum::<f64>() / 4.0;
        assert!((mean - 1.0).abs() < 1e-12);
        assert!((s.weights[0] / s.weights[2] - s.data.m_bar[(0, 0)] / s.data.m_bar[(2, 2)]).abs() < 1e-9);
        for weighting in [RobustWeighting::Scalar, RobustWeighting::Inertia] {
            for sigma in [[1e-4, 0.0, -2e-4, 0.0], [0.1, -0.3, 0.2, 0.05], [10.0, 0.0, 0.0, -5.0]] {
                s.robust_weights(weighting);
                s.sigma.copy_from_slice(&sigma);
                s.tau_bar.fill(0.0);
                let n = sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
                let (eta, eps) = (3.0, 0.01);
                s.add_robust_term(RobustTerm::Saturating, eta, eps, n);
                let dot: f64 = s.tau_bar.iter().zip(&sigma).map(|(u, v)| u * v).sum();
                assert!(dot <= 0.0);
                let un = s.tau_bar.iter().map(|v| v * v).sum::<f64>().sqrt();
                if weighting == RobustWeighting::Scalar {
                    assert!(un < eta && (un - eta * eta * n / (eps + eta * n)).abs() < 1e-12);
                }
            }
        }
    }
}
