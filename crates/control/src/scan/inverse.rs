//! Inverse feedforward: a stable approximate inverse of the sampled plant, previewed by
//! the known reference.
//!
//! The ZOH plant `P(z) = K prod(z - z_j) / prod(z - p_i)` of relative degree
//! `d = n - m` has zeros that cannot be cancelled: those on or outside the unit circle
//! (the sampling zeros of a plant of relative degree 3 or more, at -3.7 and beyond), and
//! those inside but near -1, whose inverse would ring at the Nyquist frequency.
//! Tomizuka's zero-phase error tracking controller (ZPETC, Tomizuka 1987, "Zero phase
//! error tracking algorithm for digital control", J. Dyn. Sys. Meas. Control 109) splits
//! `B = B_s B_u` and takes
//!
//! ```text
//! F(z) = z^d A(z^-1) / (K B_s(z^-1)) * B_u(z) / B_u(1)^2
//! ```
//!
//! so that `P F = B_u(z^-1) B_u(z) / B_u(1)^2`: zero phase at every frequency, unit gain
//! at DC. `F` is non-causal (it needs the reference `d + n_u` samples ahead): the
//! reference of a scan is known, so it is previewed. For a periodic reference the
//! feedforward is computed over one period in the frequency domain (the filter's
//! periodic steady state, exact); the exact stable inverse `1 / P(e^{jw})` (periodic
//! stable inversion: the non-minimum-phase part runs backwards in time) is the other
//! method.

use num_complex::Complex64;
use plant::Zpk;
use serde::{Deserialize, Serialize};

use super::model::LoopModel;
use super::spectrum::{Spectrum, bin_hz};
use crate::error::{ControlError, Result};

/// How the plant is inverted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum InverseMethod {
    /// Tomizuka's ZPETC: the uncancellable zeros replaced by their zero-phase pair.
    Zpetc,
    /// The exact inverse on the unit circle (periodic stable inversion).
    Exact,
}

/// Options of the inverse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct InverseOptions {
    /// The method.
    pub method: InverseMethod,
    /// A zero in the left half of the z-plane (`Re z <= 0`) is left uncancelled when
    /// `|z|` reaches this radius (its inverse would ring near Nyquist); zeros on or
    /// outside the unit circle are never cancelled.
    pub ringing_radius: f64,
}

impl Default for InverseOptions {
    fn default() -> InverseOptions {
        InverseOptions {
            method: InverseMethod::Zpetc,
            ringing_radius: 0.5,
        }
    }
}

/// The ZPETC filter of a sampled plant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zpetc {
    /// The plant's poles (cancelled).
    pub poles: Vec<Complex64>,
    /// The zeros cancelled.
    pub cancelled_zeros: Vec<Complex64>,
    /// The zeros left (replaced by their zero-phase pair).
    pub uncancelled_zeros: Vec<Complex64>,
    /// The plant's gain `K`.
    pub gain: f64,
    /// Relative degree `n - m` (samples of preview besides the uncancelled zeros').
    pub relative_degree: usize,
}

impl Zpetc {
    /// The ZPETC of the loop's `H P_d`.
    pub fn design(model: &LoopModel, opts: &InverseOptions) -> Result<Zpetc> {
        Zpetc::of_zpk(model.hp_zpk()?, opts)
    }

    /// The ZPETC of a sampled plant given by its zeros, poles and gain: the zeros on or
    /// outside the unit circle, and those left of the imaginary axis at least
    /// `opts.ringing_radius` from the origin (they ring at Nyquist), are kept and
    /// replaced by their zero-phase pair; the others are cancelled.
    pub fn of_zpk(zpk: Zpk, opts: &InverseOptions) -> Result<Zpetc> {
        if zpk.gain == 0.0 || !zpk.gain.is_finite() {
            return Err(ControlError::BadModel(
                "the sampled plant has no gain to invert".into(),
            ));
        }
        if zpk.poles.iter().any(|p| p.norm() >= 1.0) {
            return Err(ControlError::BadModel(
                "a model inverse needs a stable plant (a pole on or outside the unit circle)"
                    .into(),
            ));
        }
        let (mut cancelled, mut uncancelled) = (Vec::new(), Vec::new());
        for &z in &zpk.zeros {
            let left_ring = z.re <= 0.0 && z.norm() >= opts.ringing_radius;
            if z.norm() >= 1.0 - 1e-9 || left_ring {
                uncancelled.push(z);
            } else {
                cancelled.push(z);
            }
        }
        Ok(Zpetc {
            relative_degree: zpk.poles.len().saturating_sub(zpk.zeros.len()),
            poles: zpk.poles,
            cancelled_zeros: cancelled,
            uncancelled_zeros: uncancelled,
            gain: zpk.gain,
        })
    }

    /// Preview: how many samples ahead of the reference the filter reads.
    pub fn preview_samples(&self) -> usize {
        self.relative_degree + self.uncancelled_zeros.len()
    }

    /// `F(z)` at a point of the unit circle.
    pub fn eval(&self, z: Complex64) -> Complex64 {
        let zi = 1.0 / z;
        let one = Complex64::new(1.0, 0.0);
        let mut f = z.powu(self.relative_degree as u32) / self.gain;
        for p in &self.poles {
            f *= one - p * zi;
        }
        for q in &self.cancelled_zeros {
            f /= one - q * zi;
        }
        for q in &self.uncancelled_zeros {
            f *= (one - q * z) / ((one - q) * (one - q));
        }
        f
    }
}

/// The inverse feedforward of one period `r` (um, one sample per controller period):
/// `u_ff = F r` in the periodic steady state, by the DFT of the period.
pub fn inverse_feedforward(
    model: &LoopModel,
    r: &[f64],
    opts: &InverseOptions,
) -> Result<(Vec<f64>, Option<Zpetc>)> {
    let n = r.len();
    if n < 2 {
        return Err(ControlError::BadSignal(
            "a period of the reference needs at least two samples".into(),
        ));
    }
    let z = match opts.method {
        InverseMethod::Zpetc => Some(Zpetc::design(model, opts)?),
        InverseMethod::Exact => None,
    };
    let mut sp = Spectrum::new(n);
    let mut x = sp.forward(r);
    for (k, xk) in x.iter_mut().enumerate() {
        let f = bin_hz(k, n, model.ts_s);
        let at = model.z_of(f);
        let inv = match &z {
            Some(zp) => zp.eval(at),
            None => 1.0 / model.hp.eval(at),
        };
        *xk *= if inv.is_finite() {
            inv
        } else {
            Complex64::new(0.0, 0.0)
        };
    }
    Ok((sp.inverse(&mut x), z))
}
