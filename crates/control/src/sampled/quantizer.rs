//! The converters' uniform quantiser.

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};

/// Uniform quantiser with clipping: `clamp(round(x / lsb) lsb, min, max)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantizer {
    /// Step between levels (in the unit of the signal it acts on).
    pub lsb: f64,
    /// Lowest representable value.
    pub min: f64,
    /// Highest representable value.
    pub max: f64,
}

impl Quantizer {
    /// An `bits`-bit converter spanning `[min, max]` of the signal it acts on.
    pub fn bits(bits: u32, min: f64, max: f64) -> Result<Quantizer> {
        if !(1..=32).contains(&bits) || !(max > min) || !min.is_finite() || !max.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "quantizer",
                reason: format!("{bits} bits over [{min}, {max}]"),
            });
        }
        Ok(Quantizer {
            lsb: (max - min) / f64::powi(2.0, bits as i32),
            min,
            max,
        })
    }

    /// Quantise one value.
    #[inline]
    pub fn apply(&self, x: f64) -> f64 {
        ((x / self.lsb).round() * self.lsb).clamp(self.min, self.max)
    }

    /// The lowest and highest of this converter's levels inside `[lo, hi]` and its own
    /// range. Limits applied as these, before the rounding, still hold after it (a
    /// -50 V limit with 0.305 V steps is -49.74 V, not -50.05 V). Limits narrower than
    /// one step give the level nearest their middle.
    pub fn levels_within(&self, lo: f64, hi: f64) -> (f64, f64) {
        let (lo, hi) = (lo.max(self.min), hi.min(self.max));
        let mut a = (lo / self.lsb).ceil() * self.lsb;
        if a < lo {
            a += self.lsb;
        }
        let mut b = (hi / self.lsb).floor() * self.lsb;
        if b > hi {
            b -= self.lsb;
        }
        if a > b {
            let m = self.apply(0.5 * (lo + hi));
            return (m, m);
        }
        (a, b)
    }
}
