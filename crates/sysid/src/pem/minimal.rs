//! Whether a fitted `B/F` needs all its poles: a pole-zero pair that cancels.
//!
//! A model of higher order than the system (the ARX scan's AIC order 6 for the
//! thesis's 4th-order actuator) fits the extra order with a pole and a zero that
//! (nearly) cancel. The prediction-error cost is then flat along the pair: the
//! parameters are not identifiable, and the minimisation's cost-decrease test stops
//! wherever a step first gains too little, so the printed fit depends on the path
//! the iterations took. Such a model is not minimal, and its lower-order form is as
//! good.
//!
//! The test: a pole and a zero of `B/F` closer than [`CANCEL_TOL_Z`] in the z-plane
//! (both real, or both complex with their conjugates) are removed from `B` and `F`,
//! nothing else changed, and the simulation fit % (thesis Eq 3.13) on the estimation
//! record drops by less than `tol_points` points: within the procedure's tie
//! ([`crate::procedure::rules::FIT_TIE_POINTS`]), which already prefers the fewer
//! parameters. The reduced model is not re-fitted, so the test is conservative: the
//! lower-order fit does at least as well as the reduced model.
//!
//! The fit, not the size of the output's change, decides: on a noisy record a pair
//! can move the simulated output by 0.1 % of its variation while the fit, whose error
//! is mostly the noise, moves by 1e-5 points (the thesis's OE [6 6 1] on the shipped
//! records).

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

/// The nearest pole-zero pair of `m`'s `B/F` whose removal costs the simulation fit on
/// the record `(u, y)` less than `tol_points` points; `None` when there is none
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
        if fit_drop_points < tol_points {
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
    let mut full = Df2t::new(&m.b, &m.f);
    let mut reduced = Df2t::new(b, f);
    let (mut ef, mut er) = (0.0, 0.0);
    // Delays beyond the first sample are the same for both: the input is shifted.
    let d = m.nk.saturating_sub(1).min(u.len());
    for &yt in &y[..d] {
        ef += yt * yt;
        er += yt * yt;
    }
    for (&x, &yt) in u.iter().zip(&y[d..]) {
        let (a, b) = (yt - full.step(x), yt - reduced.step(x));
        ef += a * a;
        er += b * b;
    }
    (ef.sqrt(), er.sqrt())
}

/// The filter `q^-1 B(q) / F(q)` in direct form II transposed (`b = [b1, ..]`,
/// `f = [1, f1, ..]`), one sample at a time.
struct Df2t {
    b: Vec<f64>,
    a: Vec<f64>,
    s: Vec<f64>,
}

impl Df2t {
    fn new(b: &[f64], f: &[f64]) -> Df2t {
        // B(q) = b1 q^-1 + .. (one sample's delay, the rest of nk is common): pad to
        // the length of F with a leading zero.
        let n = f.len().max(b.len() + 1);
        let mut bb = vec![0.0; n];
        bb[1..=b.len()].copy_from_slice(b);
        let mut aa = vec![0.0; n];
        aa[..f.len()].copy_from_slice(f);
        Df2t {
            b: bb,
            a: aa,
            s: vec![0.0; n],
        }
    }

    #[inline]
    fn step(&mut self, x: f64) -> f64 {
        let n = self.b.len();
        let y = self.b[0] * x + self.s[0];
        for i in 1..n {
            let next = if i + 1 < n { self.s[i] } else { 0.0 };
            self.s[i - 1] = self.b[i] * x - self.a[i] * y + next;
        }
        y
    }
}

#[cfg(test)]
mod tests;
