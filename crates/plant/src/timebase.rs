//! Continuous or discrete time, with the sampling period on every discrete system.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};

/// The time axis of a system: continuous (Laplace variable `s`) or sampled with a
/// period `ts_s` (z-transform variable `z = e^{s ts}`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Timebase {
    /// Continuous time.
    Continuous,
    /// Discrete time with sampling period `ts_s` seconds.
    Discrete {
        /// Sampling period in seconds.
        ts_s: f64,
    },
}

impl Timebase {
    /// A discrete timebase, checking that the period is positive and finite.
    pub fn discrete(ts_s: f64) -> Result<Self> {
        if ts_s.is_finite() && ts_s > 0.0 {
            Ok(Timebase::Discrete { ts_s })
        } else {
            Err(PlantError::BadPeriod(ts_s))
        }
    }

    /// The sampling period, or `None` for continuous time.
    pub fn ts_s(&self) -> Option<f64> {
        match self {
            Timebase::Continuous => None,
            Timebase::Discrete { ts_s } => Some(*ts_s),
        }
    }

    /// True for continuous time.
    pub fn is_continuous(&self) -> bool {
        matches!(self, Timebase::Continuous)
    }

    /// Whether two timebases are the same (periods equal to 1e-9 relative).
    pub fn same_as(&self, other: &Timebase) -> bool {
        match (self, other) {
            (Timebase::Continuous, Timebase::Continuous) => true,
            (Timebase::Discrete { ts_s: a }, Timebase::Discrete { ts_s: b }) => {
                (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
            }
            _ => false,
        }
    }

    /// Error unless `self` and `other` agree.
    pub fn check_same(&self, other: &Timebase) -> Result<()> {
        if self.same_as(other) {
            Ok(())
        } else {
            Err(PlantError::TimebaseMismatch(*self, *other))
        }
    }

    pub(crate) fn require_continuous(&self, operation: &'static str) -> Result<()> {
        match self {
            Timebase::Continuous => Ok(()),
            found => Err(PlantError::WrongTimebase {
                operation,
                expected: "continuous",
                found: *found,
            }),
        }
    }

    pub(crate) fn require_discrete(&self, operation: &'static str) -> Result<f64> {
        match self {
            Timebase::Discrete { ts_s } => Ok(*ts_s),
            found => Err(PlantError::WrongTimebase {
                operation,
                expected: "discrete",
                found: *found,
            }),
        }
    }
}

impl fmt::Display for Timebase {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Timebase::Continuous => write!(f, "continuous"),
            Timebase::Discrete { ts_s } => write!(f, "discrete (Ts = {ts_s:e} s)"),
        }
    }
}
