//! Hysteresis compensation: the exact inverse of a Hammerstein chain as a feedforward
//! voltage, and the tracking error of the sampled loop with and without it.
//!
//! The loop's plant is the chain `v -> w = H[v] -> G -> y` ([`LoopConfig::hysteresis`]).
//! For a reference `r` (sensor frame) the feedforward inverts both parts: the linear
//! part first, `w = F r` ([`linear`]: the ZPETC of the sampled plant `H P_d`, previewed,
//! or its DC gain alone, `w_k = r(t_{k+1}) / (h G(1))`), then the hysteresis,
//! `v_k = H^-1[w]_k` ([`plant::hysteresis::Inverse`]) within the voltage limits. Open
//! loop it is the whole drive; under feedback (a PID-family or a general controller) it
//! is added to the controller's command ([`LoopConfig::feedforward_v`]), so the
//! controller only corrects what the inverse leaves.
//!
//! The linear part is the compensator's own model ([`Compensator::plant`]) when it has
//! one (a plant file's, as `piezoctl hysteresis -o` writes it), else the loop's.

pub mod linear;

use plant::Ss;
use plant::hysteresis::Hysteresis;

use crate::error::{ControlError, Result};
use crate::reference::Reference;
use crate::sampled::{self, Drive, LoopConfig, RunMetrics, Trace};
use crate::stepinfo::StepInfoOptions;

pub use linear::LinearInverse;

/// What the feedforward inverts: a hysteresis model and the linear model behind it.
#[derive(Debug, Clone, PartialEq)]
pub struct Compensator {
    /// The hysteresis model (effective volts out), creep discretised at the loop's period.
    pub model: Hysteresis,
    /// The inputs the model is invertible over (V).
    pub range_v: (f64, f64),
    /// How the linear part is inverted.
    pub linear: LinearInverse,
    /// The linear plant the inverse is computed on (continuous, V -> um, actuator
    /// frame); `None`: the loop's own [`LoopConfig::plant`].
    pub plant: Option<Ss>,
}

impl Compensator {
    /// `model` over `range_v` with the default linear inverse on the loop's plant.
    pub fn new(model: Hysteresis, range_v: (f64, f64)) -> Compensator {
        Compensator {
            model,
            range_v,
            linear: LinearInverse::default(),
            plant: None,
        }
    }
}

/// A feedforward voltage from a hysteresis inverse.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedforward {
    /// One voltage per controller period (V).
    pub voltage_v: Vec<f64>,
    /// Samples whose desired position was out of reach within the limits (the voltage
    /// held at the limit there).
    pub saturated: usize,
    /// The DC gain `h G(1)` of the linear part inverted (um per effective volt).
    pub dc_gain_um_per_v: f64,
    /// How the linear part was inverted.
    pub linear: LinearInverse,
    /// Samples of the reference read ahead.
    pub preview_samples: usize,
}

/// The voltage that drives `reference` through the inverse of the compensator's linear
/// part and of its hysteresis model, `n` controller periods of `cfg`, within `limits_v`
/// (also those the model is invertible over).
pub fn feedforward(
    cfg: &LoopConfig,
    comp: &Compensator,
    limits_v: (f64, f64),
    reference: &Reference,
    n: usize,
) -> Result<Feedforward> {
    let plant = comp.plant.as_ref().unwrap_or(&cfg.plant);
    let k = plant
        .dcgain()
        .map(|g| g * cfg.sensor_gain)
        .filter(|g| *g != 0.0 && g.is_finite())
        .ok_or_else(|| {
            ControlError::BadModel(
                "hysteresis compensation needs a plant with a finite, nonzero DC gain".into(),
            )
        })?;
    let (desired, preview_samples) = match comp.linear {
        LinearInverse::DcGain => (
            (1..=n)
                .map(|i| reference.at(i as f64 * cfg.ts_s, i) / k)
                .collect(),
            1,
        ),
        LinearInverse::Zpetc => {
            let f = linear::zpetc(plant, cfg.sensor_gain, cfg.ts_s)?;
            (
                linear::filter(&f, reference, cfg.ts_s, n),
                f.preview_samples(),
            )
        }
    };
    let (voltage_v, saturated) = invert(&comp.model, limits_v, &desired)?;
    Ok(Feedforward {
        voltage_v,
        saturated,
        dc_gain_um_per_v: k,
        linear: comp.linear,
        preview_samples,
    })
}

/// The inputs that make `model` produce `desired` (effective volts) within `limits_v`,
/// and how many samples were out of reach.
pub fn invert(
    model: &Hysteresis,
    limits_v: (f64, f64),
    desired: &[f64],
) -> Result<(Vec<f64>, usize)> {
    let mut inv = model
        .inverse(limits_v.0, limits_v.1)
        .map_err(|e| ControlError::BadModel(format!("hysteresis inverse: {e}")))?;
    let v = inv.apply(desired);
    Ok((v, inv.saturated()))
}

/// Tracking error of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Tracking {
    /// Largest `|r - y|` from `score_from_s` on (um).
    pub peak_error_um: f64,
    /// RMS of `r - y` from `score_from_s` on (um).
    pub rms_error_um: f64,
    /// The run's metrics.
    pub metrics: RunMetrics,
    /// The run's trace.
    pub trace: Trace,
}

/// The same loop without and with the hysteresis feedforward.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// Without compensation: the drive as given (open loop, `r / (h G(1))`).
    pub without: Tracking,
    /// With the compensator's inverse as feedforward.
    pub with: Tracking,
    /// The feedforward.
    pub feedforward: Feedforward,
}

/// Run `cfg` (whose `hysteresis` is the actuator's) with `drive` and `reference`,
/// without and with the compensator's inverse as feedforward (`Drive::OpenFeedforward`
/// becomes the inverse's voltage alone; `Drive::Closed` and `Drive::General` keep their
/// controller and add it); errors scored from `score_from_s`.
pub fn compare(
    cfg: &LoopConfig,
    drive: &Drive,
    comp: &Compensator,
    reference: &Reference,
    duration_s: f64,
    score_from_s: f64,
) -> Result<Comparison> {
    if matches!(drive, Drive::OpenVoltage(_)) {
        return Err(ControlError::InvalidParameter {
            name: "drive",
            reason: "hysteresis compensation follows a reference; a recorded voltage has none"
                .into(),
        });
    }
    if cfg.feedforward_v.is_some() {
        return Err(ControlError::InvalidParameter {
            name: "feedforward_v",
            reason: "the loop has a feedforward already: compensate one or the other".into(),
        });
    }
    let n = (duration_s / cfg.ts_s).round() as usize;
    let model_range_v = comp.range_v;
    let (lo, hi) = cfg.u_limits_v.unwrap_or(model_range_v);
    let limits = (lo.max(model_range_v.0), hi.min(model_range_v.1));
    if !(limits.1 > limits.0) {
        return Err(ControlError::InvalidParameter {
            name: "u_limits_v",
            reason: format!(
                "the voltage limits [{lo}, {hi}] V and the model's range [{}, {}] V do not overlap",
                model_range_v.0, model_range_v.1
            ),
        });
    }
    let ff = feedforward(cfg, comp, limits, reference, n.max(2))?;
    let opts = StepInfoOptions::default();
    let score = |cfg: &LoopConfig, drive: &Drive| -> Result<Tracking> {
        let (trace, metrics) = sampled::simulate_with(cfg, drive, reference, duration_s, &opts)?;
        let errs: Vec<f64> = trace
            .t_s
            .iter()
            .zip(&trace.error_um)
            .filter(|(t, _)| **t >= score_from_s)
            .map(|(_, e)| *e)
            .collect();
        if errs.is_empty() {
            return Err(ControlError::InvalidParameter {
                name: "score_from_s",
                reason: format!("{score_from_s} s is past the run's end"),
            });
        }
        Ok(Tracking {
            peak_error_um: errs.iter().fold(0.0, |m, e| m.max(e.abs())),
            rms_error_um: (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt(),
            metrics,
            trace,
        })
    };
    let without = score(cfg, drive)?;
    let (with_cfg, with_drive) = match drive {
        Drive::Closed(_) | Drive::General(_) => (
            LoopConfig {
                feedforward_v: Some(ff.voltage_v.clone()),
                ..cfg.clone()
            },
            drive.clone(),
        ),
        _ => (cfg.clone(), Drive::OpenVoltage(ff.voltage_v.clone())),
    };
    let with = score(&with_cfg, &with_drive)?;
    Ok(Comparison {
        without,
        with,
        feedforward: ff,
    })
}

#[cfg(test)]
mod tests;
