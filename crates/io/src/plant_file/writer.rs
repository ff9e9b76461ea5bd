//! Writing an identified model as a plant file (what `piezoctl identify -o` writes).

use num_complex::Complex64;
use plant::Zpk;
use sysid::model::PolyModel;

use super::schema::{ActuatorToml, FitToml, IdentificationToml, LimitsToml, PlantToml, SensorToml};
use crate::error::{Error, Result};
use crate::source::{Source, parse_toml};

/// The rest of the rig that an identified actuator is put into: the amplifier, the
/// sensor, the converters and the limits of a base plant file (the embedded thesis
/// rig, `data/plant/thesis.toml`, by default), so that the written file is a whole
/// loop that `tune`, `analyze` and `simulate` take as it is.
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// Where it came from (a path, or `<embedded data/plant/thesis.toml>`).
    pub source_name: String,
    /// Its tables (only `[amplifier]`, `[sensor]`, `[dac]`, `[adc]` and `[limits]` are
    /// carried over; its actuator, disturbance and noise are not).
    tables: PlantToml,
}

impl Rig {
    /// The rig of a plant file, checked as every plant file is ([`super::load_plant`]).
    pub fn from_source(src: &Source) -> Result<Rig> {
        super::load_plant(src)?;
        Ok(Rig {
            source_name: src.name.clone(),
            tables: parse_toml(&src.name, &src.text)?,
        })
    }

    /// What `[identification] rig` says of it.
    fn note(&self) -> String {
        let t = &self.tables;
        let mut parts = Vec::new();
        if t.amplifier.is_some() {
            parts.push("amplifier");
        }
        parts.push("sensor");
        if t.dac.is_some() {
            parts.push("DAC");
        }
        if t.adc.is_some() {
            parts.push("ADC");
        }
        parts.push("limits");
        format!(
            "{} from {} (the record's input is taken as the actuator voltage, after the amplifier)",
            parts.join(", "),
            self.source_name
        )
    }
}

/// A channel of the record a model was identified from.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentifiedChannel {
    /// Its name.
    pub name: String,
    /// Its unit, when the record says.
    pub unit: Option<String>,
    /// The factor from its unit to the plant file's (volts for the input, micrometres
    /// for the output), when the unit is known and of that kind.
    pub to_file_unit: Option<f64>,
}

/// What an identification found, as much as a plant file records: the model (discrete,
/// or the continuous fit), the data it came from and the candidates' fits.
#[derive(Debug, Clone, PartialEq)]
pub struct Identified {
    /// The record (as the user named it).
    pub data: String,
    /// Its input channel.
    pub input: IdentifiedChannel,
    /// Its output channel.
    pub output: IdentifiedChannel,
    /// The validation record, or how the record was split.
    pub validation: String,
    /// The validation simulation's initial state.
    pub initial_state: String,
    /// The chosen candidate's name (e.g. `BJ`).
    pub chosen: String,
    /// Every candidate and its fit % (Eq 3.13) on the validation record.
    pub fits: Vec<FitToml>,
    /// The chosen discrete model, as estimated, in the record's units.
    pub model: Option<PolyModel>,
    /// Its parameters' standard deviations.
    pub params_sd: Option<Vec<f64>>,
    /// Its innovation sd (output units).
    pub innovation_sd: Option<f64>,
    /// The continuous fit, when the chosen model is one (no discrete model).
    pub continuous_fit: Option<Zpk>,
    /// Signed DC gain (output units per input unit).
    pub dc_gain: Option<f64>,
    /// The matched-d2c continuous form's zeros.
    pub continuous_zeros: Vec<Complex64>,
    /// Its poles.
    pub continuous_poles: Vec<Complex64>,
    /// Its gain.
    pub continuous_gain: Option<f64>,
    /// The rest of the rig, or `None` for the actuator alone (a sensor sign and the
    /// thesis's operating range, nothing else).
    pub rig: Option<Rig>,
}

/// The sentence of `[identification] units`.
fn units_note(id: &Identified) -> String {
    let (ku, ky) = (id.input.to_file_unit, id.output.to_file_unit);
    let (iu, ou) = (id.input.unit.as_deref(), id.output.unit.as_deref());
    match (ku, ky) {
        (Some(a), Some(b)) if a == 1.0 && b == 1.0 => "recorded in V and um".to_string(),
        (Some(_), Some(_)) => format!(
            "input [{}] and output [{}] converted to V and um",
            iu.unwrap_or(""),
            ou.unwrap_or("")
        ),
        _ => {
            let unit = |u: Option<&str>| u.map_or("without unit".to_string(), |u| format!("[{u}]"));
            format!(
                "input {} and output {}: not both known units, coefficients kept in the record's units (plant files assume V in, um out)",
                unit(iu),
                unit(ou)
            )
        }
    }
}

/// `[actuator]`: the discrete model in Box-Jenkins form, or the continuous fit.
fn actuator(id: &Identified, scale: f64) -> Result<ActuatorToml> {
    let fit = id
        .fits
        .iter()
        .find(|c| c.model == id.chosen)
        .map(|c| format!(", fit {:.2} % on {}", c.fit_percent, id.validation))
        .unwrap_or_default();
    let source = format!("piezoctl identify: {} from {}{fit}", id.chosen, id.data);
    match (&id.model, &id.continuous_fit) {
        (Some(m), _) => {
            let bj = m.as_bj();
            Ok(ActuatorToml {
                source,
                form: "bj".into(),
                ts_s: Some(crate::numfmt::tidy(m.ts_s)),
                b: Some(bj.b_q().iter().map(|v| v * scale).collect()),
                f: Some(bj.f.clone()),
                c: Some(bj.c.clone()),
                d: Some(bj.d.clone()),
                noise_sd_um: id
                    .innovation_sd
                    .map(|s| s * id.output.to_file_unit.unwrap_or(1.0)),
                continuous: Some("matched".into()),
                ..ActuatorToml::default()
            })
        }
        (None, Some(z)) => Ok(ActuatorToml {
            source,
            form: "zpk".into(),
            zeros_re: Some(z.zeros.iter().map(|v| v.re).collect()),
            zeros_im: Some(z.zeros.iter().map(|v| v.im).collect()),
            poles_re: Some(z.poles.iter().map(|v| v.re).collect()),
            poles_im: Some(z.poles.iter().map(|v| v.im).collect()),
            gain: Some(z.gain * scale),
            ..ActuatorToml::default()
        }),
        (None, None) => Err(Error::NoModel),
    }
}

/// The plant file (format version 1, the one `simulate`, `analyze`, `tune` and
/// `compare` read with `--plant`) for an identified model: the discrete model in
/// Box-Jenkins form `y = B/F u + C/D e` (`[actuator] form = "bj"`; ARX and ARMAX
/// models exactly rewritten with `F = A F`, `D = A D`), or the continuous fit as
/// `form = "zpk"`; scaled to volts in and micrometres out when the channels' units
/// say how; and an `[identification]` table with what it came from (data, channels,
/// the model as estimated, parameter sd, fits, the matched-d2c continuous form, the
/// rig). The rest of the loop comes from [`Identified::rig`]: its amplifier, sensor,
/// converters and limits, each `source` saying so, with the sensor gain's sign set so
/// that the loop's feedback is negative with the model's DC gain (as the thesis's
/// sensor reversal H = -1 does for Eq 3.15). Without a rig, the voltage limits are the
/// thesis's operating range and the sensor gain is -1 for a negative DC gain, +1
/// otherwise.
pub fn plant_toml(id: &Identified) -> Result<String> {
    let scale = id.output.to_file_unit.unwrap_or(1.0) / id.input.to_file_unit.unwrap_or(1.0);
    let negative = id.dc_gain.is_some_and(|g| g < 0.0);
    let re = |v: &[Complex64]| v.iter().map(|z| z.re).collect::<Vec<_>>();
    let im = |v: &[Complex64]| v.iter().map(|z| z.im).collect::<Vec<_>>();
    let (sensor, limits, amplifier, dac, adc) = match &id.rig {
        Some(rig) => {
            let t = &rig.tables;
            let g = t.sensor.gain.abs();
            let gain = if negative { -g } else { g };
            let sign = if gain == t.sensor.gain {
                String::new()
            } else {
                format!(
                    "; its sign set to {} (the file says {}) so that the loop's feedback is negative with this model's {} DC gain",
                    if negative { "-" } else { "+" },
                    t.sensor.gain,
                    if negative { "negative" } else { "positive" }
                )
            };
            (
                SensorToml {
                    source: format!("from {}: {}{sign}", rig.source_name, t.sensor.source),
                    gain,
                    ..t.sensor.clone()
                },
                LimitsToml {
                    source: format!("from {}: {}", rig.source_name, t.limits.source),
                    ..t.limits.clone()
                },
                t.amplifier.clone().map(|mut a| {
                    a.source = format!("from {}: {}", rig.source_name, a.source);
                    a
                }),
                t.dac.clone().map(|mut a| {
                    a.source = format!("from {}: {}", rig.source_name, a.source);
                    a
                }),
                t.adc.clone().map(|mut a| {
                    a.source = format!("from {}: {}", rig.source_name, a.source);
                    a
                }),
            )
        }
        None => (
            SensorToml {
                source: if negative {
                    "the model maps the recorded input to the recorded output, whose DC gain is negative: -1 makes the loop's feedback negative, as the thesis's sensor reversal does for its Eq 3.15; set your sensor's sign"
                } else {
                    "the model maps the recorded input to the recorded output: no further sensor gain"
                }
                .into(),
                gain: if negative { -1.0 } else { 1.0 },
                scale_um_per_v: None,
                resolution_um: None,
                range_um: None,
            },
            LimitsToml {
                source: "not identified: the thesis's operating range (2.1); set your actuator's"
                    .into(),
                operating_v: [-50.0, 500.0],
                absolute_v: None,
            },
            None,
            None,
            None,
        ),
    };
    let file = PlantToml {
        version: 1,
        name: format!("{} identified from {}", id.chosen, id.data),
        actuator: actuator(id, scale)?,
        amplifier,
        sensor,
        dac,
        adc,
        limits,
        disturbance: None,
        noise: None,
        identification: Some(IdentificationToml {
            data: id.data.clone(),
            input: id.input.name.clone(),
            output: id.output.name.clone(),
            units: units_note(id),
            validation: id.validation.clone(),
            initial_state: id.initial_state.clone(),
            chosen: id.chosen.clone(),
            fits: id.fits.clone(),
            estimated: id.model.clone(),
            params_sd: id.params_sd.clone(),
            continuous_zeros_re: re(&id.continuous_zeros),
            continuous_zeros_im: im(&id.continuous_zeros),
            continuous_poles_re: re(&id.continuous_poles),
            continuous_poles_im: im(&id.continuous_poles),
            continuous_gain: id.continuous_gain,
            rig: Some(id.rig.as_ref().map_or_else(
                || "none: the actuator alone (--rig none), with a sensor sign and the thesis's operating range".to_string(),
                Rig::note,
            )),
        }),
        hysteresis: None,
        creep: None,
    };
    let body = toml::to_string(&file).map_err(|e| Error::Serialize {
        what: "the plant file",
        message: e.to_string(),
    })?;
    Ok(format!(
        "# piezoctl plant file, format version 1 (written by `piezoctl identify -o`; the\n# format is described in data/plant/thesis.toml). Use it with --plant.\n{body}"
    ))
}
