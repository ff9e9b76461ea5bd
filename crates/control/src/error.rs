//! Errors of the control crate.

/// Why a control computation could not be carried out. Fits that ran but did not
/// converge are not errors: they return a status with the best iterate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// An error from the model vocabulary.
    #[error(transparent)]
    Plant(#[from] plant::PlantError),
    /// A parameter outside its admissible range.
    #[error("invalid {name}: {reason}")]
    InvalidParameter {
        /// The parameter's name (with unit).
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A signal with NaN or infinity.
    #[error("non-finite value in {0}")]
    NonFinite(&'static str),
    /// A signal too short or otherwise unusable.
    #[error("{0}")]
    BadSignal(String),
    /// A model that does not fit the operation (unstable, improper, empty ...).
    #[error("{0}")]
    BadModel(String),
    /// A sampled-data run that diverged, for callers that cannot use its metrics (the
    /// run itself returns [`crate::sampled::RunStatus::Diverged`]).
    #[error("{0}")]
    Diverged(crate::sampled::Divergence),
    /// Ziegler-Nichols does not apply to this loop: there is no critical point.
    #[error("{0}")]
    NoCriticalPoint(crate::rootlocus::NoCriticalPoint),
    /// A method that does not apply to this plant (e.g. Ziegler-Nichols with an
    /// infinite gain margin).
    #[error("{0}")]
    NotApplicable(String),
}

/// Shorthand for results of this crate.
pub type Result<T> = std::result::Result<T, ControlError>;
