//! Run and step metrics accumulated sample by sample.
//!
//! The step metrics are measured against the run's final value (its last sample), as
//! python-control's `step_info` and MATLAB's `stepinfo` take it for a sampled response,
//! unless the options give one ([`with_final_value`]).

use super::{RunMetrics, RunStatus, Trace};
use crate::error::Result;
use crate::reference::Reference;
use crate::stepinfo::{StepInfo, StepInfoOptions, non_negative, step_info};

/// Step metrics computed on the fly, with exactly the definitions of
/// [`crate::stepinfo::step_info`] (checked by a test). Internal "not yet" markers are
/// NaN; the public result uses `Option`.
pub(super) struct StepAcc {
    pub(super) t_step: f64,
    pub(super) y0: f64,
    pub(super) yf: f64,
    pub(super) change: f64,
    pub(super) sign: f64,
    pub(super) lo_level: f64,
    pub(super) hi_level: f64,
    pub(super) band: f64,
    pub(super) settling_pct: f64,
    pub(super) started: bool,
    pub(super) first_t: f64,
    pub(super) prev_t: f64,
    pub(super) prev_y: f64,
    pub(super) n_after: usize,
    pub(super) t_lo: f64,
    pub(super) t_hi: f64,
    pub(super) last_out: (f64, f64),
    pub(super) after_out: (f64, f64),
    pub(super) any_out: bool,
    pub(super) last_was_out: bool,
    pub(super) peak: f64,
    pub(super) peak_t: f64,
    pub(super) max_along: f64,
    pub(super) min_along: f64,
}

impl StepAcc {
    #[inline]
    pub(super) fn new(t_step: f64, y0: f64, yf: f64, opts: &StepInfoOptions) -> StepAcc {
        let change = yf - y0;
        let (lo, hi) = opts.rise_limits_pct;
        StepAcc {
            t_step,
            y0,
            yf,
            change,
            sign: change.signum(),
            lo_level: y0 + change * lo / 100.0,
            hi_level: y0 + change * hi / 100.0,
            band: opts.settling_pct / 100.0 * change.abs(),
            settling_pct: opts.settling_pct,
            started: false,
            first_t: f64::NAN,
            prev_t: f64::NAN,
            prev_y: f64::NAN,
            n_after: 0,
            t_lo: f64::NAN,
            t_hi: f64::NAN,
            last_out: (f64::NAN, f64::NAN),
            after_out: (f64::NAN, f64::NAN),
            any_out: false,
            last_was_out: false,
            peak: 0.0,
            peak_t: 0.0,
            max_along: f64::NEG_INFINITY,
            min_along: f64::INFINITY,
        }
    }

    #[inline(always)]
    pub(super) fn cross(&self, t: f64, y: f64, level: f64) -> f64 {
        if self.n_after == 0 {
            return t;
        }
        let (t0, y0) = (self.prev_t, self.prev_y);
        let frac = if y != y0 {
            (level - y0) / (y - y0)
        } else {
            1.0
        };
        t0 + frac.clamp(0.0, 1.0) * (t - t0)
    }

    #[inline(always)]
    pub(super) fn push(&mut self, t: f64, y: f64) {
        if !self.started {
            if t < self.t_step {
                return;
            }
            self.started = true;
            self.first_t = t;
        }
        if self.t_hi.is_nan() {
            if self.t_lo.is_nan() && self.sign * (y - self.lo_level) >= 0.0 {
                self.t_lo = self.cross(t, y, self.lo_level);
            }
            if self.sign * (y - self.hi_level) >= 0.0 {
                self.t_hi = self.cross(t, y, self.hi_level);
            }
        }
        let e = (y - self.yf).abs();
        if self.last_was_out {
            self.after_out = (t, e);
        }
        self.last_was_out = e > self.band;
        if self.last_was_out {
            self.last_out = (t, e);
            self.any_out = true;
        }
        let along = self.sign * (y - self.y0);
        let dev = along.abs();
        if dev > self.peak {
            self.peak = dev;
            self.peak_t = t;
        }
        if along > self.max_along {
            self.max_along = along;
        }
        if along < self.min_along {
            self.min_along = along;
        }
        self.prev_t = t;
        self.prev_y = y;
        self.n_after += 1;
    }

    #[inline]
    pub(super) fn finish(&self) -> Option<StepInfo> {
        if self.n_after < 2 {
            return None;
        }
        let opt = |v: f64| if v.is_nan() { None } else { Some(v) };
        let settling_time_s = if !self.any_out {
            Some(self.first_t - self.t_step)
        } else if self.last_was_out {
            None
        } else {
            let ((t0, e0), (t1, e1)) = (self.last_out, self.after_out);
            let frac = if e0 != e1 {
                ((e0 - self.band) / (e0 - e1)).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let settle = t0 + frac * (t1 - t0);
            // As step_info: back inside only for the run's last SETTLED_SHARE: unsettled.
            (self.prev_t - settle >= crate::stepinfo::SETTLED_SHARE * (self.prev_t - self.t_step))
                .then_some(settle - self.t_step)
        };
        let c = self.change.abs();
        Some(StepInfo {
            rise_time_s: match (opt(self.t_lo), opt(self.t_hi)) {
                (Some(a), Some(b)) => Some(b - a),
                _ => None,
            },
            rise_time_0_s: opt(self.t_hi).map(|b| b - self.t_step),
            settling_time_s,
            settling_pct: self.settling_pct,
            overshoot_pct: non_negative((self.max_along - c) / c * 100.0),
            undershoot_pct: non_negative(-self.min_along / c * 100.0),
            peak: self.peak,
            peak_time_s: self.peak_t - self.t_step,
            final_value: self.yf,
        })
    }
}

/// Run metrics accumulated sample by sample.
pub(super) struct Acc {
    pub(super) h: f64,
    pub(super) total: usize,
    pub(super) k: usize,
    pub(super) tail_start: usize,
    pub(super) skip: usize,
    pub(super) iae: f64,
    pub(super) ise: f64,
    pub(super) tail_sum: f64,
    pub(super) last_r: f64,
    pub(super) max_err: f64,
    pub(super) u_max: f64,
    pub(super) u_min: f64,
    pub(super) step: Option<StepAcc>,
    pub(super) diverged: bool,
    pub(super) last_y: f64,
}

impl Acc {
    #[inline]
    pub(super) fn new(reference: &Reference, opts: &StepInfoOptions, total: usize, h: f64) -> Acc {
        let step =
            match reference {
                Reference::Step { amplitude_um, t0_s } if *amplitude_um != 0.0 => Some(
                    StepAcc::new(*t0_s, 0.0, opts.final_value.unwrap_or(*amplitude_um), opts),
                ),
                _ => None,
            };
        let tail = (total / 20).max(1);
        Acc {
            h,
            total,
            k: 0,
            tail_start: total - tail,
            skip: total / 10,
            iae: 0.0,
            ise: 0.0,
            tail_sum: 0.0,
            last_r: 0.0,
            max_err: 0.0,
            u_max: f64::NEG_INFINITY,
            u_min: f64::INFINITY,
            step,
            diverged: false,
            last_y: 0.0,
        }
    }

    #[inline(always)]
    pub(super) fn push(&mut self, t: f64, r: f64, y: f64, u: f64) {
        if !y.is_finite() {
            self.diverged = true;
        }
        let e = r - y;
        self.iae += e.abs();
        self.ise += e * e;
        if self.k >= self.tail_start {
            self.tail_sum += y;
        }
        if self.k >= self.skip {
            self.max_err = self.max_err.max(e.abs());
        }
        if u > self.u_max {
            self.u_max = u;
        }
        if u < self.u_min {
            self.u_min = u;
        }
        self.last_r = r;
        self.last_y = y;
        if let Some(s) = self.step.as_mut() {
            s.push(t, y);
        }
        self.k += 1;
    }

    #[inline]
    pub(super) fn finish(&self, saturated: usize, n_ctrl: usize) -> RunMetrics {
        let tail = (self.total - self.tail_start) as f64;
        RunMetrics {
            step: self.step.as_ref().and_then(|s| s.finish()),
            steady_state_error_um: self.last_r - self.tail_sum / tail,
            u_max_v: self.u_max,
            u_min_v: self.u_min,
            saturation_fraction: saturated as f64 / n_ctrl as f64,
            iae_um_s: self.iae * self.h,
            ise_um2_s: self.ise * self.h,
            max_abs_error_um: self.max_err,
            final_position_um: self.last_y,
            status: RunStatus::Finished,
        }
    }
}

/// A run with the step metrics measured against the final value: `run(opts)` runs the
/// loop once with these step-metric options. With a final value in `opts`, or a
/// reference that is not a step, one run. Otherwise the loop runs with the reference as
/// a provisional final value; a kept trace then gives the metrics against its last
/// sample directly ([`step_info`], the same definitions), and a metrics-only run is run
/// again (deterministic: same seed, same samples) with the final value it ended at.
/// A run that diverged or ended where it started has no step metrics.
pub(super) fn with_final_value(
    reference: &Reference,
    opts: &StepInfoOptions,
    mut run: impl FnMut(&StepInfoOptions) -> Result<(Option<Trace>, RunMetrics)>,
) -> Result<(Option<Trace>, RunMetrics)> {
    let t0_s = match reference {
        Reference::Step { amplitude_um, t0_s } if opts.final_value.is_none() => {
            if *amplitude_um == 0.0 {
                return run(opts);
            }
            *t0_s
        }
        _ => return run(opts),
    };
    let provisional = StepInfoOptions {
        final_value: Some(match reference {
            Reference::Step { amplitude_um, .. } => *amplitude_um,
            _ => unreachable!("matched a step above"),
        }),
        ..*opts
    };
    let (trace, mut m) = run(&provisional)?;
    let yf = m.final_position_um;
    if !m.status.is_finished() || !yf.is_finite() || yf == 0.0 {
        m.step = None;
        return Ok((trace, m));
    }
    let measured = StepInfoOptions {
        final_value: Some(yf),
        ..*opts
    };
    match trace {
        Some(tr) => {
            m.step = step_info(&tr.t_s, &tr.position_um, t0_s, 0.0, &measured).ok();
            Ok((Some(tr), m))
        }
        None => run(&measured),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn final_value_from_the_trace_and_from_a_second_run_agree() {
        // The P-only loop kp = 0.96 on A G H (Eq 5.3) settles far short of the reference:
        // its metrics are against where it ends, the same whether a kept trace gives the
        // last sample or the metrics-only run is run again with it.
        use crate::sampled::{Drive, LoopConfig, simulate, simulate_metrics};
        let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
        let cfg = LoopConfig::ideal(p, -1.0, 20e-6, Some((-50.0, 500.0)));
        let d = Drive::Closed(crate::Pid::pi(0.96, 0.0));
        let r = Reference::Step {
            amplitude_um: 1.0,
            t0_s: 0.0,
        };
        let (tr, a) = simulate(&cfg, &d, &r, 5e-3).unwrap();
        let b = simulate_metrics(&cfg, &d, &r, 5e-3, &StepInfoOptions::default()).unwrap();
        assert_eq!(a.step, b.step);
        let s = a.step.unwrap();
        assert_eq!(s.final_value, *tr.position_um.last().unwrap());
        assert_eq!(s.final_value, b.final_position_um);
        assert!(s.final_value < 0.1 && s.overshoot_pct > 100.0, "{s:?}");
        // A final value given is used as it is.
        let given = StepInfoOptions {
            final_value: Some(1.0),
            ..Default::default()
        };
        let c = simulate_metrics(&cfg, &d, &r, 5e-3, &given).unwrap();
        assert_eq!(c.step.unwrap().final_value, 1.0);
        assert_eq!(c.step.unwrap().overshoot_pct, 0.0);
    }

    #[test]
    fn online_step_metrics_equal_step_info() {
        // A lightly damped second-order response with overshoot and ringing.
        let h = 1e-3;
        let t: Vec<f64> = (0..20_000).map(|k| k as f64 * h).collect();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                if t < 0.5 {
                    0.0
                } else {
                    1.0 - (-(t - 0.5) * 0.8).exp() * (6.0 * (t - 0.5)).cos()
                }
            })
            .collect();
        let opts = StepInfoOptions {
            final_value: Some(1.0),
            settling_pct: 5.0,
            ..Default::default()
        };
        let want = step_info(&t, &y, 0.5, 0.0, &opts).unwrap();
        let mut acc = StepAcc::new(0.5, 0.0, 1.0, &opts);
        for (a, b) in t.iter().zip(&y) {
            acc.push(*a, *b);
        }
        assert_eq!(acc.finish().unwrap(), want);
    }
}
