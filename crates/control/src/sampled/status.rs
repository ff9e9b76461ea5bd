//! What a run returns besides its trace: the summary figures and how it ended.

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::stepinfo::StepInfo;

/// Summary figures of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunMetrics {
    /// Step metrics on the true position (step references only).
    pub step: Option<StepInfo>,
    /// Steady-state error: reference minus the mean position over the last 5 % (um).
    pub steady_state_error_um: f64,
    /// Largest applied voltage (V).
    pub u_max_v: f64,
    /// Smallest applied voltage (V).
    pub u_min_v: f64,
    /// Fraction of controller samples with the output saturated.
    pub saturation_fraction: f64,
    /// Integral of |error| (um s).
    pub iae_um_s: f64,
    /// Integral of error^2 (um^2 s).
    pub ise_um2_s: f64,
    /// Largest |error| after the first 10 % of the run (um).
    pub max_abs_error_um: f64,
    /// Position at the end of the run (um): the final value the step metrics are
    /// measured against unless one is given, as `step_info` / `stepinfo` take the last
    /// sample of a response.
    pub final_position_um: f64,
    /// Whether the run stayed finite (left out of the JSON when it did).
    #[serde(default, skip_serializing_if = "RunStatus::is_finished")]
    pub status: RunStatus,
}

/// Where a run that could not stay finite left the finite numbers behind.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Divergence {
    /// Index of the first output sample whose position is not finite.
    pub sample: usize,
    /// Its time (s).
    pub t_s: f64,
    /// The position there (um): infinite or NaN.
    pub position_um: f64,
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the simulation diverged (non-finite position, {} at sample {}, t = {:.6} s): the \
             loop is unstable and unbounded",
            self.position_um, self.sample, self.t_s
        )
    }
}

/// How a run ended. A loop that ran but diverged is not an `Err`: its metrics are
/// returned (non-finite) with the place where it diverged.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum RunStatus {
    /// Every sample finite.
    #[default]
    Finished,
    /// The position became infinite or NaN.
    Diverged(Divergence),
}

impl RunStatus {
    /// Whether every sample stayed finite.
    pub fn is_finished(&self) -> bool {
        *self == RunStatus::Finished
    }

    /// `Err(ControlError::Diverged)` for a diverged run, for callers that cannot use its
    /// metrics.
    pub fn check(&self) -> Result<()> {
        match self {
            RunStatus::Finished => Ok(()),
            RunStatus::Diverged(d) => Err(ControlError::Diverged(*d)),
        }
    }
}
