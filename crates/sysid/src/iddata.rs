//! [`IoData`]: one recorded experiment, the input of every estimator (as MATLAB's
//! `iddata`): the input `u`, the output `y`, their sampling period as a
//! [`plant::Timebase`], and the two channels' names and units.
//!
//! The constructor checks what every estimator needs (equal lengths, at least two
//! samples, finite values, a positive finite period), so that a record that exists is
//! usable and the estimators only check what is particular to them (enough samples for
//! their orders).
//!
//! ```
//! use plant::Timebase;
//! use sysid::iddata::IoData;
//!
//! let data = IoData::new(vec![0.0, 1.0, 0.0], vec![0.0, 0.0, 0.5], Timebase::discrete(20e-6)?)?
//!     .with_input("/u", Some("V"))
//!     .with_output("/y", Some("um"));
//! assert_eq!(data.len(), 3);
//! assert_eq!(data.sample_rate_hz(), 50_000.0);
//! assert_eq!(data.output().unit.as_deref(), Some("um"));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use plant::Timebase;
use serde::{Deserialize, Serialize};

use crate::error::check_finite;

/// Why samples cannot make an [`IoData`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DataError {
    /// Input and output differ in length.
    #[error("input has {input} samples but output has {output}: records must be aligned")]
    LengthMismatch {
        /// Input samples.
        input: usize,
        /// Output samples.
        output: usize,
    },
    /// Fewer than two samples.
    #[error("a record needs at least 2 samples, got {0}")]
    TooShort(usize),
    /// NaN or infinity.
    #[error("non-finite value in the {what} at sample {index}")]
    NonFinite {
        /// `"input"` or `"output"`.
        what: &'static str,
        /// First bad sample.
        index: usize,
    },
    /// The timebase is continuous, or its period is not positive and finite.
    #[error("a record needs a discrete timebase with a positive, finite period; got {0}")]
    BadTimebase(Timebase),
}

/// A channel's name and unit (e.g. `/y`, `um`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Channel {
    /// Name (topic or column).
    pub name: String,
    /// Unit, when known.
    pub unit: Option<String>,
}

impl Channel {
    /// The name with its unit in brackets, as reports print it: `/y [um]`, or `/y`.
    pub fn label(&self) -> String {
        match &self.unit {
            Some(u) => format!("{} [{u}]", self.name),
            None => self.name.clone(),
        }
    }
}

/// An input/output record sampled at one period (checked at construction).
#[derive(Debug, Clone, PartialEq)]
pub struct IoData {
    u: Vec<f64>,
    y: Vec<f64>,
    ts_s: f64,
    input: Channel,
    output: Channel,
}

impl IoData {
    /// A record from its samples and timebase; the channels are named `u` and `y`
    /// without units until [`IoData::with_input`] / [`IoData::with_output`].
    pub fn new(u: Vec<f64>, y: Vec<f64>, timebase: Timebase) -> Result<IoData, DataError> {
        let ts_s = match timebase {
            Timebase::Discrete { ts_s } if ts_s.is_finite() && ts_s > 0.0 => ts_s,
            tb => return Err(DataError::BadTimebase(tb)),
        };
        if u.len() != y.len() {
            return Err(DataError::LengthMismatch {
                input: u.len(),
                output: y.len(),
            });
        }
        if u.len() < 2 {
            return Err(DataError::TooShort(u.len()));
        }
        for (what, x) in [("input", &u), ("output", &y)] {
            if let Err(crate::SysidError::NonFinite { index, .. }) = check_finite(what, x) {
                return Err(DataError::NonFinite { what, index });
            }
        }
        Ok(IoData {
            u,
            y,
            ts_s,
            input: Channel {
                name: "u".into(),
                unit: None,
            },
            output: Channel {
                name: "y".into(),
                unit: None,
            },
        })
    }

    /// Name the input channel.
    pub fn with_input(mut self, name: &str, unit: Option<&str>) -> IoData {
        self.input = Channel {
            name: name.into(),
            unit: unit.map(Into::into),
        };
        self
    }

    /// Name the output channel.
    pub fn with_output(mut self, name: &str, unit: Option<&str>) -> IoData {
        self.output = Channel {
            name: name.into(),
            unit: unit.map(Into::into),
        };
        self
    }

    /// Input samples.
    pub fn u(&self) -> &[f64] {
        &self.u
    }

    /// Output samples.
    pub fn y(&self) -> &[f64] {
        &self.y
    }

    /// Number of samples (at least 2).
    pub fn len(&self) -> usize {
        self.u.len()
    }

    /// Always false: a record has at least two samples.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The timebase (always discrete).
    pub fn timebase(&self) -> Timebase {
        Timebase::Discrete { ts_s: self.ts_s }
    }

    /// The sampling period in seconds.
    pub fn ts_s(&self) -> f64 {
        self.ts_s
    }

    /// The sample rate in Hz, `1 / ts_s`, rounded to the integer when it is one to
    /// 1e-9 relative (so that a 50 kHz record's bins are multiples of exactly
    /// 50000 / n Hz, not of `1 / (1 / 50000)`).
    pub fn sample_rate_hz(&self) -> f64 {
        let fs = 1.0 / self.ts_s;
        if (fs - fs.round()).abs() < 1e-9 * fs {
            fs.round()
        } else {
            fs
        }
    }

    /// The input channel.
    pub fn input(&self) -> &Channel {
        &self.input
    }

    /// The output channel.
    pub fn output(&self) -> &Channel {
        &self.output
    }

    /// The samples back: `(u, y)`.
    pub fn into_samples(self) -> (Vec<f64>, Vec<f64>) {
        (self.u, self.y)
    }
}

/// A record from copies of `u` and `y` at period `ts_s`, for the crate's tests.
#[cfg(test)]
pub(crate) fn io(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid test record")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tb() -> Timebase {
        Timebase::Discrete { ts_s: 1e-3 }
    }

    #[test]
    fn constructor_refuses_what_no_estimator_can_use() {
        assert_eq!(
            IoData::new(vec![0.0; 3], vec![0.0; 4], tb()).unwrap_err(),
            DataError::LengthMismatch {
                input: 3,
                output: 4
            }
        );
        assert_eq!(
            IoData::new(vec![1.0], vec![1.0], tb()).unwrap_err(),
            DataError::TooShort(1)
        );
        assert_eq!(
            IoData::new(vec![0.0, 1.0, 2.0], vec![0.0, f64::NAN, 1.0], tb()).unwrap_err(),
            DataError::NonFinite {
                what: "output",
                index: 1
            }
        );
        assert_eq!(
            IoData::new(vec![f64::INFINITY, 0.0], vec![0.0, 1.0], tb()).unwrap_err(),
            DataError::NonFinite {
                what: "input",
                index: 0
            }
        );
        for bad in [
            Timebase::Continuous,
            Timebase::Discrete { ts_s: 0.0 },
            Timebase::Discrete { ts_s: -1e-3 },
            Timebase::Discrete { ts_s: f64::NAN },
        ] {
            assert!(matches!(
                IoData::new(vec![0.0; 2], vec![0.0; 2], bad).unwrap_err(),
                DataError::BadTimebase(_)
            ));
        }
    }

    #[test]
    fn channels_default_to_u_and_y_and_carry_units() {
        let d = IoData::new(vec![0.0; 2], vec![1.0; 2], tb()).unwrap();
        assert_eq!(
            (d.input().label(), d.output().label()),
            ("u".into(), "y".into())
        );
        let d = d.with_input("/u", Some("V")).with_output("/y", None);
        assert_eq!(d.input().label(), "/u [V]");
        assert_eq!(d.output().label(), "/y");
        assert_eq!(d.timebase(), tb());
    }

    #[test]
    fn sample_rate_is_the_integer_when_the_period_is_its_inverse() {
        // 1 / 2e-5 need not be 50000 to the last bit: the rate is reported as 50000.
        let d = IoData::new(
            vec![0.0; 2],
            vec![0.0; 2],
            Timebase::Discrete { ts_s: 2e-5 },
        )
        .unwrap();
        assert_eq!(d.sample_rate_hz(), 50_000.0);
        let d = IoData::new(vec![0.0; 2], vec![0.0; 2], Timebase::Discrete { ts_s: 0.3 }).unwrap();
        assert_eq!(d.sample_rate_hz(), 1.0 / 0.3);
    }
}
