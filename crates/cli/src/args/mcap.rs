//! The MCAP output options shared by the commands that write time series (`excite`,
//! `simulate`, `compare -o`): the message layout and the time of the first sample.
//!
//! The default layout is one message per sample, the layout Foxglove's plot panel draws
//! as a time series when a file is opened (a block of samples per message plots there as
//! one point per block). Blocks stay a choice (`--mcap-layout block`): a quarter of the
//! size, and the layout piezoctl's own records (`data/*.mcap`) use; both are read by
//! every command.

use clap::{Args, ValueEnum};
use piezo_io::mcap_out::Layout;

use crate::units;

/// Samples per message of the block layout.
pub const BLOCK_SAMPLES: usize = 1000;

/// The message layout of an MCAP output, as the user names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LayoutArg {
    /// One `{"value": ..}` message per sample, stamped at its time (Foxglove plots it).
    Sample,
    /// Blocks of 1000 samples per message, `{"t0_ns", "sample_rate_hz", "unit", "values"}`.
    Block,
}

/// How time series are laid out in MCAP output.
#[derive(Debug, Clone, Args)]
pub struct McapOutArgs {
    /// Message layout of MCAP output: `sample` (one message per sample, which Foxglove's
    /// plot panel draws as a time series) or `block` (1000 samples per message, a
    /// quarter of the size).
    #[arg(long, value_enum, value_name = "LAYOUT", default_value = "sample")]
    pub mcap_layout: LayoutArg,
    /// The per-sample layout (the default now; kept for scripts written before).
    #[arg(long, hide = true, conflicts_with = "mcap_layout")]
    pub mcap_per_sample: bool,
    /// Time of the first sample in MCAP output, UTC (RFC 3339, e.g. 2026-12-16T17:00:00Z);
    /// default: 1970-01-01, times from 0.
    #[arg(long, value_name = "UTC", value_parser = units::start_time_ns)]
    pub start_time: Option<u64>,
}

impl McapOutArgs {
    /// The layout to write.
    pub fn layout(&self) -> Layout {
        match self.mcap_layout {
            _ if self.mcap_per_sample => Layout::PerSample,
            LayoutArg::Sample => Layout::PerSample,
            LayoutArg::Block => Layout::Block(BLOCK_SAMPLES),
        }
    }

    /// Nanoseconds since the Unix epoch of the first sample (0 when no time was given).
    pub fn start_ns(&self) -> u64 {
        self.start_time.unwrap_or(0)
    }
}

impl Default for McapOutArgs {
    fn default() -> Self {
        McapOutArgs {
            mcap_layout: LayoutArg::Sample,
            mcap_per_sample: false,
            start_time: None,
        }
    }
}
