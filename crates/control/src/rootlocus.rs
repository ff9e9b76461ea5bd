//! Imaginary-axis crossings of the root locus `1 + K L(s) = 0`, for positive and
//! negative `K`.
//!
//! A closed-loop pole sits at `s = j w` exactly when `L(j w)` is real, with
//! `K = -1 / L(j w)`: `K > 0` where `L` is real and negative (the phase crossovers),
//! `K < 0` where it is real and positive. `w = 0` is a crossing of a real pole through
//! the origin when `L(0)` is finite and nonzero. The frequencies are found as in
//! [`crate::margins`] (sign changes of `Im L / |L|` on a mode-resolving grid, bisected on
//! the model, on a grid extended until `|L| < 1`) and each is checked against the
//! eigenvalues of `A - K B C / (1 + K D)` with a residual scaled to the gain: a crossing
//! whose gain is too large for the eigenvalues to resolve it (rounding in `Im L` near a
//! phase asymptote, e.g. K = -1.8e28 at 1.6e10 Hz on an ISE-PI with kp = 1.7e-13) is
//! dropped.
//!
//! The Ziegler-Nichols critical gain is the first positive crossing met as `K` rises
//! from 0 with a stable open loop: [`critical_gain`].

use num_complex::Complex64;
use plant::Zpk;
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::freqgrid::{self, GridOptions, sign_changes};

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// A gain at which a closed-loop pole (pair) sits on the imaginary axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AxisCrossing {
    /// The gain `K` (positive or negative).
    pub gain: f64,
    /// Frequency of the crossing (rad/s); 0 for a real pole through the origin.
    pub omega_rad_s: f64,
    /// Frequency (Hz).
    pub f_hz: f64,
    /// Period `1 / f` (s); `None` at the origin.
    pub period_s: Option<f64>,
    /// Distance of the nearest eigenvalue of `A - K B C / (1 + K D)` from `j w`, never
    /// taken below the eigenvalues' own rounding `eps ||A - K B C / (1 + K D)||_F`
    /// (which grows with `|K|`), relative to `max(w, 1)`: a check of the crossing that
    /// a gain too large to resolve cannot pass (`None` if the eigenvalues could not be
    /// computed). Crossings with a residual above [`MAX_RESIDUAL`] are not reported.
    pub residual: Option<f64>,
}

/// The largest residual of a reported crossing.
pub const MAX_RESIDUAL: f64 = 1e-6;

/// The residual of a crossing at gain `k` and point `target` of the closed loop of the
/// realisation `ss` (`x' = A x + B u`, `y = C x + D u`, `u = -K y`), relative to `scale`.
pub(crate) fn gain_scaled_residual(
    ss: &plant::Ss,
    k: f64,
    target: Complex64,
    scale: f64,
) -> Option<f64> {
    let den = 1.0 + k * ss.d;
    if den.abs() < 1e-14 || !k.is_finite() {
        return None;
    }
    let a = &ss.a - (&ss.b * ss.c.transpose()) * (k / den);
    let ev = plant::linalg::eigenvalues(&a).ok()?;
    let d = ev
        .iter()
        .map(|e| (e - target).norm())
        .fold(f64::INFINITY, f64::min);
    let floor = f64::EPSILON * a.norm();
    let r = d.max(floor) / scale;
    r.is_finite().then_some(r)
}

fn residual(l: &Zpk, k: f64, w: f64) -> Option<f64> {
    let ss = l.to_ss().ok()?;
    gain_scaled_residual(&ss, k, Complex64::new(0.0, w), w.max(1.0))
}

/// Every imaginary-axis crossing of `1 + K L = 0`, sorted by `K` (negative first).
pub fn axis_crossings(l: &Zpk) -> Result<Vec<AxisCrossing>> {
    if !l.timebase.is_continuous() {
        return Err(ControlError::BadModel(format!(
            "root-locus axis crossings need a continuous loop, got a {} one",
            l.timebase
        )));
    }
    if !l.is_proper() || l.gain == 0.0 {
        return Err(ControlError::BadModel(
            "root-locus axis crossings need a proper, nonzero loop".into(),
        ));
    }
    let ev = |w: f64| freqgrid::eval_jw(l, w);
    let mut grid = freqgrid::model_grid(l, &GridOptions::default());
    freqgrid::extend_until_below_one(&mut grid, GridOptions::default().points_per_decade, &ev);
    let im: Vec<f64> = grid
        .iter()
        .map(|&w| {
            let v = ev(w);
            v.im / v.norm()
        })
        .collect();
    let mut out: Vec<AxisCrossing> = sign_changes(&grid, &im, |w| {
        let v = ev(w);
        v.im / v.norm()
    })
    .into_iter()
    .filter_map(|w| {
        let v = ev(w);
        if !(v.norm().is_finite() && v.norm() > 0.0) {
            return None;
        }
        let k = -1.0 / v.re;
        Some(AxisCrossing {
            gain: k,
            omega_rad_s: w,
            f_hz: w / TAU,
            period_s: Some(TAU / w),
            residual: residual(l, k, w),
        })
    })
    .collect();
    let l0 = l.eval(Complex64::new(0.0, 0.0));
    if l0.norm().is_finite() && l0.norm() > 0.0 && !l.poles.iter().any(|p| p.norm() == 0.0) {
        let k = -1.0 / l0.re;
        out.push(AxisCrossing {
            gain: k,
            omega_rad_s: 0.0,
            f_hz: 0.0,
            period_s: None,
            residual: residual(l, k, 0.0),
        });
    }
    // A crossing the eigenvalues at its gain do not confirm (or cannot resolve) is not
    // one: rounding in Im L near a phase asymptote of a multiple of 180 deg.
    out.retain(|c| c.residual.is_some_and(|r| r <= MAX_RESIDUAL));
    out.sort_by(|a, b| a.gain.total_cmp(&b.gain));
    Ok(out)
}

/// The Ziegler-Nichols critical point: the smallest positive gain on the imaginary axis,
/// for a loop that is stable at `K = 0+`.
pub fn critical_gain(l: &Zpk) -> Result<AxisCrossing> {
    if !l.is_stable() {
        return Err(ControlError::NoCriticalPoint(
            NoCriticalPoint::UnstableOpenLoop,
        ));
    }
    let all = axis_crossings(l)?;
    all.iter()
        .copied()
        .find(|c| c.gain > 0.0 && c.omega_rad_s > 0.0)
        .ok_or_else(|| {
            ControlError::NoCriticalPoint(NoCriticalPoint::NoPositiveCrossing {
                dc_gain: l.dcgain().filter(|g| g.is_finite()),
                crossings: all,
            })
        })
}

/// Why a loop has no Ziegler-Nichols critical point (no positive gain `K` that puts a
/// closed-loop pole pair on the imaginary axis above 0 Hz).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub enum NoCriticalPoint {
    /// The open loop is unstable: small proportional gains do not start from a stable
    /// loop.
    UnstableOpenLoop,
    /// The gain margin is infinite for `K > 0`.
    NoPositiveCrossing {
        /// The loop's DC gain `L(0)` when finite (negative: positive feedback at DC).
        dc_gain: Option<f64>,
        /// Every crossing there is (all for `K < 0` or at the origin).
        crossings: Vec<AxisCrossing>,
    },
}

impl NoCriticalPoint {
    /// The first crossing for a negative gain above 0 Hz: where the locus would cross
    /// with the loop's sign reversed.
    pub fn reversed_crossing(&self) -> Option<&AxisCrossing> {
        match self {
            NoCriticalPoint::NoPositiveCrossing { crossings, .. } => crossings
                .iter()
                .find(|c| c.gain < 0.0 && c.omega_rad_s > 0.0),
            NoCriticalPoint::UnstableOpenLoop => None,
        }
    }
}

impl std::fmt::Display for NoCriticalPoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            NoCriticalPoint::UnstableOpenLoop => write!(
                f,
                "the open loop is unstable: Ziegler-Nichols needs a loop that is stable under \
                 small proportional gain"
            ),
            NoCriticalPoint::NoPositiveCrossing { crossings, .. } => {
                write!(
                    f,
                    "no positive gain puts a closed-loop pole on the imaginary axis (the gain \
                     margin is infinite): proportional control cannot drive this loop to \
                     sustained oscillation, so there is no critical gain and period for \
                     Ziegler-Nichols"
                )?;
                if let Some(c) = crossings.iter().find(|c| c.gain < 0.0) {
                    write!(
                        f,
                        "; the locus crosses for negative gain K = {:.4} at {:.1} Hz: \
                         check the sign of the loop (sensor gain)",
                        c.gain, c.f_hz
                    )?;
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use plant::{Tf, Timebase};

    #[test]
    fn third_order_crossing() {
        // 1 + K / (s^3 + 2 s^2 + 3 s + 4): Routh gives K = 2 at w = sqrt 3 and K = -4 at 0.
        let l = Tf::new(vec![1.0], vec![1.0, 2.0, 3.0, 4.0], Timebase::Continuous)
            .unwrap()
            .to_zpk()
            .unwrap();
        let c = axis_crossings(&l).unwrap();
        assert_eq!(c.len(), 2, "{c:?}");
        assert!((c[0].gain + 4.0).abs() < 1e-9 && c[0].omega_rad_s == 0.0);
        assert!((c[1].gain - 2.0).abs() < 1e-9);
        assert!((c[1].omega_rad_s - 3f64.sqrt()).abs() < 1e-9);
        assert!(c[1].residual.unwrap() < 1e-6);
        assert_eq!(critical_gain(&l).unwrap(), c[1]);
    }
}
