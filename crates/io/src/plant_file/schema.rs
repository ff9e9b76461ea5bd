//! The plant file's schema (format version 1), one struct per table, for reading and
//! writing alike: what `load_plant` refuses as an unknown key is exactly what these
//! structs do not name, and what `identify -o` writes is these structs serialised.
//!
//! Optional keys are left out when writing (`None` is not written), in the order of
//! the fields here; the `source` keys say where a value came from, for the reader of
//! the file, and are not used by the loader.

use serde::{Deserialize, Serialize};
use sysid::model::PolyModel;

/// The whole file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantToml {
    /// Format version: 1.
    pub version: u32,
    /// A name for reports.
    pub name: String,
    /// `[actuator]`: the model, V -> um.
    pub actuator: ActuatorToml,
    /// `[amplifier]`: its dynamics (unity DC gain).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplifier: Option<AmplifierToml>,
    /// `[sensor]`.
    pub sensor: SensorToml,
    /// `[dac]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dac: Option<DacToml>,
    /// `[adc]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adc: Option<AdcToml>,
    /// `[limits]`: the voltage ranges.
    pub limits: LimitsToml,
    /// `[disturbance]`: the low-frequency disturbance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub disturbance: Option<DisturbanceToml>,
    /// `[noise]`: the sensor noise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise: Option<NoiseToml>,
    /// `[identification]`: where an identified model came from (`piezoctl identify
    /// -o`), for the reader; not used by the loader.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub identification: Option<IdentificationToml>,
    /// `[hysteresis]`: plays in front of the actuator (`super::hysteresis`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hysteresis: Option<super::hysteresis::HysteresisToml>,
    /// `[creep]`: creep lags in front of the actuator (`super::hysteresis`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub creep: Option<super::hysteresis::CreepToml>,
}

/// `[actuator]`: `form = "tf"` (`num`, `den`), `"zpk"` (`zeros_re`, .., `gain`) or
/// `"bj"` (`b`, `f`, `c`, `d`, `noise_sd_um`); discrete with `ts_s`, then `continuous`
/// says how the continuous equivalent is made.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorToml {
    /// Where the model came from.
    #[serde(default)]
    pub source: String,
    /// `tf`, `zpk` or `bj`.
    pub form: String,
    /// Sampling period (s) of a discrete model.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ts_s: Option<f64>,
    /// Numerator, highest power first (`tf`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub num: Option<Vec<f64>>,
    /// Denominator, highest power first (`tf`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub den: Option<Vec<f64>>,
    /// `B(q)` in `q^-1` (`bj`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub b: Option<Vec<f64>>,
    /// Monic `F(q)` (`bj`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub f: Option<Vec<f64>>,
    /// Monic `C(q)` (`bj`, default `[1]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c: Option<Vec<f64>>,
    /// Monic `D(q)` (`bj`, default `[1]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<Vec<f64>>,
    /// Innovation sd (um) of the noise model (`bj`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_sd_um: Option<f64>,
    /// `matched` (default), `zoh` or `tustin`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continuous: Option<String>,
    /// Real parts of the zeros (`zpk`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeros_re: Option<Vec<f64>>,
    /// Imaginary parts of the zeros (`zpk`, default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub zeros_im: Option<Vec<f64>>,
    /// Real parts of the poles (`zpk`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poles_re: Option<Vec<f64>>,
    /// Imaginary parts of the poles (`zpk`, default 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub poles_im: Option<Vec<f64>>,
    /// Gain (`zpk`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
}

/// `[amplifier]`: continuous `num/den`, unity DC gain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AmplifierToml {
    /// Where the model came from.
    #[serde(default)]
    pub source: String,
    /// Numerator.
    pub num: Vec<f64>,
    /// Denominator.
    pub den: Vec<f64>,
    /// Its voltage gain (informative: the loop works in actuator volts).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain_v_per_v: Option<f64>,
}

/// `[sensor]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Sensor gain H.
    pub gain: f64,
    /// um per ADC volt (default 1).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale_um_per_v: Option<f64>,
    /// Decoder resolution (um).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resolution_um: Option<f64>,
    /// Decoder range (um).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub range_um: Option<[f64; 2]>,
}

/// `[dac]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DacToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Resolution in bits.
    pub bits: u32,
    /// Output range (V) before the amplifier.
    pub range_v: [f64; 2],
    /// Amplifier gain from DAC volts to actuator volts.
    pub amplifier_gain_v_per_v: f64,
}

/// `[adc]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdcToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Resolution in bits.
    pub bits: u32,
    /// Input range (V).
    pub range_v: [f64; 2],
}

/// `[limits]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Operating voltage range (V).
    pub operating_v: [f64; 2],
    /// Absolute voltage range (V).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub absolute_v: Option<[f64; 2]>,
}

/// `[disturbance]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisturbanceToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Frequency band (Hz).
    pub freq_hz: [f64; 2],
    /// Mean amplitude (um).
    pub amplitude_mean_um: f64,
    /// Amplitude sd (um).
    pub amplitude_sd_um: f64,
}

/// `[noise]`: the sensor noise as the Box-Jenkins noise model (`sd_um`, `c`, `d`), or
/// as spectra (`white_um_per_rthz`, `corner_hz`, `lowest_hz`, `[[noise.band]]`,
/// `amplifier_v_per_rthz`; crates/io/src/plant_file/noise.rs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Innovation sd (um).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sd_um: Option<f64>,
    /// Monic `C(q)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub c: Option<Vec<f64>>,
    /// Monic `D(q)`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub d: Option<Vec<f64>>,
    /// Spectrum form: the sensor noise's white level (um/sqrt(Hz), one-sided).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub white_um_per_rthz: Option<f64>,
    /// Spectrum form: the 1/f corner (Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub corner_hz: Option<f64>,
    /// Spectrum form: where the 1/f part turns flat (Hz; default a decade below the corner).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lowest_hz: Option<f64>,
    /// Spectrum form: the amplifier's output noise (V/sqrt(Hz), white).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub amplifier_v_per_rthz: Option<f64>,
    /// Spectrum form: `[[noise.band]]`, disturbance bands on the stage.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub band: Vec<BandToml>,
}

/// `[[noise.band]]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BandToml {
    /// Lower edge (Hz).
    pub lo_hz: f64,
    /// Upper edge (Hz).
    pub hi_hz: f64,
    /// RMS over the band (um).
    pub rms_um: f64,
}

/// One candidate's validation fit in `[identification]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitToml {
    /// The candidate, e.g. `BJ`.
    pub model: String,
    /// Its fit % (Eq 3.13) on the validation record.
    pub fit_percent: f64,
}

/// `[identification]`: what an identified model came from. Every key is optional when
/// read, and keys not named here are accepted: the table is for the file's reader.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct IdentificationToml {
    /// The record.
    pub data: String,
    /// Its input channel.
    pub input: String,
    /// Its output channel.
    pub output: String,
    /// How the channels' units were converted.
    pub units: String,
    /// The validation record (or how the record was split).
    pub validation: String,
    /// The validation simulation's initial state.
    pub initial_state: String,
    /// The chosen candidate.
    pub chosen: String,
    /// Every candidate's fit.
    pub fits: Vec<FitToml>,
    /// The discrete model as estimated (before the rewrite to `form = "bj"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub estimated: Option<PolyModel>,
    /// Parameter standard deviations.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub params_sd: Option<Vec<f64>>,
    /// The matched-d2c continuous form: zeros, real parts.
    pub continuous_zeros_re: Vec<f64>,
    /// Zeros, imaginary parts.
    pub continuous_zeros_im: Vec<f64>,
    /// Poles, real parts.
    pub continuous_poles_re: Vec<f64>,
    /// Poles, imaginary parts.
    pub continuous_poles_im: Vec<f64>,
    /// Gain.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub continuous_gain: Option<f64>,
    /// Where the rest of the loop (amplifier, sensor, converters, limits) came from.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rig: Option<String>,
}

/// The highest model order a plant or controller file may give (polynomials of at most
/// `MAX_MODEL_ORDER + 1` coefficients, at most `MAX_MODEL_ORDER` zeros or poles): the
/// thesis's models are of order 12 at most; 2001 coefficients hung the Schur
/// decomposition of every command that read them.
pub const MAX_MODEL_ORDER: usize = 100;

/// The largest magnitude of a zero or pole (rad/s, or in the z-plane), 1e12.
pub const MAX_ROOT: f64 = 1e12;

/// The sensor gains accepted, in magnitude (a gain of 5e-324 broke `tune`).
pub const SENSOR_GAIN_RANGE: (f64, f64) = (1e-9, 1e9);

/// The largest disturbance amplitude (mean or sd) accepted, 1 m in um.
pub const MAX_AMPLITUDE_UM: f64 = 1e6;
