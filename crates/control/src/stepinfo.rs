//! Step-response metrics, defined as python-control's `step_info` and MATLAB's
//! `stepinfo`, with crossing times interpolated linearly between samples.
//!
//! For a response `y(t)` with final value `y_f` from an initial value `y_0`. The final
//! value is the loop's, not the reference: the last sample of the record unless one is
//! given, as both tools take it for sampled data (for a system they take its DC gain:
//! give that as [`StepInfoOptions::final_value`]). A P-only loop that settles short of
//! the reference thus has its overshoot and rise measured against where it settles; its
//! tracking error against the reference is a separate figure (the sampled loop's
//! `steady_state_error_um`). Unlike python-control, which takes crossing times at the
//! samples, crossings are interpolated, so times may differ by up to one sample period
//! (tests/crosscheck/step_info.py).
//!
//! - rise time: from the first time `y` reaches 10 % of the change to the first time it
//!   reaches 90 % (also reported from 0 %, i.e. from the step instant, to 90 %);
//! - settling time: the last time `|y - y_f|` leaves the band of `settling_pct` % of
//!   the change (2 % by default), measured from the step instant;
//! - overshoot / undershoot: the peak excursion beyond `y_f` / before `y_0`, in % of the
//!   change; peak and peak time: the largest `|y - y_0|`.

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};

/// Options of [`step_info`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StepInfoOptions {
    /// Settling band in percent of the step change (default 2).
    pub settling_pct: f64,
    /// Rise-time limits in percent (default 10 and 90).
    pub rise_limits_pct: (f64, f64),
    /// Final value to measure against; `None` takes the last sample.
    pub final_value: Option<f64>,
}

impl Default for StepInfoOptions {
    fn default() -> Self {
        StepInfoOptions {
            settling_pct: 2.0,
            rise_limits_pct: (10.0, 90.0),
            final_value: None,
        }
    }
}

impl StepInfoOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        if !(self.settling_pct > 0.0 && self.settling_pct < 100.0) {
            return Err(ControlError::InvalidParameter {
                name: "settling_pct",
                reason: format!("{} % must be in (0, 100)", self.settling_pct),
            });
        }
        let (lo, hi) = self.rise_limits_pct;
        if !(0.0 <= lo && lo < hi && hi <= 100.0) {
            return Err(ControlError::InvalidParameter {
                name: "rise_limits_pct",
                reason: format!("({lo}, {hi}) must satisfy 0 <= low < high <= 100"),
            });
        }
        Ok(())
    }
}

/// Step-response metrics. Times are measured from the step instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepInfo {
    /// Rise time between the rise limits (10-90 % by default), seconds; `None` if the
    /// response never reaches the upper limit.
    pub rise_time_s: Option<f64>,
    /// Time from the step to the upper rise limit (0-90 %), seconds.
    pub rise_time_0_s: Option<f64>,
    /// Settling time, seconds; `None` when the response does not settle within the run:
    /// still outside the band at the end, or back inside it only for the last
    /// [`SETTLED_SHARE`] of the record after the step (a limit cycle that leaves the
    /// band again and again, whose last exit is an accident of where the run stops).
    pub settling_time_s: Option<f64>,
    /// Settling band used, percent.
    pub settling_pct: f64,
    /// Overshoot in percent of the change (0 if none).
    pub overshoot_pct: f64,
    /// Undershoot in percent of the change (0 if none).
    pub undershoot_pct: f64,
    /// Peak value of `|y - y_0|` (in the output unit).
    pub peak: f64,
    /// Time of the peak, seconds.
    pub peak_time_s: f64,
    /// Final value used.
    pub final_value: f64,
}

fn crossing(t: &[f64], y: &[f64], level: f64, sign: f64, start: usize) -> Option<f64> {
    for k in start..y.len() {
        if sign * (y[k] - level) >= 0.0 {
            if k == 0 {
                return Some(t[0]);
            }
            let (y0, y1) = (y[k - 1], y[k]);
            let frac = if y1 != y0 {
                (level - y0) / (y1 - y0)
            } else {
                1.0
            };
            return Some(t[k - 1] + frac.clamp(0.0, 1.0) * (t[k] - t[k - 1]));
        }
    }
    None
}

/// `v`, or 0 when it is not positive (never -0).
pub(crate) fn non_negative(v: f64) -> f64 {
    if v > 0.0 { v } else { 0.0 }
}

/// The share of the record after the step that a response must spend inside the
/// settling band at its end to count as settled (python-control's `step_info` takes the
/// last exit whatever follows it; the settling time is its, when the run settles).
pub const SETTLED_SHARE: f64 = 0.05;

/// Step metrics of the response `y` sampled at times `t` (step applied at `t_step_s`,
/// starting from `y0`, the value before the step).
pub fn step_info(
    t: &[f64],
    y: &[f64],
    t_step_s: f64,
    y0: f64,
    opts: &StepInfoOptions,
) -> Result<StepInfo> {
    opts.validate()?;
    if t.len() != y.len() {
        return Err(ControlError::BadSignal(format!(
            "time has {} samples, response {}",
            t.len(),
            y.len()
        )));
    }
    if y.len() < 2 {
        return Err(ControlError::BadSignal(
            "a step response needs at least two samples".into(),
        ));
    }
    if t.iter().chain(y).any(|v| !v.is_finite()) {
        return Err(ControlError::NonFinite("step response"));
    }
    let start = t.partition_point(|&x| x < t_step_s);
    let (t, y) = (&t[start..], &y[start..]);
    if y.len() < 2 {
        return Err(ControlError::BadSignal(
            "the step comes after the end of the record".into(),
        ));
    }
    let yf = opts.final_value.unwrap_or(y[y.len() - 1]);
    let change = yf - y0;
    if change == 0.0 {
        return Err(ControlError::BadSignal(
            "the response does not move: final value equals initial value".into(),
        ));
    }
    let sign = change.signum();
    let (lo, hi) = opts.rise_limits_pct;
    let t_lo = crossing(t, y, y0 + change * lo / 100.0, sign, 0);
    let t_hi = crossing(t, y, y0 + change * hi / 100.0, sign, 0);
    let rise_time_s = match (t_lo, t_hi) {
        (Some(a), Some(b)) => Some(b - a),
        _ => None,
    };
    let rise_time_0_s = t_hi.map(|b| b - t_step_s);
    // Settling: last sample outside the band, then interpolate the entry into the band.
    let band = opts.settling_pct / 100.0 * change.abs();
    let settling_time_s = match (0..y.len()).rev().find(|&k| (y[k] - yf).abs() > band) {
        None => Some(t[0] - t_step_s),
        Some(k) if k + 1 == y.len() => None,
        Some(k) => {
            let (e0, e1) = ((y[k] - yf).abs(), (y[k + 1] - yf).abs());
            let frac = if e0 != e1 {
                ((e0 - band) / (e0 - e1)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let settle = t[k] + frac * (t[k + 1] - t[k]);
            let (t0, t_end) = (t[0].min(t_step_s), t[t.len() - 1]);
            (t_end - settle >= SETTLED_SHARE * (t_end - t0)).then_some(settle - t_step_s)
        }
    };
    let (mut peak, mut peak_k) = (0.0, 0);
    for (k, v) in y.iter().enumerate() {
        if (v - y0).abs() > peak {
            peak = (v - y0).abs();
            peak_k = k;
        }
    }
    let max_along = y
        .iter()
        .map(|v| sign * (v - y0))
        .fold(f64::NEG_INFINITY, f64::max);
    let min_along = y
        .iter()
        .map(|v| sign * (v - y0))
        .fold(f64::INFINITY, f64::min);
    let overshoot_pct = non_negative((max_along - change.abs()) / change.abs() * 100.0);
    let undershoot_pct = non_negative(-min_along / change.abs() * 100.0);
    Ok(StepInfo {
        rise_time_s,
        rise_time_0_s,
        settling_time_s,
        settling_pct: opts.settling_pct,
        overshoot_pct,
        undershoot_pct,
        peak,
        peak_time_s: t[peak_k] - t_step_s,
        final_value: yf,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::{Tf, Timebase};

    #[test]
    fn matlab_stepinfo_example() {
        // MATLAB documentation, stepinfo: sys = tf([1 5 5],[1 1.65 5 6.5 2]) has
        // RiseTime 3.8456, SettlingTime 27.9762, Overshoot 7.4915, PeakTime 8.0530.
        let g = Tf::new(
            vec![1.0, 5.0, 5.0],
            vec![1.0, 1.65, 5.0, 6.5, 2.0],
            Timebase::Continuous,
        )
        .unwrap();
        let dt = 1e-3;
        let n = 60_001;
        let y = g.to_ss().unwrap().step(1.0, dt, n).unwrap();
        let t: Vec<f64> = (0..n).map(|k| k as f64 * dt).collect();
        let opts = StepInfoOptions {
            final_value: g.dcgain(),
            ..Default::default()
        };
        let info = step_info(&t, &y, 0.0, 0.0, &opts).unwrap();
        // MATLAB evaluates on its own coarse default time grid; on a 1 ms grid the
        // exact response gives slightly different figures. python-control 0.10.2
        // `step_info(y, t, yfinal=2.5)` on the same 1 ms grid: RiseTime 3.843,
        // SettlingTime 27.981, Overshoot 7.512989, PeakTime 8.084.
        let rel = |a: f64, b: f64| (a - b).abs() / b;
        assert!(rel(info.rise_time_s.unwrap(), 3.8456) < 5e-3, "{info:?}");
        assert!(
            rel(info.settling_time_s.unwrap(), 27.9762) < 5e-3,
            "{info:?}"
        );
        assert!(rel(info.overshoot_pct, 7.4915) < 5e-3, "{info:?}");
        assert!(rel(info.peak_time_s, 8.0530) < 5e-3, "{info:?}");
        assert!((info.rise_time_s.unwrap() - 3.843).abs() < 1e-3, "{info:?}");
        assert!(
            (info.settling_time_s.unwrap() - 27.981).abs() < 1e-3,
            "{info:?}"
        );
        assert!((info.overshoot_pct - 7.512989).abs() < 1e-5, "{info:?}");
        assert!((info.peak_time_s - 8.084).abs() < 1e-9, "{info:?}");
        assert!((info.final_value - 2.5).abs() < 1e-12);
    }

    #[test]
    fn first_order_rise_and_settling() {
        // y = 1 - exp(-t): 10-90 rise ln 9 = 2.1972, 2 % settling ln 50 = 3.9120.
        let dt = 1e-4;
        let t: Vec<f64> = (0..200_000).map(|k| k as f64 * dt).collect();
        let y: Vec<f64> = t.iter().map(|t| 1.0 - (-t).exp()).collect();
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            ..Default::default()
        };
        let i = step_info(&t, &y, 0.0, 0.0, &opts).unwrap();
        assert!((i.rise_time_s.unwrap() - 9f64.ln()).abs() < 1e-6);
        assert!((i.rise_time_0_s.unwrap() - 10f64.ln()).abs() < 1e-6);
        assert!((i.settling_time_s.unwrap() - 50f64.ln()).abs() < 1e-6);
        assert_eq!(i.overshoot_pct, 0.0);
    }

    #[test]
    fn a_limit_cycle_outside_the_band_does_not_settle_within_the_run() {
        // A 1 um step reached in about 0.5 ms, then a sustained +-35 nm ripple at 8 kHz
        // around 1 um (the quantised notch-PI of docs/design.md) against a 2 % band:
        // the last exit is within one ripple period of the end, not a settling time.
        let t: Vec<f64> = (0..1500).map(|k| k as f64 * 20e-6).collect();
        let ripple = |x: f64| 0.035 * (2.0 * std::f64::consts::PI * 8.1e3 * x).sin();
        let y: Vec<f64> = t
            .iter()
            .map(|&x| 1.0 - (-x / 1e-4).exp() + ripple(x))
            .collect();
        let o = StepInfoOptions {
            final_value: Some(1.0),
            ..Default::default()
        };
        let info = step_info(&t, &y, 0.0, 0.0, &o).unwrap();
        assert_eq!(info.settling_time_s, None, "{info:?}");
        // The same with the ripple decaying: it settles, at the last exit
        // (python-control's definition).
        let y: Vec<f64> = t
            .iter()
            .map(|&x| 1.0 - (-x / 1e-4).exp() + ripple(x) * (-x / 2e-3).exp())
            .collect();
        let info = step_info(&t, &y, 0.0, 0.0, &o).unwrap();
        let last_out = t
            .iter()
            .zip(&y)
            .filter(|(_, v)| (**v - 1.0).abs() > 0.02)
            .map(|(x, _)| *x)
            .fold(0.0, f64::max);
        let ts = info.settling_time_s.unwrap();
        assert!(ts >= last_out && ts <= last_out + 20e-6, "{ts} {last_out}");
    }

    #[test]
    fn negative_steps_and_undershoot() {
        let t: Vec<f64> = (0..1000).map(|k| k as f64 * 0.01).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| -(1.0 - (-t).exp()) + 2.0 * t * (-5.0 * t).exp())
            .collect();
        let i = step_info(&t, &y, 0.0, 0.0, &StepInfoOptions::default()).unwrap();
        assert!(i.undershoot_pct > 0.0);
        assert!(i.final_value < 0.0);
    }

    #[test]
    fn errors_are_named() {
        assert!(step_info(&[0.0, 1.0], &[0.0], 0.0, 0.0, &StepInfoOptions::default()).is_err());
        assert!(
            step_info(
                &[0.0, 1.0],
                &[0.0, f64::NAN],
                0.0,
                0.0,
                &StepInfoOptions::default()
            )
            .is_err()
        );
        assert!(
            step_info(
                &[0.0, 1.0],
                &[0.0, 0.0],
                0.0,
                0.0,
                &StepInfoOptions::default()
            )
            .is_err()
        );
        let bad = StepInfoOptions {
            settling_pct: 0.0,
            ..Default::default()
        };
        assert!(step_info(&[0.0, 1.0], &[0.0, 1.0], 0.0, 0.0, &bad).is_err());
    }
}
