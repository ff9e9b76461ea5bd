//! Recorded experiments: named, uniformly sampled channels read from MCAP or CSV, and
//! the choice of the input and output channels for identification.
//!
//! Checks made here, each failing with a message that names the file and channel:
//! a `--sample-rate` within 1 mHz .. 1 GHz that agrees with the file's own rate when the
//! file has one, finite samples, one sample rate for both channels, aligned starts (an offset of a
//! whole number of samples is trimmed and reported), equal lengths (the common span is
//! kept and reported). Channels stamped sample by sample (ROS 2 bags, CSV time columns
//! with jitter) are put on one uniform grid by [`align`] (nearest sample, the jitter
//! measured and reported; `--sample-rate` then states the nominal rate). Messages about
//! channels list what the file has (at most [`csv_in::LIST_MAX`] of them), including the
//! MCAP channels that were not read (not numeric, or not named).

use std::path::{Path, PathBuf};

use crate::csv_in;
use crate::error::{ChannelProblem, Error, Result};

pub mod align;
pub mod input;
pub(crate) mod par;
mod select;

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
    /// The time of each sample in seconds after the first, when the file stamps every
    /// sample on its own (per-sample MCAP messages, a CSV time column with jitter);
    /// `None` when the samples are uniform by construction (the rate and start say it
    /// all). Such stamps may jitter: [`align`] puts them on a grid.
    pub stamps_s: Option<Vec<f64>>,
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
    /// What reading it did that a report should say (e.g. a CSV's dropped index column).
    pub notes: Vec<String>,
    /// The rate `--sample-rate` gave, which stamped channels are put on.
    pub nominal_rate_hz: Option<f64>,
    /// Whether the rate is physical: `false` for a CSV with neither a time column nor a
    /// `--sample-rate`, whose samples are taken one per unit time ("1 Hz"): frequencies
    /// are then in cycles/sample.
    pub physical_rate: bool,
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
    /// Whether the sample rate is physical (see [`Record::physical_rate`]); when not, the
    /// timebase's period is one sample and frequencies are in cycles/sample.
    pub physical_rate: bool,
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
    /// Read a record, by extension: `.mcap`, or `.csv` (also `.txt`, `.tsv`, as LabVIEW
    /// and spreadsheets name them; `sample_rate_hz` gives the rate of CSV files without
    /// a time column). Every numeric channel is read. A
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
        let mut notes = Vec::new();
        let (mut channels, skipped) = match ext.as_str() {
            "mcap" => {
                let (channels, skipped) = super::mcap_in::read(path, field, only)?;
                for c in channels.iter().filter(|c| c.stamps_s.is_none()) {
                    agree_rate(
                        path,
                        sample_rate_hz,
                        c.sample_rate_hz,
                        &format!("rate of channel {} in the file", c.name),
                    )?;
                }
                (channels, skipped)
            }
            "csv" | "txt" | "tsv" => {
                let (channels, csv_notes) = read_csv(path, sample_rate_hz)?;
                notes = csv_notes;
                (channels, Vec::new())
            }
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
        // Stamped channels go on the nominal grid when there is one: each stamp must lie
        // within align::MAX_JITTER of it.
        if let Some(fs) = sample_rate_hz {
            let stamped: Vec<(&Channel, f64)> = channels
                .iter()
                .filter(|c| c.stamps_s.is_some())
                .map(|c| (c, 0.0))
                .collect();
            let fits = align::fits(&stamped, 1.0 / fs);
            let stamped = channels.iter_mut().filter(|c| c.stamps_s.is_some());
            for (c, f) in stamped.zip(fits) {
                if f.max > align::MAX_JITTER {
                    let source =
                        format!("--sample-rate; the stamps give {:.4} Hz", c.sample_rate_hz);
                    return Err(jitter_error(path, c, &f, fs, &source));
                }
                c.sample_rate_hz = fs;
            }
        }
        let physical_rate = !notes.iter().any(|n| n.starts_with(NO_RATE));
        let rec = Record {
            path: path.to_path_buf(),
            channels,
            skipped,
            notes,
            nominal_rate_hz: sample_rate_hz,
            physical_rate,
        };
        if rec.channels.is_empty() {
            return Err(Error::NoNumericChannel {
                path: path.to_path_buf(),
                named: only.map(|n| n.join(" or ")),
                found: rec.list(),
            });
        }
        // One channel per core; the first channel's non-finite sample is reported.
        let big = rec.channels.iter().map(|c| c.values.len()).sum::<usize>() >= par::PAR_MIN;
        let chans: Vec<&Channel> = rec.channels.iter().collect();
        let firsts = par::map(big, chans, |c| sysid::error::first_non_finite(&c.values));
        for (c, first) in rec.channels.iter().zip(firsts) {
            if let Some(i) = first {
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
        let all = self.channels.len() + self.skipped.len();
        let mut s = self
            .channels
            .iter()
            .map(|c| {
                format!(
                    "{} ({} samples at {}{})",
                    c.name,
                    c.values.len(),
                    if self.physical_rate {
                        format!("{} Hz", c.sample_rate_hz)
                    } else {
                        "no stated rate".into()
                    },
                    c.unit
                        .as_deref()
                        .map(|u| format!(", {u}"))
                        .unwrap_or_default()
                )
            })
            .chain(skipped)
            .take(csv_in::LIST_MAX)
            .collect::<Vec<_>>()
            .join("; ");
        if all > csv_in::LIST_MAX {
            s.push_str(&format!("; and {} more", all - csv_in::LIST_MAX));
        }
        s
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
}

/// A note of [`read_csv`] for a file with no rate: its first words.
const NO_RATE: &str = "no time column and no --sample-rate";

/// Stamps of `c` further than [`align::MAX_JITTER`] from the grid at `fs` Hz (from
/// `source`).
fn jitter_error(path: &Path, c: &Channel, f: &align::Fit, fs: f64, source: &str) -> Error {
    Error::Stamps {
        path: path.to_path_buf(),
        channel: c.name.clone(),
        message: format!(
            "sample {} is {} of a period from a uniform grid at {fs} Hz ({source}); at most {} \
             is accepted (a stamp jitter of +-5 % passes, a dropped sample or a drift from the \
             rate does not)",
            f.at,
            align::pct(f.max),
            align::pct(align::MAX_JITTER)
        ),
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

/// Read every numeric column of a CSV file ([`csv_in::read_table`]'s rules), with the
/// notes a report should carry. The time column (`time_s`, or `time`, `t`, with a unit
/// as in `time [ms]`) gives the sample rate: uniform (every step within 1e-6 of the mean
/// step; `sample_rate_hz`, when given too, must agree), or stamps with jitter that
/// [`align`] puts on a grid. Without a time column `sample_rate_hz` gives the rate;
/// without either, the samples are taken one per second and the record has no
/// physical rate ([`Record::physical_rate`]).
pub fn read_csv(path: &Path, sample_rate_hz: Option<f64>) -> Result<(Vec<Channel>, Vec<String>)> {
    let mut table = csv_in::read_table(path)?;
    let mut notes = std::mem::take(&mut table.notes);
    let n = table.lines.len();
    let mut stamps = None;
    let (fs, t0) = match (table.time, sample_rate_hz) {
        (Some(tc), flag) => {
            let t = &table.columns[tc];
            let name = &table.headers[tc];
            // read_table checked the times are finite and increase.
            let dt = (t[n - 1] - t[0]) / (n - 1) as f64;
            if (1..n).all(|k| ((t[k] - t[k - 1]) - dt).abs() <= 1e-6 * dt) {
                // Time columns printed in decimal make 1/dt miss a round rate by an ulp.
                let fs = round_rate(1.0 / dt);
                let what = format!("time stamps in column {name}");
                (agree_rate(path, flag, fs, &what)?, t[0])
            } else {
                let rel: Vec<f64> = t.iter().map(|v| v - t[0]).collect();
                // The time column alone, as a channel of stamps (no values needed).
                let probe = Channel {
                    name: name.clone(),
                    unit: None,
                    sample_rate_hz: 1.0 / dt,
                    t0_s: t[0],
                    t0_ns: None,
                    values: Vec::new(),
                    stamps_s: Some(rel),
                };
                let (fs, _) = align::grid_rate(&[(&probe, 0.0)], flag);
                let f = align::fit(&probe, 0.0, 1.0 / fs);
                if f.max > align::MAX_JITTER {
                    return Err(Error::Csv {
                        path: path.to_path_buf(),
                        row: Some(table.lines[f.at]),
                        message: format!(
                            "non-uniform time stamps in column {name}: this sample is {} of a \
                             step from a uniform grid at {fs} Hz (the mean step is {dt} s); at \
                             most {} is accepted",
                            align::pct(f.max),
                            align::pct(align::MAX_JITTER)
                        ),
                    });
                }
                stamps = probe.stamps_s;
                (fs, t[0])
            }
        }
        (None, Some(fs)) => (fs, 0.0),
        (None, None) => {
            notes.push(format!(
                "{NO_RATE}: the samples are numbered, frequencies are in cycles/sample"
            ));
            (1.0, 0.0)
        }
    };
    let t_col = table.time;
    let columns = std::mem::take(&mut table.columns);
    let channels = table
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
                stamps_s: stamps.clone(),
            }
        })
        .collect();
    Ok((channels, notes))
}

#[cfg(test)]
mod tests;
