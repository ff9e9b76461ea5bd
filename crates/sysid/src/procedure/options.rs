//! The options of [`identify`](super::identify).

use serde::{Deserialize, Serialize};

use crate::arx::ArxProcedure;
use crate::error::SysidError;
use crate::validate::{CompareOptions, InitialState};

/// Which models [`identify`] fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Structures {
    /// The thesis procedure: ARX, OE and BJ compared (with the delay check when the
    /// delay is scanned).
    #[default]
    Auto,
    /// ARX [na nb nk] by least squares.
    Arx,
    /// ARMAX [na nb nc nk] by prediction-error minimisation.
    Armax,
    /// Output error OE [nb nf nk].
    Oe,
    /// Box-Jenkins BJ [nb nc nd nf nk].
    Bj,
    /// A continuous transfer function with `nf` poles and `nf - 1` zeros fitted to the
    /// FRF.
    Tf,
}

/// Options of [`identify`] (plain data; [`Options::validate`] checks them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Options {
    /// The models to fit.
    pub structures: Structures,
    /// Order of A (ARX, ARMAX).
    pub na: usize,
    /// Number of B coefficients.
    pub nb: usize,
    /// Order of C (ARMAX, BJ).
    pub nc: usize,
    /// Order of D (BJ).
    pub nd: usize,
    /// Order of F (OE, BJ; the IV estimates of the delay check); for
    /// [`Structures::Tf`] the number of poles.
    pub nf: usize,
    /// Input delay in samples; `None`: the ARX delay scan's choice, checked by the IV
    /// estimates (for [`Structures::Tf`], which needs none, 1).
    pub nk: Option<usize>,
    /// Largest number of Levenberg-Marquardt iterations of the ARMAX/OE/BJ fits.
    pub max_iter: usize,
    /// Welch segment length in samples; `None`: [`rules::default_nperseg`].
    pub nperseg: Option<usize>,
    /// Initial state of the validation simulations.
    pub initial_state: InitialState,
    /// Samples at the start of the validation record left out of every fit %.
    pub skip: usize,
    /// Minimise the automatic procedure's OE and BJ from several initial models (IV,
    /// ARX, the FRF's tf fit) and keep the best validated one, on records of at most
    /// [`super::rules::MULTI_START_MAX_SAMPLES`]; `false` (or a longer record): the IV
    /// start alone.
    pub multi_start: bool,
    /// The ARX procedure's scans (delay scan order, delays, largest order, criterion).
    pub arx: ArxProcedure,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            structures: Structures::Auto,
            na: 4,
            nb: 4,
            nc: 1,
            nd: 1,
            nf: 4,
            nk: None,
            max_iter: 50,
            nperseg: None,
            initial_state: InitialState::Estimate,
            skip: 0,
            multi_start: true,
            arx: ArxProcedure {
                max_order: 6,
                ..ArxProcedure::default()
            },
        }
    }
}

impl Options {
    /// Check what does not depend on the record (the orders and the segment length are
    /// checked against the record by the estimators).
    pub fn validate(&self) -> crate::Result<()> {
        if self.max_iter == 0 {
            return Err(SysidError::BadOption {
                name: "max_iter",
                reason: "at least one iteration is needed".into(),
            });
        }
        self.arx.validate()
    }

    /// How the validation simulations are scored.
    pub fn compare_options(&self) -> CompareOptions {
        CompareOptions {
            initial_state: self.initial_state,
            skip: self.skip,
        }
    }

    /// Whether the delay comes from the ARX scan (no delay given, not a tf fit).
    pub fn scans_delay(&self) -> bool {
        self.nk.is_none() && self.structures != Structures::Tf
    }

    /// How many [`Progress::Finished`] events [`identify`] reports at most that end a
    /// unit of work (the frequency response, the scan, each candidate): the length of
    /// a progress bar (the automatic procedure reports 3 fewer when the scan's orders
    /// are the options').
    pub fn work_units(&self) -> u64 {
        // Auto: ARX, OE and BJ at the scan's orders and at the options' (the bar may
        // end early when they are the same).
        let fits = match self.structures {
            Structures::Auto if self.scans_delay() => 6,
            Structures::Auto => 3,
            _ => 1,
        };
        1 + u64::from(self.scans_delay()) + fits
    }
}
