//! The channel options shared by the commands that read a recorded experiment
//! (`identify`, `compare`): which channels are the input and the output, and how to
//! read their samples into a [`piezo_io::record::Selected`] (an `IoData` and notes).

use std::path::Path;

use anyhow::Result;
use clap::Args;

use crate::units;
use piezo_io::record::{Record, Selected};

/// Where the input and output samples are in a recording.
#[derive(Debug, Clone, Args)]
pub struct ChannelArgs {
    /// Input channel (MCAP topic or CSV column); with two channels the first is taken.
    #[arg(long = "input-channel", alias = "input", value_name = "CHANNEL")]
    pub input: Option<String>,
    /// Output channel (MCAP topic or CSV column).
    #[arg(long = "output-channel", alias = "output", value_name = "CHANNEL")]
    pub output: Option<String>,
    /// JSON field path of the sample value in per-sample MCAP messages (default `value`).
    #[arg(long)]
    pub field: Option<String>,
    /// Sample rate with unit (e.g. `50kHz`): needed for CSV files without a `time_s`
    /// column; for any other file it must agree with the rate the file gives.
    #[arg(long, value_parser = units::positive_frequency_hz)]
    pub sample_rate: Option<f64>,
}

impl ChannelArgs {
    /// Read `path` and pick the input/output pair (checked: one rate, aligned, equal
    /// lengths, finite; what was done to pair them is in the notes).
    pub fn read(&self, path: &Path) -> Result<Selected> {
        let rec = Record::read_io(
            path,
            self.field.as_deref(),
            self.sample_rate,
            self.input.as_deref(),
            self.output.as_deref(),
        )?;
        Ok(rec.select(self.input.as_deref(), self.output.as_deref())?)
    }
}
