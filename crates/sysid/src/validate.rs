//! Validation on a separate record (thesis 3.3): fit %, k-step prediction, residual
//! tests.
//!
//! - Fit % (thesis Eq 3.13): `100 (1 - |y - yhat| / |y - mean(y)|)`.
//! - Simulation starts either from rest ([`InitialState::Zero`]) or from an initial
//!   state estimated by least squares on the record ([`InitialState::Estimate`], as
//!   MATLAB's `compare` does by default). The free response of `B/(A F)` of order `n`
//!   is spanned by the `n` sequences `q^-i / (A F) delta`, `i < n`, each over the whole
//!   record; their weights are fitted to `y - G u`. Lightly damped plants can make the
//!   two fits differ by tens of points, so every result says which was used.
//! - [`CompareOptions::skip`] leaves samples at the start out of the score (and of the
//!   initial-state estimate); [`Comparison::rms_error`] is the RMS error beside fit %.
//! - k-step prediction: `yhat(t | t-k) = y(t) - Hbar_k(q) e(t)`, with `e` the one-step
//!   prediction errors and `Hbar_k` the first `k` impulse-response terms of
//!   `H = C/(A D)` (Ljung 1999, 3.2); `k = 1` is the one-step predictor.
//! - Residual tests: the normalised autocorrelation of `e` at lags `1..=M` and its
//!   cross-correlation with `u` at lags `-M..=M`, against the 99 % bound
//!   `2.58 / sqrt(N)` for white, input-independent residuals.

use serde::{Deserialize, Serialize};

use crate::error::{Result, SysidError, check_io};
use crate::filt::{conv, filter};
use crate::iddata::IoData;
use crate::lsq::QrAccumulator;
use crate::model::PolyModel;

mod quality;
mod score;

pub use quality::{DataWarning, EXCITATION_RATIO, assess, excitation_order};

/// How the simulation is started.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum InitialState {
    /// From rest.
    Zero,
    /// Least-squares estimate from the record (MATLAB `compare`'s default).
    #[default]
    Estimate,
}

/// Fit % of thesis Eq 3.13. `None` when `y` is constant, the lengths differ, or the
/// error is beyond `f64` (more than ~1e308 times the output's variation).
///
/// Each norm is taken of its deviations divided by their largest magnitude, and the
/// two scales are divided apart, so that subnormal outputs (whose squares underflow
/// to zero) are scored like any others.
pub fn fit_percent(y: &[f64], yhat: &[f64]) -> Option<f64> {
    if y.len() != yhat.len() || y.is_empty() {
        return None;
    }
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let (num_scale, num) = scaled_norm(y.iter().zip(yhat).map(|(a, b)| a - b));
    let (den_scale, den) = scaled_norm(y.iter().map(|a| a - mean));
    if !(den_scale > 0.0 && den > 0.0) {
        return None;
    }
    let ratio = (num_scale / den_scale) * (num / den);
    let fit = 100.0 * (1.0 - ratio);
    fit.is_finite().then_some(fit)
}

/// `(s, r)` with `s = max |x|` and `r = |x / s|_2`, so that `|x|_2 = s r` without
/// underflow or overflow in the squares; `(0, 0)` for zeros.
fn scaled_norm(x: impl Iterator<Item = f64> + Clone) -> (f64, f64) {
    let s = x.clone().fold(0.0f64, |m, v| m.max(v.abs()));
    if s == 0.0 || !s.is_finite() {
        return (s, if s == 0.0 { 0.0 } else { 1.0 });
    }
    (s, x.map(|v| (v / s).powi(2)).sum::<f64>().sqrt())
}

/// Root-mean-square of `y - yhat`, in the output's unit (0 for empty slices).
pub fn rms_error(y: &[f64], yhat: &[f64]) -> f64 {
    let n = y.len().min(yhat.len());
    if n == 0 {
        return 0.0;
    }
    let (s, r) = scaled_norm(y.iter().zip(yhat).map(|(a, b)| a - b));
    s * (r / (n as f64).sqrt())
}

/// How a simulation is scored against a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(default)]
pub struct CompareOptions {
    /// How the simulation is started.
    pub initial_state: InitialState,
    /// Samples at the start of the record left out of the score (and of the
    /// initial-state estimate); the simulation still runs over them.
    pub skip: usize,
}

/// A simulation compared with a record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    /// Fit % (thesis Eq 3.13) over the scored samples.
    pub fit_percent: f64,
    /// RMS of `y - yhat` over the scored samples, in the output's unit.
    pub rms_error: f64,
    /// How the simulation was started.
    pub initial_state: InitialState,
    /// Samples left out of the score at the start.
    pub skip: usize,
    /// Simulated output (every sample, the skipped ones too).
    pub yhat: Vec<f64>,
}

/// The mean of `y`, or the error when `y` is constant.
fn check_y(y: &[f64]) -> Result<f64> {
    let mean = y.iter().sum::<f64>() / y.len().max(1) as f64;
    if y.iter().all(|v| (v - mean).abs() == 0.0) {
        return Err(SysidError::BadOption {
            name: "output record",
            reason: "is constant: fit % is undefined".into(),
        });
    }
    Ok(mean)
}

/// The error when a simulation has no fit %.
fn no_fit() -> SysidError {
    SysidError::BadOption {
        name: "output record",
        reason: "varies too little for fit %: the simulation's error is more than 1e308 \
                 times the output's variation (are the output's units those of the model?)"
            .into(),
    }
}

/// The fit % of `yhat`, or the error that says why there is none.
fn fit_or_err(y: &[f64], yhat: &[f64]) -> Result<f64> {
    check_y(y)?;
    fit_percent(y, yhat).ok_or_else(no_fit)
}

/// Simulate `m` on the record's input and compare with its output (MATLAB
/// `compare(data, m)` with `Inf` horizon).
pub fn compare(m: &PolyModel, data: &IoData, init: InitialState) -> Result<Comparison> {
    compare_slices(
        m,
        data.u(),
        data.y(),
        &CompareOptions {
            initial_state: init,
            skip: 0,
        },
    )
}

/// [`compare`] with the samples to leave out of the score.
pub fn compare_with(m: &PolyModel, data: &IoData, opts: &CompareOptions) -> Result<Comparison> {
    compare_slices(m, data.u(), data.y(), opts)
}

/// [`compare_with`] on bare slices.
pub(crate) fn compare_slices(
    m: &PolyModel,
    u: &[f64],
    y: &[f64],
    opts: &CompareOptions,
) -> Result<Comparison> {
    check_io(u, y, 2, "a comparison")?;
    let skip = opts.skip;
    if skip + 2 > y.len() {
        return Err(SysidError::TooShort {
            what: format!("a comparison that leaves out the first {skip} samples"),
            needed: skip + 2,
            got: y.len(),
        });
    }
    let mean = check_y(&y[skip..])?;
    let mut yhat = m.simulate(u);
    if opts.initial_state == InitialState::Estimate {
        add_free_response(m, y, &mut yhat, skip);
    }
    // fit_percent and rms_error of the scored samples, in two passes (same numbers).
    let s = score::score(&y[skip..], &yhat[skip..], mean);
    Ok(Comparison {
        fit_percent: s.fit_percent.ok_or_else(no_fit)?,
        rms_error: s.rms_error,
        initial_state: opts.initial_state,
        skip,
        yhat,
    })
}

/// Add to `yhat` the free response of `B/(A F)` whose weights best fit `y - yhat` over
/// the samples from `skip` on (least squares).
///
/// The free response of order `n` is spanned by the `n` sequences `q^-i / (A F)
/// delta`, `i < n`: one impulse response `h` of `1/(A F)` delayed by `0..n` samples,
/// each over the whole record (a basis cut short where the response has not died out
/// would fit the record's end with a truncated mode). Where `h` has decayed below
/// 1e-20 of its peak the basis is zero to working precision and those rows cannot
/// move the weights, so the least squares runs over the rows before that (for the
/// thesis's modes ~10^4 of 2^19), and `h` is never carried into subnormal numbers,
/// whose arithmetic is a hundred times slower.
fn add_free_response(m: &PolyModel, y: &[f64], yhat: &mut [f64], skip: usize) {
    let af = m.af();
    let n = (af.len() - 1).max(m.b_q().len().saturating_sub(1));
    let len = y.len();
    if n == 0 || len - skip <= 2 * n {
        return;
    }
    let h = decaying_impulse_response(&af, len);
    // Column i is h delayed by i, nonzero up to sample h.len() - 1 + i.
    let rows = (h.len() + n - 1).min(len);
    if rows <= skip + n {
        return;
    }
    let mut padded = vec![0.0; n + rows];
    padded[n..n + h.len()].copy_from_slice(&h);
    let col = |i: usize| &padded[n - i..n - i + rows];
    let resid: Vec<f64> = y[skip..rows]
        .iter()
        .zip(&yhat[skip..rows])
        .map(|(a, b)| a - b)
        .collect();
    let mut cols: Vec<&[f64]> = (0..n).map(|i| &col(i)[skip..]).collect();
    cols.push(&resid);
    let mut acc = QrAccumulator::new(n + 1);
    acc.push_columns(&cols);
    if let Ok(sol) = acc.finish().solve_last() {
        for (i, w) in sol.theta.iter().enumerate() {
            for (yh, bv) in yhat[..rows].iter_mut().zip(col(i)) {
                *yh += w * bv;
            }
        }
    }
}

/// Impulse response of `1 / den` (`den[0] != 0`), at most `max_len` samples, stopped
/// once the last `len(den) - 1` values (the recursion's whole state) are all below
/// 1e-20 of the peak: from there on it stays negligible for a stable `den`. An unstable
/// or undecayed one runs to `max_len`.
fn decaying_impulse_response(den: &[f64], max_len: usize) -> Vec<f64> {
    let a0 = den[0];
    let a: Vec<f64> = den[1..].iter().map(|v| v / a0).collect();
    let n = a.len();
    let mut h: Vec<f64> = Vec::with_capacity(max_len.min(1 << 16));
    let mut peak = 0.0f64;
    let mut quiet = 0usize;
    for t in 0..max_len {
        let mut v = if t == 0 { 1.0 / a0 } else { 0.0 };
        for (k, ak) in a.iter().enumerate() {
            if t > k {
                v -= ak * h[t - 1 - k];
            }
        }
        peak = peak.max(v.abs());
        h.push(v);
        if v.abs() < 1e-20 * peak {
            quiet += 1;
            if quiet >= n.max(1) {
                break;
            }
        } else {
            quiet = 0;
        }
    }
    h
}

/// k-step-ahead predictions of the record's output (`k >= 1`) from zero initial
/// conditions.
pub fn predict(m: &PolyModel, data: &IoData, k: usize) -> Result<Vec<f64>> {
    predict_slices(m, data.u(), data.y(), k)
}

fn predict_slices(m: &PolyModel, u: &[f64], y: &[f64], k: usize) -> Result<Vec<f64>> {
    check_io(u, y, 1, "a prediction")?;
    if k == 0 {
        return Err(SysidError::BadOption {
            name: "prediction horizon",
            reason: "k must be at least 1 sample".into(),
        });
    }
    let e = m.residuals(u, y);
    let mut imp = vec![0.0; k];
    imp[0] = 1.0;
    let hk = filter(&m.c, &conv(&m.a, &m.d), &imp);
    let he = filter(&hk, &[1.0], &e);
    Ok(y.iter().zip(&he).map(|(a, b)| a - b).collect())
}

/// Fit % of the k-step predictor.
pub fn prediction_fit(m: &PolyModel, data: &IoData, k: usize) -> Result<f64> {
    let p = predict(m, data, k)?;
    fit_or_err(data.y(), &p)
}

/// Residual whiteness and independence from the input.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ResidualTests {
    /// Autocorrelation of `e` at lags `1..=max_lag`, normalised by `r_ee(0)`.
    pub autocorrelation: Vec<f64>,
    /// Cross-correlation of `e` and `u` at lags `-max_lag..=max_lag` (index `max_lag`
    /// is lag 0), normalised by `sqrt(r_ee(0) r_uu(0))`; positive lag: `e(t)` against
    /// `u(t - lag)`.
    pub cross_correlation: Vec<f64>,
    /// 99 % confidence bound `2.58 / sqrt(N)`.
    pub bound_99: f64,
    /// Lags outside the bound in the autocorrelation.
    pub auto_outside: usize,
    /// Lags outside the bound in the cross-correlation.
    pub cross_outside: usize,
}

/// Residual tests with lags up to `max_lag` (MATLAB `resid`, default 25).
pub fn residual_tests(m: &PolyModel, data: &IoData, max_lag: usize) -> Result<ResidualTests> {
    let (u, y) = (data.u(), data.y());
    check_io(u, y, 2 * max_lag + 2, "residual tests")?;
    let e = m.residuals(u, y);
    let n = e.len();
    let corr = |a: &[f64], b: &[f64], lag: isize| -> f64 {
        // sum a(t) b(t - lag) / N
        let mut s = 0.0;
        if lag >= 0 {
            let l = lag as usize;
            for t in l..n {
                s += a[t] * b[t - l];
            }
        } else {
            let l = (-lag) as usize;
            for t in 0..n - l {
                s += a[t] * b[t + l];
            }
        }
        s / n as f64
    };
    let ree0 = corr(&e, &e, 0);
    let ruu0 = corr(u, u, 0);
    let auto: Vec<f64> = (1..=max_lag as isize)
        .map(|l| corr(&e, &e, l) / ree0.max(f64::MIN_POSITIVE))
        .collect();
    let norm = (ree0 * ruu0).sqrt().max(f64::MIN_POSITIVE);
    let cross: Vec<f64> = (-(max_lag as isize)..=max_lag as isize)
        .map(|l| corr(&e, u, l) / norm)
        .collect();
    let bound = 2.58 / (n as f64).sqrt();
    Ok(ResidualTests {
        auto_outside: auto.iter().filter(|v| v.abs() > bound).count(),
        cross_outside: cross.iter().filter(|v| v.abs() > bound).count(),
        autocorrelation: auto,
        cross_correlation: cross,
        bound_99: bound,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iddata::io;
    use crate::model::Structure;
    use crate::signals::white_noise;

    #[test]
    fn fit_of_perfect_and_mean_predictions() {
        let y = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(fit_percent(&y, &y), Some(100.0));
        assert_eq!(fit_percent(&y, &[2.5; 4]), Some(0.0));
        assert_eq!(fit_percent(&[1.0; 3], &[1.0; 3]), None);
    }

    #[test]
    fn estimated_initial_state_removes_a_free_response() {
        let m = PolyModel::new(Structure::Oe, &[], &[1.0], &[], &[], &[-1.9, 0.95], 1, 1.0);
        let u = white_noise(3000, 1.0, 9);
        let mut y = m.simulate(&u);
        // Add the free response of an initial condition.
        let mut d = vec![0.0; u.len()];
        d[0] = 30.0;
        let free = filter(&[1.0], &m.f, &d);
        for (a, b) in y.iter_mut().zip(&free) {
            *a += b;
        }
        let z = compare(&m, &io(&u, &y, 1.0), InitialState::Zero).unwrap();
        let e = compare(&m, &io(&u, &y, 1.0), InitialState::Estimate).unwrap();
        assert!(z.fit_percent < 95.0, "{}", z.fit_percent);
        assert!(e.fit_percent > 99.999, "{}", e.fit_percent);
    }

    #[test]
    fn truncated_initial_state_estimate_equals_the_full_least_squares() {
        // Lightly damped (|p| = 0.995, ~200 samples per e-fold) so the truncation
        // matters: the brute-force fit with full-length basis sequences must agree.
        let f = [-2.0 * 0.995 * 0.3f64.cos(), 0.995 * 0.995];
        let m = PolyModel::new(Structure::Oe, &[], &[0.5, 0.2], &[], &[], &f, 1, 1.0);
        let n = 20000;
        let u = white_noise(n, 1.0, 4);
        let mut y = m.simulate(&u);
        let noise = white_noise(n, 0.05, 5);
        let mut d = vec![0.0; n];
        d[0] = 7.0;
        d[1] = -3.0;
        let free = filter(&[1.0], &m.af(), &d);
        for ((a, b), e) in y.iter_mut().zip(&free).zip(&noise) {
            *a += b + e;
        }
        let fast = compare(&m, &io(&u, &y, 1.0), InitialState::Estimate).unwrap();
        // Brute force: every basis sequence over the whole record.
        let yhat0 = m.simulate(&u);
        let order = 2;
        let resid: Vec<f64> = y.iter().zip(&yhat0).map(|(a, b)| a - b).collect();
        let mut basis = Vec::new();
        for i in 0..order {
            let mut delta = vec![0.0; n];
            delta[i] = 1.0;
            basis.push(filter(&[1.0], &m.af(), &delta));
        }
        let mut cols: Vec<&[f64]> = basis.iter().map(|b| b.as_slice()).collect();
        cols.push(&resid);
        let mut acc = QrAccumulator::new(order + 1);
        acc.push_columns(&cols);
        let sol = acc.finish().solve_last().unwrap();
        let mut yhat = yhat0.clone();
        for (b, w) in basis.iter().zip(&sol.theta) {
            for (yh, bv) in yhat.iter_mut().zip(b) {
                *yh += w * bv;
            }
        }
        let slow = fit_percent(&y, &yhat).unwrap();
        assert!(
            (fast.fit_percent - slow).abs() < 1e-9,
            "{} vs {slow}",
            fast.fit_percent
        );
        for (a, b) in fast.yhat.iter().zip(&yhat) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    #[test]
    fn one_step_prediction_of_true_model_leaves_the_noise() {
        let m = PolyModel::new(Structure::Bj, &[], &[0.5], &[0.5], &[-0.8], &[-0.6], 1, 1.0);
        let u = white_noise(4000, 1.0, 1);
        let e = white_noise(4000, 0.1, 2);
        let y = m.simulate_with_noise(&u, &e);
        let p1 = predict(&m, &io(&u, &y, 1.0), 1).unwrap();
        for t in 0..y.len() {
            assert!((y[t] - p1[t] - e[t]).abs() < 1e-10);
        }
        let r = residual_tests(&m, &io(&u, &y, 1.0), 25).unwrap();
        assert!(r.auto_outside <= 2 && r.cross_outside <= 2, "{r:?}");
        // Longer horizons predict worse.
        let f1 = prediction_fit(&m, &io(&u, &y, 1.0), 1).unwrap();
        let f5 = prediction_fit(&m, &io(&u, &y, 1.0), 5).unwrap();
        assert!(f1 > f5);
    }
}
