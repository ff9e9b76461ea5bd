//! The argument layer: flags shared by several commands, each turned into library
//! options here, once (as ripgrep's low-level flags become its high-level options).
//!
//! One spelling per quantity across commands: the loop and controller rate is `--rate`
//! (a rate with unit, `50kHz`, or its period, `20us`), a record's rate is
//! `--sample-rate`, output files are `-o/--out`, and the channels of a record are
//! `--input-channel` / `--output-channel`. Older spellings (`--ts`, `--input`,
//! `--output`, `--output-model`) stay as hidden aliases for one release.

pub mod channels;
pub mod loops;
pub mod mcap;
pub mod prep;
pub mod validation;
