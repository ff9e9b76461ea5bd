//! Errors of the identification crate: input that cannot be used.
//!
//! A fit that ran but did not converge is not an error: it returns a
//! [`FitReport`](crate::pem::FitReport) with a [`FitStatus`](crate::pem::FitStatus).

/// Why an identification step could not run on the given data or options.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SysidError {
    /// Input and output records differ in length.
    #[error("input has {input} samples but output has {output}: records must be aligned")]
    LengthMismatch {
        /// Input samples.
        input: usize,
        /// Output samples.
        output: usize,
    },
    /// The record is too short for what was asked.
    #[error("record too short: {what} needs at least {needed} samples, got {got}")]
    TooShort {
        /// What needed the samples.
        what: String,
        /// Samples needed.
        needed: usize,
        /// Samples available.
        got: usize,
    },
    /// NaN or infinity in a record.
    #[error("non-finite value in {what} at sample {index}")]
    NonFinite {
        /// Which record.
        what: &'static str,
        /// First bad sample.
        index: usize,
    },
    /// The input does not excite the model: the regression is rank deficient.
    #[error(
        "the input is not persistently exciting for {what}: regressor {column} is (nearly) a combination of the others"
    )]
    NotExciting {
        /// The estimator.
        what: String,
        /// The dependent regressor.
        column: String,
    },
    /// An option outside its valid range.
    #[error("invalid option {name}: {reason}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// What is wrong and what was expected.
        reason: String,
    },
    /// Samples that cannot make a record ([`crate::iddata::IoData`]).
    #[error("{0}")]
    Data(#[from] crate::iddata::DataError),
    /// The model vocabulary refused a model (e.g. a conversion failed).
    #[error("model error: {0}")]
    Plant(#[from] plant::PlantError),
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, SysidError>;

/// Check that `x` holds only finite numbers: at once when `x` lies inside a live
/// record's samples, which its constructor checked ([`crate::iddata::finite`]).
pub(crate) fn check_finite(what: &'static str, x: &[f64]) -> Result<()> {
    if crate::iddata::finite::known(x) {
        return Ok(());
    }
    #[cfg(test)]
    SCANS.with(|n| n.set(n.get() + 1));
    match first_non_finite(x) {
        Some(index) => Err(SysidError::NonFinite { what, index }),
        None => Ok(()),
    }
}

/// The index of the first NaN or infinity in `x`. Fast path: `v * 0` is 0 for finite
/// `v`, NaN otherwise; sixteen partial sums vectorise, and only samples that fail it
/// are searched one by one.
pub fn first_non_finite(x: &[f64]) -> Option<usize> {
    let mut s = [0.0f64; 16];
    let c = x.chunks_exact(16);
    let r = c.remainder();
    for v in c {
        for l in 0..16 {
            s[l] += v[l] * 0.0;
        }
    }
    if s.iter().chain(r).all(|v| v.is_finite()) && s.iter().sum::<f64>() == 0.0 {
        return None;
    }
    x.iter().position(|v| !v.is_finite())
}

#[cfg(test)]
thread_local! {
    /// Scans made by [`check_finite`] on this thread (tests: which calls read the samples).
    pub(crate) static SCANS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Check an input/output pair: same length, finite, at least `needed` samples.
pub(crate) fn check_io(u: &[f64], y: &[f64], needed: usize, what: &str) -> Result<()> {
    check_lengths(u, y, needed, what)?;
    check_finite("input", u)?;
    check_finite("output", y)
}

/// [`check_io`] without the finiteness check (for callers that fold it into their own
/// pass over the samples).
pub(crate) fn check_lengths(u: &[f64], y: &[f64], needed: usize, what: &str) -> Result<()> {
    if u.len() != y.len() {
        return Err(SysidError::LengthMismatch {
            input: u.len(),
            output: y.len(),
        });
    }
    if u.len() < needed {
        return Err(SysidError::TooShort {
            what: what.to_string(),
            needed,
            got: u.len(),
        });
    }
    Ok(())
}
