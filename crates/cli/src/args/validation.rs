//! The validation record of `identify` (`--validate FILE`) with channel flags of its
//! own: it may come from another tool than the estimation record (an MCAP bag
//! validated on a CSV file, or the reverse) and name its channels otherwise. Each
//! `--validate-*` flag left out is the estimation record's flag.

use std::path::PathBuf;

use clap::Args;
use sysid::iddata::Window;

use super::channels::ChannelArgs;
use super::prep;
use crate::units;

/// `--validate FILE` and the channels of that file.
#[derive(Debug, Clone, Args)]
pub struct ValidationArgs {
    /// Independent validation record (.mcap or .csv); fit % is computed on it. Its
    /// channels are those of the estimation record unless the --validate-* flags name
    /// others.
    #[arg(long, value_name = "FILE")]
    pub validate: Option<PathBuf>,
    /// Input channel of the validation record (default: --input-channel).
    #[arg(long, value_name = "CHANNEL", requires = "validate")]
    pub validate_input_channel: Option<String>,
    /// Output channel of the validation record (default: --output-channel).
    #[arg(long, value_name = "CHANNEL", requires = "validate")]
    pub validate_output_channel: Option<String>,
    /// JSON field path of the samples in the validation record (default: --field).
    #[arg(long, value_name = "PATH", requires = "validate")]
    pub validate_field: Option<String>,
    /// Sample rate of the validation record, with unit (default: --sample-rate).
    #[arg(long, value_name = "RATE", requires = "validate", value_parser = units::positive_frequency_hz)]
    pub validate_sample_rate: Option<f64>,
    /// The samples of the validation record used, START:END (as --range, which applies
    /// to the estimation record only).
    #[arg(long, value_name = "START:END", requires = "validate", value_parser = prep::window)]
    pub validate_range: Option<Window>,
}

impl ValidationArgs {
    /// The channel flags of the validation record: its own where given, else the
    /// estimation record's.
    pub fn channels(&self, est: &ChannelArgs) -> ChannelArgs {
        let mut c = est.clone();
        if let Some(v) = &self.validate_input_channel {
            c.input = Some(v.clone());
        }
        if let Some(v) = &self.validate_output_channel {
            c.output = Some(v.clone());
        }
        if let Some(v) = &self.validate_field {
            c.field = Some(v.clone());
        }
        if let Some(v) = self.validate_sample_rate {
            c.sample_rate = Some(v);
        }
        c
    }
}
