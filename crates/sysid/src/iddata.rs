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

pub(crate) mod finite;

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
    /// A sample window that the record does not hold, or that holds fewer than two
    /// samples.
    #[error(
        "window {start}..{end} (samples) of a record of {len} samples: expected 0 <= START < END <= {len}, at least 2 samples"
    )]
    BadWindow {
        /// First sample asked for.
        start: usize,
        /// One past the last (exclusive end).
        end: usize,
        /// The record's length.
        len: usize,
    },
}

/// One end of a sample window: a sample index, or a time from the record's start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bound {
    /// Sample index (0 is the first sample).
    Sample(usize),
    /// Seconds from the first sample (sample `round(t / ts_s)`).
    Seconds(f64),
}

/// A sample window `START:END`, END exclusive; a missing end is the record's.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Window {
    /// First sample (default 0).
    pub start: Option<Bound>,
    /// One past the last sample (default the record's length).
    pub end: Option<Bound>,
}

/// The trend taken out of each channel by [`IoData::detrended`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Detrend {
    /// Nothing.
    #[default]
    None,
    /// Each channel's mean.
    Mean,
    /// Each channel's least-squares straight line (MATLAB `detrend`).
    Linear,
}

/// What [`IoData::detrended`] took out: `offset + slope * t` per channel (`t` in
/// seconds from the first sample), in the channels' units.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Trend {
    /// Input offset.
    pub u_offset: f64,
    /// Input slope (per second).
    pub u_slope: f64,
    /// Output offset.
    pub y_offset: f64,
    /// Output slope (per second).
    pub y_slope: f64,
}

/// The least-squares line `a + b t` of `x` against `t = i ts_s`, or the mean (`b = 0`).
fn line(x: &[f64], ts_s: f64, linear: bool) -> (f64, f64) {
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    if !linear {
        return (mean, 0.0);
    }
    // Centred sample index c = i - (n-1)/2: sum c = 0, sum c^2 = n (n^2 - 1) / 12.
    let mid = (n - 1.0) / 2.0;
    let scc = n * (n * n - 1.0) / 12.0;
    let sxc: f64 = x
        .iter()
        .enumerate()
        .map(|(i, v)| (i as f64 - mid) * (v - mean))
        .sum();
    let slope_per_sample = sxc / scc;
    (mean - slope_per_sample * mid, slope_per_sample / ts_s)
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
pub struct IoData {
    /// `u` and `y` listed as finite while the record lives (`None` after
    /// [`IoData::detrended`] made a non-finite sample). First, so that the listing ends
    /// before the buffers are freed ([`finite`]).
    finite: Option<[finite::Mark; 2]>,
    u: Vec<f64>,
    y: Vec<f64>,
    ts_s: f64,
    input: Channel,
    output: Channel,
}

impl std::fmt::Debug for IoData {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoData")
            .field("u", &self.u)
            .field("y", &self.y)
            .field("ts_s", &self.ts_s)
            .field("input", &self.input)
            .field("output", &self.output)
            .finish()
    }
}

impl PartialEq for IoData {
    fn eq(&self, o: &IoData) -> bool {
        (&self.u, &self.y, self.ts_s, &self.input, &self.output)
            == (&o.u, &o.y, o.ts_s, &o.input, &o.output)
    }
}

impl Clone for IoData {
    fn clone(&self) -> IoData {
        let mut c = IoData::of_checked(self.u.clone(), self.y.clone(), self.ts_s);
        if self.finite.is_none() {
            c.finite = None;
        }
        c.input = self.input.clone();
        c.output = self.output.clone();
        c
    }
}

impl IoData {
    /// A record of samples known to be finite (copies of a record's), its buffers
    /// listed as such; channels `u` and `y`.
    fn of_checked(u: Vec<f64>, y: Vec<f64>, ts_s: f64) -> IoData {
        IoData {
            finite: Some([finite::Mark::new(&u), finite::Mark::new(&y)]),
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
        }
    }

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
        Ok(IoData::of_checked(u, y, ts_s))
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

    /// The sample index of a window bound (times rounded to the nearest sample).
    fn index(&self, b: Bound) -> usize {
        match b {
            Bound::Sample(i) => i,
            Bound::Seconds(t) => {
                let k = (t / self.ts_s).round();
                if k.is_finite() && k >= 0.0 {
                    // Saturates at usize::MAX for a time beyond any record: refused.
                    k as usize
                } else {
                    usize::MAX
                }
            }
        }
    }

    /// The samples `START..END` of the window (END exclusive), with the same channels.
    pub fn window(&self, w: &Window) -> Result<IoData, DataError> {
        let len = self.len();
        let start = w.start.map_or(0, |b| self.index(b));
        let end = w.end.map_or(len, |b| self.index(b));
        if start >= end || end > len || end - start < 2 {
            return Err(DataError::BadWindow { start, end, len });
        }
        let mut w = IoData::of_checked(
            self.u[start..end].to_vec(),
            self.y[start..end].to_vec(),
            self.ts_s,
        );
        if self.finite.is_none() {
            w.finite = None;
        }
        w.input = self.input.clone();
        w.output = self.output.clone();
        Ok(w)
    }

    /// The record with each channel's mean or straight line taken out, and what was
    /// taken out.
    pub fn detrended(mut self, d: Detrend) -> (IoData, Trend) {
        if d == Detrend::None {
            return (self, Trend::default());
        }
        // The samples change: unlisted first, listed again below if still finite.
        let was_finite = self.finite.take().is_some();
        let linear = d == Detrend::Linear;
        let ts = self.ts_s;
        let remove = |x: &mut [f64]| {
            let (a, b) = line(x, ts, linear);
            for (i, v) in x.iter_mut().enumerate() {
                *v -= a + b * ts * i as f64;
            }
            (a, b)
        };
        let (u_offset, u_slope) = remove(&mut self.u);
        let (y_offset, y_slope) = remove(&mut self.y);
        // Finite samples less a finite line overflow only near f64::MAX: checked once
        // here rather than by every estimator.
        if was_finite
            && check_finite("input", &self.u).is_ok()
            && check_finite("output", &self.y).is_ok()
        {
            self.finite = Some([finite::Mark::new(&self.u), finite::Mark::new(&self.y)]);
        }
        (
            self,
            Trend {
                u_offset,
                u_slope,
                y_offset,
                y_slope,
            },
        )
    }

    /// The samples back: `(u, y)`.
    pub fn into_samples(self) -> (Vec<f64>, Vec<f64>) {
        let IoData { finite, u, y, .. } = self;
        // Unlisted before the caller may write the buffers.
        drop(finite);
        (u, y)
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
    fn windows_in_samples_and_seconds_and_their_refusals() {
        let d = IoData::new((0..10).map(f64::from).collect(), vec![1.0; 10], tb()).unwrap();
        let w = d
            .window(&Window {
                start: Some(Bound::Sample(2)),
                end: Some(Bound::Seconds(5e-3)),
            })
            .unwrap();
        assert_eq!(w.u(), &[2.0, 3.0, 4.0]);
        assert_eq!(d.window(&Window::default()).unwrap(), d);
        for (start, end) in [(5, 5), (6, 5), (0, 11), (3, 4)] {
            let e = d
                .window(&Window {
                    start: Some(Bound::Sample(start)),
                    end: Some(Bound::Sample(end)),
                })
                .unwrap_err();
            assert_eq!(
                e,
                DataError::BadWindow {
                    start,
                    end,
                    len: 10
                }
            );
        }
        assert!(
            d.window(&Window {
                start: Some(Bound::Seconds(-1.0)),
                end: None
            })
            .is_err()
        );
    }

    #[test]
    fn detrending_removes_the_mean_or_the_line_exactly() {
        // y = 3 + 2 t (t in s at 1 ms) plus a zero-mean, zero-slope part.
        let wig = [1.0, -1.0, -1.0, 1.0];
        let y: Vec<f64> = (0..4)
            .map(|i| 3.0 + 2.0 * 1e-3 * i as f64 + wig[i])
            .collect();
        let d = IoData::new(vec![1.0, 2.0, 3.0, 4.0], y, tb()).unwrap();
        let (m, t) = d.clone().detrended(Detrend::Mean);
        assert!((t.u_offset - 2.5).abs() < 1e-12 && t.u_slope == 0.0);
        assert!(m.u().iter().sum::<f64>().abs() < 1e-12);
        let (l, t) = d.detrended(Detrend::Linear);
        assert!((t.y_offset - 3.0).abs() < 1e-12, "{t:?}");
        assert!((t.y_slope - 2.0).abs() < 1e-9, "{t:?}");
        assert!((t.u_slope - 1000.0).abs() < 1e-9, "{t:?}");
        for (a, b) in l.y().iter().zip(wig) {
            assert!((a - b).abs() < 1e-12);
        }
        assert!(l.u().iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn a_records_samples_are_read_for_finiteness_once_and_only_while_it_lives() {
        use crate::SysidError;
        use crate::error::{SCANS, check_finite};
        let scans = || SCANS.with(|n| n.get());
        let d = IoData::new(vec![1.0, 2.0, 3.0], vec![0.0, 1.0, 2.0], tb()).unwrap();
        let n0 = scans();
        // The estimators' checks of the record's samples, of parts of them, of a
        // window's and a copy's, do not read them again; other slices are read.
        let w = d
            .window(&Window {
                start: Some(Bound::Sample(1)),
                end: None,
            })
            .unwrap();
        let c = d.clone();
        for x in [d.u(), &d.y()[1..], w.u(), c.y()] {
            check_finite("input", x).unwrap();
        }
        assert_eq!(scans(), n0);
        check_finite("input", &[1.0, 2.0]).unwrap();
        assert_eq!(scans(), n0 + 1);
        // Samples given back, or of a dropped record, are not listed any more: written
        // non-finite, they are refused.
        let at = c.u().as_ptr() as usize;
        assert!(finite::listed(at));
        drop(c);
        assert!(!finite::listed(at));
        let (mut u, _) = d.into_samples();
        u[1] = f64::NAN;
        assert_eq!(
            check_finite("input", &u),
            Err(SysidError::NonFinite {
                what: "input",
                index: 1
            })
        );
        // Detrended samples are checked once more, and listed only if finite.
        let (m, _) = w.detrended(Detrend::Linear);
        let n1 = scans();
        check_finite("input", m.u()).unwrap();
        assert_eq!(scans(), n1);
        let big = IoData::new(vec![f64::MAX, f64::MAX, 0.0], vec![0.0; 3], tb()).unwrap();
        let (inf, _) = big.detrended(Detrend::Mean);
        assert!(check_finite("input", inf.u()).is_err());
        assert!(check_finite("input", inf.clone().u()).is_err());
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
