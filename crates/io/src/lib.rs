//! piezoctl's files, one home each, reading and writing together: records (MCAP in
//! piezoctl's layout or ROS 2 CDR, CSV) in [`record`], traces out ([`csv_out`],
//! [`mcap_out`]), plant files ([`plant_file`]) and controller files
//! ([`controller_file`]) with the embedded defaults, and atomic writes ([`atomic`]).
//!
//! Arrows point one way: `piezoctl (cli) -> piezo_io -> {control, sysid} -> plant`.

pub mod atomic;
pub mod controller_file;
pub mod csv_in;
pub mod csv_out;
pub mod frf_file;
pub mod mcap_in;
pub mod mcap_out;
pub mod plant_file;
pub mod record;
pub mod source;
