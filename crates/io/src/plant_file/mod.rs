//! Plant files (TOML, format version 1; documented in `data/plant/thesis.toml`) and the
//! embedded default plants, read and written in one place:
//!
//! - [`schema`]: the tables, one struct each, that both directions use;
//! - [`reader`]: [`load_plant`], checking each table and assembling a [`PlantSpec`];
//! - [`writer`]: [`plant_toml`], an identified model ([`Identified`]) as the plant file
//!   `piezoctl identify -o` writes.
//!
//! Every error names the file, the line and the key, says what was expected and what
//! was found.
//!
//! ```
//! use piezo_io::plant_file::{DEFAULT_PLANT, load_plant};
//! use piezo_io::source::Source;
//!
//! let spec = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1))?;
//! assert_eq!(spec.operating_v, (-50.0, 500.0));
//! # Ok::<(), piezo_io::Error>(())
//! ```

mod discrete;
pub mod hysteresis;
pub mod noise;
pub mod reader;
pub mod schema;
pub mod writer;

use std::path::Path;

use control::sampled::{Disturbance, Quantizer, SensorNoise};
use plant::{Ss, Tf, Zpk};

use crate::error::Result;
use crate::source::Source;

pub use discrete::actuator_model;
pub use hysteresis::{PlantHysteresis, with_hysteresis};
pub use reader::load_plant;
pub use writer::{Identified, IdentifiedChannel, Rig, plant_toml};

/// The embedded default plant: the thesis's complete loop (Eq 5.3).
pub const DEFAULT_PLANT: (&str, &str) = (
    "<embedded data/plant/thesis.toml>",
    include_str!("../../../../data/plant/thesis.toml"),
);
/// The thesis actuator straight from the Box-Jenkins model (Eq 3.12).
pub const BJ_PLANT: (&str, &str) = (
    "<embedded data/plant/thesis_bj.toml>",
    include_str!("../../../../data/plant/thesis_bj.toml"),
);

/// The thesis loop behind a synthetic hysteresis of 15 % of range and creep (issue 14).
pub const HYSTERESIS_PLANT: (&str, &str) = (
    "<embedded data/plant/thesis_hysteresis.toml>",
    include_str!("../../../../data/plant/thesis_hysteresis.toml"),
);

/// A plant file, checked and assembled.
#[derive(Debug, Clone)]
pub struct PlantSpec {
    /// Where it came from.
    pub source_name: String,
    /// Its `name`.
    pub name: String,
    /// Continuous actuator model (V -> um, actuator frame).
    pub actuator: Zpk,
    /// The discrete model it came from, if the file gave one.
    pub actuator_discrete: Option<Tf>,
    /// Amplifier dynamics (unity DC gain), if any.
    pub amplifier: Option<Zpk>,
    /// amplifier x actuator, the plant of the loop (V -> um).
    pub loop_plant: Zpk,
    /// Its state-space form.
    pub loop_ss: Ss,
    /// Sensor gain H.
    pub sensor_gain: f64,
    /// DAC as a quantiser of the actuator voltage.
    pub dac: Option<Quantizer>,
    /// Decoder resolution as a quantiser in um.
    pub decoder: Option<Quantizer>,
    /// ADC as a quantiser in um.
    pub adc: Option<Quantizer>,
    /// Operating voltage range (V).
    pub operating_v: (f64, f64),
    /// Absolute voltage range (V).
    pub absolute_v: Option<(f64, f64)>,
    /// Low-frequency disturbance.
    pub disturbance: Option<Disturbance>,
    /// Sensor noise (the Box-Jenkins form of `[noise]`); the spectrum form is in
    /// `noise_spectrum` and becomes a [`SensorNoise`] at the loop rate
    /// ([`PlantSpec::sensor_noise`]).
    pub noise: Option<SensorNoise>,
    /// `[noise]` as spectra, when given so (its band is in `disturbance` already).
    pub noise_spectrum: Option<control::budget::NoiseSpectrum>,
    /// `[noise] amplifier_v_per_rthz` (either form): the amplifier's voltage noise,
    /// V/sqrt(Hz) one-sided, continuous-time white at the plant's input
    /// ([`control::sampled::amplifier`]).
    pub amplifier_v_per_rthz: Option<f64>,
    /// The Box-Jenkins model itself, when the actuator was given in form "bj".
    pub actuator_bj: Option<BjActuator>,
    /// Hysteresis and creep in front of the actuator (`[hysteresis]`, `[creep]`).
    pub hysteresis: Option<PlantHysteresis>,
}

/// A Box-Jenkins actuator `y = B/F u + C/D e` in `q^-1` (form = "bj"), as given.
#[derive(Debug, Clone, PartialEq)]
pub struct BjActuator {
    /// `[b0, b1, ..]`, b0 usually 0 (one sample of delay).
    pub b: Vec<f64>,
    /// Monic `[1, f1, ..]`.
    pub f: Vec<f64>,
    /// Monic `[1, c1, ..]` (default `[1]`).
    pub c: Vec<f64>,
    /// Monic `[1, d1, ..]` (default `[1]`).
    pub d: Vec<f64>,
    /// Sampling period (s).
    pub ts_s: f64,
    /// Innovation standard deviation `noise_sd_um` (um), if given.
    pub noise_sd_um: Option<f64>,
}

/// Resolve a plant argument: `thesis` / `thesis-bj` / `thesis-hysteresis` (embedded) or a file; `None` is the default.
pub fn plant_source(arg: Option<&Path>) -> Result<Source> {
    match arg {
        None => Ok(Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)),
        Some(p) if p == Path::new("thesis") => {
            Ok(Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1))
        }
        Some(p) if p == Path::new("thesis-bj") => Ok(Source::embedded(BJ_PLANT.0, BJ_PLANT.1)),
        Some(p) if p == Path::new("thesis-hysteresis") => {
            Ok(Source::embedded(HYSTERESIS_PLANT.0, HYSTERESIS_PLANT.1))
        }
        Some(p) => Source::read(p),
    }
}

#[cfg(test)]
mod tests;
