//! The checks of a run's inputs, before any work.

use super::LoopConfig;
use crate::error::{ControlError, Result};
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

/// Check the run's inputs; the number of controller samples.
pub(super) fn check_run(
    cfg: &LoopConfig,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
    keep: bool,
) -> Result<usize> {
    opts.validate()?;
    cfg.validate()?;
    reference.validate()?;
    if !(duration_s > 0.0 && duration_s.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: format!("{duration_s} s must be positive"),
        });
    }
    let n_ctrl = (duration_s / cfg.ts_s).round() as usize;
    if n_ctrl < 2 {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: format!("{duration_s} s is less than two controller periods"),
        });
    }
    // A kept trace costs 7 columns of 8 bytes per output sample: cap it at 2e7 samples
    // (1.1 GB); metrics alone need no memory per sample and are capped only at 1e9.
    let samples = n_ctrl.saturating_mul(cfg.oversample);
    let cap = if keep { 20_000_000 } else { 1_000_000_000 };
    if samples > cap {
        return Err(ControlError::InvalidParameter {
            name: "duration_s",
            reason: format!(
                "{samples} output samples exceed the limit of {cap}{}: shorten the run or lower the oversampling",
                if keep {
                    " for a kept trace (output file or plot)"
                } else {
                    ""
                }
            ),
        });
    }
    Ok(n_ctrl)
}
