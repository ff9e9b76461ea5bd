//! The signal primitives every crate shares, at the bottom of the house: one seeded
//! generator and one IIR filter.
//!
//! - [`Rng`]: SplitMix64 with Box-Muller standard normals, and [`white_noise`]. `sysid`
//!   draws excitation noise and `control` the sampled loop's disturbance and sensor
//!   noise from it, so one `--seed` means one stream everywhere. The shipped records
//!   in `data/records/` and the fixtures in `tests/fixtures/` were made from it.
//! - [`filter`], [`filter_into`], [`filter2`]: `y = (B / A) x` over a whole signal,
//!   with zero initial conditions (direct form II transposed, as
//!   `scipy.signal.lfilter(b, a, x)`), and [`Iir`], the same recursion one sample at a
//!   time, for loops that produce their input as they go.
//!
//! A polynomial `P(q) = p0 + p1 q^-1 + ... + pn q^-n` is the slice `[p0, p1, .., pn]`.
//!
//! ```
//! use plant::signal::{Iir, Rng, filter, white_noise};
//! let e = white_noise(1000, 0.1, 7);
//! let mut rng = Rng::new(7);
//! assert_eq!(e[0], 0.1 * rng.normal());
//! // Coloured noise (1 + 0.5 q^-1) / (1 - 0.9 q^-1) e, whole or sample by sample.
//! let (c, d) = ([1.0, 0.5], [1.0, -0.9]);
//! let v = filter(&c, &d, &e);
//! let mut iir = Iir::new(&c, &d);
//! assert!(e.iter().zip(&v).all(|(x, y)| iir.step(*x) == *y));
//! ```

mod iir;
mod rng;

pub use iir::{Iir, filter, filter_into, filter2, normalized};
pub use rng::{Rng, white_noise};
