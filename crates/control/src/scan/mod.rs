//! Scanning: periodic references, their metrics, inverse feedforward and iterative
//! learning, all run through the one sampled loop ([`crate::sampled`]) with its
//! feedforward input.
//!
//! - [`profile`]: the rounded triangle and the raster's axes; [`Lines`], where the scan
//!   lines of a period lie.
//! - [`metrics::scan_metrics`] -> [`ScanMetrics`]: RMS and peak error over the central
//!   part of each line, linearity error in % of range, per period and over all.
//! - [`model::LoopModel`]: `H P_d` and `C` of the sampled loop, and the process
//!   sensitivity `T_ff` from the feedforward to the position.
//! - [`inverse`]: ZPETC (Tomizuka) or the exact periodic stable inverse of `H P_d`.
//! - [`ilc`]: `u_{k+1} = Q (u_k + L e_k)`, `L` from the model or a measured FRF, and the
//!   robust monotone-convergence check `|Q (1 - L T)| < 1` over a stated band.
//! - [`repetitive`]: repetitive control, `RC(z) = kr z^(m-N) Q / (1 - Q z^-N)` in the
//!   loop (`LoopConfig::repetitive`), with its stability check `|Q (1 - kr z^m T)| < 1`.
//! - [`run`]: [`ScanPlan`] (warm-up and measured periods of the loop with a periodic
//!   feedforward) and [`learn`].
//!
//! ```
//! use control::scan::{self, ilc, LoopModel, ScanPlan};
//! use control::{LoopConfig, Pid, Reference};
//! use plant::{Ss, Tf, Timebase};
//!
//! // A first-order plant, 1 um/V, 1 kHz bandwidth, under a PI at 10 kHz.
//! let p = Ss::from_zpk(
//!     &Tf::new(vec![6283.0], vec![1.0, 6283.0], Timebase::Continuous).unwrap().to_zpk().unwrap(),
//! ).unwrap();
//! let pid = Pid::pi(0.5, 500.0);
//! let ts = 1e-4;
//! let r = Reference::ScanTriangle { amplitude_um: 1.0, period_s: 0.01, rounding: 0.1 };
//! let (period, lines) = scan::period_of(&r, ts).unwrap();
//! let model = LoopModel::new(&p, 1.0, &pid, ts).unwrap();
//! let d = ilc::design(&model, &ilc::LearningSource::Model, period.len(), &Default::default()).unwrap();
//! assert!(d.check.holds);
//! let plan = ScanPlan {
//!     cfg: LoopConfig::ideal(p, 1.0, ts, None),
//!     pid, period_um: period, lines, warmup_periods: 2, periods: 1, central: 0.8,
//! };
//! let zeros = vec![0.0; plan.n()];
//! let l = scan::learn(&plan, &d, 5, zeros, false, &mut |_| {}).unwrap();
//! assert!(l.iterations[5].rms_error_um < 0.1 * l.iterations[0].rms_error_um);
//! ```

pub mod ilc;
pub mod inverse;
pub mod metrics;
pub mod model;
pub mod profile;
pub mod repetitive;
pub mod run;
mod spectrum;

pub use ilc::{ConvergenceCheck, IlcDesign, IlcOptions, Learner, LearningSource};
pub use inverse::{InverseMethod, InverseOptions, Zpetc, inverse_feedforward};
pub use metrics::{LineFigures, PeriodFigures, ScanMetrics, scan_metrics};
pub use model::{LoopModel, scaled_plant};
pub use profile::Lines;
pub use repetitive::{RcDesign, Repetitive, RepetitiveOptions, RepetitiveRun, RepetitiveStatus};
pub use run::{IterationFigures, Learning, LearningStatus, ScanPlan, Trial, TrialBuffers, learn};
pub use spectrum::{RealDft, Spectrum};

use crate::error::{ControlError, Result};
use crate::reference::{MAX_HELD_SAMPLES, Reference};

/// The samples per period of a periodic reference at period `ts_s`, checked.
fn samples(period_s: f64, ts_s: f64) -> Result<usize> {
    let n = (period_s / ts_s).round();
    if !(n >= 4.0) || n > MAX_HELD_SAMPLES as f64 {
        return Err(ControlError::InvalidParameter {
            name: "period",
            reason: format!(
                "{period_s} s is {n} controller periods of {ts_s} s: a scan period needs 4 to {MAX_HELD_SAMPLES}"
            ),
        });
    }
    Ok(n as usize)
}

/// One period of a periodic reference at the controller rate (exactly a whole number
/// of samples: the period is rounded to the nearest sample), and its lines.
pub fn period_of(reference: &Reference, ts_s: f64) -> Result<(Vec<f64>, Lines)> {
    reference.validate()?;
    let sampled = |n: usize, f: &dyn Fn(f64) -> f64| {
        (0..n).map(|k| f(k as f64 / n as f64)).collect::<Vec<f64>>()
    };
    Ok(match reference {
        Reference::ScanTriangle {
            amplitude_um,
            period_s,
            rounding,
        } => {
            let n = samples(*period_s, ts_s)?;
            let v = sampled(n, &|ph| {
                amplitude_um * profile::rounded_triangle(ph, *rounding)
            });
            let lines = Lines::between_extremes(&v);
            (v, lines)
        }
        Reference::Triangle {
            amplitude_um,
            period_s,
        } => {
            let n = samples(*period_s, ts_s)?;
            let v = sampled(n, &|ph| amplitude_um * profile::rounded_triangle(ph, 0.0));
            let lines = Lines::between_extremes(&v);
            (v, lines)
        }
        Reference::Sine {
            amplitude_um,
            freq_hz,
            offset_um,
        } => {
            let n = samples(1.0 / freq_hz, ts_s)?;
            let v = sampled(n, &|ph| {
                offset_um + amplitude_um * (2.0 * std::f64::consts::PI * ph).sin()
            });
            let lines = Lines::between_extremes(&v);
            (v, lines)
        }
        Reference::Raster {
            line_um,
            line_period_s,
            lines,
            step_um,
            rounding,
            slow,
        } => {
            let per_line = samples(*line_period_s, ts_s)?;
            let n = per_line * lines;
            if n > MAX_HELD_SAMPLES {
                return Err(ControlError::InvalidParameter {
                    name: "raster",
                    reason: format!("{n} samples a frame, more than {MAX_HELD_SAMPLES}"),
                });
            }
            let v: Vec<f64> = (0..n)
                .map(|k| {
                    if *slow {
                        step_um * profile::raster_slow(k as f64 / n as f64, *lines, *rounding)
                    } else {
                        line_um * profile::rounded_triangle(k as f64 / per_line as f64, *rounding)
                    }
                })
                .collect();
            let l = if *slow {
                Lines::equal(n, *lines)
            } else {
                let one = Lines::between_extremes(&v[..per_line]);
                Lines {
                    period: n,
                    lines: (0..*lines)
                        .flat_map(|i| {
                            one.lines
                                .iter()
                                .map(move |&(a, len)| (a + i * per_line, len))
                        })
                        .collect(),
                }
            };
            (v, l)
        }
        Reference::Periodic { values_um } => {
            if values_um.len() < 4 {
                return Err(ControlError::BadSignal(format!(
                    "a periodic profile needs at least 4 samples, got {}",
                    values_um.len()
                )));
            }
            (values_um.clone(), Lines::between_extremes(values_um))
        }
        _ => {
            return Err(ControlError::NotApplicable(
                "a scan needs a periodic reference (triangle, raster, sine or a periodic profile)"
                    .into(),
            ));
        }
    })
}
