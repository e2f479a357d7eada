//! One error type for the whole engine. Library code never panics on user input:
//! every bad parameter becomes an [`Error`] that names the parameter and its allowed range.

use thiserror::Error;

/// Everything that can go wrong in mpmcd.
#[derive(Debug, Error)]
pub enum Error {
    /// A user-supplied parameter is outside its allowed range.
    #[error("parameter `{name}` = {value} is out of range: {allowed}")]
    OutOfRange {
        name: String,
        value: String,
        allowed: String,
    },
    /// A parameter map had a key the builder does not know.
    #[error("unknown key `{key}` in {context}; allowed keys: {allowed}")]
    UnknownKey {
        key: String,
        context: String,
        allowed: String,
    },
    /// A parameter has the wrong type or shape.
    #[error("parameter `{name}`: {message}")]
    BadParameter { name: String, message: String },
    /// The scene cannot be simulated as described.
    #[error("invalid scene: {0}")]
    Scene(String),
    /// A body's iteration matrix could not be factorised (not positive definite).
    #[error("step {step}: factorisation of body {body} failed: {message}")]
    Factorization {
        step: u64,
        body: usize,
        message: String,
    },
    /// Newton or contact iterations did not converge and no retry was possible.
    #[error("step {step}: {solver} did not converge after {iterations} iterations (residual {residual:.3e}, tolerance {tolerance:.1e})")]
    NotConverged {
        step: u64,
        solver: String,
        iterations: usize,
        residual: f64,
        tolerance: f64,
    },
    /// A NaN or infinity appeared; the place is named: the stage after which the guard
    /// found it, the body, and the material point or grid node (`location`).
    #[error("step {step}, stage {stage}: non-finite {field} at body {body}, {location}")]
    NonFinite {
        step: u64,
        stage: String,
        field: String,
        body: usize,
        /// `point N` or `node [i, j]`.
        location: String,
    },
    /// A material point's volume V_p = det(I + ∇Δu)·V_p (Eq. 4) became zero or negative:
    /// the step inverted the material there.
    #[error("step {step}: volume of body {body}, point {point} became {volume:e} m² (must stay positive)")]
    NonPositiveVolume {
        step: u64,
        body: usize,
        point: usize,
        volume: f64,
    },
    /// A material point of a scene with walls or body contacts moved more than
    /// [`crate::scene::MAX_CELLS_PER_STEP`] cells in one step, and so did its body's
    /// boundary (a disc spinning about its centre passes): the step is linearised on the
    /// contact geometry of its start, so such a step is retried with a smaller dt
    /// (unjammed grains under slow loading at long steps have almost no inertia to hold
    /// them and can jump many cells).
    #[error("step {step}: point {point} of body {body} moved {cells:.2} cells in one step (at most {limit} allowed)")]
    MovedTooFar {
        step: u64,
        body: usize,
        point: usize,
        cells: f64,
        limit: f64,
    },
    /// A step failed and halving the time step down to its floor did not help; the scene
    /// is left at the state before the step (the last good state).
    #[error("step {step} at t = {time:e} s could not be completed with dt = {dt:e} s after {retries} retries (dt_min = {dt_min:e} s): {reason}")]
    StepFailed {
        step: u64,
        /// Time at the start of the failed step (s).
        time: f64,
        /// Step size of the last attempt (s).
        dt: f64,
        dt_min: f64,
        retries: usize,
        reason: Box<Error>,
    },
    /// A callback (wall motion, measure, script function) failed.
    #[error("{0}")]
    Callback(String),
    /// Writing or reading output failed. A full disk or quota is said so in words
    /// ([`io_text`]).
    #[error("{path}: {}", io_text(.source))]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// Anything from serialisation (RON, VTK).
    #[error("{0}")]
    Format(String),
    /// The run was interrupted by the user (Ctrl-C).
    #[error("interrupted at step {step}")]
    Interrupted { step: u64 },
}

/// Result alias used throughout the engine.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Whether a smaller time step may cure this failure of a step (no convergence,
    /// a non-finite value, an inverted point, a matrix that lost positive definiteness:
    /// all shrink with h since M̂ = M + θ²h²K → M).
    pub fn is_step_failure(&self) -> bool {
        self.step_failure_cause().is_some()
    }

    /// A short name of a step failure's cause, for the count of retried steps by cause:
    /// `"contact solver \"auto\" not converged"` (the method's script name), `"Newton not
    /// converged"`, `"non-finite value"`, `"point volume <= 0"`, `"factorisation
    /// failed"`, `"point moved more than a cell"`; `None` for other errors (those that
    /// are not [step failures](Self::is_step_failure): one list of the variants for
    /// both).
    pub fn step_failure_cause(&self) -> Option<String> {
        match self {
            Error::NotConverged { solver, .. } => Some(format!("{solver} not converged")),
            Error::NonFinite { .. } => Some("non-finite value".into()),
            Error::NonPositiveVolume { .. } => Some("point volume <= 0".into()),
            Error::Factorization { .. } => Some("factorisation failed".into()),
            Error::MovedTooFar { .. } => Some("point moved more than a cell".into()),
            _ => None,
        }
    }

    /// Shorthand for an out-of-range parameter.
    pub fn range(name: &str, value: impl std::fmt::Display, allowed: &str) -> Self {
        Error::OutOfRange {
            name: name.to_string(),
            value: value.to_string(),
            allowed: allowed.to_string(),
        }
    }

    /// Whether this is an I/O error of a full disk or an exhausted quota (ENOSPC,
    /// EDQUOT).
    pub fn is_storage_full(&self) -> bool {
        matches!(self, Error::Io { source, .. } if is_storage_full(source))
    }

    /// Shorthand for an I/O error with the path it concerns.
    pub fn io(path: impl AsRef<std::path::Path>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            source,
        }
    }
}

/// Whether `e` says the disk or the quota is full.
fn is_storage_full(e: &std::io::Error) -> bool {
    use std::io::ErrorKind;
    matches!(e.kind(), ErrorKind::StorageFull | ErrorKind::QuotaExceeded)
}

/// The text of an I/O error: the system's, except for a full disk or quota, which is
/// said in words together with what it means for the files already written (each is
/// written whole, then renamed, so none is left half-written).
pub fn io_text(e: &std::io::Error) -> String {
    use std::io::ErrorKind;
    let code = e
        .raw_os_error()
        .map(|n| format!(" (os error {n})"))
        .unwrap_or_default();
    match e.kind() {
        ErrorKind::StorageFull => format!(
            "no space left on device{code}: the disk is full; the files written before \
             are complete and readable"
        ),
        ErrorKind::QuotaExceeded => format!(
            "disk quota exceeded{code}: no space left for this user; the files written \
             before are complete and readable"
        ),
        _ => e.to_string(),
    }
}

/// Checks that `value` lies in the open or closed interval described, returning a
/// clear [`Error::OutOfRange`] otherwise. `lo`/`hi` are `None` for an unbounded side.
pub fn check_range(
    name: &str,
    value: f64,
    lo: Option<(f64, bool)>,
    hi: Option<(f64, bool)>,
    unit: &str,
) -> Result<f64> {
    let ok_lo = match lo {
        None => true,
        Some((l, incl)) => {
            if incl {
                value >= l
            } else {
                value > l
            }
        }
    };
    let ok_hi = match hi {
        None => true,
        Some((h, incl)) => {
            if incl {
                value <= h
            } else {
                value < h
            }
        }
    };
    if value.is_finite() && ok_lo && ok_hi {
        return Ok(value);
    }
    let lo_s = match lo {
        None => "(-inf".to_string(),
        Some((l, true)) => format!("[{l}"),
        Some((l, false)) => format!("({l}"),
    };
    let hi_s = match hi {
        None => "inf)".to_string(),
        Some((h, true)) => format!("{h}]"),
        Some((h, false)) => format!("{h})"),
    };
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    Err(Error::range(
        name,
        value,
        &format!("allowed {lo_s}, {hi_s}{unit}"),
    ))
}
