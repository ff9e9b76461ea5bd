//! The Prandtl-Ishlinskii model: a weighted sum of play operators, and its closed-form
//! inverse.

use crate::error::{PlantError, Result};

use super::MAX_PLAYS;

/// One step of the play (backlash) operator of threshold `r`: the output follows the
/// input at a distance of at most `r`, `max(v - r, min(v + r, z))` from previous
/// output `z`.
#[inline]
pub fn play(r: f64, z: f64, v: f64) -> f64 {
    (v - r).max((v + r).min(z))
}

/// `w = sum_i a_i F_{r_i}[v]`, thresholds `0 = r_0 < r_1 < ... < r_n` and every partial
/// sum `a_0 + ... + a_j` positive (then each branch is strictly increasing and the
/// model has an inverse of the same kind). Identified models have `a_i >= 0`; their
/// inverses have negative weights beyond the first.
#[derive(Debug, Clone, PartialEq)]
pub struct PrandtlIshlinskii {
    thresholds: Vec<f64>,
    weights: Vec<f64>,
}

impl PrandtlIshlinskii {
    /// A model from its thresholds (V) and weights, checked.
    pub fn new(thresholds: Vec<f64>, weights: Vec<f64>) -> Result<PrandtlIshlinskii> {
        let n = thresholds.len();
        if n == 0 || n != weights.len() || n > MAX_PLAYS {
            return Err(PlantError::Dimension(format!(
                "Prandtl-Ishlinskii model with {n} thresholds and {} weights (1 to {MAX_PLAYS} of each, as many weights as thresholds)",
                weights.len()
            )));
        }
        if let Some(i) = thresholds.iter().position(|r| !r.is_finite()) {
            return Err(PlantError::NonFinite(format!("play threshold r{i}")));
        }
        if let Some(i) = weights.iter().position(|a| !a.is_finite()) {
            return Err(PlantError::NonFinite(format!("play weight a{i}")));
        }
        if thresholds[0] != 0.0 {
            return Err(PlantError::Numerical(format!(
                "the first play threshold must be 0 (got {})",
                thresholds[0]
            )));
        }
        if let Some(i) = (1..n).find(|&i| !(thresholds[i] > thresholds[i - 1])) {
            return Err(PlantError::Numerical(format!(
                "play thresholds must increase: r{i} = {} after r{} = {}",
                thresholds[i],
                i - 1,
                thresholds[i - 1]
            )));
        }
        let mut partial = 0.0;
        for (j, a) in weights.iter().enumerate() {
            partial += a;
            if !(partial > 0.0) {
                return Err(PlantError::Numerical(format!(
                    "the weights a0 + ... + a{j} sum to {partial:.4e}: the model would not be invertible (every partial sum must be positive)"
                )));
            }
        }
        Ok(PrandtlIshlinskii {
            thresholds,
            weights,
        })
    }

    /// `n` thresholds spread evenly over half an input span `span_v`:
    /// `r_i = i span / (2 n)`, `i = 0 .. n - 1` (a play of threshold at least half the
    /// span never moves after the first traversal).
    pub fn uniform_thresholds(span_v: f64, n: usize) -> Vec<f64> {
        (0..n)
            .map(|i| i as f64 * span_v / (2.0 * n as f64))
            .collect()
    }

    /// Thresholds `r_i` (V).
    pub fn thresholds(&self) -> &[f64] {
        &self.thresholds
    }

    /// Weights `a_i`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Number of play operators.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Never true: a model has at least one play.
    pub fn is_empty(&self) -> bool {
        self.weights.is_empty()
    }

    /// One sample: the output for input `v`, each play's output in `z` updated.
    #[inline]
    pub fn step(&self, z: &mut [f64], v: f64) -> f64 {
        let mut w = 0.0;
        for ((zi, r), a) in z.iter_mut().zip(&self.thresholds).zip(&self.weights) {
            *zi = play(*r, *zi, v);
            w += a * *zi;
        }
        w
    }

    /// The output for a whole input sequence, every play starting at 0.
    pub fn apply(&self, v: &[f64]) -> Vec<f64> {
        let mut z = vec![0.0; self.len()];
        v.iter().map(|&x| self.step(&mut z, x)).collect()
    }

    /// The inverse model (Krejci; Kuhnen): thresholds
    /// `r'_j = sum_{i<=j} a_i (r_j - r_i)`, weights `a'_0 = 1 / a_0` and
    /// `a'_j = -a_j / (A_j A_{j-1})` with `A_j = a_0 + ... + a_j`. Composed with the
    /// model, from rest (every play at 0) to rest, it is the identity.
    pub fn inverse(&self) -> PrandtlIshlinskii {
        let n = self.len();
        let (r, a) = (&self.thresholds, &self.weights);
        let mut ri = Vec::with_capacity(n);
        let mut ai = Vec::with_capacity(n);
        let mut partial = 0.0;
        for j in 0..n {
            let before = partial;
            partial += a[j];
            ri.push((0..=j).map(|i| a[i] * (r[j] - r[i])).sum());
            ai.push(if j == 0 {
                1.0 / a[0]
            } else {
                -a[j] / (partial * before)
            });
        }
        PrandtlIshlinskii {
            thresholds: ri,
            weights: ai,
        }
    }

    /// The inverse model's play outputs that correspond to this model's play outputs
    /// `z`: `z'_j = A_j z_j + sum_{i>j} a_i z_i`.
    pub fn inverse_state(&self, z: &[f64]) -> Vec<f64> {
        let a = &self.weights;
        let n = self.len();
        let mut partial = 0.0;
        (0..n)
            .map(|j| {
                partial += a[j];
                partial * z[j] + (j + 1..n).map(|i| a[i] * z[i]).sum::<f64>()
            })
            .collect()
    }
}
