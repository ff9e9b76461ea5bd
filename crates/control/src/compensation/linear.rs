//! The linear part of the chain's inverse: the desired position mapped to the effective
//! voltage `w` that the hysteresis inverse then produces.
//!
//! Two maps, both from the sampled plant `H P_d(z)` the loop runs (ZOH, sensor frame):
//!
//! - [`LinearInverse::DcGain`]: `w_k = r_{k+1} / (h G(1))`, one period of preview (the
//!   position at `k + 1` is the first to see the voltage applied at `k`). Exact at DC
//!   only: every corner of the reference (a triangle's turnaround) reaches the plant
//!   unfiltered and rings its lightly damped modes, which a controller that notches
//!   those modes (thesis Eq 3.15's 2.4 kHz mode under a notch-PI) does not damp.
//! - [`LinearInverse::Zpetc`]: Tomizuka's zero-phase error tracking controller of
//!   `H P_d` (the split of the zeros is [`crate::scan::Zpetc`]'s),
//!
//!   ```text
//!   F(z) = z^d A(z^-1) / (K B_s(z^-1)) * B_u(z) / B_u(1)^2,
//!   ```
//!
//!   run in the time domain on the whole previewed reference: the non-causal factor
//!   `z^d B_u(z)` reads the reference `d + n_u` samples ahead (held at its last value
//!   beyond the end), then the causal factor `A(z^-1) / (K B_s(z^-1))` runs from rest.
//!   `H P_d F` has zero phase and unit DC gain, so the plant's own modes are cancelled
//!   in the feedforward and the corners do not ring them. Unlike
//!   [`crate::scan::inverse_feedforward`] (the periodic steady state of one scan period)
//!   it needs no periodic reference.

use num_complex::Complex64;
use plant::Ss;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::reference::Reference;
use crate::sampled::margins::zoh_plant;
use crate::scan::{InverseOptions, Zpetc};

/// How the desired position becomes the effective voltage before the hysteresis inverse.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LinearInverse {
    /// `w_k = r_{k+1} / (h G(1))`: the DC gain only.
    DcGain,
    /// ZPETC of the sampled plant `H P_d`, previewed (the default).
    #[default]
    Zpetc,
}

impl LinearInverse {
    /// The name a person reads.
    pub fn label(self) -> &'static str {
        match self {
            LinearInverse::DcGain => "DC gain",
            LinearInverse::Zpetc => "ZPETC of the sampled plant",
        }
    }
}

/// The ZPETC of the sampled plant `p` (continuous, V -> um, actuator frame) with sensor
/// gain `h` at period `ts_s`.
pub fn zpetc(p: &Ss, h: f64, ts_s: f64) -> Result<Zpetc> {
    // The zeros split as scan's inverse feedforward splits them.
    Zpetc::of_zpk(zoh_plant(p, h, ts_s)?.to_zpk()?, &InverseOptions::default())
}

/// `F r` for `n` controller periods of `reference` (um, sensor frame), from rest:
/// the effective voltage (V) whose response through `H P_d` is
/// `B_u(z^-1) B_u(z) / B_u(1)^2 r`.
pub fn filter(f: &Zpetc, reference: &Reference, ts_s: f64, n: usize) -> Vec<f64> {
    let one = Complex64::new(1.0, 0.0);
    // z^d prod_q (1 - q z) / (1 - q)^2: coefficients of z^j, j = 0 .. n_u.
    let mut b = vec![one];
    for q in &f.uncancelled_zeros {
        let mut next = vec![Complex64::new(0.0, 0.0); b.len() + 1];
        for (j, c) in b.iter().enumerate() {
            next[j] += c;
            next[j + 1] -= c * q;
        }
        let s = (one - q) * (one - q);
        b = next.into_iter().map(|c| c / s).collect();
    }
    let d = f.relative_degree;
    let ahead = d + b.len() - 1;
    let r: Vec<f64> = (0..n + ahead)
        .map(|k| reference.at(k as f64 * ts_s, k))
        .collect();
    let mut x: Vec<Complex64> = (0..n)
        .map(|k| {
            b.iter()
                .enumerate()
                .map(|(j, c)| c * r[k + d + j])
                .sum::<Complex64>()
                / f.gain
        })
        .collect();
    // The causal factor, one first-order factor at a time (each well conditioned):
    // (1 - p z^-1) for every pole, 1 / (1 - q z^-1) for every cancelled zero.
    for p in &f.poles {
        let mut prev = Complex64::new(0.0, 0.0);
        for xk in x.iter_mut() {
            let cur = *xk;
            *xk = cur - p * prev;
            prev = cur;
        }
    }
    for q in &f.cancelled_zeros {
        let mut prev = Complex64::new(0.0, 0.0);
        for xk in x.iter_mut() {
            *xk += q * prev;
            prev = *xk;
        }
    }
    x.into_iter().map(|c| c.re).collect()
}
