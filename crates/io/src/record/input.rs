//! The recorded input signal of `simulate --input`: one channel of a record (CSV or
//! MCAP), chosen by the rules `identify` uses for its input, with the same flags
//! (`--input-channel`, `--field`, `--sample-rate`).
//!
//! Rules: the channel `--input-channel` names (a leading `/` optional; a CSV column by
//! its name without the unit, as identify reports it); else the first of `/u`, `u`,
//! `voltage_v`, `/voltage`, `voltage` the record has; else its only channel; else, of
//! two, the first (identify's rule: the first of two is the input); else an error that
//! lists the channels. A unit, when the file gives one, must be V. CSV times may be
//! breakpoints (any increasing times: the signal is held between them); a CSV without a
//! time column needs `--sample-rate`. MCAP times are counted from the first sample
//! (log times since 1970 are 0.24 us apart as f64 seconds), on the channel's grid when
//! its samples are stamped one by one ([`super::align`], jitter in the notes).

use std::path::Path;

use super::{Channel, Record, align, round_rate};
use crate::csv_in::{self, Column};
use crate::error::{Error, Result};

/// The names taken as the input when none is given, in this order.
pub const DEFAULT_INPUTS: [&str; 5] = ["/u", "u", "voltage_v", "/voltage", "voltage"];

/// A recorded input signal and which channel it is.
#[derive(Debug, Clone)]
pub struct InputSignal {
    /// Its samples and their times (s).
    pub column: Column,
    /// The channel (MCAP topic, or CSV column name without its unit).
    pub name: String,
    /// What was done to read it, for the report.
    pub notes: Vec<String>,
}

/// Read the input signal of `path` by the rules above.
pub fn read_input(
    path: &Path,
    channel: Option<&str>,
    field: Option<&str>,
    sample_rate_hz: Option<f64>,
) -> Result<InputSignal> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let rec = match ext.as_str() {
        "csv" | "txt" | "tsv" => csv_record(path, sample_rate_hz)?,
        _ => {
            // A named channel is the only one decoded.
            let only = channel.map(|c| [c]);
            Record::read_only(path, field, sample_rate_hz, only.as_ref().map(|o| &o[..]))?
        }
    };
    let (ch, mut notes) = rec.pick_input(channel)?;
    if let Some(u) = ch.unit.as_deref() {
        if u != "V" {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: None,
                message: format!("channel {} is in {u}, expected a voltage in V", ch.name),
            });
        }
    }
    let times: Vec<f64> = match &ch.stamps_s {
        // CSV breakpoints are the times the signal changes.
        Some(s) if ext != "mcap" => s.iter().map(|v| ch.t0_s + v).collect(),
        // MCAP stamps jitter around the channel's grid (align): its points are the times.
        Some(_) => {
            let (fs, source) = align::grid_rate(&[(ch, 0.0)], rec.nominal_rate_hz);
            let f = align::fit(ch, 0.0, 1.0 / fs);
            if f.max > align::MAX_JITTER {
                return Err(super::jitter_error(path, ch, &f, fs, &source));
            }
            if f.max > 1e-6 {
                notes.push(format!(
                    "{} stamped sample by sample: taken at {fs} Hz ({source}); stamp jitter max {}, rms {} of a period",
                    ch.name,
                    align::pct(f.max),
                    align::pct(f.rms)
                ));
            }
            (0..ch.values.len()).map(|k| k as f64 / fs).collect()
        }
        // From the first sample: log times since 1970 (MCAP, TDMS wf_start_time) are
        // 0.24 us apart as f64 seconds. A CSV's own time column is kept as written.
        None if !matches!(ext.as_str(), "csv" | "txt" | "tsv") => (0..ch.values.len())
            .map(|k| k as f64 / ch.sample_rate_hz)
            .collect(),
        None => (0..ch.values.len())
            .map(|k| ch.t0_s + k as f64 / ch.sample_rate_hz)
            .collect(),
    };
    notes.splice(0..0, rec.notes.iter().cloned());
    Ok(InputSignal {
        column: Column {
            t_s: times,
            values: ch.values.clone(),
        },
        name: ch.name.clone(),
        notes,
    })
}

/// A CSV file as a record of its columns at the time column's times (increasing, not
/// necessarily uniform: kept as stamps), or at `sample_rate_hz` without one.
fn csv_record(path: &Path, sample_rate_hz: Option<f64>) -> Result<Record> {
    let mut table = csv_in::read_table(path)?;
    let n = table.lines.len();
    let (fs, t0, stamps) = match (table.time, sample_rate_hz) {
        (Some(tc), _) => {
            let t = &table.columns[tc];
            let fs = round_rate((n - 1) as f64 / (t[n - 1] - t[0]));
            (
                fs,
                t[0],
                Some(t.iter().map(|v| v - t[0]).collect::<Vec<f64>>()),
            )
        }
        (None, Some(fs)) => (fs, 0.0, None),
        (None, None) => {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: None,
                message: format!(
                    "no time column (time_s) in the header ({}): give the rate with --sample-rate",
                    csv_in::list_names(&table.headers)
                ),
            });
        }
    };
    let mut channels = Vec::new();
    for (j, h) in table.headers.iter().enumerate() {
        if Some(j) == table.time {
            continue;
        }
        let (name, unit) = csv_in::name_unit(h);
        let values = std::mem::take(&mut table.columns[j]);
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::Csv {
                path: path.to_path_buf(),
                row: Some(table.lines[k]),
                message: format!("{} in column {h} is not finite", values[k]),
            });
        }
        channels.push(Channel {
            name,
            unit,
            sample_rate_hz: fs,
            t0_s: t0,
            t0_ns: None,
            values,
            stamps_s: stamps.clone(),
        });
    }
    Ok(Record {
        path: path.to_path_buf(),
        channels,
        skipped: Vec::new(),
        notes: std::mem::take(&mut table.notes),
        nominal_rate_hz: sample_rate_hz,
        physical_rate: true,
    })
}

impl Record {
    /// The input channel by the rules of [`read_input`], with a note when it was not
    /// named.
    pub fn pick_input(&self, named: Option<&str>) -> Result<(&Channel, Vec<String>)> {
        if let Some(n) = named {
            return Ok((self.find(n, "--input-channel")?, Vec::new()));
        }
        let by_name = DEFAULT_INPUTS
            .iter()
            .find_map(|n| self.find(n, "--input-channel").ok());
        let (ch, why) = match (by_name, self.channels.len()) {
            (Some(c), _) => (c, "its name"),
            (None, 1) => (&self.channels[0], "the only channel"),
            (None, 2) => (
                &self.channels[0],
                "the first of two, as identify takes them",
            ),
            (None, _) => {
                return Err(Error::Channel {
                    path: self.path.clone(),
                    name: DEFAULT_INPUTS[0].into(),
                    flag: format!("--input-channel (default {})", DEFAULT_INPUTS.join(", ")),
                    problem: crate::error::ChannelProblem::Missing,
                    found: self.list(),
                });
            }
        };
        Ok((
            ch,
            vec![format!(
                "took {} as the input ({why}; name another with --input-channel)",
                ch.name
            )],
        ))
    }
}
