//! coopctl: two cooperating robot arms carrying one rigid payload.
//!
//! The tree reads like the paper: `model` (immutable arm, payload and dual-arm
//! descriptions), `kinematics` and `ik` (one arm), `dynamics` (one arm), `payload`
//! (the rigid plate), `closed_chain` (two arms and the plate), `object_model` (the
//! reduced object-space model, eqs. 29-36), `constrained_dynamics` (the closed-chain
//! evaluator), `integrator` (RK4 and others), `plant` (the exact constrained system:
//! state, steps, projection), `disturbance` (torque disturbances and measurement noise), `sim`
//! (the closed loop), `system` (preset systems and their options); `pair` (two `f64` lanes
//! as one number: both arms' link-frame recursions at once) and `trig` (joint angles'
//! sines and cosines) under the kernels. Python bindings live at the edge in `python/`.

#[cfg(test)]
pub(crate) mod alloc_counter;
pub mod base_parameters;
pub mod closed_chain;
pub mod codec;
pub mod constrained_dynamics;
pub mod control;
pub mod disturbance;
pub mod distribution;
pub mod dynamics;
pub mod error;
pub mod ik;
pub mod integrator;
pub mod kinematics;
pub mod linalg;
pub mod model;
pub mod object_model;
pub mod pair;
pub mod path_check;
pub mod payload;
pub mod plant;
pub mod sim;
pub mod spatial;
pub mod system;
pub mod trajectory;
pub mod trig;
pub mod uncertainty;

pub use error::{Error, Result};

#[cfg(feature = "python")]
mod python;
