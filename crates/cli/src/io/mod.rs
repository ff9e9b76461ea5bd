//! File input and output: atomic writes, MCAP, CSV and TOML.

pub mod atomic;
pub mod csv_in;
pub mod csv_out;
pub mod mcap_in;
pub mod mcap_out;
pub mod model_file;
pub mod record;
