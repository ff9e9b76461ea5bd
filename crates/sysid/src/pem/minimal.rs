//! Whether a fitted `B/F` needs all its poles: a pole-zero pair that cancels.
//!
//! A model of higher order than the system (the ARX scan's AIC order 6 for the
//! thesis's 4th-order actuator) fits the extra order with a pole and a zero that
//! (nearly) cancel. The prediction-error cost is then flat along the pair: the
//! parameters are not identifiable, and the minimisation's cost-decrease test stops
//! wherever a step first gains too little, so the printed fit depends on the path
//! the iterations took. Such a model is not minimal, and its lower-order form is as
//! good. This is the thesis's step 3 of the procedure (3.2.2: "if the model order
//! seems unnecessarily high, look for pole-zero cancellations"), applied to the OE and
//! BJ fits themselves: the ARX model of the scan spends its extra order on the noise
//! (`1/A`) and shows no cancellation there.
//!
//! The test: a pole and a zero of `B/F` closer than [`CANCEL_TOL_Z`] in the z-plane
//! (both real, or both complex with their conjugates) are removed from `B` and `F`,
//! nothing else changed, and the simulation fit % (thesis Eq 3.13) on the estimation
//! record moves by less than `tol_points` points either way: within the procedure's tie
//! ([`crate::procedure::rules::FIT_TIE_POINTS`]), which already prefers the fewer
//! parameters. The reduced model is not re-fitted, so the test is conservative: a
//! lower-order fit that reaches its minimum does at least as well. Either way: a pair
//! whose removal raises the fit by more than that does not cancel, it harms (a poor
//! start's, which the minimisation is there to move).
//!
//! The fit, not the size of the output's change, decides: on a noisy record the error
//! is mostly the noise, and a change of the output that is not along it moves the fit
//! at second order. On the shipped records the pair of OE [6 6 1] moves the simulated
//! output by more than 0.01 % of its variation, and the fit by 5e-4 points.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::model::{PolyModel, Structure};

/// Pole-zero pairs closer than this in the z-plane are tested (the ARX scan's
/// cancellation tolerance, [`crate::arx::ArxProcedure::cancel_tol_z`]).
pub const CANCEL_TOL_Z: f64 = 0.01;

/// A pole-zero pair of `B/F` whose removal the output does not notice.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CancellingPair {
    /// The pole (z-plane; the upper one of a complex pair).
    pub pole: Complex64,
    /// The zero (z-plane).
    pub zero: Complex64,
    /// Their distance in the z-plane.
    pub distance: f64,
    /// The pole's natural frequency `|ln p| / (2 pi Ts)`, Hz (as the report's poles).
    pub frequency_hz: f64,
    /// How many points the simulation fit % (thesis Eq 3.13) on the estimation record
    /// drops without the pair: `100 (|y - B'/F' u| - |y - B/F u|) / |y - mean(y)|`,
    /// `B'/F'` the model without it (negative when the fit rises).
    pub fit_drop_points: f64,
}

/// The nearest pole-zero pair of `m`'s `B/F` whose removal moves the simulation fit on
/// the record `(u, y)` by less than `tol_points` points; `None` when there is none
/// (or `m` is not OE or BJ, whose `B/F` is the whole input path).
pub fn cancelling_pair(
    m: &PolyModel,
    u: &[f64],
    y: &[f64],
    tol_points: f64,
) -> Option<CancellingPair> {
    if !matches!(m.structure, Structure::Oe | Structure::Bj) || u.len() != y.len() {
        return None;
    }
    let pairs = crate::arx::cancellations(m, CANCEL_TOL_Z).ok()?;
    if pairs.is_empty() {
        return None;
    }
    let n = y.len() as f64;
    let mean = y.iter().sum::<f64>() / n;
    let spread = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>().sqrt();
    if !(spread > 0.0) {
        return None;
    }
    for p in pairs {
        // A complex pair is tested once, at its upper pole (the deflation takes the
        // conjugates with it).
        let real = p.pole.im == 0.0;
        if real != (p.zero.im == 0.0) || p.pole.im < 0.0 {
            continue;
        }
        let (Some(b), Some(f)) = (deflate(&m.b, p.zero), deflate(&m.f, p.pole)) else {
            continue;
        };
        let (full, reduced) = errors(m, &b, &f, u, y);
        let fit_drop_points = 100.0 * (reduced - full) / spread;
        if fit_drop_points.abs() < tol_points {
            let upper = |z: Complex64| if z.im < 0.0 { z.conj() } else { z };
            let pole = upper(p.pole);
            return Some(CancellingPair {
                pole,
                zero: upper(p.zero),
                distance: p.distance,
                frequency_hz: pole.ln().norm() / (2.0 * std::f64::consts::PI * m.ts_s),
                fit_drop_points,
            });
        }
    }
    None
}

/// `p` (descending powers of `z`) divided by `z - r` for a real root, or by
/// `(z - r)(z - conj r)` for a complex one; the remainder (the root's rounding) is
/// dropped. `None` when `p` is too short to lose the factor.
fn deflate(p: &[f64], r: Complex64) -> Option<Vec<f64>> {
    let (c1, c2) = if r.im == 0.0 {
        (-r.re, 0.0)
    } else {
        (-2.0 * r.re, r.norm_sqr())
    };
    let k = if r.im == 0.0 { 1 } else { 2 };
    if p.len() <= k {
        return None;
    }
    let mut q = vec![0.0; p.len() - k];
    for i in 0..q.len() {
        let back1 = if i >= 1 { q[i - 1] } else { 0.0 };
        let back2 = if i >= 2 { q[i - 2] } else { 0.0 };
        q[i] = p[i] - c1 * back1 - c2 * back2;
    }
    Some(q)
}

/// The simulation errors `|y - B/F u|` and `|y - B'/F' u|` (2-norms), both filters
/// run from rest in one pass without storing either output (a long record's copy is
/// not needed).
fn errors(m: &PolyModel, b: &[f64], f: &[f64], u: &[f64], y: &[f64]) -> (f64, f64) {
    // Delays beyond the first sample are the same for both: the input is shifted.
    let d = m.nk.saturating_sub(1).min(u.len());
    let head: f64 = y[..d].iter().map(|v| v * v).sum();
    let full = coefficients(&m.b, &m.f);
    let reduced = coefficients(b, f);
    let (u, y) = (&u[..u.len() - d], &y[d..]);
    let (ef, er) = match full.0.len() {
        n if n <= 8 => run::<8>(&full, &reduced, u, y),
        n if n <= 16 => run::<16>(&full, &reduced, u, y),
        _ => run_dyn(&full, &reduced, u, y),
    };
    ((head + ef).sqrt(), (head + er).sqrt())
}

/// `q^-1 B(q) / F(q)` (`b = [b1, ..]`, `f = [1, f1, ..]`) as the numerator and
/// denominator of one length, in powers of `q^-1` from 0.
fn coefficients(b: &[f64], f: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let n = f.len().max(b.len() + 1);
    let mut num = vec![0.0; n];
    num[1..=b.len()].copy_from_slice(b);
    let mut den = vec![0.0; n];
    den[..f.len()].copy_from_slice(f);
    (num, den)
}

/// The two filters (the reduced one no longer than the full one) in direct form II
/// transposed with `M - 1` states each, padded with zeros: the sums of squares of
/// `y - output`.
fn run<const M: usize>(
    full: &(Vec<f64>, Vec<f64>),
    reduced: &(Vec<f64>, Vec<f64>),
    u: &[f64],
    y: &[f64],
) -> (f64, f64) {
    let pad = |v: &[f64]| {
        let mut a = [0.0; M];
        a[..v.len()].copy_from_slice(v);
        a
    };
    let (b1, a1, b2, a2) = (pad(&full.0), pad(&full.1), pad(&reduced.0), pad(&reduced.1));
    let (mut s1, mut s2) = ([0.0; M], [0.0; M]);
    let (mut e1, mut e2) = (0.0, 0.0);
    for (&x, &yt) in u.iter().zip(y) {
        let o1 = b1[0] * x + s1[0];
        let o2 = b2[0] * x + s2[0];
        for k in 1..M {
            let next1 = if k + 1 < M { s1[k] } else { 0.0 };
            let next2 = if k + 1 < M { s2[k] } else { 0.0 };
            s1[k - 1] = b1[k] * x - a1[k] * o1 + next1;
            s2[k - 1] = b2[k] * x - a2[k] * o2 + next2;
        }
        e1 += (yt - o1) * (yt - o1);
        e2 += (yt - o2) * (yt - o2);
    }
    (e1, e2)
}

/// [`run`] for filters of any length (state vectors on the heap).
fn run_dyn(
    full: &(Vec<f64>, Vec<f64>),
    reduced: &(Vec<f64>, Vec<f64>),
    u: &[f64],
    y: &[f64],
) -> (f64, f64) {
    let m = full.0.len();
    let pad = |v: &[f64]| {
        let mut a = vec![0.0; m];
        a[..v.len()].copy_from_slice(v);
        a
    };
    let filters = [
        (pad(&full.0), pad(&full.1)),
        (pad(&reduced.0), pad(&reduced.1)),
    ];
    let mut sums = [0.0; 2];
    for ((b, a), sum) in filters.iter().zip(&mut sums) {
        let mut s = vec![0.0; m];
        for (&x, &yt) in u.iter().zip(y) {
            let o = b[0] * x + s[0];
            for k in 1..m {
                let next = if k + 1 < m { s[k] } else { 0.0 };
                s[k - 1] = b[k] * x - a[k] * o + next;
            }
            *sum += (yt - o) * (yt - o);
        }
    }
    (sums[0], sums[1])
}

#[cfg(test)]
mod tests;
