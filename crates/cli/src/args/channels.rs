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
    /// Sample rate with unit (e.g. `50kHz`): the rate of a CSV file without a time
    /// column (without it such a record is in samples, its frequencies in cycles/sample);
    /// for any other file it must agree with the rate the file gives, or, when the file
    /// stamps each sample (ROS 2 bags), the nominal rate its stamps are put on.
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
        Ok(rec.into_selected(self.input.as_deref(), self.output.as_deref())?)
    }

    /// [`ChannelArgs::read`], taking a record with no rate of its own (a CSV with no
    /// time column, no `--sample-rate`) at `rate_hz` (a model's), with a note saying so.
    pub fn read_at(&self, path: &Path, rate_hz: f64) -> Result<Selected> {
        let sel = self.read(path)?;
        if sel.physical_rate {
            return Ok(sel);
        }
        let at = ChannelArgs {
            sample_rate: Some(rate_hz),
            ..self.clone()
        };
        let mut sel = at.read(path)?;
        sel.notes.push(format!(
            "no time column and no --sample-rate: the samples are taken at the model's {rate_hz} Hz"
        ));
        Ok(sel)
    }
}
