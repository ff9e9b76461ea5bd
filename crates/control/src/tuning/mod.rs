//! Controller tuning: Ziegler-Nichols from the root locus ([`zn`]), exact-ISE optimal
//! PI / PID / PI-D ([`ise`]), and the robust Ms/Mt-constrained PID of Hast, Astrom,
//! Bernhardsson and Boyd ([`ms`]), plus the small optimiser they share ([`neldermead`]).
//!
//! Every tuner takes the plant `P` (volts to micrometres) and the sensor gain `H`
//! separately, as the thesis's loop has them (`L = C H P`, `H = -1`).

pub mod ise;
pub mod ms;
pub mod neldermead;
pub mod noise;
pub mod zn;

/// The sign a gain must have for a right-signed controller on `H P`: the sign of its DC
/// gain (of its low-frequency real part for measured data).
pub fn loop_sign(dc_gain: f64) -> f64 {
    if dc_gain < 0.0 { -1.0 } else { 1.0 }
}
