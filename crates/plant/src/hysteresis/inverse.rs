//! The inverse of a generalised hysteresis model, one sample at a time.

use crate::error::Result;

use super::{Hysteresis, HysteresisState, pi::play};

/// The input that makes a [`Hysteresis`] model produce a desired output, sample by
/// sample, within the input limits `[lo, hi]`.
///
/// The model's output is `f(v) = offset + p(v) + sum_i a_i clamp(z_i, v - r_i, v + r_i)
/// + creep(x)` for the present input `v` and memory `(z, x)`; with `a_i >= 0` and
/// `a_0 + p'(v) > 0` on `[lo, hi]` ([`Hysteresis::check_invertible`]) it is strictly
/// increasing there, so `f(v) = w` has one root, found by Newton steps kept inside a
/// shrinking bracket (bisection when a step leaves it). The model's memory is then
/// advanced with the root, so the inverse tracks the model exactly. A desired output
/// beyond `f(lo) .. f(hi)` gives the limit and counts as saturated.
#[derive(Debug, Clone)]
pub struct Inverse<'a> {
    model: &'a Hysteresis,
    state: HysteresisState,
    lo: f64,
    hi: f64,
    last: f64,
    saturated: usize,
}

impl<'a> Inverse<'a> {
    /// The inverse of `model` over inputs `[lo, hi]`, from rest.
    pub fn new(model: &'a Hysteresis, lo: f64, hi: f64) -> Result<Inverse<'a>> {
        model.check_invertible(lo, hi)?;
        Ok(Inverse {
            model,
            state: model.rest(),
            lo,
            hi,
            last: 0.0_f64.clamp(lo, hi),
            saturated: 0,
        })
    }

    /// Samples so far whose desired output was out of reach within the limits.
    pub fn saturated(&self) -> usize {
        self.saturated
    }

    /// The input for desired output `w`; the model's memory advances with it.
    pub fn step(&mut self, w: f64) -> f64 {
        let m = self.model;
        let creep = m.creep.as_ref().map_or(0.0, |c| c.output(&self.state.lags));
        let z = &self.state.plays;
        let (r, a) = (m.pi.thresholds(), m.pi.weights());
        let f = |v: f64| -> (f64, f64) {
            let mut y = m.offset + m.poly_at(v) + creep;
            let mut slope = m.poly_slope(v);
            for i in 0..z.len() {
                let out = play(r[i], z[i], v);
                y += a[i] * out;
                if out != z[i] {
                    slope += a[i];
                }
            }
            (y - w, slope)
        };
        let (flo, _) = f(self.lo);
        let (fhi, _) = f(self.hi);
        let scale = w.abs().max(flo.abs()).max(1.0);
        let v = if flo >= 0.0 {
            if flo > 1e-12 * scale {
                self.saturated += 1;
            }
            self.lo
        } else if fhi <= 0.0 {
            if fhi < -1e-12 * scale {
                self.saturated += 1;
            }
            self.hi
        } else {
            solve(&f, self.lo, self.hi, self.last.clamp(self.lo, self.hi))
        };
        self.last = v;
        m.step(&mut self.state, v);
        v
    }

    /// The inputs for a whole desired output sequence.
    pub fn apply(&mut self, w: &[f64]) -> Vec<f64> {
        w.iter().map(|&x| self.step(x)).collect()
    }
}

/// The root of increasing `f` in `(lo, hi)` with `f(lo) < 0 < f(hi)`, from guess `v0`.
fn solve(f: &impl Fn(f64) -> (f64, f64), mut lo: f64, mut hi: f64, v0: f64) -> f64 {
    let mut v = v0;
    for _ in 0..200 {
        let (y, slope) = f(v);
        if y == 0.0 {
            return v;
        }
        if y < 0.0 {
            lo = v;
        } else {
            hi = v;
        }
        let newton = v - y / slope;
        let next = if slope > 0.0 && newton > lo && newton < hi {
            newton
        } else {
            0.5 * (lo + hi)
        };
        if next == v || hi - lo <= f64::EPSILON * (lo.abs().max(hi.abs()).max(1.0)) {
            return next;
        }
        v = next;
    }
    v
}
