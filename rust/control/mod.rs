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

pub mod pd;

pub use pd::{Pd, PdGains};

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
    /// Adaptive state for logging (parameter or bound estimates); empty for static laws.
    fn estimates(&self) -> &[f64] {
        &[]
    }
    /// The last generalised object force `tau_bar` (k) the law demanded.
    fn tau_bar(&self) -> &[f64];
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
        }
    }

    /// Number of free coordinates k.
    pub fn k(&self) -> usize {
        self.xi.len()
    }

    /// Reads the measurement and the reference: fills `xi`, `xi_dot`, `e`, `e_dot`, and
    /// evaluates the controller's object-space model at the measured state (the measured
    /// joints seed the pose completion so the model is on the plant's branch).
    pub fn update(&mut self, meas: &Measurement<'_>, reference: &Reference<'_>) -> Result<()> {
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
        self.data.chain.x0 = *meas.x0;
        object_model::object_model(&self.model, &mut self.data, &self.xi, &self.xi_dot)
    }

    /// Distributes `self.tau_bar` to the joint torques `tau` (eq. 36, minimum norm).
    pub fn distribute(&mut self, tau: &mut [f64]) -> Result<()> {
        object_model::distribute(&mut self.data, &self.tau_bar, None, tau)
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
