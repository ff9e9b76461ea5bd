//! Records from the tools labs record with: MATLAB MAT-files version 5 ([`mat`]), NumPy
//! `.npy` and `.npz` ([`npy`], the zip container in [`zip`]) and LabVIEW TDMS ([`tdms`]).
//!
//! Each reader parses the file into [`Group`]s of signals (a MAT-file's top level or one
//! struct, a `.npz` archive, a TDMS group) with whatever gives their timebase: a time
//! vector, a sample time or a rate, a start time; [`finish`] then makes the record's
//! [`Channel`]s with the checks every reader makes: a uniform, finite time vector as
//! long as the signals, one rate from the file or `--sample-rate`. The formats and the
//! layouts read are in docs/formats.md.
//!
//! Hostile input: every length, dimension or count the file claims is checked against
//! the bytes that are really there before anything is allocated for it; compressed data
//! (MAT `miCOMPRESSED`, deflated `.npz` members) is inflated with a bound,
//! [`decoded_limit`], as the MCAP reader bounds its chunks; nesting is limited to
//! [`MAX_DEPTH`].

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::record::{Channel, Skipped, round_rate};

pub mod mat;
mod mat_layout;
pub mod npy;
pub mod tdms;
pub mod zip;

#[cfg(test)]
mod tests;

/// Containers (structs, cells) nested deeper than this are refused.
pub const MAX_DEPTH: usize = 16;

/// The most bytes that compressed data in a file of `file_len` bytes may inflate to:
/// 64 times the file, at most 4 GiB (the MCAP reader's bound).
pub fn decoded_limit(file_len: usize) -> usize {
    file_len.saturating_mul(64).min(4 << 30)
}

/// The names of time vectors, in the order they are looked for.
pub const TIME_NAMES: [&str; 5] = ["time_s", "time", "t", "Time", "tout"];

/// The names of a sample time in seconds.
pub const TS_NAMES: [&str; 4] = ["Ts", "ts", "dt", "ts_s"];

/// The names of a sample rate in hertz.
pub const FS_NAMES: [&str; 4] = ["fs", "Fs", "sample_rate_hz", "fs_hz"];

/// A numeric signal of a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Signal {
    /// The channel name the flags match (`voltage`, `rec.voltage`, `y1`).
    pub name: String,
    /// Where it is in the file, for messages (`variable rec, field voltage`).
    pub place: String,
    /// Unit, when the file gives one.
    pub unit: Option<String>,
    /// Samples.
    pub values: Vec<f64>,
}

/// Where a group's timebase comes from.
#[derive(Debug, Clone, PartialEq)]
pub enum Timebase {
    /// Nothing in the file: `--sample-rate` is needed.
    None,
    /// A time vector in seconds, and where it is.
    Vector(String, Vec<f64>),
    /// A sample period in seconds, where it is, and the start time.
    Period(String, f64, f64),
}

/// Signals sharing one timebase.
#[derive(Debug, Clone, PartialEq)]
pub struct Group {
    /// Where the group is, for messages (`variable rec`, `group 'Measured'`).
    pub place: String,
    /// Its signals.
    pub signals: Vec<Signal>,
    /// Its timebase.
    pub time: Timebase,
    /// The start time in nanoseconds since 1970, exactly, when the file keeps it so.
    pub t0_ns: Option<u64>,
}

/// The error for `place` (`variable u`, `channel 'g'/'u'`) in `path`.
pub(crate) fn bad(path: &Path, place: impl Into<String>, message: impl Into<String>) -> Error {
    let place = place.into();
    Error::LabFile {
        path: path.to_path_buf(),
        place: (!place.is_empty()).then_some(place),
        message: message.into(),
    }
}

/// Read the whole of `path` (a record is read whole by every reader).
pub(crate) fn read_all(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })
}

/// The sample rate and start of a group: from its time vector (uniform and finite, as
/// long as every signal), its period, or `flag`.
fn rate_of(path: &Path, g: &Group, flag: Option<f64>) -> Result<(f64, f64)> {
    match &g.time {
        Timebase::Vector(place, t) => {
            let n = t.len();
            if let Some(i) = t.iter().position(|v| !v.is_finite()) {
                return Err(bad(
                    path,
                    place,
                    format!("time stamp {} at index {i} is not finite", t[i]),
                ));
            }
            if n < 2 {
                return Err(bad(
                    path,
                    place,
                    format!("{n} time stamps: at least 2 needed"),
                ));
            }
            let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
            if !(dt > 0.0) {
                return Err(bad(path, place, "the time stamps do not increase"));
            }
            if let Some(k) = (1..n).find(|&k| ((t[k] - t[k - 1]) - dt).abs() > 0.01 * dt) {
                return Err(bad(
                    path,
                    place,
                    format!(
                        "non-uniform time stamps: step {} s at index {k}, the mean step is {dt} s",
                        t[k] - t[k - 1]
                    ),
                ));
            }
            if let Some(s) = g.signals.iter().find(|s| s.values.len() != n) {
                return Err(bad(
                    path,
                    &s.place,
                    format!(
                        "{} samples, but the time vector ({place}) has {n}",
                        s.values.len()
                    ),
                ));
            }
            Ok((round_rate(1.0 / dt), t[0]))
        }
        Timebase::Period(place, ts, t0) => {
            if !(ts.is_finite() && *ts > 0.0) {
                return Err(bad(
                    path,
                    place,
                    format!("sample time {ts} s is not positive"),
                ));
            }
            Ok((round_rate(1.0 / ts), *t0))
        }
        Timebase::None => match flag {
            Some(fs) => Ok((fs, 0.0)),
            None => Err(bad(
                path,
                &g.place,
                format!(
                    "no time vector ({}) and no sample time ({}) or rate ({}): give the rate \
                     with --sample-rate",
                    TIME_NAMES.join(", "),
                    TS_NAMES.join(", "),
                    FS_NAMES.join(", ")
                ),
            )),
        },
    }
}

/// The record's channels from its groups, with the checks every reader makes (see the
/// module's doc). Finiteness of the samples is checked by [`crate::record::Record`].
pub fn finish(path: &Path, groups: Vec<Group>, flag: Option<f64>) -> Result<Vec<Channel>> {
    let mut out = Vec::new();
    for g in groups {
        if g.signals.is_empty() {
            continue;
        }
        let (fs, t0) = rate_of(path, &g, flag)?;
        for s in g.signals {
            out.push(Channel {
                name: s.name,
                unit: s.unit,
                sample_rate_hz: fs,
                t0_s: t0,
                t0_ns: g.t0_ns,
                values: s.values,
                stamps_s: None,
            });
        }
    }
    Ok(out)
}

/// Read a MAT-file, `.npy`, `.npz` or `.tdms` record (by the extension `ext`, lower
/// case): its numeric channels and the variables that were not read.
pub fn read(path: &Path, ext: &str, flag: Option<f64>) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    let (groups, skipped) = match ext {
        "mat" => mat_layout::read(path)?,
        "npy" => (npy::read_npy(path, None)?, Vec::new()),
        "npz" => npy::read_npz(path)?,
        "tdms" => tdms::read(path)?,
        _ => {
            return Err(Error::UnknownFormat {
                path: PathBuf::from(path),
                ext: ext.to_string(),
            });
        }
    };
    Ok((finish(path, groups, flag)?, skipped))
}

/// Whether `ext` (lower case) is one of the formats of this module.
pub fn is_lab_ext(ext: &str) -> bool {
    matches!(ext, "mat" | "npy" | "npz" | "tdms")
}

/// Little- or big-endian reading of a byte slice, checked: every read says whether the
/// bytes are there.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Cur<'a> {
    pub buf: &'a [u8],
    pub pos: usize,
    pub be: bool,
}

impl<'a> Cur<'a> {
    pub fn new(buf: &'a [u8], be: bool) -> Cur<'a> {
        Cur { buf, pos: 0, be }
    }

    /// Bytes left.
    pub fn left(&self) -> usize {
        self.buf.len() - self.pos
    }

    /// The next `n` bytes, or `None` if the slice ends first.
    pub fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len())?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Some(s)
    }

    fn arr<const N: usize>(&mut self) -> Option<[u8; N]> {
        let mut a: [u8; N] = self.take(N)?.try_into().ok()?;
        if self.be {
            a.reverse();
        }
        Some(a)
    }

    pub fn u16(&mut self) -> Option<u16> {
        self.arr().map(u16::from_le_bytes)
    }
    pub fn u32(&mut self) -> Option<u32> {
        self.arr().map(u32::from_le_bytes)
    }
    pub fn u64(&mut self) -> Option<u64> {
        self.arr().map(u64::from_le_bytes)
    }
    pub fn i64(&mut self) -> Option<i64> {
        self.arr().map(i64::from_le_bytes)
    }
}

/// Numeric element types shared by the formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Num {
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
}

impl Num {
    pub fn size(self) -> usize {
        match self {
            Num::I8 | Num::U8 => 1,
            Num::I16 | Num::U16 => 2,
            Num::I32 | Num::U32 | Num::F32 => 4,
            Num::I64 | Num::U64 | Num::F64 => 8,
        }
    }
}

/// `bytes` (a whole number of elements of `ty`) as f64, in the file's byte order.
pub(crate) fn to_f64(bytes: &[u8], ty: Num, be: bool) -> Vec<f64> {
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            bytes
                .chunks_exact($n)
                .map(|c| {
                    let a: [u8; $n] = c.try_into().expect("chunks_exact");
                    (if be {
                        <$t>::from_be_bytes(a)
                    } else {
                        <$t>::from_le_bytes(a)
                    }) as f64
                })
                .collect()
        };
    }
    match ty {
        Num::I8 => bytes.iter().map(|&b| b as i8 as f64).collect(),
        Num::U8 => bytes.iter().map(|&b| b as f64).collect(),
        Num::I16 => conv!(i16, 2),
        Num::U16 => conv!(u16, 2),
        Num::I32 => conv!(i32, 4),
        Num::U32 => conv!(u32, 4),
        Num::I64 => conv!(i64, 8),
        Num::U64 => conv!(u64, 8),
        Num::F32 => conv!(f32, 4),
        Num::F64 => conv!(f64, 8),
    }
}
