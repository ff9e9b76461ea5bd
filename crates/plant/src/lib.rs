//! The model vocabulary of piezoctl and the thesis actuator's numerics.
//!
//! Principal types:
//! - [`Timebase`]: continuous, or discrete with a sampling period; every system has one,
//!   and systems with different timebases are never combined silently.
//! - [`Tf`] (numerator/denominator), [`Zpk`] (zeros, poles, gain) and [`Ss`] (state
//!   space), with conversions between them that stay accurate at the thesis's
//!   magnitudes (coefficients from 1e-4 to 1e29): computation happens in state space
//!   and pole-zero form with scaled frequency, never in raw high-order polynomials.
//! - [`Frf`]: a frequency response on a grid, measured or computed.
//! - [`discretize`]: c2d by ZOH, Tustin (with prewarp) and matched pole-zero; d2c by
//!   ZOH (matrix logarithm), Tustin and matched pole-zero (thesis Eq 3.14).
//! - [`interconnect`]: series, parallel and feedback (with a sensor block in the loop).
//! - [`signal`]: the primitives every crate shares, one seeded generator
//!   ([`signal::Rng`]) and one IIR filter ([`signal::filter`], [`signal::Iir`]).
//!
//! ```
//! use plant::{Tf, Timebase, discretize};
//! // Thesis Eq 3.12, the Box-Jenkins actuator model B/F at Ts = 20 us (q^-1 form).
//! let b = [0.0, -0.0199, 0.03581, -0.02098, 0.0006357];
//! let f = [1.0, -2.895, 3.862, -2.845, 0.9694];
//! let g = Tf::from_q_inverse(&b, &f, 20e-6).unwrap();
//! let gc = discretize::d2c_matched(&g.to_zpk().unwrap()).unwrap();
//! let dc_db = 20.0 * gc.dcgain().unwrap().abs().log10();
//! assert!((dc_db - (-26.28)).abs() < 0.01); // docs/golden.md: -26.28 dB from the BJ model
//! ```

pub mod discretize;
pub mod error;
pub mod freq;
pub mod hysteresis;
pub mod interconnect;
pub mod linalg;
pub mod poly;
pub mod signal;
pub mod ss;
pub mod tf;
pub mod thesis;
pub mod timebase;
pub mod zpk;

pub use error::{PlantError, Result};
pub use freq::Frf;
pub use ss::Ss;
pub use tf::Tf;
pub use timebase::Timebase;
pub use zpk::{Mode, Zpk};
