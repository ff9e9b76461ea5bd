//! Continuous <-> discrete conversions.
//!
//! - ZOH: `[[Ad, Bd], [0, 1]] = expm([[A, B], [0, 0]] Ts)`; back by the matrix logarithm.
//! - Tustin: `s = (2 / T') (z - 1) / (z + 1)`, with `T' = 2 tan(w Ts / 2) / w` when
//!   prewarped at `w`; back by the inverse map.
//! - Matched pole-zero (thesis Eq 3.14, `z = e^{s Ts}`): poles and finite zeros mapped
//!   one by one, gain matched at DC (or at a quarter of the Nyquist frequency when a
//!   pole or zero sits at DC).

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};
use crate::linalg;
use crate::ss::Ss;
use crate::timebase::Timebase;
use crate::zpk::{Zpk, point};

/// State-space discretisation methods.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "method", rename_all = "snake_case")]
pub enum Method {
    /// Zero-order hold: exact for piecewise-constant inputs.
    Zoh,
    /// Bilinear (Tustin), optionally prewarped to match at `prewarp_hz`.
    Tustin {
        /// Frequency (Hz) at which the response is matched exactly.
        prewarp_hz: Option<f64>,
    },
}

/// What to do with zeros at infinity in matched c2d.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InfiniteZeros {
    /// Leave them out (the discrete model keeps the continuous relative degree).
    Drop,
    /// Map all but one to z = -1 (one sample of delay kept; Franklin and Powell).
    MinusOneKeepDelay,
    /// Map all to z = -1.
    MinusOne,
}

fn tustin_period(ts_s: f64, prewarp_hz: Option<f64>) -> Result<f64> {
    match prewarp_hz {
        None => Ok(ts_s),
        Some(f) => {
            let w = 2.0 * std::f64::consts::PI * f;
            if !(f > 0.0 && w * ts_s < std::f64::consts::PI) {
                return Err(PlantError::Numerical(format!(
                    "prewarp frequency {f} Hz must be positive and below the Nyquist frequency {} Hz",
                    0.5 / ts_s
                )));
            }
            Ok(2.0 * (w * ts_s / 2.0).tan() / w)
        }
    }
}

/// Discretise a continuous state-space model with period `ts_s`.
pub fn c2d(sys: &Ss, ts_s: f64, method: Method) -> Result<Ss> {
    sys.timebase.require_continuous("c2d")?;
    let tb = Timebase::discrete(ts_s)?;
    let n = sys.order();
    if n == 0 {
        return Ok(Ss {
            timebase: tb,
            ..sys.clone()
        });
    }
    match method {
        Method::Zoh => {
            let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
            m.view_mut((0, 0), (n, n)).copy_from(&(&sys.a * ts_s));
            m.view_mut((0, n), (n, 1)).copy_from(&(&sys.b * ts_s));
            let e = linalg::expm(&m);
            let a = e.view((0, 0), (n, n)).into_owned();
            let b = DVector::from_iterator(n, e.view((0, n), (n, 1)).iter().copied());
            Ok(Ss {
                a,
                b,
                c: sys.c.clone(),
                d: sys.d,
                timebase: tb,
            })
        }
        Method::Tustin { prewarp_hz } => {
            let t = tustin_period(ts_s, prewarp_hz)?;
            let eye = DMatrix::<f64>::identity(n, n);
            let ima = &eye - &sys.a * (t / 2.0);
            let lu = ima.clone().lu();
            let a = lu.solve(&(&eye + &sys.a * (t / 2.0))).ok_or_else(|| {
                PlantError::Numerical("I - A T/2 is singular (pole at s = 2/T)".into())
            })?;
            let b = lu
                .solve(&(&sys.b * t))
                .ok_or_else(|| PlantError::Numerical("I - A T/2 is singular".into()))?;
            let c = ima
                .transpose()
                .lu()
                .solve(&sys.c)
                .ok_or_else(|| PlantError::Numerical("I - A T/2 is singular".into()))?;
            let d = sys.d + c.dot(&sys.b) * (t / 2.0);
            Ok(Ss {
                a,
                b,
                c,
                d,
                timebase: tb,
            })
        }
    }
}

/// Continuous equivalent of a discrete state-space model.
pub fn d2c(sys: &Ss, method: Method) -> Result<Ss> {
    let ts_s = sys.timebase.require_discrete("d2c")?;
    let n = sys.order();
    if n == 0 {
        return Ok(Ss {
            timebase: Timebase::Continuous,
            ..sys.clone()
        });
    }
    match method {
        Method::Zoh => {
            let mut m = DMatrix::<f64>::zeros(n + 1, n + 1);
            m.view_mut((0, 0), (n, n)).copy_from(&sys.a);
            m.view_mut((0, n), (n, 1)).copy_from(&sys.b);
            m[(n, n)] = 1.0;
            let l = linalg::logm(&m)? / ts_s;
            let a = l.view((0, 0), (n, n)).into_owned();
            let b = DVector::from_iterator(n, l.view((0, n), (n, 1)).iter().copied());
            Ok(Ss {
                a,
                b,
                c: sys.c.clone(),
                d: sys.d,
                timebase: Timebase::Continuous,
            })
        }
        Method::Tustin { prewarp_hz } => {
            let t = tustin_period(ts_s, prewarp_hz)?;
            let eye = DMatrix::<f64>::identity(n, n);
            let api = (&sys.a + &eye).try_inverse().ok_or_else(|| {
                PlantError::NoContinuousEquivalent(
                    "a pole at z = -1 has no Tustin equivalent".into(),
                )
            })?;
            let a = (&sys.a - &eye) * &api * (2.0 / t);
            let b = &api * &sys.b * (2.0 / t);
            let c = (sys.c.transpose() * &api * 2.0).transpose();
            // Dd = D + C Bd / 2 with C the continuous output matrix, so
            // D = Dd - Cd (Ad + I)^-1 Bd.
            let d = sys.d - sys.c.dot(&(&api * &sys.b));
            Ok(Ss {
                a,
                b,
                c,
                d,
                timebase: Timebase::Continuous,
            })
        }
    }
}

/// Matched pole-zero discretisation of a continuous zero-pole-gain model.
pub fn c2d_matched(sys: &Zpk, ts_s: f64, infinite: InfiniteZeros) -> Result<Zpk> {
    sys.timebase.require_continuous("c2d (matched)")?;
    let tb = Timebase::discrete(ts_s)?;
    let map = |r: &Complex64| (r * ts_s).exp();
    let mut zeros: Vec<Complex64> = sys.zeros.iter().map(map).collect();
    let poles: Vec<Complex64> = sys.poles.iter().map(map).collect();
    let excess = sys.poles.len().saturating_sub(sys.zeros.len());
    let add = match infinite {
        InfiniteZeros::Drop => 0,
        InfiniteZeros::MinusOne => excess,
        InfiniteZeros::MinusOneKeepDelay => excess.saturating_sub(1),
    };
    zeros.extend(std::iter::repeat_n(Complex64::new(-1.0, 0.0), add));
    let unit = Zpk::new(zeros, poles, 1.0, tb)?;
    let gain = match_gain(sys, &unit)?;
    Ok(unit.scaled(gain))
}

/// Matched pole-zero continuous equivalent of a discrete model (thesis Eq 3.14).
///
/// Zeros at z = 0 (pure delays) and on the negative real axis (images of zeros at
/// infinity) have no continuous counterpart and are dropped; a pole there is an error.
pub fn d2c_matched(sys: &Zpk) -> Result<Zpk> {
    let ts_s = sys.timebase.require_discrete("d2c (matched)")?;
    let on_neg_axis =
        |z: &Complex64| z.norm() == 0.0 || (z.im.abs() <= 1e-12 * z.norm() && z.re < 0.0);
    if let Some(p) = sys.poles.iter().find(|p| on_neg_axis(p)) {
        return Err(PlantError::NoContinuousEquivalent(format!(
            "pole at z = {p} (at the origin or on the negative real axis)"
        )));
    }
    let map = |z: &Complex64| z.ln() / ts_s;
    let zeros: Vec<Complex64> = sys
        .zeros
        .iter()
        .filter(|z| !on_neg_axis(z))
        .map(map)
        .collect();
    let poles: Vec<Complex64> = sys.poles.iter().map(map).collect();
    let unit = Zpk::new(zeros, poles, 1.0, Timebase::Continuous)?;
    let gain = match_gain(sys, &unit)?;
    Ok(unit.scaled(gain))
}

/// [`d2c_matched`] of a discrete model with a pure delay: its poles at `z = 0` beyond
/// the zeros there are `d` samples of delay, which the matched map cannot take; the
/// rest is mapped. Returns the continuous model without the delay, and `d`.
pub fn d2c_matched_delay(sys: &Zpk) -> Result<(Zpk, usize)> {
    let (rest, d) = split_delay(sys)?;
    Ok((d2c_matched(&rest)?, d))
}

/// A discrete model as `z^-d` times the rest: the poles at `z = 0` beyond the zeros
/// there, and the model without its roots at the origin.
pub fn split_delay(sys: &Zpk) -> Result<(Zpk, usize)> {
    sys.timebase.require_discrete("split_delay")?;
    let at0 = |r: &&Complex64| r.norm() == 0.0;
    let np0 = sys.poles.iter().filter(at0).count();
    let nz0 = sys.zeros.iter().filter(at0).count();
    // Every pole at the origin goes, with as many zeros there as it cancels.
    let poles: Vec<Complex64> = sys
        .poles
        .iter()
        .filter(|r| r.norm() != 0.0)
        .copied()
        .collect();
    let mut drop = np0.min(nz0);
    let zeros: Vec<Complex64> = sys
        .zeros
        .iter()
        .filter(|r| {
            if r.norm() == 0.0 && drop > 0 {
                drop -= 1;
                false
            } else {
                true
            }
        })
        .copied()
        .collect();
    let rest = Zpk::new(zeros, poles, sys.gain, sys.timebase)?;
    Ok((rest, np0.saturating_sub(nz0)))
}

/// Gain that makes `unit` (gain 1) match `target` at DC, or at a quarter of the Nyquist
/// frequency of whichever is discrete when a pole or zero sits at DC.
fn match_gain(target: &Zpk, unit: &Zpk) -> Result<f64> {
    let ts = target
        .timebase
        .ts_s()
        .or(unit.timebase.ts_s())
        .unwrap_or(1.0);
    let candidates = [0.0, std::f64::consts::PI / (4.0 * ts)];
    for w in candidates {
        let ht = target.eval(point(target.timebase, w));
        let hu = unit.eval(point(unit.timebase, w));
        if ht.norm().is_finite() && hu.norm().is_finite() && hu.norm() > 0.0 && ht.norm() > 0.0 {
            // Keep the sign of the real ratio at DC; at other frequencies match magnitude
            // and take the sign of the real part of the ratio.
            let r = ht / hu;
            return Ok(if w == 0.0 {
                r.re
            } else {
                r.norm() * r.re.signum()
            });
        }
    }
    if target.gain == 0.0 {
        return Ok(0.0);
    }
    Err(PlantError::Numerical(
        "cannot match gains: response vanishes or is infinite at the test frequencies".into(),
    ))
}
