//! Why [`identify`](super::identify) could not run, and where.

use std::fmt;

use crate::error::SysidError;
use crate::model::Structure;

/// The step of [`identify`] an error came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Step {
    /// The Welch estimate with segments of this many samples.
    FrequencyResponse {
        /// Segment length.
        nperseg: usize,
    },
    /// The ARX delay and order scans.
    ArxScan,
    /// The fit of one structure (`procedure`: as a candidate of [`Structures::Auto`]).
    Fit {
        /// The structure.
        structure: Structure,
        /// Part of the thesis procedure rather than asked for alone.
        procedure: bool,
    },
    /// The continuous transfer function fit.
    TfFit,
    /// The fitted transfer function put behind a zero-order hold.
    Hold,
    /// The held model in polynomial form.
    HeldModel,
    /// A candidate's validation simulation.
    Validation,
    /// The chosen model's discrete, delay and continuous forms.
    Forms,
}

impl fmt::Display for Step {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Step::FrequencyResponse { nperseg } => {
                write!(f, "frequency response ({nperseg}-sample segments)")
            }
            Step::ArxScan => write!(f, "ARX order procedure"),
            Step::Fit { structure, .. } => write!(f, "{structure} fit"),
            Step::TfFit => write!(f, "transfer function fit"),
            Step::Hold => write!(f, "the fitted transfer function behind a zero-order hold"),
            Step::HeldModel => write!(f, "the held transfer function as a model"),
            Step::Validation => write!(f, "validation"),
            Step::Forms => write!(f, "the chosen model's forms"),
        }
    }
}

/// Why [`identify`] could not run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The options are unusable.
    #[error("invalid options: {0}")]
    Options(#[source] SysidError),
    /// The validation record's sample time differs from the estimation record's.
    #[error(
        "the validation record's sample time {valid_s} s differs from the estimation record's {est_s} s"
    )]
    RateMismatch {
        /// Estimation record's period.
        est_s: f64,
        /// Validation record's period.
        valid_s: f64,
    },
    /// An estimator refused the data.
    #[error("{step}")]
    Sysid {
        /// Where.
        step: Step,
        /// Why.
        #[source]
        source: SysidError,
    },
    /// The model vocabulary refused a conversion.
    #[error("{step}")]
    Plant {
        /// Where.
        step: Step,
        /// Why.
        #[source]
        source: plant::PlantError,
    },
    /// A fit's thread panicked (a bug).
    #[error("the {0} fit panicked")]
    Panicked(Structure),
}
