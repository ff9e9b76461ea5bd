//! Frequency-response data: measured (from spectra) or computed from a model.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};

/// A frequency response on a grid, with optional coherence (for measured data).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Frf {
    /// Frequencies in Hz, increasing.
    pub f_hz: Vec<f64>,
    /// Complex response at each frequency.
    pub h: Vec<Complex64>,
    /// Coherence in [0, 1] at each frequency, when estimated from data.
    pub coherence: Option<Vec<f64>>,
}

impl Frf {
    /// Build from a grid and values, checking lengths and order.
    pub fn new(f_hz: Vec<f64>, h: Vec<Complex64>, coherence: Option<Vec<f64>>) -> Result<Frf> {
        if f_hz.len() != h.len() || coherence.as_ref().is_some_and(|c| c.len() != f_hz.len()) {
            return Err(PlantError::Dimension(format!(
                "frequency grid has {} points, response {}, coherence {:?}",
                f_hz.len(),
                h.len(),
                coherence.as_ref().map(|c| c.len())
            )));
        }
        if f_hz.windows(2).any(|w| !(w[1] > w[0])) {
            return Err(PlantError::Dimension(
                "frequency grid must be strictly increasing".into(),
            ));
        }
        if f_hz.iter().any(|f| !f.is_finite())
            || h.iter().any(|z| !z.re.is_finite() || !z.im.is_finite())
        {
            return Err(PlantError::NonFinite("frequency response".into()));
        }
        Ok(Frf { f_hz, h, coherence })
    }

    /// Response of a model given as a closure from rad/s to the complex response.
    pub fn from_fn(f_hz: &[f64], mut h: impl FnMut(f64) -> Complex64) -> Frf {
        let vals = f_hz
            .iter()
            .map(|&f| h(2.0 * std::f64::consts::PI * f))
            .collect();
        Frf {
            f_hz: f_hz.to_vec(),
            h: vals,
            coherence: None,
        }
    }

    /// Magnitude in dB.
    pub fn mag_db(&self) -> Vec<f64> {
        self.h.iter().map(|z| 20.0 * z.norm().log10()).collect()
    }

    /// Phase in degrees, unwrapped along the grid (starting in (-180, 180]).
    pub fn phase_deg(&self) -> Vec<f64> {
        unwrap_deg(
            &self
                .h
                .iter()
                .map(|z| z.arg().to_degrees())
                .collect::<Vec<_>>(),
        )
    }
}

/// Unwrap a phase sequence in degrees so that consecutive values differ by < 180.
pub fn unwrap_deg(p: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(p.len());
    let mut offset = 0.0;
    for (i, &v) in p.iter().enumerate() {
        if i > 0 {
            let prev = p[i - 1];
            let d = v - prev;
            if d > 180.0 {
                offset -= 360.0;
            } else if d < -180.0 {
                offset += 360.0;
            }
        }
        out.push(v + offset);
    }
    out
}

/// `n` logarithmically spaced frequencies from `f0` to `f1` (inclusive).
pub fn logspace(f0: f64, f1: f64, n: usize) -> Vec<f64> {
    if n == 1 {
        return vec![f0];
    }
    let (a, b) = (f0.log10(), f1.log10());
    (0..n)
        .map(|i| 10f64.powf(a + (b - a) * i as f64 / (n - 1) as f64))
        .collect()
}
