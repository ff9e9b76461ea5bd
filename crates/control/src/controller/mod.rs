//! General linear controllers: a structure of named parts that reduces to the one
//! discrete two-degree-of-freedom law the sampled loop runs,
//!
//! ```text
//!  u_k = Cr(z) r_k - Cy(z) y_k
//! ```
//!
//! at the loop period `Ts`, `r` the reference and `y` the measurement (sensor frame).
//!
//! The structure ([`Controller`]):
//!
//! ```text
//!  r --[reference parts F]--(+)--[tracking parts T1 T2 ...]-- v --+
//!                           | -                                    |
//!  y -----------------------+                        inner loop K (optional):
//!                                   series:    u = K (v -/+ y~)        (IRC)
//!                                   parallel:  u = v -/+ K y~          (PPF, damping feedback)
//!                                   y~ = y + Df u                      (IRC's feed-through)
//! ```
//!
//! A PID-family part in the tracking chain keeps its own two degrees of freedom: its
//! derivative on the measurement acts on `y` (thesis Fig 4.16), the rest on the signal
//! it is given. Without an inner loop and with one PID part, `Cr = C1` and
//! `Cy = C1 + C2` of [`crate::discrete::DiscretePid::coefficients`].
//!
//! Discretisation, per part (stated in [`PartKind`]): a PID by the loop's own law
//! (forward Euler integrator, backward Euler derivative: [`crate::discrete`]), an
//! integrator `k / s` by ZOH (`k Ts z^-1 / (1 - z^-1)`, the same as the PID's), notches,
//! second-order filters and lead-lags by Tustin prewarped at their centre frequency,
//! a general continuous zpk by the method it names (ZOH or Tustin with an optional
//! prewarp), second-order sections as given (at the loop period).
//!
//! [`Controller::discretize`] gives a [`DiscreteController`]: a state-space
//! realisation with two inputs (`r`, `y`) that the loop steps, each part's states
//! appearing once, and the second-order sections of `Cr` and `Cy` that a controller
//! file records and `piezoctl export` writes.
//!
//! No anti-windup: the loop clamps the command to its limits and the law's states run
//! on the unclamped linear law (a PID-family controller alone keeps its anti-windup by
//! running as [`crate::sampled::Drive::Closed`]).
//!
//! ```
//! use control::controller::{Controller, Part, PartKind};
//! use control::Pid;
//! let c = Controller::series(vec![
//!     Part::new("notch 1", PartKind::Notch { f_hz: 2440.0, zeta_zero: 0.015, zeta_pole: 1.0 }),
//!     Part::new("PI", PartKind::Pid(Pid::pi(0.864, 2894.0))),
//! ]);
//! let d = c.discretize(20e-6).unwrap();
//! assert_eq!(d.cr.sections.len(), 2);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};
use crate::pid::Pid;

mod build;
pub(crate) use build::part_ss;
pub mod fixed;
mod law;
mod sos;

pub use law::{DiscreteController, LawState, StateSpace2};
pub use sos::{Section, Sos};

/// A general linear controller: reference prefilter, tracking chain, inner loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Controller {
    /// Parts in series on the reference alone (a prefilter `F`; none: `F = 1`).
    #[serde(default)]
    pub reference: Vec<Part>,
    /// Parts in series on the error `F r - y` (none: unit gain).
    #[serde(default)]
    pub tracking: Vec<Part>,
    /// An inner loop closed on the measurement, around the tracking chain's output.
    #[serde(default)]
    pub inner: Option<InnerLoop>,
}

/// A named part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Part {
    /// A name a person reads ("notch 1", "PI", "PPF mode 1").
    pub name: String,
    /// What it is (flattened: a file writes `kind = "notch"` beside the name).
    #[serde(flatten)]
    pub kind: PartKind,
}

/// The parts a controller is made of, each with its discretisation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum PartKind {
    /// A static gain `k` (exact).
    Gain {
        /// The gain.
        k: f64,
    },
    /// A PID-family controller, discretised as the loop runs it ([`crate::discrete`]).
    Pid(Pid),
    /// An integrator `k / s`, by ZOH: `k Ts z^-1 / (1 - z^-1)` (IRC's damping
    /// integrator, an outer integral tracking controller).
    Integrator {
        /// The gain `k` (1/s times the signal's units).
        k: f64,
    },
    /// A notch `(s^2 + 2 zeta_zero w s + w^2) / (s^2 + 2 zeta_pole w s + w^2)`, unit DC
    /// gain, `w = 2 pi f_hz`; Tustin prewarped at `f_hz` (the depth lands on `f_hz`).
    Notch {
        /// Centre frequency (Hz), below Nyquist.
        f_hz: f64,
        /// Damping of the zeros (0: infinite depth).
        zeta_zero: f64,
        /// Damping of the poles (> 0).
        zeta_pole: f64,
    },
    /// A second-order low-pass `gain w^2 / (s^2 + 2 zeta w s + w^2)`, `w = 2 pi f_hz`
    /// (PPF's compensator, a roll-off filter); Tustin prewarped at `f_hz`.
    SecondOrder {
        /// Natural frequency (Hz), below Nyquist.
        f_hz: f64,
        /// Damping (> 0).
        zeta: f64,
        /// DC gain.
        gain: f64,
    },
    /// A lead-lag `gain (s / wz + 1) / (s / wp + 1)`; Tustin prewarped at
    /// `sqrt(f_zero f_pole)`, where its phase peaks.
    LeadLag {
        /// Zero frequency (Hz).
        f_zero_hz: f64,
        /// Pole frequency (Hz).
        f_pole_hz: f64,
        /// DC gain.
        gain: f64,
    },
    /// A continuous transfer function in zero-pole-gain form (proper), discretised by
    /// `method`.
    Zpk {
        /// The model (continuous).
        zpk: plant::Zpk,
        /// ZOH or Tustin (prewarped or not).
        method: plant::discretize::Method,
    },
    /// Second-order sections given at the loop period (used as they are).
    Sos(Sos),
}

/// Which way the inner loop feeds the measurement back.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Feedback {
    /// `-y~` (the usual sign).
    #[default]
    Negative,
    /// `+y~` (positive position feedback).
    Positive,
}

/// Where the inner compensator `K` sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Placement {
    /// `u = K (v -/+ y~)`: the tracking output is the inner loop's reference (IRC with
    /// an outer tracking integrator).
    Series,
    /// `u = v -/+ K y~`: the compensator's output is added to the command (PPF).
    #[default]
    Parallel,
}

/// An inner (damping) loop closed on the measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InnerLoop {
    /// A name a person reads ("IRC", "PPF").
    pub name: String,
    /// The compensator `K`, parts in series.
    pub parts: Vec<Part>,
    /// The feed-through `Df`: `K` sees `y~ = y + Df u` (IRC, Aphale, Fleming & Moheimani
    /// 2007); 0 for none.
    #[serde(default)]
    pub feedthrough: f64,
    /// The sign of the measurement's feedback.
    #[serde(default)]
    pub feedback: Feedback,
    /// Where `K` sits.
    #[serde(default)]
    pub placement: Placement,
}

impl Part {
    /// A part named `name`.
    pub fn new(name: &str, kind: PartKind) -> Part {
        Part {
            name: name.to_string(),
            kind,
        }
    }
}

impl Controller {
    /// Parts in series on the error, no prefilter, no inner loop.
    pub fn series(tracking: Vec<Part>) -> Controller {
        Controller {
            reference: vec![],
            tracking,
            inner: None,
        }
    }

    /// A PID-family controller as a general one (the same law, without anti-windup).
    pub fn from_pid(pid: &Pid) -> Controller {
        Controller::series(vec![Part::new("PID", PartKind::Pid(*pid))])
    }

    /// The only part when the controller is a single PID-family part (no prefilter,
    /// no inner loop): such a controller runs through the PID law with its anti-windup.
    pub fn as_pid(&self) -> Option<Pid> {
        match (&self.reference[..], &self.tracking[..], &self.inner) {
            (
                [],
                [
                    Part {
                        kind: PartKind::Pid(p),
                        ..
                    },
                ],
                None,
            ) => Some(*p),
            _ => None,
        }
    }

    /// Every part with where it sits ("reference", "tracking", "inner").
    pub fn parts(&self) -> impl Iterator<Item = (&'static str, &Part)> {
        let inner = self.inner.iter().flat_map(|l| l.parts.iter());
        self.reference
            .iter()
            .map(|p| ("reference", p))
            .chain(self.tracking.iter().map(|p| ("tracking", p)))
            .chain(inner.map(|p| ("inner", p)))
    }

    /// The law at the loop period `ts_s`: realisation and sections (checked: finite
    /// parameters, frequencies below Nyquist, sections at `ts_s`, a well-posed inner
    /// loop).
    pub fn discretize(&self, ts_s: f64) -> Result<DiscreteController> {
        if !(ts_s > 0.0 && ts_s.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "ts_s",
                reason: format!("controller period {ts_s} s must be positive"),
            });
        }
        DiscreteController::new(self.realise(ts_s)?)
    }

    /// The realisation alone (what the loop steps), without the sections.
    pub fn realise(&self, ts_s: f64) -> Result<StateSpace2> {
        if !(ts_s > 0.0 && ts_s.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "ts_s",
                reason: format!("controller period {ts_s} s must be positive"),
            });
        }
        build::realise(self, ts_s)
    }
}

#[cfg(test)]
mod tests;
