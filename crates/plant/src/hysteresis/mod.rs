//! Rate-independent hysteresis and creep at the input of the linear dynamics.
//!
//! A piezoelectric actuator driven open loop over its range shows hysteresis of 10-20 %
//! of the stroke and a slow creep after each step; the thesis models only the linear
//! dynamics (chapter 3). piezoctl puts both nonlinearities in front of the identified
//! linear model, as a Hammerstein chain:
//!
//! ```text
//!  v (V) --> [ Prandtl-Ishlinskii + output polynomial ] --+--> w (V, effective) --> G (linear dynamics) --> y
//!        \-> [ creep: sum of first-order lags ] ----------/
//! ```
//!
//! - [`PrandtlIshlinskii`]: weighted play (backlash) operators `F_r`,
//!   `w = sum_i a_i F_{r_i}[v]`, thresholds `0 = r_0 < r_1 < ...`, weights `a_i >= 0`
//!   with `a_0 > 0`. Its inverse is again a Prandtl-Ishlinskii model, in closed form
//!   ([`PrandtlIshlinskii::inverse`]; docs/hysteresis.md gives the derivation).
//! - [`Hysteresis`]: the generalised model for asymmetric loops, a memoryless
//!   polynomial `p(v) = sum_k p_k v^k` (degree at most 3) added to the play sum, plus an
//!   offset and optional [`Creep`]. It is invertible when `a_0 + p'(v) > 0` over the
//!   operating range ([`Hysteresis::check_invertible`]): then `w` is a strictly
//!   increasing function of the present `v` for any memory of the plays, and the inverse
//!   ([`Inverse`]) solves that scalar equation each sample to machine precision.
//! - [`loop_width`]: the width of the major loop over an input range, the figure
//!   "hysteresis in % of range" is read from.
//!
//! Everything runs at one sampling period: the plays are rate independent, the creep
//! lags are discretised exactly (ZOH). The creep term at sample `k` depends on the input
//! up to `k - 1`, so the chain stays causal and its inverse exact.

mod creep;
mod inverse;
mod pi;

#[cfg(test)]
mod tests;

pub use creep::Creep;
pub use inverse::Inverse;
pub use pi::{PrandtlIshlinskii, play};

use crate::error::{PlantError, Result};

/// Highest degree of the memoryless output polynomial of [`Hysteresis`].
pub const MAX_POLY_DEGREE: usize = 3;
/// Most play operators a model may have (identification uses 8 to 20).
pub const MAX_PLAYS: usize = 200;

/// Generalised Prandtl-Ishlinskii hysteresis with creep:
/// `w = offset + p(v) + sum_i a_i F_{r_i}[v] + creep[v]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hysteresis {
    /// The play operators and their weights.
    pub pi: PrandtlIshlinskii,
    /// `p_1, p_2, p_3`: coefficients of `v, v^2, v^3` (empty: the classical model).
    pub poly: Vec<f64>,
    /// Constant added to the output (V).
    pub offset: f64,
    /// Creep lags, if any.
    pub creep: Option<Creep>,
}

/// Memory of a [`Hysteresis`] model: the play outputs and the creep lag states.
#[derive(Debug, Clone, PartialEq)]
pub struct HysteresisState {
    /// Output of each play operator.
    pub plays: Vec<f64>,
    /// State of each creep lag.
    pub lags: Vec<f64>,
}

impl Hysteresis {
    /// A classical Prandtl-Ishlinskii model with no polynomial, offset or creep.
    pub fn classical(pi: PrandtlIshlinskii) -> Hysteresis {
        Hysteresis {
            pi,
            poly: Vec::new(),
            offset: 0.0,
            creep: None,
        }
    }

    /// Check the parameters: finite, polynomial degree at most [`MAX_POLY_DEGREE`].
    pub fn validate(&self) -> Result<()> {
        if self.poly.len() > MAX_POLY_DEGREE {
            return Err(PlantError::Dimension(format!(
                "hysteresis polynomial of degree {} (at most {MAX_POLY_DEGREE})",
                self.poly.len()
            )));
        }
        if let Some(i) = self.poly.iter().position(|p| !p.is_finite()) {
            return Err(PlantError::NonFinite(format!(
                "hysteresis polynomial coefficient p{}",
                i + 1
            )));
        }
        if !self.offset.is_finite() {
            return Err(PlantError::NonFinite("hysteresis offset".into()));
        }
        Ok(())
    }

    /// The state at rest at `v = 0`: every play output 0, every creep lag 0.
    pub fn rest(&self) -> HysteresisState {
        HysteresisState {
            plays: vec![0.0; self.pi.len()],
            lags: vec![0.0; self.creep.as_ref().map_or(0, Creep::len)],
        }
    }

    /// `p(v)`.
    pub fn poly_at(&self, v: f64) -> f64 {
        self.poly.iter().rev().fold(0.0, |acc, p| (acc + p) * v)
    }

    /// `p'(v)`.
    pub fn poly_slope(&self, v: f64) -> f64 {
        let mut s = 0.0;
        let mut vk = 1.0;
        for (k, p) in self.poly.iter().enumerate() {
            s += (k + 1) as f64 * p * vk;
            vk *= v;
        }
        s
    }

    /// The smallest slope `a_0 + p'(v)` of the output against the present input over
    /// `[lo, hi]` (exact: `p'` is at most quadratic).
    pub fn min_slope(&self, lo: f64, hi: f64) -> f64 {
        let mut candidates = vec![lo, hi];
        // p'(v) = p1 + 2 p2 v + 3 p3 v^2 has its extremum at v = -p2 / (3 p3).
        if self.poly.len() == 3 && self.poly[2] != 0.0 {
            let v = -self.poly[1] / (3.0 * self.poly[2]);
            if v > lo && v < hi {
                candidates.push(v);
            }
        }
        let a0 = self.pi.weights()[0];
        candidates
            .into_iter()
            .map(|v| a0 + self.poly_slope(v))
            .fold(f64::INFINITY, f64::min)
    }

    /// Refuse a model whose output is not strictly increasing in the present input over
    /// `[lo, hi]` (V): it has no inverse there.
    /// The play weights must be non-negative (each play's output then never falls as
    /// the input rises, whatever the memory).
    pub fn check_invertible(&self, lo: f64, hi: f64) -> Result<()> {
        self.validate()?;
        if let Some(i) = self.pi.weights().iter().position(|a| *a < 0.0) {
            return Err(PlantError::Numerical(format!(
                "play weight a{i} = {:.4e} is negative: the generalised model needs non-negative weights to be invertible",
                self.pi.weights()[i]
            )));
        }
        let s = self.min_slope(lo, hi);
        if !(s > 0.0) {
            return Err(PlantError::Numerical(format!(
                "the hysteresis model is not invertible over {lo} .. {hi} V: its slope a0 + p'(v) falls to {s:.4e}"
            )));
        }
        Ok(())
    }

    /// One sample: the output for input `v`, the memory updated.
    pub fn step(&self, st: &mut HysteresisState, v: f64) -> f64 {
        let creep = self.creep.as_ref().map_or(0.0, |c| c.output(&st.lags));
        let w = self.offset + self.poly_at(v) + self.pi.step(&mut st.plays, v) + creep;
        if let Some(c) = &self.creep {
            c.advance(&mut st.lags, v);
        }
        w
    }

    /// The model with its output multiplied by `c > 0` (every weight, polynomial
    /// coefficient, the offset and the creep gains): a model of the position in um
    /// divided by a linear part's DC gain (um per effective volt) becomes a model of the
    /// effective voltage. Its inverse is the inverse of `c` times the model.
    pub fn scaled(&self, c: f64) -> Result<Hysteresis> {
        if !(c > 0.0 && c.is_finite()) {
            return Err(PlantError::Numerical(format!(
                "a hysteresis model can only be scaled by a positive, finite factor (got {c})"
            )));
        }
        let weights = self.pi.weights().iter().map(|a| a * c).collect();
        let creep = match &self.creep {
            Some(k) => Some(Creep::new(
                k.taus_s().to_vec(),
                k.gains().iter().map(|g| g * c).collect(),
                k.ts_s(),
            )?),
            None => None,
        };
        Ok(Hysteresis {
            pi: PrandtlIshlinskii::new(self.pi.thresholds().to_vec(), weights)?,
            poly: self.poly.iter().map(|p| p * c).collect(),
            offset: self.offset * c,
            creep,
        })
    }

    /// The output for a whole input sequence, from rest.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut st = self.rest();
        v.iter().map(|&x| self.step(&mut st, x)).collect()
    }

    /// The inverse: for a desired output sequence, the input that produces it.
    pub fn inverse(&self, lo: f64, hi: f64) -> Result<Inverse<'_>> {
        Inverse::new(self, lo, hi)
    }
}

/// Width of the major hysteresis loop of the rate-independent part (plays, polynomial,
/// offset; no creep) between inputs `lo` and `hi` (V), and the output span over it:
/// `(max_v (descending(v) - ascending(v)), output span)`, both in the output's unit.
///
/// The input goes from rest to `hi`, down to `lo` and up to `hi` again; the
/// descending branch is the second leg, the ascending the third; both are sampled at
/// `points` inputs (at least 16).
pub fn loop_width(h: &Hysteresis, lo: f64, hi: f64, points: usize) -> (f64, f64) {
    let rate_independent = Hysteresis {
        creep: None,
        ..h.clone()
    };
    let n = points.max(16);
    let mut st = rate_independent.rest();
    let leg = |a: f64, b: f64| (0..=n).map(move |i| a + (b - a) * i as f64 / n as f64);
    for v in leg(0.0, hi) {
        rate_independent.step(&mut st, v);
    }
    let down: Vec<f64> = leg(hi, lo)
        .map(|v| rate_independent.step(&mut st, v))
        .collect();
    let up: Vec<f64> = leg(lo, hi)
        .map(|v| rate_independent.step(&mut st, v))
        .collect();
    // down[i] is at v = hi - i dv, up[n - i] at the same v.
    let width = (0..=n).map(|i| down[i] - up[n - i]).fold(0.0, f64::max);
    let (mn, mx) = down
        .iter()
        .chain(&up)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    (width, mx - mn)
}
