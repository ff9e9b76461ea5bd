//! What [`identify`](super::identify) reports: its progress as it runs, and what it
//! found.

use serde::{Deserialize, Serialize};

use plant::Zpk;

use super::Structures;
use crate::arx::ArxProcedureReport;
use crate::model::PolyModel;
use crate::pem::FitStatus;
use crate::spectra::Spectra;
use crate::tffit::TfFit;

/// A stage of [`identify`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Stage {
    /// The Welch estimate (one unit of work).
    FrequencyResponse,
    /// The ARX delay and order scans (one unit of work).
    ArxScan,
    /// The IV estimates at the scan's delay and its neighbours.
    DelayCheck,
    /// The fits of these structures (each candidate is one unit of work when it has
    /// been validated: [`Stage::Candidate`]).
    Fits(Structures),
    /// A candidate fitted and validated (one unit of work).
    Candidate,
}

/// What [`identify`] reports to its progress callback.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Progress {
    /// A stage began.
    Started(Stage),
    /// A stage ended.
    Finished(Stage),
}

/// Something the report should say about how the procedure ran.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Note {
    /// The record was too short for the default segments: shorter ones were used.
    ShorterSegments {
        /// Record length.
        samples: usize,
        /// Segment length used.
        nperseg: usize,
        /// Bin width (Hz).
        bin_hz: f64,
    },
    /// Only one Welch segment: the coherence is 1 by construction.
    OneSegment,
    /// The tf fit took the zero-order hold's half-sample lag out.
    HoldLagRemoved {
        /// The lag removed (s).
        lag_s: f64,
    },
    /// The tie rule chose `chosen` over the better-fitting `best`.
    TieRule {
        /// The chosen candidate.
        chosen: String,
        /// Its fit %.
        chosen_fit: f64,
        /// The best-fitting candidate.
        best: String,
        /// Its fit %.
        best_fit: f64,
    },
    /// Discrete zeros at the origin or on the negative real axis that the matched
    /// continuous form leaves out.
    ZerosWithoutContinuousMatch(usize),
}

/// One fitted candidate and its validation fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Its name with its orders, as MATLAB writes them (`BJ [4 1 1 4 2]`).
    pub name: String,
    /// Fit % (thesis Eq 3.13) on the validation record.
    pub fit_percent: f64,
    /// How its iterative fit ended (`None` for least squares).
    pub status: Option<FitStatus>,
    /// Its accepted iterations (`None` for least squares).
    pub iterations: Option<usize>,
    /// The initial model its minimisation started from, when it was chosen among
    /// several (`IV`, `ARX`, `tf fit`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<String>,
    /// Every start's minimum, best validated first (empty for a single start).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub local_minima: Vec<super::LocalMinimum>,
    /// A pole-zero pair of its `B/F` that cancels ([`crate::pem::minimal`]): the model
    /// is not minimal, and the choice passes it over for a minimal one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cancelling_pair: Option<crate::pem::minimal::CancellingPair>,
}

/// The chosen model's forms, as reported.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelForms {
    /// Poles and zeros of G: the discrete model without the delay beyond its first
    /// sample, or the continuous tf fit.
    pub zpk: Zpk,
    /// Signed DC gain.
    pub dc_gain: Option<f64>,
    /// Samples of pure delay beyond the first (poles at z = 0 split off).
    pub extra_delay_samples: usize,
    /// The matched continuous form (thesis Eq 3.14) of the discrete model without its
    /// delay; `None` for the tf fit, or when the conversion fails.
    pub matched_continuous: Option<Zpk>,
}

/// Everything [`identify`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifyReport {
    /// The Welch segment length used.
    pub nperseg: usize,
    /// The Welch estimate (H1 with coherence, peaks).
    pub spectra: Spectra,
    /// The ARX procedure, when the delay was scanned.
    pub arx_scan: Option<ArxProcedureReport>,
    /// The delay check: the IV estimate's validation fit % at the scan's delay and its
    /// neighbours (empty when not run).
    pub delay_check: Vec<(usize, f64)>,
    /// The candidates in the order fitted.
    pub candidates: Vec<Candidate>,
    /// The chosen candidate's name (`continuous tf` for the tf fit).
    pub chosen: String,
    /// The chosen discrete model (`None` for the tf fit).
    pub model: Option<PolyModel>,
    /// Its parameters' standard deviations, when known.
    pub params_sd: Option<Vec<f64>>,
    /// The continuous fit (for [`Structures::Tf`]).
    pub tf_fit: Option<TfFit>,
    /// The chosen model's forms.
    pub forms: ModelForms,
    /// RMS one-step prediction error of the chosen discrete model on the estimation
    /// record (its innovation sd estimate, in output units).
    pub innovation_sd: Option<f64>,
    /// What the report should say, in order.
    pub notes: Vec<Note>,
}
