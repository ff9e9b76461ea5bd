//! Damping and tracking controllers designed from a model or a measured response:
//! notch filters with a PI, integral resonant control (IRC) with an outer integral, and
//! positive position feedback (PPF) with an outer PI, each tuned by optimisation on the
//! loop that runs (the sampled loop at the controller period, the plant behind a ZOH).
//!
//! - [`responses`]: the responses a design must hold on, each `H P_d(e^{j w Ts})` on
//!   its own grid with its bounds: the model's (ZOH of amplifier x actuator), the model
//!   with every actuator mode shifted ([`perturb::frequency_scaled`]), and measured
//!   ones (an FRF CSV, with the amplifier multiplied in when the record was taken
//!   without it).
//! - [`structures`]: the three structures as general controllers
//!   ([`crate::controller::Controller`]), a parameter vector each, and their starts
//!   from the modes (the textbook rules: a notch on the mode, IRC's feed-through from the
//!   model's static gain, Aphale, Fleming & Moheimani 2007; PPF tuned to the mode).
//! - [`evaluate`]: the figures of a law on a response: bandwidth (-3 dB of r -> y),
//!   every gain and phase crossover with its margin, Ms, Mt; the exact closed-loop poles
//!   on a model.
//! - [`optimize`]: the largest nominal bandwidth subject to every response's bounds
//!   (Nelder-Mead on the logarithms of the parameters, penalties for the bounds, the
//!   closed-loop poles checked at each new best point), verified on the dense grid.
//! - [`noise`]: the noise objective: the smallest predicted RMS position noise at a
//!   bandwidth (or the largest bandwidth under a noise bound) under the same bounds,
//!   and the bandwidth / resolution trade-off curve of a structure (issue 16).

use serde::{Deserialize, Serialize};

pub mod batch;
pub mod evaluate;
pub mod judge;
pub mod noise;
pub mod optimize;
pub mod perturb;
pub mod plan;
pub mod responses;
pub mod spectral;
pub mod structures;

#[cfg(test)]
mod tests;

pub use evaluate::{Figures, figures};
pub use optimize::{DesignReport, DesignStatus, design};
pub use responses::{Response, ResponseKind};
pub use structures::{Method, ModeTarget};

/// Bounds a design must meet on one response.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Smallest |gain margin| (dB) over every phase crossover.
    pub gm_db: f64,
    /// Smallest phase margin (deg) over every gain crossover.
    pub pm_deg: f64,
    /// Largest sensitivity peak, if bounded.
    pub ms: Option<f64>,
}

impl Bounds {
    /// The nominal bounds of issue 13: GM >= 6 dB, PM >= 45 deg, Ms <= 1.6.
    pub const NOMINAL: Bounds = Bounds {
        gm_db: 6.0,
        pm_deg: 45.0,
        ms: Some(1.6),
    };
    /// The bounds with the modes shifted: GM >= 4 dB, PM >= 35 deg, Ms <= 3.
    pub const PERTURBED: Bounds = Bounds {
        gm_db: 4.0,
        pm_deg: 35.0,
        ms: Some(3.0),
    };
}

/// Options of a design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct DesignOptions {
    /// Bounds on the nominal responses (the model, measured responses).
    pub nominal: Bounds,
    /// Bounds on the shifted responses.
    pub perturbed: Bounds,
    /// About the most objective evaluations of the optimiser (default 1200).
    pub max_evaluations: usize,
    /// Optimiser restarts from the best point (default 1).
    pub restarts: usize,
}

impl Default for DesignOptions {
    fn default() -> Self {
        DesignOptions {
            nominal: Bounds::NOMINAL,
            perturbed: Bounds::PERTURBED,
            max_evaluations: 1200,
            restarts: 1,
        }
    }
}

impl DesignOptions {
    /// Check the options.
    pub fn validate(&self) -> crate::Result<()> {
        for b in [self.nominal, self.perturbed] {
            if !(b.gm_db >= 0.0 && b.gm_db.is_finite() && b.pm_deg >= 0.0 && b.pm_deg < 180.0)
                || b.ms.is_some_and(|m| !(m > 1.0 && m.is_finite()))
            {
                return Err(crate::ControlError::InvalidParameter {
                    name: "bounds",
                    reason: format!(
                        "GM {} dB, PM {} deg, Ms {:?}: GM >= 0, 0 <= PM < 180, Ms > 1",
                        b.gm_db, b.pm_deg, b.ms
                    ),
                });
            }
        }
        if self.max_evaluations < 10 {
            return Err(crate::ControlError::InvalidParameter {
                name: "max_evaluations",
                reason: format!("{} must be at least 10", self.max_evaluations),
            });
        }
        Ok(())
    }
}
