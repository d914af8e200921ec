//! Immutable model descriptions, built and validated once.
pub mod arm;
pub mod presets;

pub use arm::{ArmModel, ArmSpec, DhJoint, JointLimit, Link};
