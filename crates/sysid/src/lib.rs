//! System identification for piezoctl: from an input/output record to a validated
//! model (thesis chapter 3; section 2.7 for noise).
//!
//! Principal types and functions, one module per stage:
//! - [`iddata`]: [`IoData`], one recorded experiment (input, output, their
//!   [`plant::Timebase`], channel names and units), checked at construction: the one
//!   input of every estimator below, as MATLAB's `iddata`.
//! - [`procedure`]: the thesis's identification procedure as one call,
//!   [`procedure::identify`] (segment choice, ARX delay and order scans, the IV delay
//!   check, the candidate fits, the choice between them, validation, the matched
//!   continuous form), with its rules in [`procedure::rules`].
//! - [`signals`]: excitation (linear/log [`signals::chirp`], [`signals::prbs`],
//!   Schroeder [`signals::multisine`], sine, step, doublet) and seeded noise.
//! - [`spectra`]: Welch cross-spectra ([`spectra::Welch`], [`spectra::WelchOptions`])
//!   giving H1 as a [`plant::Frf`] with coherence, plus H2, low-coherence bins and the
//!   resonances / anti-resonances in Hz ([`spectra::Spectra`]).
//! - [`model`]: [`PolyModel`], the family `A y = B/F u + C/D e` with its
//!   [`Structure`] (ARX, ARMAX, OE, BJ), simulation, residuals and conversion to
//!   [`plant::Tf`] / [`plant::Zpk`] (discrete, and continuous by matched d2c).
//! - [`lsq`]: least squares by Householder QR accumulated over row blocks.
//! - [`arx`]: ARX by least squares and the thesis's order procedure 3.2.2
//!   ([`arx::arx_procedure`]: delay scan, order scan by AIC/FPE/BIC, pole-zero
//!   cancellations).
//! - [`iv`]: instrumental variables (consistent starts under coloured noise).
//! - [`pem`]: prediction-error minimisation for ARMAX, OE and BJ by
//!   Levenberg-Marquardt with analytic gradients; a [`pem::FitReport`] carries the
//!   [`pem::FitStatus`], iteration history and parameter standard deviations.
//! - [`tffit`]: continuous-time transfer function fitted to a frequency response
//!   (Sanathanan-Koerner, then Levenberg-Marquardt), with modes in Hz and damping.
//! - [`validate`]: fit % (thesis Eq 3.13) with zero or estimated initial state,
//!   k-step prediction, residual tests.
//! - [`hysteresis`]: Prandtl-Ishlinskii hysteresis and creep identified in front of a
//!   linear model, non-negative weights by constrained least squares (clarabel).
//! - [`modal`]: modes from a measured response (peaks with coherence, a fitted modal
//!   model: frequency, damping, residue).
//! - [`noise`]: amplitude spectra of sine-driven records, SNAR (thesis 2.7).
//!
//! Errors ([`SysidError`]) are for unusable input; a fit that runs but does not
//! converge returns its best iterate with a status.
//!
//! ```
//! use plant::Timebase;
//! use sysid::{IoData, PolyModel, Structure};
//! use sysid::pem::{oe, PemOptions};
//! use sysid::signals::white_noise;
//! use sysid::validate::{compare, InitialState};
//!
//! // A lightly damped second-order plant, y = B/F u + e.
//! let truth = PolyModel::new(Structure::Oe, &[], &[0.1, 0.05], &[], &[], &[-1.6, 0.9], 1, 1e-3);
//! let u = white_noise(4000, 1.0, 1);
//! let y: Vec<f64> = truth.simulate(&u).iter().zip(white_noise(4000, 0.05, 2))
//!     .map(|(a, e)| a + e).collect();
//! let data = IoData::new(u, y, Timebase::discrete(1e-3).unwrap()).unwrap();
//! let fit = oe(&data, 2, 2, 1, &PemOptions::default()).unwrap();
//! assert!(fit.status.converged());
//! assert!((fit.model.f[1] - (-1.6)).abs() < 0.01);
//! let c = compare(&fit.model, &data, InitialState::Zero).unwrap();
//! assert!(c.fit_percent > 80.0);
//!
//! // The whole thesis procedure (Welch, ARX scans, IV delay check, ARX/OE/BJ at the
//! // scan's orders and at these when they differ, choice).
//! let opts = sysid::procedure::Options { na: 2, nb: 2, nf: 2, ..Default::default() };
//! let found = sysid::procedure::identify(&data, None, &opts, &mut |_| {}).unwrap();
//! assert!(found.candidates.len() == 3 || found.candidates.len() == 6);
//! assert_eq!(found.model.unwrap().nk, 1);
//! ```

// Index loops mirror the formulas (R[i][j], lags t - k) more plainly than iterators.
#![allow(clippy::needless_range_loop)]

pub mod arx;
pub mod error;
pub mod filt;
pub mod hysteresis;
pub mod iddata;
pub mod iv;
pub mod lsq;
pub mod modal;
pub mod model;
pub mod noise;
pub(crate) mod par;
pub mod pem;
pub mod procedure;
pub mod signals;
pub mod spectra;
pub mod tffit;
pub mod validate;

pub use error::{Result, SysidError};
pub use iddata::IoData;
pub use model::{Orders, PolyModel, Structure};
