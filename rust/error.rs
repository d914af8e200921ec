//! The one error type of the crate. Every variant carries the data a user needs to see
//! what went wrong and where; the Python edge maps each variant to one exception type.

/// Everything that can go wrong in coopctl.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A model field is physically or numerically inconsistent (raised at construction).
    #[error("{model}: {field} of link {link}: {reason}")]
    InvalidLink {
        model: String,
        link: usize,
        field: &'static str,
        reason: String,
    },
    /// A model-level field (not tied to one link) is inconsistent.
    #[error("{model}: {field}: {reason}")]
    InvalidModel {
        model: String,
        field: &'static str,
        reason: String,
    },
    /// An argument has the wrong length or shape.
    #[error("{what}: expected {expected}, got {got}")]
    Shape {
        what: &'static str,
        expected: String,
        got: String,
    },
    /// An argument holds NaN or an infinity.
    #[error("{what}[{index}] is not finite ({value})")]
    NonFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
    /// An argument is finite but outside its admissible range.
    #[error("{what}: {reason}")]
    InvalidArgument { what: &'static str, reason: String },
    /// The wrist centre of a pose lies outside the arm's workspace.
    #[error(
        "{arm}: pose out of reach: the wrist centre is {} m from the shoulder, the arm reaches {} m to {} m (off by {} m)",
        length(*distance), length(*min_reach), length(*max_reach), length(*excess)
    )]
    Unreachable {
        arm: String,
        distance: f64,
        min_reach: f64,
        max_reach: f64,
        excess: f64,
    },
    /// A tool pose farther from an arm's base than any configuration reaches: what a
    /// general arm's (numeric) inverse kinematics reports when it cannot converge and the
    /// distance proves why (the paper arm's closed form gives [`Error::Unreachable`]).
    #[error("{arm}: pose out of reach: the tool is {distance:.6} m from the base, the arm reaches at most {max_reach:.6} m (the sum of its links' DH offsets; off by {excess:.6} m)")]
    BeyondReach {
        arm: String,
        distance: f64,
        max_reach: f64,
        excess: f64,
    },
    /// The orientation of a pose cannot be taken by a 5-DOF arm: its approach axis is out
    /// of the arm's vertical plane.
    #[error("{arm}: orientation not attainable: the approach axis leaves the arm's vertical plane by {angle:.3e} rad")]
    OrientationUnattainable { arm: String, angle: f64 },
    /// Every inverse-kinematics solution violates the joint limits.
    #[error("{arm}: every inverse-kinematics solution found ({solutions}) violates the joint limits")]
    JointLimits { arm: String, solutions: usize },
    /// An iterative solver stopped without meeting its tolerance.
    #[error("{solver} did not converge in {iterations} iterations: residual {residual:.3e} (tolerance {tolerance:.1e})")]
    NoConvergence {
        solver: &'static str,
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    /// A matrix that must be invertible is singular (or numerically so).
    #[error("singular configuration in {during}: {detail}")]
    Singular { during: &'static str, detail: String },
    /// The closed chain cannot take the requested object pose or velocity.
    #[error("infeasible {what}: {detail}")]
    Infeasible { what: &'static str, detail: String },
    /// The model has no closed-form solution for this request.
    #[error("{what} is not available for {model}: {reason}")]
    Unsupported {
        what: &'static str,
        model: String,
        reason: String,
    },
    /// A simulation produced a non-finite state or left its admissible set.
    #[error("simulation stopped at t = {t:.6} s (step {step}): {detail}")]
    Diverged { t: f64, step: usize, detail: String },
    /// A controller failed at a sample of a run (a Python controller raised, or returned
    /// torques the run cannot read): the law's fault, not the plant diverging.
    #[error("the controller failed at t = {t:.6} s (step {step}): {detail}")]
    ControllerFailed { t: f64, step: usize, detail: String },
    /// A request would exceed a stated resource budget (memory of the logs, number of
    /// steps, samples); the message says how much it needs and how to stay within it.
    #[error("{what}: {reason}")]
    ResourceLimit { what: &'static str, reason: String },
    /// An object is in use by another thread (a simulation running on it).
    #[error("{what} in use by another simulation or call (it is not shared across threads while one runs; use one per thread)")]
    Busy { what: &'static str },
    /// A bug: an invariant of coopctl itself does not hold (a caught panic).
    #[error("internal error in {during}: {detail} (this is a bug in coopctl; please report it)")]
    Internal { during: &'static str, detail: String },
}

/// Result with the crate's error.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `values` has `expected` entries, all finite.
pub fn check_vector(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    check_len(what, values, expected)?;
    check_finite(what, values)
}

/// Checks that an output buffer `values` has `expected` entries (what it holds is
/// overwritten, so it is not read).
pub fn check_len(what: &'static str, values: &[f64], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::Shape {
            what,
            expected: format!("length {expected}"),
            got: format!("length {}", values.len()),
        });
    }
    Ok(())
}

/// Checks that every entry of `values` is finite.
pub fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(index) => Err(Error::NonFinite {
            what,
            index,
            value: values[index],
        }),
        None => Ok(()),
    }
}

/// A length for a message: six decimals in the range of arms (to 1e6 m), else
/// scientific (a corrupt or absurd input must not print 300 digits).
fn length(v: f64) -> String {
    if v.is_finite() && v.abs() < 1e6 {
        format!("{v:.6}")
    } else {
        format!("{v:.3e}")
    }
}

/// A number as a message or a repr shows it: Rust's shortest round-trip digits, in
/// scientific notation outside `[1e-5, 1e16)` (where plain `{}` prints hundreds of
/// digits: 1e300, 5e-324).
#[derive(Debug, Clone, Copy)]
pub struct Num(pub f64);

impl std::fmt::Display for Num {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-5..1e16).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}
