//! Creep: a sum of slow first-order lags driven by the input, discretised exactly.

use crate::error::{PlantError, Result};

/// Creep as `sum_i c_i / (tau_i s + 1)` acting on the input voltage, added to the
/// hysteresis output (Kuhnen's linear creep operator). Each lag is discretised exactly
/// (ZOH) at the sampling period, `x_{k+1} = e^{-T/tau} x_k + (1 - e^{-T/tau}) v_k`, and
/// the output at sample `k` is `sum_i c_i x_{i,k}`: it depends on the input up to
/// `k - 1`. After a voltage step the creep grows over decades of time as the lags
/// spread over decades of `tau`, the logarithmic creep of piezo stacks.
#[derive(Debug, Clone, PartialEq)]
pub struct Creep {
    taus_s: Vec<f64>,
    gains: Vec<f64>,
    poles: Vec<f64>,
    ts_s: f64,
}

impl Creep {
    /// Lags of time constants `taus_s` (s) and gains `gains` at sampling period `ts_s`.
    pub fn new(taus_s: Vec<f64>, gains: Vec<f64>, ts_s: f64) -> Result<Creep> {
        if taus_s.len() != gains.len() || taus_s.is_empty() || taus_s.len() > 32 {
            return Err(PlantError::Dimension(format!(
                "creep with {} time constants and {} gains (1 to 32 of each)",
                taus_s.len(),
                gains.len()
            )));
        }
        if !(ts_s > 0.0 && ts_s.is_finite()) {
            return Err(PlantError::BadPeriod(ts_s));
        }
        if let Some(t) = taus_s.iter().find(|t| !(**t > 0.0 && t.is_finite())) {
            return Err(PlantError::Numerical(format!(
                "creep time constant {t} s: must be positive and finite"
            )));
        }
        if let Some(i) = gains.iter().position(|c| !c.is_finite()) {
            return Err(PlantError::NonFinite(format!("creep gain c{i}")));
        }
        let poles = taus_s.iter().map(|t| (-ts_s / t).exp()).collect();
        Ok(Creep {
            taus_s,
            gains,
            poles,
            ts_s,
        })
    }

    /// Time constants `tau_i` (s).
    pub fn taus_s(&self) -> &[f64] {
        &self.taus_s
    }

    /// Gains `c_i` (of the input's unit per input unit).
    pub fn gains(&self) -> &[f64] {
        &self.gains
    }

    /// Sampling period (s).
    pub fn ts_s(&self) -> f64 {
        self.ts_s
    }

    /// Number of lags.
    pub fn len(&self) -> usize {
        self.gains.len()
    }

    /// Never true: a creep model has at least one lag.
    pub fn is_empty(&self) -> bool {
        self.gains.is_empty()
    }

    /// The output `sum_i c_i x_i` of lag states `x`.
    #[inline]
    pub fn output(&self, x: &[f64]) -> f64 {
        x.iter().zip(&self.gains).map(|(x, c)| x * c).sum()
    }

    /// Advance the lag states `x` by one sample with input `v`.
    #[inline]
    pub fn advance(&self, x: &mut [f64], v: f64) {
        for (xi, p) in x.iter_mut().zip(&self.poles) {
            *xi = p * *xi + (1.0 - p) * v;
        }
    }

    /// Each lag's response to `v` from rest (the regressors of an identification):
    /// `out[i][k] = x_{i,k}`.
    pub fn lag_responses(&self, v: &[f64]) -> Vec<Vec<f64>> {
        self.poles
            .iter()
            .map(|p| {
                let mut x = 0.0;
                v.iter()
                    .map(|&vk| {
                        let out = x;
                        x = p * x + (1.0 - p) * vk;
                        out
                    })
                    .collect()
            })
            .collect()
    }
}
