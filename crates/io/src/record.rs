//! Recorded experiments: named, uniformly sampled channels read from MCAP or CSV, and
//! the choice of the input and output channels for identification.
//!
//! Checks made here, each failing with a message that names the file and channel:
//! a `--sample-rate` within 1 mHz .. 1 GHz that agrees with the file's own rate when the
//! file has one, finite samples, one sample rate for both channels, aligned starts (an offset of a
//! whole number of samples is trimmed and reported), equal lengths (the common span is
//! kept and reported). Messages about channels list what the file has, including the
//! MCAP channels that were not read (not numeric, or not named).

use std::path::{Path, PathBuf};

use crate::csv_in;
use crate::error::{ChannelProblem, Error, Result};

/// One uniformly sampled channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Channel {
    /// Topic (MCAP) or column header (CSV).
    pub name: String,
    /// Unit from metadata or the header, when known.
    pub unit: Option<String>,
    /// Sample rate in Hz.
    pub sample_rate_hz: f64,
    /// Time of the first sample in seconds.
    pub t0_s: f64,
    /// The same in nanoseconds, exactly, when the file keeps time so (MCAP log times,
    /// often nanoseconds since 1970, whose f64 seconds are 0.24 us apart).
    pub t0_ns: Option<u64>,
    /// Samples.
    pub values: Vec<f64>,
}

/// A channel of the file that was not read, and why (not numeric, not named, empty).
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// Topic.
    pub name: String,
    /// Why it was not read, e.g. `not numeric: rcl_interfaces/msg/Log: ...`.
    pub why: String,
}

/// A file's channels.
#[derive(Debug, Clone)]
pub struct Record {
    /// Where it came from.
    pub path: PathBuf,
    /// Its numeric channels (those read).
    pub channels: Vec<Channel>,
    /// The channels that were not read.
    pub skipped: Vec<Skipped>,
}

/// Whether channel `name` is what the user's `wanted` names: the same, or the same
/// but for a leading `/`.
pub fn name_matches(name: &str, wanted: &str) -> bool {
    name == wanted || name.trim_start_matches('/') == wanted.trim_start_matches('/')
}

/// A checked input/output pair, ready for the estimators: the samples with their
/// timebase, channel names and units ([`sysid::IoData`]), and what was done to pair
/// them (channel choice, alignment), for the report.
#[derive(Debug, Clone)]
pub struct Selected {
    /// The samples, timebase, names and units.
    pub data: sysid::IoData,
    /// What was done to pair them (channel choice, alignment), for the report.
    pub notes: Vec<String>,
}

/// The sample rates `--sample-rate` may give, in Hz: 1 mHz to 1 GHz.
pub const SAMPLE_RATE_RANGE_HZ: (f64, f64) = (1e-3, 1e9);

/// A rate from `--sample-rate`, checked against [`SAMPLE_RATE_RANGE_HZ`] (the clap
/// parser only asks for a positive frequency: `1e300Hz` is one).
fn check_rate_flag(path: &Path, fs: f64) -> Result<()> {
    let (lo, hi) = SAMPLE_RATE_RANGE_HZ;
    if !(lo..=hi).contains(&fs) {
        return Err(Error::SampleRateRange {
            path: path.to_path_buf(),
            rate_hz: fs,
        });
    }
    Ok(())
}

/// The rate to use when the file has its own (`from_file`, from `what`) and the user may
/// have given `--sample-rate` too: they must agree within 1e-6 relative.
fn agree_rate(path: &Path, flag: Option<f64>, from_file: f64, what: &str) -> Result<f64> {
    match flag {
        Some(fs) if (fs - from_file).abs() > 1e-6 * from_file => Err(Error::SampleRateDisagrees {
            path: path.to_path_buf(),
            flag_hz: fs,
            file_hz: from_file,
            what: what.to_string(),
        }),
        _ => Ok(from_file),
    }
}

impl Record {
    /// Read a record, by extension: `.mcap`, or `.csv` (`sample_rate_hz` is needed for
    /// CSV files without a time column). Every numeric channel is read. A
    /// `sample_rate_hz` given for a file that has its own rate (MCAP, or a CSV time
    /// column) must agree with it.
    pub fn read(path: &Path, field: Option<&str>, sample_rate_hz: Option<f64>) -> Result<Record> {
        Record::read_only(path, field, sample_rate_hz, None)
    }

    /// Read what [`Record::select`] with `input` and `output` needs: with both named,
    /// only those MCAP channels are decoded (the others are listed as not read);
    /// otherwise every numeric channel, since the choice depends on how many there are.
    pub fn read_io(
        path: &Path,
        field: Option<&str>,
        sample_rate_hz: Option<f64>,
        input: Option<&str>,
        output: Option<&str>,
    ) -> Result<Record> {
        match (input, output) {
            (Some(i), Some(o)) => Record::read_only(path, field, sample_rate_hz, Some(&[i, o])),
            _ => Record::read_only(path, field, sample_rate_hz, None),
        }
    }

    /// [`Record::read`], decoding only the MCAP channels that `only` names (CSV files
    /// are read whole).
    pub fn read_only(
        path: &Path,
        field: Option<&str>,
        sample_rate_hz: Option<f64>,
        only: Option<&[&str]>,
    ) -> Result<Record> {
        if let Some(fs) = sample_rate_hz {
            check_rate_flag(path, fs)?;
        }
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let (channels, skipped) = match ext.as_str() {
            "mcap" => {
                let (channels, skipped) = super::mcap_in::read(path, field, only)?;
                for c in &channels {
                    agree_rate(
                        path,
                        sample_rate_hz,
                        c.sample_rate_hz,
                        &format!("rate of channel {} in the file", c.name),
                    )?;
                }
                (channels, skipped)
            }
            "csv" => (read_csv(path, sample_rate_hz)?, Vec::new()),
            e if crate::lab::is_lab_ext(e) => {
                let (channels, skipped) = crate::lab::read(path, e, sample_rate_hz)?;
                for c in &channels {
                    let what = format!("rate of channel {} in the file", c.name);
                    agree_rate(path, sample_rate_hz, c.sample_rate_hz, &what)?;
                }
                (channels, skipped)
            }
            _ => {
                return Err(Error::UnknownFormat {
                    path: path.to_path_buf(),
                    ext,
                });
            }
        };
        let rec = Record {
            path: path.to_path_buf(),
            channels,
            skipped,
        };
        if rec.channels.is_empty() {
            return Err(Error::NoNumericChannel {
                path: path.to_path_buf(),
                named: only.map(|n| n.join(" or ")),
                found: rec.list(),
            });
        }
        for c in &rec.channels {
            if let Some(i) = c.values.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite {
                    path: path.to_path_buf(),
                    channel: c.name.clone(),
                    value: c.values[i],
                    index: i,
                    t_s: c.t0_s + i as f64 / c.sample_rate_hz,
                });
            }
        }
        Ok(rec)
    }

    /// The channels for messages: name, samples, rate and unit of each one read, then
    /// those not read with the reason.
    fn list(&self) -> String {
        let skipped = self
            .skipped
            .iter()
            .map(|s| format!("{} ({})", s.name, s.why));
        let all: Vec<String> = self
            .channels
            .iter()
            .map(|c| {
                format!(
                    "{} ({} samples at {} Hz{})",
                    c.name,
                    c.values.len(),
                    c.sample_rate_hz,
                    c.unit
                        .as_deref()
                        .map(|u| format!(", {u}"))
                        .unwrap_or_default()
                )
            })
            .chain(skipped)
            .collect();
        crate::lab::listed(&all, "; ")
    }

    /// The input and output must be named: `one` when one was (and the other is not
    /// the only one left).
    fn name_them(&self, one: bool) -> Error {
        Error::NameChannels {
            path: self.path.clone(),
            one_named: one,
            count: self.channels.len(),
            found: self.list(),
        }
    }

    /// The channel called `name` (a leading `/` is optional); `flag` names the option
    /// it came from in the messages, which list the file's channels.
    pub fn find(&self, name: &str, flag: &str) -> Result<&Channel> {
        let hits: Vec<&Channel> = self
            .channels
            .iter()
            .filter(|c| name_matches(&c.name, name))
            .collect();
        match hits.len() {
            1 => Ok(hits[0]),
            n => Err(Error::Channel {
                path: self.path.clone(),
                name: name.to_string(),
                flag: flag.to_string(),
                problem: match self.skipped.iter().find(|s| name_matches(&s.name, name)) {
                    _ if n > 1 => ChannelProblem::Ambiguous,
                    Some(s) => ChannelProblem::NotRead(s.why.clone()),
                    None => ChannelProblem::Missing,
                },
                found: self.list(),
            }),
        }
    }

    /// Choose input and output. With neither named and exactly two channels, the first
    /// is the input (the report says so).
    pub fn select(&self, input: Option<&str>, output: Option<&str>) -> Result<Selected> {
        let mut notes = Vec::new();
        let (u, y) = match (input, output) {
            (Some(i), Some(o)) => (
                self.find(i, "--input-channel")?,
                self.find(o, "--output-channel")?,
            ),
            (Some(i), None) | (None, Some(i)) => {
                let named = self.find(
                    i,
                    if input.is_some() {
                        "--input-channel"
                    } else {
                        "--output-channel"
                    },
                )?;
                let others: Vec<&Channel> = self
                    .channels
                    .iter()
                    .filter(|c| c.name != named.name)
                    .collect();
                if others.len() != 1 {
                    return Err(self.name_them(true));
                }
                notes.push(format!("took {} as the other channel", others[0].name));
                if input.is_some() {
                    (named, others[0])
                } else {
                    (others[0], named)
                }
            }
            (None, None) => {
                if self.channels.len() != 2 {
                    return Err(self.name_them(false));
                }
                notes.push(format!(
                    "two channels: took {} as the input and {} as the output (override with --input-channel/--output-channel)",
                    self.channels[0].name, self.channels[1].name
                ));
                (&self.channels[0], &self.channels[1])
            }
        };
        if (input.is_none() || output.is_none()) && !self.skipped.is_empty() {
            let left: Vec<String> = self
                .skipped
                .iter()
                .map(|s| format!("{} ({})", s.name, s.why))
                .collect();
            notes.push(format!("left out: {}", left.join("; ")));
        }
        if u.name == y.name {
            return Err(Error::SameChannel {
                path: self.path.clone(),
                channel: u.name.clone(),
            });
        }
        let rel = (u.sample_rate_hz - y.sample_rate_hz).abs() / u.sample_rate_hz;
        if rel > 1e-6 {
            return Err(Error::RatesDiffer {
                path: self.path.clone(),
                channels: (u.name.clone(), y.name.clone()),
                rates_hz: (u.sample_rate_hz, y.sample_rate_hz),
            });
        }
        let ts = 1.0 / u.sample_rate_hz;
        let offset = match (u.t0_ns, y.t0_ns) {
            (Some(a), Some(b)) => (i128::from(b) - i128::from(a)) as f64 * 1e-9 / ts,
            _ => (y.t0_s - u.t0_s) / ts,
        };
        let shift = offset.round();
        if (offset - shift).abs() > 0.01 {
            return Err(Error::NotAligned {
                path: self.path.clone(),
                channels: (u.name.clone(), y.name.clone()),
                offset_samples: offset,
            });
        }
        let (mut us, mut ys) = (&u.values[..], &y.values[..]);
        let shift = shift as i64;
        if shift > 0 {
            us = &us[(shift as usize).min(us.len())..];
            notes.push(format!(
                "{} starts {shift} samples after {}: dropped the first {shift} input samples",
                y.name, u.name
            ));
        } else if shift < 0 {
            ys = &ys[((-shift) as usize).min(ys.len())..];
            notes.push(format!(
                "{} starts {n} samples after {}: dropped the first {n} output samples",
                u.name,
                y.name,
                n = -shift
            ));
        }
        let n = us.len().min(ys.len());
        if us.len() != ys.len() {
            notes.push(format!(
                "lengths differ ({} input, {} output samples after alignment): kept the common {n}",
                us.len(),
                ys.len()
            ));
        }
        let timebase = plant::Timebase::discrete(ts).map_err(|source| Error::Timebase {
            path: self.path.clone(),
            source,
        })?;
        let data = sysid::IoData::new(us[..n].to_vec(), ys[..n].to_vec(), timebase)
            .map_err(|source| Error::Data {
                path: self.path.clone(),
                source,
            })?
            .with_input(&u.name, u.unit.as_deref())
            .with_output(&y.name, y.unit.as_deref());
        Ok(Selected { data, notes })
    }
}

/// A rate within 1e-9 of a whole number of hertz is that number: time stamps printed
/// in decimal, or a rate written as `1 / ts`, miss it by an ulp.
pub fn round_rate(fs: f64) -> f64 {
    if (fs - fs.round()).abs() < 1e-9 * fs {
        fs.round()
    } else {
        fs
    }
}

/// Read every numeric column of a CSV file with a header ([`csv_in::read_table`]'s
/// rules). The time column (`time_s`, or `time`, `t`, with a unit as in `time [ms]`)
/// gives the sample rate and must be uniform; `sample_rate_hz`, when given too, must
/// agree with it. Without a time column `sample_rate_hz` must be given.
pub fn read_csv(path: &Path, sample_rate_hz: Option<f64>) -> Result<Vec<Channel>> {
    let mut table = csv_in::read_table(path)?;
    let n = table.lines.len();
    let csv_err = |row: Option<u64>, message: String| Error::Csv {
        path: path.to_path_buf(),
        row,
        message,
    };
    let (fs, t0) = match (table.time, sample_rate_hz) {
        (Some(tc), flag) => {
            let t = &table.columns[tc];
            let name = &table.headers[tc];
            let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
            if !(dt > 0.0) {
                return Err(csv_err(None, format!("column {name} does not increase")));
            }
            if let Some(k) = (1..n).find(|&k| ((t[k] - t[k - 1]) - dt).abs() > 0.01 * dt) {
                return Err(csv_err(
                    None,
                    format!(
                        "non-uniform time stamps in column {name}: step {} s at line {}, the mean step is {dt} s",
                        t[k] - t[k - 1],
                        table.lines[k]
                    ),
                ));
            }
            // Time columns printed in decimal make 1/dt miss a round rate by an ulp.
            let fs = round_rate(1.0 / dt);
            let what = format!("time stamps in column {name}");
            (agree_rate(path, flag, fs, &what)?, t[0])
        }
        (None, Some(fs)) => (fs, 0.0),
        (None, None) => {
            return Err(csv_err(
                None,
                format!(
                    "no time column (time_s) in the header ({}): give the rate with --sample-rate",
                    table.headers.join(", ")
                ),
            ));
        }
    };
    let t_col = table.time;
    let columns = std::mem::take(&mut table.columns);
    Ok(table
        .headers
        .iter()
        .zip(columns)
        .enumerate()
        .filter(|(j, _)| Some(*j) != t_col)
        .map(|(_, (h, values))| {
            let (name, unit) = csv_in::name_unit(h);
            Channel {
                name,
                unit,
                sample_rate_hz: fs,
                t0_s: t0,
                t0_ns: None,
                values,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests;
