//! Whether a record can tell a good model from a bad one ([`assess`]).
//!
//! Fit % (thesis Eq 3.13) measures how much of the output's variation the simulation
//! reproduces; it says little about the model's dynamics when the input is not
//! persistently exciting of the model's order (a step excites one direction), when most of
//! the error is an offset or a drift the model does not have (a floor disturbance),
//! or when the model drifts over the record (a pole near `z = 1` turns a step into a
//! ramp). Each is a [`DataWarning`].

use serde::{Deserialize, Serialize};

use super::Comparison;
use crate::iddata::IoData;
use crate::model::PolyModel;

/// Why a record is poor validation data for a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
#[non_exhaustive]
pub enum DataWarning {
    /// The input is persistently exciting of a lower order than the model has poles.
    NarrowInput {
        /// Its order of excitation ([`excitation_order`] over twice the model's order
        /// of lags).
        excitation_order: usize,
        /// The model's number of poles.
        model_order: usize,
    },
    /// Most of the error is a straight line (an offset or a drift).
    Drift {
        /// Share of the error's energy that the least-squares line explains (%).
        share_percent: f64,
    },
    /// The model has a real pole so close to `z = 1` that it drifts over the record.
    SlowPole {
        /// The pole.
        pole: f64,
        /// Its time constant `-ts / ln p` (s).
        time_constant_s: f64,
        /// The scored record's duration (s).
        record_s: f64,
    },
}

impl std::fmt::Display for DataWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DataWarning::NarrowInput {
                excitation_order,
                model_order,
            } => write!(
                f,
                "the input is persistently exciting of order {excitation_order} only, less than \
                 the model's {model_order} poles (a step or a slow sine): fit % measures mostly \
                 the DC gain and the initial state, not the dynamics (validate on a chirp or \
                 noise record)"
            ),
            DataWarning::Drift { share_percent } => write!(
                f,
                "a straight line explains {share_percent:.0} % of the error: an offset or a \
                 drift that the model does not have dominates the fit (--detrend mean or \
                 linear takes it out)"
            ),
            DataWarning::SlowPole {
                pole,
                time_constant_s,
                record_s,
            } => write!(
                f,
                "the model has a pole at z = {pole:.6} (time constant {time_constant_s:.3e} s, \
                 longer than the {record_s:.3e} s record): it drifts, and a step into it ramps"
            ),
        }
    }
}

/// Shares above this of the error's energy in its straight line are a drift.
const DRIFT_SHARE: f64 = 0.5;

/// Fits at or above this are not questioned for a drift in the error.
const DRIFT_FIT_PERCENT: f64 = 90.0;

/// What makes `data` (from sample `c.skip` on) poor validation data for `m`, given
/// the comparison `c` of `m` on it; empty when nothing does.
pub fn assess(m: &PolyModel, data: &IoData, c: &Comparison) -> Vec<DataWarning> {
    let skip = c.skip.min(data.len());
    let (u, y) = (&data.u()[skip..], &data.y()[skip..]);
    let yhat = &c.yhat[skip.min(c.yhat.len())..];
    let mut out = Vec::new();
    let af = m.af();
    let order = af.len() - 1;
    let pe = excitation_order(u, 2 * order);
    if pe < order {
        out.push(DataWarning::NarrowInput {
            excitation_order: pe,
            model_order: order,
        });
    }
    if c.fit_percent < DRIFT_FIT_PERCENT && y.len() == yhat.len() && y.len() > 2 {
        let e: Vec<f64> = y.iter().zip(yhat).map(|(a, b)| a - b).collect();
        let share = line_share(&e);
        if share > DRIFT_SHARE {
            out.push(DataWarning::Drift {
                share_percent: 100.0 * share,
            });
        }
    }
    let record_s = u.len() as f64 * data.ts_s();
    if let Ok(z) = m.g_zpk() {
        let slowest = z
            .poles
            .iter()
            .filter(|p| p.im.abs() < 1e-12 && p.re > 0.0 && p.re < 1.0 + 1e-12)
            .map(|p| p.re)
            .fold(None, |a: Option<f64>, p| Some(a.map_or(p, |a| a.max(p))));
        if let Some(p) = slowest {
            let tau = if p >= 1.0 {
                f64::INFINITY
            } else {
                -data.ts_s() / p.ln()
            };
            if tau > record_s {
                out.push(DataWarning::SlowPole {
                    pole: p,
                    time_constant_s: tau,
                    record_s,
                });
            }
        }
    }
    out
}

/// Eigenvalues of the `lags x lags` Toeplitz matrix of `x`'s autocovariance (mean
/// removed) above this fraction of the largest count as excited directions.
pub const EXCITATION_RATIO: f64 = 1e-2;

/// The order of persistent excitation of `x` as far as `lags` can tell (Ljung 1999,
/// 13.2): how many eigenvalues of the `lags x lags` Toeplitz matrix of its
/// autocovariance `r(0..lags)` exceed [`EXCITATION_RATIO`] of the largest. A step and
/// a slow sine excite 1 or 2 directions, a broadband chirp or white noise all `lags`.
pub fn excitation_order(x: &[f64], lags: usize) -> usize {
    let n = x.len();
    if n < 2 * lags.max(1) {
        return 0;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let scale = x.iter().fold(0.0f64, |m, v| m.max((v - mean).abs()));
    if scale == 0.0 {
        return 0;
    }
    let d: Vec<f64> = x.iter().map(|v| (v - mean) / scale).collect();
    let r: Vec<f64> = (0..lags)
        .map(|k| d[k..].iter().zip(&d).map(|(a, b)| a * b).sum::<f64>() / n as f64)
        .collect();
    let m = nalgebra::DMatrix::from_fn(lags, lags, |i, j| r[i.abs_diff(j)]);
    let ev = nalgebra::SymmetricEigen::new(m).eigenvalues;
    let top = ev.iter().cloned().fold(0.0f64, f64::max);
    if top <= 0.0 {
        return 0;
    }
    ev.iter().filter(|&&v| v > EXCITATION_RATIO * top).count()
}

/// Share of `e`'s energy `sum e^2` in its least-squares line `a + b t`.
fn line_share(e: &[f64]) -> f64 {
    let n = e.len() as f64;
    let energy: f64 = e.iter().map(|v| v * v).sum();
    if energy == 0.0 {
        return 0.0;
    }
    let mean = e.iter().sum::<f64>() / n;
    let mid = (n - 1.0) / 2.0;
    let scc = n * (n * n - 1.0) / 12.0;
    let sec: f64 = e
        .iter()
        .enumerate()
        .map(|(i, v)| (i as f64 - mid) * v)
        .sum();
    // Energy of the line: n mean^2 + slope^2 sum c^2 (mean and centred slope are
    // orthogonal).
    (n * mean * mean + sec * sec / scc) / energy
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iddata::io;
    use crate::model::Structure;
    use crate::signals::white_noise;
    use crate::validate::{InitialState, compare};

    #[test]
    fn a_step_excites_one_direction_and_noise_all() {
        // Lags 8 (twice a 4th-order model's poles). Python/numpy gives the same ratios
        // (eigvalsh of scipy.linalg.toeplitz of the biased autocovariance).
        for pos in [512, 2048, 3500] {
            let step: Vec<f64> = (0..4096).map(|i| if i < pos { 0.0 } else { 5.0 }).collect();
            assert_eq!(excitation_order(&step, 8), 1, "step at {pos}");
        }
        assert_eq!(excitation_order(&white_noise(4096, 1.0, 3), 8), 8);
        let sine: Vec<f64> = (0..4096)
            .map(|i| (2.0 * std::f64::consts::PI * 500.0 * 20e-6 * i as f64).sin())
            .collect();
        assert_eq!(excitation_order(&sine, 8), 2);
        let chirp = crate::signals::chirp(
            4096,
            20e-6,
            100.0,
            10_000.0,
            1.0,
            crate::signals::Sweep::Linear,
        )
        .unwrap();
        assert!(excitation_order(&chirp, 8) >= 4);
    }

    #[test]
    fn a_step_into_a_drifting_model_is_poor_validation_data() {
        // y = 1e-3 / (1 - 0.99999 q^-1) u: time constant 1e5 samples.
        let m = PolyModel::new(Structure::Oe, &[], &[1e-3], &[], &[], &[-0.99999], 1, 1.0);
        let u: Vec<f64> = (0..2000).map(|i| if i < 100 { 0.0 } else { 1.0 }).collect();
        let drift: Vec<f64> = (0..2000).map(|i| 1e-4 * i as f64).collect();
        let y: Vec<f64> = m
            .simulate(&u)
            .iter()
            .zip(&drift)
            .map(|(a, b)| a + 0.5 * b)
            .collect();
        let d = io(&u, &y, 1.0);
        let c = compare(&m, &d, InitialState::Zero).unwrap();
        let w = assess(&m, &d, &c);
        assert!(
            w.iter().any(|w| matches!(w, DataWarning::SlowPole { .. })),
            "{w:?}"
        );
        // A well-damped model on white noise: nothing to say.
        let g = PolyModel::new(Structure::Oe, &[], &[0.5], &[], &[], &[-0.5], 1, 1.0);
        let u = white_noise(2000, 1.0, 1);
        let y = g.simulate(&u);
        let d = io(&u, &y, 1.0);
        let c = compare(&g, &d, InitialState::Zero).unwrap();
        assert!(assess(&g, &d, &c).is_empty());
    }

    #[test]
    fn an_offset_in_the_error_is_a_drift() {
        let g = PolyModel::new(Structure::Oe, &[], &[0.5], &[], &[], &[-0.5], 1, 1.0);
        let u = white_noise(2000, 1.0, 1);
        let y: Vec<f64> = g.simulate(&u).iter().map(|v| v + 3.0).collect();
        let d = io(&u, &y, 1.0);
        let c = compare(&g, &d, InitialState::Zero).unwrap();
        let w = assess(&g, &d, &c);
        assert!(
            matches!(w.as_slice(), [DataWarning::Drift { share_percent }] if *share_percent > 99.0),
            "{w:?}"
        );
    }
}
