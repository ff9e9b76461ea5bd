//! File input and output: atomic writes, MCAP, CSV and TOML.

pub mod atomic;
pub mod model_file;
