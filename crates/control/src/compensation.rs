//! Hysteresis compensation: the exact inverse of a hysteresis model as a feedforward
//! voltage, and the tracking error of the sampled loop with and without it.
//!
//! The loop's plant is the Hammerstein chain `v -> w = H[v] -> G -> y`
//! ([`LoopConfig::hysteresis`]). For a reference `r` (sensor frame), the desired
//! effective voltage is `w_k = r(t_{k+1}) / (h G(1))`, one controller period ahead (the
//! position at sample `k + 1` is the first to see the voltage applied at `k`), and the
//! feedforward is `v_k = H^-1[w]_k`, the inverse of [`plant::hysteresis::Inverse`]
//! within the voltage limits. Open loop it is the whole drive; under feedback it is
//! added to the controller's command ([`LoopConfig::feedforward_v`]), so the
//! controller only corrects what the inverse and the DC gain leave.

use plant::hysteresis::Hysteresis;

use crate::error::{ControlError, Result};
use crate::reference::Reference;
use crate::sampled::{self, Drive, LoopConfig, RunMetrics, Trace};
use crate::stepinfo::StepInfoOptions;

/// A feedforward voltage from a hysteresis inverse.
#[derive(Debug, Clone, PartialEq)]
pub struct Feedforward {
    /// One voltage per controller period (V).
    pub voltage_v: Vec<f64>,
    /// Samples whose desired position was out of reach within the limits (the voltage
    /// held at the limit there).
    pub saturated: usize,
    /// The DC gain `h G(1)` the reference was divided by (um per effective volt).
    pub dc_gain_um_per_v: f64,
}

/// The voltage that drives `reference` through the linear plant's DC gain and the
/// inverse of `model` (creep discretised at the loop's period), `n` controller periods,
/// within `limits_v` (also those the model is invertible over).
pub fn feedforward(
    cfg: &LoopConfig,
    model: &Hysteresis,
    limits_v: (f64, f64),
    reference: &Reference,
    n: usize,
) -> Result<Feedforward> {
    let k = cfg
        .plant
        .dcgain()
        .map(|g| g * cfg.sensor_gain)
        .filter(|g| *g != 0.0 && g.is_finite())
        .ok_or_else(|| {
            ControlError::BadModel(
                "hysteresis compensation needs a plant with a finite, nonzero DC gain".into(),
            )
        })?;
    let desired: Vec<f64> = (1..=n)
        .map(|i| reference.at(i as f64 * cfg.ts_s, i) / k)
        .collect();
    let (voltage_v, saturated) = invert(model, limits_v, &desired)?;
    Ok(Feedforward {
        voltage_v,
        saturated,
        dc_gain_um_per_v: k,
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
    /// With the inverse of the compensating model as feedforward.
    pub with: Tracking,
    /// The feedforward.
    pub feedforward: Feedforward,
}

/// Run `cfg` (whose `hysteresis` is the actuator's) with `drive` and `reference`,
/// without and with the inverse of `model` as feedforward (`Drive::OpenFeedforward`
/// becomes the inverse's voltage alone, `Drive::Closed` keeps its controller and adds
/// it); errors scored from `score_from_s`.
pub fn compare(
    cfg: &LoopConfig,
    drive: &Drive,
    model: &Hysteresis,
    model_range_v: (f64, f64),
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
    let ff = feedforward(cfg, model, limits, reference, n.max(2))?;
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
        Drive::Closed(_) => (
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
mod tests {
    use super::*;
    use crate::Pid;
    use plant::hysteresis::PrandtlIshlinskii;
    use plant::{Ss, Tf, Timebase};

    fn first_order() -> LoopConfig {
        // 2 um/V, 1 kHz pole.
        let w = 2.0 * std::f64::consts::PI * 1e3;
        let tf = Tf::new(vec![2.0 * w], vec![1.0, w], Timebase::Continuous).unwrap();
        let mut cfg = LoopConfig::ideal(
            Ss::from_zpk(&tf.to_zpk().unwrap()).unwrap(),
            1.0,
            20e-6,
            Some((-50.0, 500.0)),
        );
        cfg.hysteresis = Some(model());
        cfg
    }

    fn model() -> Hysteresis {
        Hysteresis::classical(
            PrandtlIshlinskii::new(vec![0.0, 30.0, 60.0], vec![0.6, 0.25, 0.15]).unwrap(),
        )
    }

    #[test]
    fn the_feedforward_is_the_inverse_of_the_reference_over_the_dc_gain() {
        let cfg = first_order();
        let r = Reference::Sine {
            amplitude_um: 100.0,
            freq_hz: 10.0,
            offset_um: 300.0,
        };
        let ff = feedforward(&cfg, &model(), (-50.0, 500.0), &r, 5000).unwrap();
        assert!((ff.dc_gain_um_per_v - 2.0).abs() < 1e-9);
        // Through the model, the voltage gives r / 2 one period ahead.
        let w = model().apply(&ff.voltage_v);
        for (k, wk) in w.iter().enumerate() {
            let want = r.at((k + 1) as f64 * 20e-6, k + 1) / 2.0;
            assert!((wk - want).abs() < 1e-9 * 550.0, "{k}: {wk} against {want}");
        }
        assert_eq!(ff.saturated, 0);
    }

    #[test]
    fn the_exact_inverse_tracks_and_the_uncompensated_loop_does_not() {
        let cfg = first_order();
        let r = Reference::Triangle {
            amplitude_um: 600.0,
            period_s: 0.1,
        };
        let c = compare(
            &cfg,
            &Drive::OpenFeedforward,
            &model(),
            (-50.0, 500.0),
            &r,
            0.3,
            0.1,
        )
        .unwrap();
        assert!(
            c.without.peak_error_um > 20.0,
            "{}",
            c.without.peak_error_um
        );
        // What is left is the 1 kHz pole's lag, 600 um / 50 ms x 0.16 ms = 1.9 um.
        assert!(c.with.peak_error_um < 2.0, "{}", c.with.peak_error_um);
        assert!(c.with.peak_error_um < 0.1 * c.without.peak_error_um);
        let pi = Drive::Closed(Pid::pi(0.05, 500.0));
        let c = compare(&cfg, &pi, &model(), (-50.0, 500.0), &r, 0.3, 0.1).unwrap();
        assert!(c.with.peak_error_um < 0.2 * c.without.peak_error_um);
    }

    #[test]
    fn a_recorded_voltage_or_a_second_feedforward_is_refused() {
        let cfg = first_order();
        let r = Reference::Triangle {
            amplitude_um: 1.0,
            period_s: 0.1,
        };
        let e = compare(
            &cfg,
            &Drive::OpenVoltage(vec![0.0; 10]),
            &model(),
            (-50.0, 500.0),
            &r,
            0.1,
            0.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("recorded voltage"), "{e}");
        let mut twice = cfg.clone();
        twice.feedforward_v = Some(vec![0.0; 10]);
        let e = compare(
            &twice,
            &Drive::OpenFeedforward,
            &model(),
            (-50.0, 500.0),
            &r,
            0.1,
            0.0,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("feedforward already"), "{e}");
    }
}
