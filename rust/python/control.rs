//! `coopctl.Controller`: the control laws, built from a dual-arm system (the
//! controller's own model, which may differ from the plant's).

use std::sync::Mutex;

use pyo3::prelude::*;

use super::{array1, is_sequence, opt_real, real_arg, vec_arg, IntoPy};
use crate::control::{InternalForce,
    pd, Adaptive, AdaptiveGains, AdaptiveRobust, AdaptiveRobustGains, BoundModification, ComputedTorque, ComputedTorqueGains,
    Controller, DiscreteAdaptiveRobust, DiscreteAdaptiveRobustGains, ControllerKind, Measurement, Pd, PdGains, Reference, Robust, RobustGains, RobustTerm, RobustWeighting, Setting,
};

/// A control law with its own model and state. Build it with one of the constructors
/// (`Controller.pd`, ...); `compute` gives the joint torques for one sample.
#[pyclass(name = "Controller", module = "coopctl", frozen)]
pub struct PyController {
    pub inner: Mutex<Box<dyn Controller>>,
    pub k: usize,
    pub joints: usize,
    /// The law's name, read without the lock (a running simulation holds it).
    pub name: &'static str,
}

impl PyController {
    pub fn wrap(c: Box<dyn Controller>, k: usize, joints: usize) -> PyController {
        PyController {
            name: c.name(),
            inner: Mutex::new(c),
            k,
            joints,
        }
    }

    /// Runs `f` on the law. The lock is only tried: while another thread's simulation
    /// runs on this controller (holding it without the GIL) this is a
    /// `coopctl.BusyError` at once, never a wait (a poisoned lock is recovered: a failed
    /// sample leaves the law's own state consistent).
    pub fn with<R>(&self, f: impl FnOnce(&mut dyn Controller) -> R) -> PyResult<R> {
        let mut g = super::try_lock(&self.inner, "controller")?;
        Ok(f(g.as_mut()))
    }
}

/// Reads an optional per-coordinate gain vector (k), defaulting to `default`.
pub fn gains_arg(obj: Option<Bound<'_, PyAny>>, what: &'static str, default: &[f64]) -> PyResult<Vec<f64>> {
    match obj {
        None => Ok(default.to_vec()),
        Some(o) => {
            if !is_sequence(&o) {
                return Ok(vec![real_arg(&o, what)?; default.len()]);
            }
            vec_arg(&o, what, default.len())
        }
    }
}

/// Reads an optional 3-vector (scalar broadcast) defaulting to `default`.
fn gains3_arg(obj: Option<Bound<'_, PyAny>>, what: &'static str, default: &[f64; 3]) -> PyResult<[f64; 3]> {
    let v = gains_arg(obj, what, default)?;
    Ok([v[0], v[1], v[2]])
}

fn weighting_arg(w: Option<&str>, default: RobustWeighting) -> PyResult<RobustWeighting> {
    let Some(w) = w else { return Ok(default) };
    RobustWeighting::ALL.into_iter().find(|k| k.name() == w).ok_or_else(|| {
        let names: Vec<String> = RobustWeighting::ALL.iter().map(|k| format!("'{}'", k.name())).collect();
        pyo3::exceptions::PyValueError::new_err(format!("weighting: expected {}, got {w:?}", names.join(" or ")))
    })
}

fn wrap_law(c: Box<dyn Controller>, model: &crate::closed_chain::DualArmModel) -> PyController {
    PyController::wrap(c, model.free.free.len(), model.joint_count())
}

#[pymethods]
impl PyController {
    /// The law `name` ("pd", "computed_torque", "robust", "adaptive", "adaptive_robust")
    /// with its default gains.
    #[staticmethod]
    fn from_name(system: super::SystemArg<'_>, name: &Bound<'_, PyAny>) -> PyResult<Self> {
        let name = super::opt_str(Some(name), "name")?.unwrap_or_default();
        let kind: ControllerKind = name
            .parse()
            .map_err(|e: crate::Error| pyo3::exceptions::PyValueError::new_err(format!("name: {e}")))?;
        let model = system.model.clone();
        Ok(wrap_law(kind.build(model.clone()).py_err()?, &model))
    }

    /// Names of the laws `from_name` knows.
    #[staticmethod]
    fn kinds() -> Vec<&'static str> {
        ControllerKind::ALL.iter().map(|k| k.name()).collect()
    }

    /// Computed torque, `tau_bar = M_hat (xi_d_ddot - Kd e_dot - Kp e) + C_hat xi_dot + G_hat`.
    /// `kp` (1/s^2) and `kd` (1/s) are scalars or one per free coordinate; by default
    /// 10 rad/s, critically damped (`kp = 100`, `kd = 20`).
    #[staticmethod]
    #[pyo3(signature = (system, *, kp = None, kd = None))]
    fn computed_torque(system: super::SystemArg<'_>, kp: Option<Bound<'_, PyAny>>, kd: Option<Bound<'_, PyAny>>) -> PyResult<Self> {
        let model = system.model.clone();
        let mut g = ComputedTorqueGains::default_for(&model);
        g.kp = gains_arg(kp, "kp", &g.kp)?;
        g.kd = gains_arg(kd, "kd", &g.kd)?;
        let law = ComputedTorque::new(model.clone(), g).py_err()?;
        Ok(wrap_law(Box::new(law), &model))
    }

    /// Robust passivity-based control, eq. (43), with `u0` of eq. (50) (`term =
    /// "saturating"`) or eq. (49) (`"high_gain"`). Defaults: `a = 10` (1/s), `kd = 20/s
    /// times the model's M_bar diagonal`, `eta = 10`, `eps = 0.1`, `weighting = "inertia"`
    /// (or `"scalar"`, the paper's).
    #[staticmethod]
    #[pyo3(signature = (system, *, a = None, kd = None, eta = None, eps = None, term = None, weighting = None))]
    #[pyo3(text_signature = "(system, *, a=None, kd=None, eta=None, eps=None, term='saturating', weighting=None)")]
    fn robust(
        system: super::SystemArg<'_>,
        a: Option<Bound<'_, PyAny>>,
        kd: Option<Bound<'_, PyAny>>,
        eta: Option<Bound<'_, PyAny>>,
        eps: Option<Bound<'_, PyAny>>,
        term: Option<Bound<'_, PyAny>>,
        weighting: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let term = super::opt_str(term.as_ref(), "term")?.unwrap_or_else(|| "saturating".into());
        let term = term.as_str();
        let weighting = super::opt_str(weighting.as_ref(), "weighting")?;
        let weighting = weighting.as_deref();
        let eta = opt_real(eta.as_ref(), "eta")?;
        let eps = opt_real(eps.as_ref(), "eps")?;
        let model = system.model.clone();
        let mut g = RobustGains::default_for(&model).py_err()?;
        g.a = gains_arg(a, "a", &g.a)?;
        g.kd = gains_arg(kd, "kd", &g.kd)?;
        g.eta = eta.unwrap_or(g.eta);
        g.eps = eps.unwrap_or(g.eps);
        g.term = RobustTerm::ALL.into_iter().find(|t| t.name() == term).ok_or_else(|| {
            pyo3::exceptions::PyValueError::new_err(format!(
                "term: expected '{}' (eq. 50) or '{}' (eq. 49), got {term:?}",
                RobustTerm::Saturating.name(),
                RobustTerm::HighGain.name()
            ))
        })?;
        g.weighting = weighting_arg(weighting, g.weighting)?;
        let law = Robust::new(model.clone(), g).py_err()?;
        Ok(wrap_law(Box::new(law), &model))
    }

    /// Slotine-Li adaptive control, `tau_bar = Y_bar rho_hat - K_D sigma`,
    /// `rho_hat_dot = -Gamma Y_bar^T sigma` (explicit Euler over `dt`), starting from the
    /// model's own parameters. `gamma` is a scalar or one per parameter (P = 110 for the
    /// paper pair); defaults `a = 10`, `kd = 20/s M_ii`, `gamma = 2`.
    #[staticmethod]
    #[pyo3(signature = (system, *, a = None, kd = None, gamma = None))]
    fn adaptive(
        system: super::SystemArg<'_>,
        a: Option<Bound<'_, PyAny>>,
        kd: Option<Bound<'_, PyAny>>,
        gamma: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let model = system.model.clone();
        let mut g = AdaptiveGains::default_for(&model).py_err()?;
        g.a = gains_arg(a, "a", &g.a)?;
        g.kd = gains_arg(kd, "kd", &g.kd)?;
        g.gamma = gains_arg(gamma, "gamma", &g.gamma)?;
        let law = Adaptive::new(model.clone(), g).py_err()?;
        Ok(wrap_law(Box::new(law), &model))
    }

    /// The paper's adaptive-robust law (eqs. 50, 53, 54, 57 with the stable sign).
    /// `preset = "paper"` is the law as printed; `"sampled"` turns on the remedies for a
    /// sampled loop (inertia weighting, `eps_min = 0.1`, projection onto
    /// `theta_max = [100, 1000, 10000]`). Any keyword given overrides the preset:
    /// `modification` is `"none"`, `"sigma"` (with `sigma_mod`, 1/s) or `"projection"`
    /// (with `theta_max`); `weighting` is `"scalar"` or `"inertia"`;
    /// `gravity_feedforward` adds the model's G_bar (beyond the paper).
    /// `estimates` is `[theta_hat (3), eps]`.
    ///
    /// `preset = "discrete"` is the form that keeps the paper's promises at a sampled
    /// rate: acceleration-level gains shaped by the model's `M_bar`, the gain capped at
    /// `kappa / dt` (`kappa = 1/2`), an adapted bias (integral action on sigma) and bound
    /// adaptation frozen while capped. Its keywords: `a` (1/s), `kd` (the scalar `k_D` of
    /// `K_D = k_D M_hat`, 1/s, default 20), `gamma`, `theta0` (default 0), `eps0`, `k_eps`,
    /// `kappa`, `bias` (default True); the printed law's remedies do not apply to it.
    /// `estimates` is `[theta_hat (3), eps, beta_hat (k)]`.
    #[staticmethod]
    #[pyo3(signature = (
        system, *, preset = None, a = None, kd = None, gamma = None, theta0 = None, eps0 = None, k_eps = None,
        eps_min = None, modification = None, sigma_mod = None, theta_max = None, weighting = None,
        gravity_feedforward = None, kappa = None, bias = None
    ))]
    #[pyo3(text_signature = "(system, *, preset='paper', a=None, kd=None, gamma=None, theta0=None, eps0=None, k_eps=None, eps_min=None, modification=None, sigma_mod=None, theta_max=None, weighting=None, gravity_feedforward=False, kappa=None, bias=None)")]
    #[allow(clippy::too_many_arguments)]
    fn adaptive_robust(
        system: super::SystemArg<'_>,
        preset: Option<Bound<'_, PyAny>>,
        a: Option<Bound<'_, PyAny>>,
        kd: Option<Bound<'_, PyAny>>,
        gamma: Option<Bound<'_, PyAny>>,
        theta0: Option<Bound<'_, PyAny>>,
        eps0: Option<Bound<'_, PyAny>>,
        k_eps: Option<Bound<'_, PyAny>>,
        eps_min: Option<Bound<'_, PyAny>>,
        modification: Option<Bound<'_, PyAny>>,
        sigma_mod: Option<Bound<'_, PyAny>>,
        theta_max: Option<Bound<'_, PyAny>>,
        weighting: Option<Bound<'_, PyAny>>,
        gravity_feedforward: Option<Bound<'_, PyAny>>,
        kappa: Option<Bound<'_, PyAny>>,
        bias: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let preset = super::opt_str(preset.as_ref(), "preset")?.unwrap_or_else(|| "paper".into());
        let preset = preset.as_str();
        let modification = super::opt_str(modification.as_ref(), "modification")?;
        let modification = modification.as_deref();
        let weighting = super::opt_str(weighting.as_ref(), "weighting")?;
        let weighting = weighting.as_deref();
        let gravity_feedforward = super::opt_bool(gravity_feedforward.as_ref(), "gravity_feedforward")?.unwrap_or(false);
        let bias = super::opt_bool(bias.as_ref(), "bias")?;
        let eps0 = opt_real(eps0.as_ref(), "eps0")?;
        let k_eps = opt_real(k_eps.as_ref(), "k_eps")?;
        let eps_min = opt_real(eps_min.as_ref(), "eps_min")?;
        let sigma_mod = opt_real(sigma_mod.as_ref(), "sigma_mod")?;
        let kappa = opt_real(kappa.as_ref(), "kappa")?;
        let model = system.model.clone();
        if preset == "discrete" {
            let printed_only = [
                ("eps_min", eps_min.is_some()),
                ("modification", modification.is_some()),
                ("sigma_mod", sigma_mod.is_some()),
                ("theta_max", theta_max.is_some()),
                ("weighting", weighting.is_some()),
                ("gravity_feedforward", gravity_feedforward),
            ];
            if let Some((what, _)) = printed_only.iter().find(|(_, given)| *given) {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "{what}: an option of the presets 'paper' and 'sampled', not of 'discrete' (which caps its gain at kappa/dt instead)"
                )));
            }
            let mut g = DiscreteAdaptiveRobustGains::default_for(&model);
            g.a = gains_arg(a, "a", &g.a)?;
            if let Some(kd) = kd {
                if is_sequence(&kd) {
                    return Err(pyo3::exceptions::PyTypeError::new_err("kd: preset 'discrete' takes one number k_D in 1/s (K_D = k_D M_hat)"));
                }
                g.kd = real_arg(&kd, "kd")?;
            }
            g.gamma = gains3_arg(gamma, "gamma", &g.gamma)?;
            g.theta0 = gains3_arg(theta0, "theta0", &g.theta0)?;
            g.eps0 = eps0.unwrap_or(g.eps0);
            g.k_eps = k_eps.unwrap_or(g.k_eps);
            g.kappa = kappa.unwrap_or(g.kappa);
            g.bias = bias.unwrap_or(g.bias);
            let law = DiscreteAdaptiveRobust::new(model.clone(), g).py_err()?;
            return Ok(wrap_law(Box::new(law), &model));
        }
        if let Some(what) = [("kappa", kappa.is_some()), ("bias", bias.is_some())].iter().find(|(_, g)| *g).map(|(w, _)| w) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!("{what}: an option of preset 'discrete' only")));
        }
        let mut g = match preset {
            "paper" => AdaptiveRobustGains::paper(&model),
            "sampled" => AdaptiveRobustGains::sampled(&model),
            o => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "preset: expected 'paper', 'sampled' or 'discrete', got {o:?}"
                )))
            }
        }
        .py_err()?;
        g.a = gains_arg(a, "a", &g.a)?;
        g.kd = gains_arg(kd, "kd", &g.kd)?;
        g.gamma = gains3_arg(gamma, "gamma", &g.gamma)?;
        g.theta0 = gains3_arg(theta0, "theta0", &g.theta0)?;
        g.eps0 = eps0.unwrap_or(g.eps0);
        g.k_eps = k_eps.unwrap_or(g.k_eps);
        g.eps_min = eps_min.unwrap_or(g.eps_min);
        let current_max = match g.modification {
            BoundModification::Projection { theta_max } => theta_max,
            _ => [100.0, 1000.0, 10000.0],
        };
        // sigma-modification and projection are alternatives: asking for both, or for
        // one modification with the other's parameter, is a conflict, not a choice.
        if sigma_mod.is_some() && theta_max.is_some() {
            return Err(pyo3::exceptions::PyValueError::new_err(
                "sigma_mod, theta_max: conflicting options: sigma_mod belongs to modification='sigma', theta_max to modification='projection'; give one",
            ));
        }
        match (modification, sigma_mod.is_some(), theta_max.is_some()) {
            (Some(m), true, _) if m != "sigma" => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "sigma_mod: conflicts with modification={m:?} (it is the leak rate of modification='sigma')"
                )))
            }
            (Some(m), _, true) if m != "projection" => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "theta_max: conflicts with modification={m:?} (it is the bound of modification='projection')"
                )))
            }
            _ => {}
        }
        let mode = modification.or(match (sigma_mod.is_some(), theta_max.is_some()) {
            (true, false) => Some("sigma"),
            (false, true) => Some("projection"),
            _ => None,
        });
        g.modification = match mode {
            None => g.modification,
            Some("none") => BoundModification::None,
            Some("sigma") => BoundModification::SigmaModification {
                rate: sigma_mod.ok_or_else(|| pyo3::exceptions::PyValueError::new_err("sigma_mod: required with modification='sigma' (leak rate, 1/s)"))?,
            },
            Some("projection") => BoundModification::Projection {
                theta_max: gains3_arg(theta_max, "theta_max", &current_max)?,
            },
            Some(o) => {
                return Err(pyo3::exceptions::PyValueError::new_err(format!(
                    "modification: expected 'none', 'sigma' or 'projection', got {o:?}"
                )))
            }
        };
        g.weighting = weighting_arg(weighting, g.weighting)?;
        if gravity_feedforward {
            g.gravity = pd::GravityCompensation::Model;
        }
        let law = AdaptiveRobust::new(model.clone(), g).py_err()?;
        Ok(wrap_law(Box::new(law), &model))
    }

    /// The generalised object force `tau_bar` (k,) of the last sample.
    #[getter]
    fn tau_bar<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let v = self.with(|c| c.tau_bar().to_vec())?;
        Ok(array1(py, &v))
    }

    /// PD with model gravity compensation, `tau_bar = -Kp e - Kd e_dot + G_bar`.
    /// Gains are scalars or one per free coordinate; by default 10 rad/s critically
    /// damped on the diagonal of the model's M_bar.
    #[staticmethod]
    #[pyo3(signature = (system, *, kp = None, kd = None, gravity_compensation = None))]
    #[pyo3(text_signature = "(system, *, kp=None, kd=None, gravity_compensation=True)")]
    fn pd(
        system: super::SystemArg<'_>,
        kp: Option<Bound<'_, PyAny>>,
        kd: Option<Bound<'_, PyAny>>,
        gravity_compensation: Option<Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let gravity_compensation = super::opt_bool(gravity_compensation.as_ref(), "gravity_compensation")?.unwrap_or(true);
        let model = system.model.clone();
        let mut gains = PdGains::default_for(&model).py_err()?;
        gains.kp = gains_arg(kp, "kp", &gains.kp)?;
        gains.kd = gains_arg(kd, "kd", &gains.kd)?;
        gains.gravity_compensation = if gravity_compensation {
            pd::GravityCompensation::Model
        } else {
            pd::GravityCompensation::None
        };
        let k = model.free.free.len();
        let n = model.joint_count();
        Ok(PyController::wrap(Box::new(Pd::new(model, gains).py_err()?), k, n))
    }

    /// Sets how the torques that only squeeze the plate are chosen: `None` for the paper's
    /// minimum-norm distribution (eq. 36), or a target squeeze force in N (positive when
    /// the arms press the plate together) that the law then holds in its own model with
    /// the least extra null-space torque, without changing the motion (DESIGN.md §3.11).
    #[pyo3(signature = (target))]
    fn set_squeeze(&self, target: Option<Bound<'_, PyAny>>) -> PyResult<()> {
        let internal = match opt_real(target.as_ref(), "target")? {
            None => InternalForce::MinimumNorm,
            Some(t) => InternalForce::Squeeze { target: t },
        };
        self.with(|c| match c.object_space() {
            Some(space) => space.set_internal_force(internal),
            None => Err(crate::Error::Unsupported {
                what: "squeeze regulation",
                model: c.name().to_string(),
                reason: "the law is not built on the object-space model".into(),
            }),
        })?
        .py_err()
    }

    /// The squeeze force (N) that `set_squeeze` set the law to hold, or None: the paper's
    /// minimum-norm distribution (always None for a law not built on the object-space
    /// model). Not part of `gains`: a law rebuilt from them takes it by `set_squeeze`.
    #[getter]
    fn squeeze(&self) -> PyResult<Option<f64>> {
        self.with(|c| squeeze_target(c))
    }

    /// Name of the law.
    #[getter]
    fn name(&self) -> &'static str {
        self.name
    }

    /// Adaptive estimates (parameters or bounds); empty for static laws.
    #[getter]
    fn estimates<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let v = self.with(|c| c.estimates().to_vec())?;
        Ok(array1(py, &v))
    }

    /// Per-sample internals of the last sample (the adaptive-robust laws: sigma, eta_hat,
    /// the robust gain and its sampled limit, u0, eps, V_sigma, V_eps); empty for others.
    #[getter]
    fn diagnostics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        let v = self.with(|c| c.diagnostics().to_vec())?;
        Ok(array1(py, &v))
    }

    /// Names of the entries of `diagnostics`.
    #[getter]
    fn diagnostic_names(&self) -> PyResult<Vec<String>> {
        self.with(|c| c.diagnostic_names())
    }

    /// Joint torques (tau1, tau2) for the plant's current measured state and the desired
    /// free-coordinate motion (each (k,)); `dt` is the control period in s.
    fn compute<'py>(
        &self,
        py: Python<'py>,
        plant: super::PlantArg<'py>,
        xi_d: &Bound<'py, PyAny>,
        xi_d_dot: &Bound<'py, PyAny>,
        xi_d_ddot: &Bound<'py, PyAny>,
        dt: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
        let dt = real_arg(dt, "dt")?;
        let xd = vec_arg(xi_d, "xi_d", self.k)?;
        let xdd = vec_arg(xi_d_dot, "xi_d_dot", self.k)?;
        let xddd = vec_arg(xi_d_ddot, "xi_d_ddot", self.k)?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!("dt: must be a positive finite period in s, got {dt}")));
        }
        let mut p = plant.get().lock()?;
        let plant: &mut crate::plant::Plant = &mut p;
        if plant.joint_count() != self.joints {
            return Err(pyo3::exceptions::PyValueError::new_err("plant: its system has another number of joints than the controller's"));
        }
        let (x0, x0_dot) = plant.object_state().py_err()?;
        let n1 = plant.model.arms[0].dof();
        let q = plant.state.q.as_slice();
        let qd = plant.state.qd.as_slice();
        let meas = Measurement {
            t: plant.state.t,
            x0: &x0,
            x0_dot: &x0_dot,
            q: [&q[..n1], &q[n1..]],
            qd: [&qd[..n1], &qd[n1..]],
        };
        let reference = Reference {
            xi: &xd,
            xi_dot: &xdd,
            xi_ddot: &xddd,
        };
        let mut tau = vec![0.0; self.joints];
        super::guarded("Controller.compute", || self.with(|c| c.compute(&meas, &reference, dt, &mut tau))?.py_err())?;
        Ok((array1(py, &tau[..n1]), array1(py, &tau[n1..])))
    }

    /// Joint torques (tau1, tau2) for a `Measurement` and a `Reference` (what a Python
    /// controller receives in `simulate`), `dt` the control period in s. The same
    /// computation as inside `simulate`, so a Python controller can wrap or mix the
    /// built-in laws; the law's state (estimates) advances as in a run.
    fn compute_from<'py>(
        &self,
        py: Python<'py>,
        measurement: super::MeasurementArg<'py>,
        reference: super::ReferenceArg<'py>,
        dt: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, numpy::PyArray1<f64>>, Bound<'py, numpy::PyArray1<f64>>)> {
        let dt = super::real_arg(dt, "dt")?;
        if !(dt.is_finite() && dt > 0.0) {
            return Err(pyo3::exceptions::PyValueError::new_err(format!("dt: must be a positive finite period in s, got {dt}")));
        }
        let (m, r): (&super::pylaw::PyMeasurement, &super::pylaw::PyReference) = (&measurement, &reference);
        if m.q.len() != self.joints {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "measurement: has {} joints, the controller's system {}",
                m.q.len(),
                self.joints
            )));
        }
        if r.xi.len() != self.k {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "reference: has {} coordinates, the controller's system {} free coordinates",
                r.xi.len(),
                self.k
            )));
        }
        let mut tau = vec![0.0; self.joints];
        self.with(|c| {
            // A measurement of another split of the joints, or naming other free
            // coordinates, would be read against this law's model without a word.
            if let Some(space) = c.object_space() {
                let (n1, free) = (space.model.arms[0].dof(), &space.model.free.free);
                if m.n1 != n1 || &m.free != free {
                    return Err(crate::error::Error::Shape {
                        what: "measurement",
                        expected: format!("robot 1 with {n1} joints and the free indices {free:?} of the controller's system"),
                        got: format!("robot 1 with {} joints and free indices {:?}", m.n1, m.free),
                    });
                }
            }
            c.compute(&m.as_core(), &r.as_core(), dt, &mut tau)
        })?
        .py_err()?;
        let n1 = m.n1;
        Ok((array1(py, &tau[..n1]), array1(py, &tau[n1..])))
    }

    /// Returns the law to the state it was built in (adaptive estimates, eps, bias),
    /// keeping its gains and squeeze setting. `simulate` does this by default.
    fn reset(&self) -> PyResult<()> {
        self.with(|c| c.reset())?.py_err()
    }

    /// The resolved gains: dict of keyword name to a float (scalars) or an array (one
    /// value per free coordinate or parameter, or per bound), in the units the constructor's keyword
    /// of that name takes, and the law's choices of form (a str such as `term`,
    /// `weighting`, `preset`, or a bool flag such as `bias`). A number passed is used as
    /// it is; the defaults are these numbers (see the README's "Gains").
    /// `Controller.<kind>(system, **gains)` builds the same law (and `set_squeeze(c.squeeze)`
    /// the same squeeze setting, which `gains` leaves out).
    #[getter]
    fn gains<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let (gains, settings) = self.with(|c| (c.gains(), c.settings()))?;
        for (name, v) in gains {
            if v.len() == 1 {
                d.set_item(name, v[0])?;
            } else {
                d.set_item(name, array1(py, &v))?;
            }
        }
        for (name, s) in settings {
            match s {
                Setting::Flag(b) => d.set_item(name, b)?,
                Setting::Choice(c) => d.set_item(name, c)?,
            }
        }
        Ok(d)
    }

    fn __repr__(&self) -> String {
        // The gains need the law: a busy one (another thread's run) shows the name only.
        let shown = self.with(|c| {
            let settings = c.settings().into_iter().map(|(n, s)| match s {
                Setting::Flag(b) => format!("{n}={}", if b { "True" } else { "False" }),
                Setting::Choice(v) => format!("{n}='{v}'"),
            });
            let gains: Vec<String> = settings
                .chain(
                    c.gains()
                        .into_iter()
                        .filter(|(_, v)| v.len() <= 6)
                        .map(|(n, v)| if v.len() == 1 { format!("{n}={}", v[0]) } else { format!("{n}={v:?}") }),
                )
                .collect();
            let gains: Vec<String> = gains.into_iter().chain(squeeze_target(c).map(|t| format!("squeeze={t}"))).collect();
            if gains.is_empty() {
                format!("Controller({})", c.name())
            } else {
                format!("Controller({}, {})", c.name(), gains.join(", "))
            }
        });
        shown.unwrap_or_else(|_| format!("Controller({})", self.name))
    }
}

/// The target of a law's [`InternalForce::Squeeze`], if it holds one.
fn squeeze_target(c: &mut dyn Controller) -> Option<f64> {
    match c.object_space().map(|s| s.internal) {
        Some(InternalForce::Squeeze { target }) => Some(target),
        _ => None,
    }
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyController>()?;
    Ok(())
}
