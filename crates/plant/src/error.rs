//! Errors of the model vocabulary.

use crate::Timebase;

/// What can make an operation on a model impossible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlantError {
    /// Two systems with different timebases were combined.
    #[error("timebases differ: {0} and {1}; convert one of them first (c2d or d2c)")]
    TimebaseMismatch(Timebase, Timebase),
    /// The operation needs a continuous (or discrete) system and got the other kind.
    #[error("{operation} needs a {expected} system, got a {found} one")]
    WrongTimebase {
        /// What was attempted.
        operation: &'static str,
        /// "continuous" or "discrete".
        expected: &'static str,
        /// The timebase found.
        found: Timebase,
    },
    /// A sampling period that is not a positive finite number of seconds.
    #[error("sampling period must be positive and finite, got {0} s")]
    BadPeriod(f64),
    /// A model with more zeros than poles where a proper one is needed.
    #[error(
        "the model is improper ({zeros} zeros, {poles} poles): {operation} needs a proper model"
    )]
    Improper {
        /// What was attempted.
        operation: &'static str,
        /// Number of finite zeros (numerator degree).
        zeros: usize,
        /// Number of poles (denominator degree).
        poles: usize,
    },
    /// A polynomial or model with no coefficients, or an all-zero denominator.
    #[error("{0}")]
    Empty(String),
    /// NaN or infinity in a coefficient.
    #[error("non-finite value in {0}")]
    NonFinite(String),
    /// Complex roots of a real system that do not come in conjugate pairs.
    #[error("complex {0} do not come in conjugate pairs: not a real system")]
    NotConjugate(&'static str),
    /// No real continuous-time equivalent exists (pole at z = 0 or on the negative real axis).
    #[error("no continuous-time equivalent: {0}")]
    NoContinuousEquivalent(String),
    /// A feedback interconnection with 1 + D1 D2 = 0.
    #[error("algebraic loop: 1 + D1*D2 = 0, the feedback interconnection is ill-posed")]
    AlgebraicLoop,
    /// Matrix dimensions that do not fit.
    #[error("dimension mismatch: {0}")]
    Dimension(String),
    /// An iterative numerical method did not converge.
    #[error("numerical failure: {0}")]
    Numerical(String),
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, PlantError>;
