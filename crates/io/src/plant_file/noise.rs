//! The plant file's `[noise]` table, in either form, reading and writing together.
//!
//! - Box-Jenkins form (the thesis rig's default, data/plant/thesis.toml): `sd_um`, `c`,
//!   `d`, white Gaussian noise filtered by `C/D` at the controller rate.
//! - Spectrum form (what `piezoctl noise REC -o` writes): `white_um_per_rthz` (the
//!   sensor noise's one-sided white level), `corner_hz` (its 1/f corner), `lowest_hz`
//!   (where the 1/f part turns flat) and `[[noise.band]]` tables (`lo_hz`, `hi_hz`,
//!   `rms_um`: disturbance on the stage, such as thesis 2.7's 0.1-0.5 Hz floor). The
//!   model is [`control::budget::NoiseSpectrum`]'s; the band becomes the loop's
//!   disturbance (so `[disturbance]` may not be given beside it), the sensor noise a
//!   C/D filter at the loop's rate ([`PlantSpec::sensor_noise`]).
//! - In either form, `amplifier_v_per_rthz`: the amplifier's voltage noise (V/sqrt(Hz),
//!   one-sided, continuous-time white at the plant's input, in the volts of the
//!   amplifier's output), which the sampled loop draws through the plant and the budget
//!   lists ([`control::sampled::amplifier`]; docs/noise.md).

use control::budget::{Band, NoiseSpectrum, Source as BudgetSource, rig_sources};
use control::sampled::{Disturbance, Quantizer, SensorNoise, amplifier};
use plant::{Ss, Tf};

use super::PlantSpec;
use super::reader::finite_vec;
use super::schema::{BandToml, NoiseToml};
use crate::error::{Error, Result};
use crate::source::Source;

/// What `[noise]` and `[disturbance]` give together.
pub(super) struct ReadNoise {
    /// The Box-Jenkins sensor noise.
    pub(super) noise: Option<SensorNoise>,
    /// The spectrum form.
    pub(super) spectrum: Option<NoiseSpectrum>,
    /// The disturbance the loop draws.
    pub(super) disturbance: Option<Disturbance>,
    /// The amplifier's noise (V/sqrt(Hz)), in either form.
    pub(super) amplifier_v_per_rthz: Option<f64>,
}

/// `[noise]` and `[disturbance]` read together; `plant` is the loop's (amplifier and
/// actuator), which the amplifier noise goes through.
pub(super) fn read(
    src: &Source,
    n: Option<&NoiseToml>,
    disturbance: Option<Disturbance>,
    plant: &Ss,
) -> Result<ReadNoise> {
    let Some(n) = n else {
        return Ok(ReadNoise {
            noise: None,
            spectrum: None,
            disturbance,
            amplifier_v_per_rthz: None,
        });
    };
    let amplifier_v_per_rthz = n
        .amplifier_v_per_rthz
        .map(|a| {
            amplifier::check_level(a)
                .and_then(|()| amplifier::check_plant(plant))
                .map(|()| a)
                .map_err(|e| match e {
                    control::ControlError::InvalidParameter { reason, .. } => {
                        src.err_at("noise", "amplifier_v_per_rthz", reason)
                    }
                    other => src.err_at("noise", "amplifier_v_per_rthz", other),
                })
        })
        .transpose()?;
    let spectrum_keys = n.white_um_per_rthz.is_some()
        || n.corner_hz.is_some()
        || n.lowest_hz.is_some()
        || !n.band.is_empty();
    let bj_keys = n.sd_um.is_some() || n.c.is_some() || n.d.is_some();
    if spectrum_keys && bj_keys {
        return Err(src.err_at(
            "noise",
            "sd_um",
            "give the sensor noise either as sd_um, c, d (Box-Jenkins) or as spectra (white_um_per_rthz, corner_hz, [[noise.band]]), not both",
        ));
    }
    if !spectrum_keys {
        let noise = if n.amplifier_v_per_rthz.is_some() && !bj_keys {
            None
        } else {
            Some(box_jenkins(src, n)?)
        };
        return Ok(ReadNoise {
            noise,
            spectrum: None,
            disturbance,
            amplifier_v_per_rthz,
        });
    }
    let w = n.white_um_per_rthz.ok_or_else(|| {
        src.err_at(
            "noise",
            "white_um_per_rthz",
            "the spectrum form needs the sensor noise's white level (um/sqrt(Hz))",
        )
    })?;
    let s = NoiseSpectrum {
        white_um_per_rthz: w,
        corner_hz: n.corner_hz,
        lowest_hz: n.lowest_hz,
        bands: n
            .band
            .iter()
            .map(|b| Band {
                lo_hz: b.lo_hz,
                hi_hz: b.hi_hz,
                rms_um: b.rms_um,
            })
            .collect(),
        amplifier_v_per_rthz: n.amplifier_v_per_rthz,
    };
    s.validate().map_err(|e| match e {
        control::ControlError::InvalidParameter { name, reason } => {
            src.err_at("noise", name, reason)
        }
        other => src.err_at("noise", "white_um_per_rthz", other),
    })?;
    let band = s
        .disturbance()
        .map_err(|e| src.err_at("noise", "band", e))?;
    if band.is_some() && disturbance.is_some() {
        return Err(src.err_at(
            "noise",
            "band",
            "[[noise.band]] and [disturbance] both give the stage's disturbance: keep one",
        ));
    }
    Ok(ReadNoise {
        noise: None,
        spectrum: Some(s),
        disturbance: band.or(disturbance),
        amplifier_v_per_rthz,
    })
}

fn box_jenkins(src: &Source, n: &NoiseToml) -> Result<SensorNoise> {
    let (Some(sd), Some(c), Some(d)) = (n.sd_um, n.c.as_ref(), n.d.as_ref()) else {
        let missing = [
            ("sd_um", n.sd_um.is_none()),
            ("c", n.c.is_none()),
            ("d", n.d.is_none()),
        ]
        .iter()
        .filter(|(_, m)| *m)
        .map(|(k, _)| *k)
        .collect::<Vec<_>>()
        .join(", ");
        return Err(src.err_at(
            "noise",
            "sd_um",
            format!("the Box-Jenkins form needs sd_um, c and d; missing {missing}"),
        ));
    };
    if !(sd >= 0.0 && sd.is_finite()) {
        return Err(src.err_at(
            "noise",
            "sd_um",
            format!("expected a non-negative sd, found {sd}"),
        ));
    }
    finite_vec(src, "noise", "c", c)?;
    finite_vec(src, "noise", "d", d)?;
    if c[0] != 1.0 || d[0] != 1.0 {
        return Err(src.err_at("noise", "c", "C(q) and D(q) must be monic (start with 1)"));
    }
    let dz = Tf::from_q_inverse(c, d, 1.0)
        .and_then(|t| t.to_zpk())
        .map_err(|e| src.err_at("noise", "d", e))?;
    if !dz.is_stable() {
        return Err(src.err_at("noise", "d", "the noise filter 1/D is unstable"));
    }
    Ok(SensorNoise {
        sd_um: sd,
        c: c.clone(),
        d: d.clone(),
    })
}

impl PlantSpec {
    /// The sensor noise at the loop period `ts_s`: the Box-Jenkins form as given, or
    /// the spectrum form's filter at that rate.
    pub fn sensor_noise(&self, ts_s: f64) -> Result<Option<SensorNoise>> {
        match &self.noise_spectrum {
            Some(s) => s.sensor_noise(ts_s).map(Some).map_err(|e| Error::Model {
                file: self.source_name.clone(),
                message: format!("[noise]: {e}"),
            }),
            None => Ok(self.noise.clone()),
        }
    }

    /// The budget's sources at `ts_s`: the converters given, the sensor noise, the
    /// disturbance, and the amplifier noise through `plant` (the loop's continuous
    /// plant, V -> um, seen through `sensor_gain`: the file's own, or the actuator alone
    /// under `--no-amplifier`).
    pub fn noise_sources(
        &self,
        plant: &Ss,
        sensor_gain: f64,
        converters: [Option<Quantizer>; 3],
        ts_s: f64,
    ) -> Result<Vec<BudgetSource>> {
        let noise = self.sensor_noise(ts_s)?;
        let mut out = rig_sources(converters, noise.as_ref(), self.disturbance.as_ref());
        if let Some(s) = &self.noise_spectrum {
            if let Some(n) = out.iter_mut().find(|s| s.name.starts_with("sensor noise")) {
                n.name = match s.corner_hz {
                    Some(fc) => format!(
                        "sensor noise ({:.1} pm/rtHz, 1/f corner {fc:.1} Hz)",
                        s.white_um_per_rthz * 1e6
                    ),
                    None => format!("sensor noise ({:.1} pm/rtHz)", s.white_um_per_rthz * 1e6),
                };
            }
        }
        if let Some(a) = self.amplifier_v_per_rthz {
            let s = control::budget::spectrum::amplifier_source(plant, sensor_gain, a, ts_s)
                .map_err(|e| Error::Model {
                    file: self.source_name.clone(),
                    message: format!("[noise] amplifier_v_per_rthz: {e}"),
                })?;
            out.push(s);
        }
        Ok(out)
    }
}

/// The `[noise]` table of `s` in the spectrum form, with its `source` note.
pub fn noise_table(s: &NoiseSpectrum, source: &str) -> NoiseToml {
    NoiseToml {
        source: source.to_string(),
        sd_um: None,
        c: None,
        d: None,
        white_um_per_rthz: Some(s.white_um_per_rthz),
        corner_hz: s.corner_hz,
        lowest_hz: s.lowest_hz,
        amplifier_v_per_rthz: s.amplifier_v_per_rthz,
        band: s
            .bands
            .iter()
            .map(|b| BandToml {
                lo_hz: b.lo_hz,
                hi_hz: b.hi_hz,
                rms_um: b.rms_um,
            })
            .collect(),
    }
}

/// `text` (a plant file) with its `[noise]` table (and `[[noise.band]]`s) replaced by
/// `table`, or `table` added at the end; with a band in `table`, its `[disturbance]`
/// table goes too (the band takes its place). Other tables and comments are kept.
pub fn replace_noise_table(text: &str, table: &NoiseToml) -> Result<String> {
    #[derive(serde::Serialize)]
    struct Wrap<'a> {
        noise: &'a NoiseToml,
    }
    let new = toml::to_string(&Wrap { noise: table }).map_err(|e| Error::Model {
        file: "[noise]".into(),
        message: e.to_string(),
    })?;
    let drop_disturbance = !table.band.is_empty();
    let mut out = String::new();
    let mut skipping = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            let name = t.trim_start_matches('[').trim_end_matches(']').trim();
            let name = name.trim_start_matches('[').trim_end_matches(']').trim();
            skipping = name == "noise"
                || name.starts_with("noise.")
                || (drop_disturbance
                    && (name == "disturbance" || name.starts_with("disturbance.")));
        }
        if !skipping {
            out.push_str(line);
            out.push('\n');
        }
    }
    while out.ends_with("\n\n") {
        out.pop();
    }
    out.push('\n');
    out.push_str(&new);
    Ok(out)
}
