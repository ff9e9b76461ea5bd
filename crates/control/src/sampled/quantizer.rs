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

/// [`Quantizer::apply`] for the loop, bit for bit, without its division and without a
/// call to libm's `round` (no SSE4.1 in the baseline target): `x / lsb` is taken as
/// `x * (1 / lsb)` and rounded half away from zero by adding and taking away 2^52,
/// unless the product is within `2^-51` of its magnitude from a half-integer, where
/// the two quotients could round differently; there (and for magnitudes from 2^52,
/// infinities and NaN) the exact `apply` runs.
///
/// Why it is exact: with `u = 2^-53`, `fl(x / lsb) = Q (1 + e0)` and
/// `fl(x fl(1 / lsb)) = Q (1 + e1) (1 + e2)` with `|e_i| <= u`, so the two quotients are
/// within `3.01 u |q|` < `2^-51 |q|` of each other. `round` is monotone and only steps at
/// half-integers; when none lies within `2^-51 |q|` of `q`, both round alike. The sign
/// of the result is the quotient's, as `round` keeps it (`-0.3` gives `-0`).
#[derive(Debug, Clone, Copy)]
pub(super) struct FastQuantizer {
    q: Quantizer,
    inv: f64,
    /// `1 / lsb` is a normal number (the error bound above holds).
    usable: bool,
    /// Below this `|x / lsb|` the level lies strictly inside `[min, max]`, so that the
    /// clamp can be left out (0 when the range does not straddle zero).
    inside: f64,
}

/// 2^52: from here on every f64 is an integer.
const TWO_52: f64 = 4_503_599_627_370_496.0;
/// 1.5 2^52: `q + MAGIC` lies in [2^52, 2^53), where the spacing is 1, for |q| < 2^51.
const MAGIC: f64 = 6_755_399_441_055_744.0;
/// The sign bit.
const SIGN: u64 = 1 << 63;

impl FastQuantizer {
    pub(super) fn new(q: Quantizer) -> FastQuantizer {
        let inv = 1.0 / q.lsb;
        let usable = inv.is_normal() && q.lsb.is_normal();
        // |q| < s / lsb (1 - 1e-12) - 1 gives a level |r lsb| <= (|q| + 0.5) lsb < s:
        // its rounded product stays below s = min(-min, max), inside the range.
        let s = (-q.min).min(q.max);
        let inside = if usable && s > 0.0 {
            (s * inv * (1.0 - 1e-12) - 1.0).clamp(0.0, 0.5 * TWO_52)
        } else {
            0.0
        };
        FastQuantizer {
            q,
            inv,
            usable,
            inside,
        }
    }

    /// `self.q.apply(x)`, bit for bit.
    #[inline(always)]
    pub(super) fn apply(&self, x: f64) -> f64 {
        let q = x * self.inv;
        let a = q.abs();
        // Inside the range (`a < inside <= 2^51`): the integer nearest `q` (ties to even,
        // the ties sent on) by adding and taking away 1.5 2^52, signed, so that no `abs`
        // precedes the rounding in the value's chain; `q`'s sign put on it (a zero from
        // a negative `q` is `-0`, as `round` gives). The clamp, a no-op there, and the
        // tie test are branches on values known early, not links of that chain.
        let s = (q + MAGIC) - MAGIC;
        if a < self.inside && 0.5 - (q - s).abs() > a * (1.0 / TWO_52 * 2.0) {
            return f64::from_bits(s.to_bits() | (q.to_bits() & SIGN)) * self.q.lsb;
        }
        // The integer nearest `a` (ties to even; the ties are sent to `apply` below).
        let r = (a + TWO_52) - TWO_52;
        let gap = 0.5 - (a - r).abs();
        if self.usable && a < TWO_52 && gap > a * (1.0 / TWO_52 * 2.0) {
            (r.copysign(q) * self.q.lsb).clamp(self.q.min, self.q.max)
        } else {
            self.exact(x)
        }
    }

    #[cold]
    #[inline(never)]
    fn exact(&self, x: f64) -> f64 {
        self.q.apply(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::signal::Rng;

    fn same(f: &FastQuantizer, x: f64) {
        let (a, b) = (f.apply(x), f.q.apply(x));
        assert!(
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
            "x {x:e} ({:#x}), lsb {:e}: {a:e} vs {b:e}",
            x.to_bits(),
            f.q.lsb
        );
    }

    #[test]
    fn the_fast_quantiser_is_apply_bit_for_bit() {
        // The thesis rig's three converters, odd steps, a power of two, a negative step,
        // and steps whose reciprocal is not normal.
        let mut qs = vec![
            Quantizer::bits(16, -10_000.0, 10_000.0).unwrap(),
            Quantizer::bits(16, -20.0, 20.0).unwrap(),
            Quantizer {
                lsb: 0.008,
                min: -16.0,
                max: 16.0,
            },
            Quantizer::bits(3, -1.0, 1.0).unwrap(),
            Quantizer::bits(32, -1e-3, 7e-3).unwrap(),
        ];
        for lsb in [
            0.1,
            0.3,
            1.0 / 3.0,
            0.25,
            1.0,
            7.0,
            1e-300,
            1e300,
            -0.5,
            5e-324,
        ] {
            qs.push(Quantizer {
                lsb,
                min: -1e308,
                max: 1e308,
            });
        }
        let mut rng = Rng::new(11);
        for q in qs {
            let f = FastQuantizer::new(q);
            let lsb = q.lsb;
            for x in [
                0.0,
                -0.0,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NAN,
                f64::MIN_POSITIVE,
                -f64::MIN_POSITIVE,
                5e-324,
                -5e-324,
                f64::MAX,
                f64::MIN,
                TWO_52,
                -TWO_52,
                TWO_52 - 0.5,
                TWO_52 * lsb,
            ] {
                same(&f, x);
            }
            for _ in 0..20_000 {
                // Near half-integers and integers of the quotient (ties and their
                // neighbours), at every scale, and plain random values.
                let k = (rng.uniform() * 2.0 - 1.0) * 10f64.powi((rng.uniform() * 18.0) as i32);
                let base = (k.trunc() + 0.5) * lsb;
                let mut x = base;
                for _ in 0..4 {
                    same(&f, x);
                    same(&f, -x);
                    x = f64::from_bits(x.to_bits().wrapping_add(1));
                }
                let mut x = base;
                for _ in 0..4 {
                    same(&f, x);
                    x = f64::from_bits(x.to_bits().wrapping_sub(1));
                }
                same(&f, k.trunc() * lsb);
                same(&f, k * lsb);
                same(&f, f64::from_bits(rng.next_u64()));
            }
        }
    }
}
