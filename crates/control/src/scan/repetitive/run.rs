//! A scan under the repetitive controller: one run of the sampled loop with
//! `LoopConfig::repetitive` set, from rest, every period measured.

use serde::{Deserialize, Serialize};

use super::RcDesign;
use crate::error::{ControlError, Result};
use crate::reference::Reference;
use crate::sampled::{Drive, Trace, simulate_with};
use crate::scan::metrics::{PeriodFigures, ScanMetrics, scan_metrics};
use crate::scan::run::ScanPlan;
use crate::stepinfo::StepInfoOptions;

/// How a repetitive run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum RepetitiveStatus {
    /// The error of the last measured periods is within twice the best period's (or
    /// below 0.5 % of the range).
    Converged,
    /// The error of the last measured periods is more than twice the best period's and
    /// above 0.5 % of the range.
    ErrorGrew {
        /// RMS error of the best period (um).
        best_um: f64,
        /// RMS error over the last measured periods (um).
        last_um: f64,
    },
    /// The run diverged (non-finite position).
    Diverged,
}

/// A scan run under the repetitive controller.
#[derive(Debug, Clone)]
pub struct RepetitiveRun {
    /// Every period of the run, from the first (the RC learns from period 1 on).
    pub periods: Vec<PeriodFigures>,
    /// Over the last `plan.periods` periods.
    pub last: ScanMetrics,
    /// Fraction of controller samples at a voltage limit (whole run).
    pub saturation_fraction: f64,
    /// Smallest and largest applied voltage (V).
    pub u_range_v: (f64, f64),
    /// How it ended.
    pub status: RepetitiveStatus,
    /// The trace, when kept.
    pub trace: Option<Trace>,
}

/// Whether the last periods' error grew: above twice the best period's and above 0.5 %
/// of the range (the converters' floor moves a period's error by about 2x).
fn grew(best: f64, last: f64, range: f64) -> bool {
    !(last <= 2.0 * best || last <= 5e-3 * range)
}

/// Run `periods` periods of the plan's scan (its loop, controller and noise seed) with
/// the repetitive controller of `design` in the loop from the first sample, and the
/// periodic feedforward `ff` (one period of volts) if given.
pub fn run(
    plan: &ScanPlan,
    design: &RcDesign,
    periods: usize,
    ff: Option<&[f64]>,
    keep: bool,
) -> Result<RepetitiveRun> {
    let n = plan.n();
    if design.filter.period != n {
        return Err(ControlError::BadSignal(format!(
            "the repetitive controller is for a period of {} samples, the scan has {n}",
            design.filter.period
        )));
    }
    if periods < plan.periods.max(1) {
        return Err(ControlError::InvalidParameter {
            name: "repetitive periods",
            reason: format!(
                "{periods} periods run, fewer than the {} measured",
                plan.periods
            ),
        });
    }
    if ff.is_some_and(|f| f.len() != n) {
        return Err(ControlError::BadSignal(format!(
            "the feedforward has {} samples, a period {n}",
            ff.map_or(0, |f| f.len())
        )));
    }
    let total = n * periods;
    let mut cfg = plan.cfg.clone();
    cfg.oversample = 1;
    cfg.feedforward_v = ff.map(|f| (0..total).map(|k| f[k % n]).collect());
    cfg.repetitive = Some(design.filter.clone());
    let reference = Reference::Periodic {
        values_um: plan.period_um.clone(),
    };
    let (tr, m) = simulate_with(
        &cfg,
        &Drive::Closed(plan.pid),
        &reference,
        total as f64 * cfg.ts_s,
        &StepInfoOptions::default(),
    )?;
    let (all, last) = if m.status.is_finished() {
        let skip = n * (periods - plan.periods);
        let all = scan_metrics(
            &tr.reference_um,
            &tr.position_um,
            0,
            &plan.lines,
            plan.central,
        )?;
        let last = scan_metrics(
            &tr.reference_um,
            &tr.position_um,
            skip,
            &plan.lines,
            plan.central,
        )?;
        (all.periods, last)
    } else {
        (Vec::new(), ScanMetrics::diverged(plan.central))
    };
    let status = if !m.status.is_finished() {
        RepetitiveStatus::Diverged
    } else {
        let best = all
            .iter()
            .map(|p| p.figures.rms_error_um)
            .fold(f64::INFINITY, f64::min);
        let l = last.all.rms_error_um;
        if grew(best, l, last.range_um) {
            RepetitiveStatus::ErrorGrew {
                best_um: best,
                last_um: l,
            }
        } else {
            RepetitiveStatus::Converged
        }
    };
    Ok(RepetitiveRun {
        periods: all,
        last,
        saturation_fraction: m.saturation_fraction,
        u_range_v: (m.u_min_v, m.u_max_v),
        status,
        trace: keep.then_some(tr),
    })
}
