//! Fixed-point form of the sections, for DSP and FPGA firmware: every section
//! coefficient in Q2.29 (a signed 32-bit integer `q`, value `q / 2^29`, range
//! `[-4, 4)`, step `2^-29 = 1.86e-9`), each gain as a Q1.30 mantissa with a power-of-two
//! exponent (`m / 2^30 * 2^e`, `0.5 <= |m / 2^30| < 1`).
//!
//! Why Q2.29: a stable section's `a1` lies in `(-2, 2)` and `a2` in `(-1, 1)`, and the
//! numerators (leading coefficient 1) of zeros inside `|z| < 1.5` stay within
//! `|b1| < 3`, `|b2| < 2.25`: two integer bits hold them all with headroom, and the
//! remaining 29 bits give the finest step a 32-bit word allows for them. The gains span
//! many decades (1e-2 .. 1e4 V/um), so they keep their own exponent.
//!
//! The quantisation error reported: the largest coefficient error, the largest move of a
//! pole, and the largest relative change of `|H(e^{j w Ts})|` on 400 frequencies up to
//! Nyquist, for `Cr` and `Cy`.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::sos::{Section, Sos};
use crate::error::{ControlError, Result};

/// Fractional bits of the section coefficients.
pub const Q_FRAC_BITS: u32 = 29;
/// Fractional bits of the gains' mantissas.
pub const GAIN_FRAC_BITS: u32 = 30;

/// One cascade in fixed point.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FixedSos {
    /// Rows `b0 b1 b2 a1 a2` in Q2.29.
    pub sections: Vec<[i32; 5]>,
    /// The gain's mantissa (Q1.30).
    pub gain_mantissa: i32,
    /// The gain's exponent: gain = mantissa / 2^30 * 2^exp.
    pub gain_exp: i32,
    /// The cascade the integers stand for (for the error figures).
    pub quantised: Sos,
    /// Largest coefficient error (absolute, in the coefficient's unit).
    pub max_coefficient_error: f64,
    /// Largest move of a pole in the z-plane.
    pub max_pole_shift: f64,
    /// Largest relative change of the magnitude response up to Nyquist.
    pub max_response_change: f64,
}

fn q(x: f64, bits: u32) -> Result<i32> {
    let v = (x * f64::powi(2.0, bits as i32)).round();
    if !(v >= i32::MIN as f64 && v <= i32::MAX as f64) {
        return Err(ControlError::InvalidParameter {
            name: "sections",
            reason: format!(
                "coefficient {x} is outside the Q{}.{bits} range [-{m}, {m})",
                31 - bits,
                m = f64::powi(2.0, 31 - bits as i32)
            ),
        });
    }
    Ok(v as i32)
}

fn back(v: i32, bits: u32) -> f64 {
    v as f64 / f64::powi(2.0, bits as i32)
}

impl FixedSos {
    /// Quantise `s` (refused when a coefficient is outside Q2.29's range).
    pub fn of(s: &Sos) -> Result<FixedSos> {
        let mut rows = Vec::new();
        let mut qs = Vec::new();
        let mut max_err = 0.0f64;
        for sec in &s.sections {
            let c = [sec.b[0], sec.b[1], sec.b[2], sec.a[1], sec.a[2]];
            let mut r = [0i32; 5];
            for (i, x) in c.iter().enumerate() {
                r[i] = q(*x, Q_FRAC_BITS)?;
                max_err = max_err.max((back(r[i], Q_FRAC_BITS) - x).abs());
            }
            // A pole (zero) at z = 1, an integrator (a differentiator), stays exactly there:
            // 1 + a1 + a2 = 0 (b0 + b1 + b2 = 0) in the integers.
            let one_q = 1i64 << Q_FRAC_BITS;
            if (1.0 + c[3] + c[4]).abs() < 1e-9 {
                r[3] = (-(one_q + r[4] as i64)) as i32;
            }
            if (c[0] + c[1] + c[2]).abs() < 1e-9 * (c[0].abs() + c[1].abs() + c[2].abs()) {
                r[1] = (-(r[0] as i64 + r[2] as i64)) as i32;
            }
            for (i, x) in c.iter().enumerate() {
                max_err = max_err.max((back(r[i], Q_FRAC_BITS) - x).abs());
            }
            let f = |i: usize| back(r[i], Q_FRAC_BITS);
            qs.push(Section {
                b: [f(0), f(1), f(2)],
                a: [1.0, f(3), f(4)],
            });
            rows.push(r);
        }
        let (gain_mantissa, gain_exp) = if s.gain == 0.0 {
            (0, 0)
        } else {
            let e = s.gain.abs().log2().floor() as i32 + 1;
            let m = s.gain / f64::powi(2.0, e);
            let mut mq = q(m, GAIN_FRAC_BITS);
            if mq.is_err() {
                mq = q(m / 2.0, GAIN_FRAC_BITS).map(|v| v * 2);
            }
            (mq?, e)
        };
        let gain_q = back(gain_mantissa, GAIN_FRAC_BITS) * f64::powi(2.0, gain_exp);
        let quantised = Sos {
            ts_s: s.ts_s,
            gain: gain_q,
            sections: qs,
        };
        let mut pole_shift = 0.0f64;
        for (a, b) in s.sections.iter().zip(&quantised.sections) {
            let pa = one(s, a).poles();
            let pb = one(s, b).poles();
            for p in &pa {
                let d = pb
                    .iter()
                    .map(|x| (x - p).norm())
                    .fold(f64::INFINITY, f64::min);
                if d.is_finite() {
                    pole_shift = pole_shift.max(d);
                }
            }
        }
        let wn = std::f64::consts::PI / s.ts_s;
        let mut resp = 0.0f64;
        for k in 1..=400 {
            let w = wn * f64::powf(1e-6, 1.0 - k as f64 / 400.0) * (1.0 - 1e-9);
            let z = Complex64::from_polar(1.0, w * s.ts_s);
            let (a, b) = (s.eval(z).norm(), quantised.eval(z).norm());
            if a > 0.0 && a.is_finite() {
                resp = resp.max((b - a).abs() / a);
            }
        }
        Ok(FixedSos {
            sections: rows,
            gain_mantissa,
            gain_exp,
            quantised,
            max_coefficient_error: max_err,
            max_pole_shift: pole_shift,
            max_response_change: resp,
        })
    }
}

fn one(s: &Sos, sec: &Section) -> Sos {
    Sos {
        ts_s: s.ts_s,
        gain: 1.0,
        sections: vec![*sec],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{Controller, Part, PartKind};
    use crate::pid::Pid;

    #[test]
    fn notch_pi_in_q2_29() {
        let c = Controller::series(vec![
            Part::new(
                "notch",
                PartKind::Notch {
                    f_hz: 2440.0,
                    zeta_zero: 0.015,
                    zeta_pole: 1.0,
                },
            ),
            Part::new("PI", PartKind::Pid(Pid::pi(2.0, 3.0e4))),
        ]);
        let d = c.discretize(20e-6).unwrap();
        let f = FixedSos::of(&d.cr).unwrap();
        // Half a step of Q2.29, a full one where a pole at z = 1 is kept exact.
        assert!(f.max_coefficient_error <= 1.0 / f64::powi(2.0, 29) * (1.0 + 1e-12));
        assert!(f.max_response_change < 1e-5, "{}", f.max_response_change);
        // The gain's mantissa keeps 30 bits: relative error below 2^-30.
        assert!((f.quantised.gain - d.cr.gain).abs() <= d.cr.gain.abs() * f64::powi(2.0, -30));
        // The integrator's pole z = 1 is exact in Q2.29.
        assert!(
            f.sections
                .iter()
                .any(|r| (1i64 << 29) + r[3] as i64 + r[4] as i64 == 0)
        );
    }

    #[test]
    fn out_of_range_is_refused() {
        let s = Sos {
            ts_s: 1e-3,
            gain: 1.0,
            sections: vec![Section {
                b: [1.0, -5.0, 0.0],
                a: [1.0, 0.0, 0.0],
            }],
        };
        let e = FixedSos::of(&s).unwrap_err().to_string();
        assert!(e.contains("Q2.29"), "{e}");
    }
}
