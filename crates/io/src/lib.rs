//! piezoctl's files, one home each, reading and writing together:
//!
//! - records (MCAP in piezoctl's layout or ROS 2 CDR, CSV, and the lab formats MAT-file
//!   v5, NumPy `.npy`/`.npz`, LabVIEW TDMS in [`lab`]) in [`record`], read through
//!   [`mcap_in`], [`lab`] and the one CSV reader [`csv_in`] (which also reads `simulate`'s
//!   reference and input signals);
//! - traces out ([`csv_out`], [`mcap_out`]);
//! - plant files ([`plant_file`]: schema, reader and writer) and controller files
//!   ([`controller_file`]) with the embedded defaults, read from a [`source::Source`];
//! - HYBAS materials and geometry ([`hybas_file`]);
//! - atomic writes ([`atomic`]).
//!
//! Every failure is an [`Error`] naming the file and the place in it (line, key,
//! column or channel). Arrows point one way: `piezoctl (cli) -> piezo_io -> {control,
//! sysid, hybas} -> plant`.
//!
//! ```
//! use piezo_io::plant_file::{BJ_PLANT, load_plant};
//! use piezo_io::source::Source;
//!
//! let spec = load_plant(&Source::embedded(BJ_PLANT.0, BJ_PLANT.1))?;
//! assert!(spec.actuator_bj.is_some());
//! let err = load_plant(&Source::embedded("p.toml", "version = 1\nname = [")).unwrap_err();
//! assert!(err.to_string().starts_with("p.toml, line 2"));
//! # Ok::<(), piezo_io::Error>(())
//! ```

pub mod atomic;
pub mod controller_file;
pub mod csv_in;
pub mod csv_out;
pub mod error;
pub mod feedforward_file;
pub mod frf_file;
pub mod hybas_file;
pub mod hysteresis_file;
pub mod lab;
pub mod mcap_in;
pub mod mcap_out;
pub mod numfmt;
pub mod plant_file;
pub mod record;
pub mod source;

pub use error::{Error, Result};
