//! Hysteresis files (TOML, format version 1): a Prandtl-Ishlinskii model with its
//! output polynomial and creep, as `piezoctl hysteresis -o` writes it and
//! `piezoctl compensate` reads it.
//!
//! ```toml
//! version = 1
//! name = "hysteresis of rec.mcap"
//! source = "identified by piezoctl hysteresis ..."
//!
//! [hysteresis]            # w = offset_v + p(v) + sum_i weights[i] F_{thresholds_v[i]}[v]
//! range_v = [-50.0, 500.0]   # the inputs it was identified over and is invertible over
//! thresholds_v = [0.0, 22.9, ...]
//! weights = [0.61, 0.07, ...]
//! poly = []                # p_1, p_2, p_3 of v, v^2, v^3 (optional)
//! offset_v = 0.0
//! output = "effective_v"   # what w is: "effective_v" (volts into the linear part, a
//!                          # model identified through the dynamics) or "position_um"
//!                          # (the position itself, `hysteresis --quasi-static`)
//!
//! [creep]                  # optional: sum_i gains[i] / (taus_s[i] s + 1), ZOH at ts_s
//! taus_s = [0.05, 0.5]
//! gains = [0.02, 0.03]
//! ts_s = 2e-5
//!
//! [fit]                    # informative: how the model fitted its record
//! loop_width_percent = 15.0
//! fit_percent = 99.6
//! rms_error = 0.012
//! output_unit = "um"
//! ```

use std::io::Write;
use std::path::Path;

use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii};
use serde::{Deserialize, Serialize};

use crate::atomic::write_atomic;
use crate::error::Result;
use crate::source::{Source, parse_toml};

/// A hysteresis file as written and read.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HysteresisFile {
    /// Format version (1).
    pub version: u32,
    /// Name of the model.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// The rate-independent part.
    pub hysteresis: HysteresisTable,
    /// Creep, if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub creep: Option<CreepTable>,
    /// How it fitted its record (informative).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fit: Option<FitTable>,
}

/// `[hysteresis]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HysteresisTable {
    /// Input range it is invertible over (V).
    pub range_v: [f64; 2],
    /// Play thresholds (V), the first 0, increasing.
    pub thresholds_v: Vec<f64>,
    /// Play weights, non-negative, the first positive.
    pub weights: Vec<f64>,
    /// Coefficients of `v, v^2, v^3`.
    #[serde(default)]
    pub poly: Vec<f64>,
    /// Constant (V).
    #[serde(default)]
    pub offset_v: f64,
    /// What the model's output is (absent: effective volts, except in a file with a
    /// `[fit]` in um and no `output`, which `hysteresis --quasi-static` wrote before
    /// the key existed: position).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub output: Option<ModelOutput>,
}

/// What a hysteresis model's output `w` is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
#[non_exhaustive]
pub enum ModelOutput {
    /// The effective voltage into the linear dynamics (identified through them).
    EffectiveV,
    /// The position itself, in um (a quasi-static fit: no linear dynamics).
    PositionUm,
}

/// `[creep]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CreepTable {
    /// Time constants (s).
    pub taus_s: Vec<f64>,
    /// Gains.
    pub gains: Vec<f64>,
    /// Sampling period the lags are discretised at (s).
    pub ts_s: f64,
}

/// `[fit]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitTable {
    /// Major-loop width in % of the output span.
    pub loop_width_percent: f64,
    /// Fit of the simulated output (%).
    pub fit_percent: f64,
    /// RMS simulation error, in `output_unit`.
    pub rms_error: f64,
    /// Unit of the record's output.
    pub output_unit: String,
}

/// A hysteresis file, checked.
#[derive(Debug, Clone)]
pub struct HysteresisSpec {
    /// Where it came from.
    pub source_name: String,
    /// Its `name`.
    pub name: String,
    /// The model, invertible over `range_v`.
    pub model: Hysteresis,
    /// Input range (V).
    pub range_v: (f64, f64),
    /// What the model's output is.
    pub output: ModelOutput,
}

impl HysteresisFile {
    /// The file of `model`, identified over `range_v`.
    pub fn new(name: &str, source: &str, model: &Hysteresis, range_v: (f64, f64)) -> Self {
        HysteresisFile {
            version: 1,
            name: name.to_string(),
            source: source.to_string(),
            hysteresis: HysteresisTable {
                range_v: [range_v.0, range_v.1],
                thresholds_v: model.pi.thresholds().to_vec(),
                weights: model.pi.weights().to_vec(),
                poly: model.poly.clone(),
                offset_v: model.offset,
                output: None,
            },
            creep: model.creep.as_ref().map(|c| CreepTable {
                taus_s: c.taus_s().to_vec(),
                gains: c.gains().to_vec(),
                ts_s: c.ts_s(),
            }),
            fit: None,
        }
    }

    /// The TOML text, with a header saying what the model is.
    pub fn to_toml(&self) -> Result<String> {
        let body = toml::to_string(self).map_err(|e| crate::Error::Serialize {
            what: "hysteresis file",
            message: e.to_string(),
        })?;
        Ok(format!(
            "# piezoctl hysteresis model (format version 1): w = offset_v + p(v) + sum_i weights[i] F_{{thresholds_v[i]}}[v]\n# (Prandtl-Ishlinskii play operators; docs/hysteresis.md), then creep lags, in front of the linear dynamics.\n{body}"
        ))
    }
}

/// Write a hysteresis file atomically.
pub fn write_hysteresis(path: &Path, inputs: &[&Path], file: &HysteresisFile) -> Result<()> {
    let body = file.to_toml()?;
    write_atomic(path, inputs, |w: &mut dyn Write| {
        w.write_all(body.as_bytes())?;
        Ok(())
    })
}

/// Parse and check a hysteresis file: every number finite, the thresholds and weights
/// a valid Prandtl-Ishlinskii model, the model invertible over its range.
pub fn load_hysteresis(src: &Source) -> Result<HysteresisSpec> {
    let f: HysteresisFile = parse_toml(&src.name, &src.text)?;
    if f.version != 1 {
        return Err(src.err_at(
            "",
            "version",
            format!("expected version 1, found {}", f.version),
        ));
    }
    let h = &f.hysteresis;
    let [lo, hi] = h.range_v;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(src.err_at(
            "hysteresis",
            "range_v",
            format!("expected [low, high] volts with low < high, found [{lo}, {hi}]"),
        ));
    }
    let pi = PrandtlIshlinskii::new(h.thresholds_v.clone(), h.weights.clone())
        .map_err(|e| src.err_at("hysteresis", "weights", e))?;
    let creep = match &f.creep {
        Some(c) => Some(
            Creep::new(c.taus_s.clone(), c.gains.clone(), c.ts_s)
                .map_err(|e| src.err_at("creep", "taus_s", e))?,
        ),
        None => None,
    };
    let model = Hysteresis {
        pi,
        poly: h.poly.clone(),
        offset: h.offset_v,
        creep,
    };
    model
        .check_invertible(lo, hi)
        .map_err(|e| src.err_at("hysteresis", "poly", e))?;
    let output = h.output.unwrap_or(match &f.fit {
        Some(fit) if fit.output_unit == "um" => ModelOutput::PositionUm,
        _ => ModelOutput::EffectiveV,
    });
    Ok(HysteresisSpec {
        source_name: src.name.clone(),
        name: f.name,
        model,
        range_v: (lo, hi),
        output,
    })
}

/// A model to compensate, as a file gives it.
#[derive(Debug, Clone)]
pub struct LoadedModel {
    /// The hysteresis model, its creep discretised at the period asked for.
    pub model: Hysteresis,
    /// The inputs it is invertible over (V).
    pub range_v: (f64, f64),
    /// What its output is.
    pub output: ModelOutput,
    /// The plant file it came from, if it is one (its linear part is the model the
    /// hysteresis was identified through).
    pub plant: Option<crate::plant_file::PlantSpec>,
}

impl LoadedModel {
    /// The model of the effective voltage: itself, or a position model (um) divided by
    /// `|h G(1)|`, the linear part's DC gain in um per volt (a quasi-static record's
    /// position rises with the voltage: non-negative weights).
    pub fn effective_v(&self, dc_gain_um_per_v: f64, file: &str) -> Result<Hysteresis> {
        match self.output {
            ModelOutput::EffectiveV => Ok(self.model.clone()),
            ModelOutput::PositionUm => {
                let k = dc_gain_um_per_v.abs();
                self.model.scaled(1.0 / k).map_err(|e| crate::Error::Model {
                    file: file.to_string(),
                    message: format!(
                        "a model of the position (um) needs the linear part's DC gain to become one of the effective voltage: {e}"
                    ),
                })
            }
        }
    }
}

/// The hysteresis model of a file that is either a hysteresis file or a plant file
/// with a `[hysteresis]` (or `[creep]`) table, its creep discretised at `ts_s`, the
/// range it is invertible over (V) and what it maps to.
pub fn load_model(src: &Source, ts_s: f64) -> Result<LoadedModel> {
    let is_plant = src
        .text
        .parse::<toml::Table>()
        .is_ok_and(|t| t.contains_key("actuator"));
    if !is_plant {
        let spec = load_hysteresis(src)?;
        let model = match &spec.model.creep {
            Some(c) => Hysteresis {
                creep: Some(
                    Creep::new(c.taus_s().to_vec(), c.gains().to_vec(), ts_s)
                        .map_err(|e| src.err_at("creep", "ts_s", e))?,
                ),
                ..spec.model.clone()
            },
            None => spec.model,
        };
        return Ok(LoadedModel {
            model,
            range_v: spec.range_v,
            output: spec.output,
            plant: None,
        });
    }
    let plant = crate::plant_file::load_plant(src)?;
    let Some(h) = &plant.hysteresis else {
        return Err(crate::Error::Model {
            file: src.name.clone(),
            message: "the plant file has no [hysteresis] or [creep] table to compensate".into(),
        });
    };
    let model = h
        .at_period(ts_s)
        .map_err(|e| src.err_at("creep", "taus_s", e))?;
    Ok(LoadedModel {
        model,
        range_v: h.range_v,
        output: ModelOutput::EffectiveV,
        plant: Some(plant),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> Hysteresis {
        Hysteresis {
            pi: PrandtlIshlinskii::new(vec![0.0, 20.0, 40.0], vec![0.6, 0.1, 0.05]).unwrap(),
            poly: vec![0.01, 1e-5],
            offset: 1.5,
            creep: Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], 20e-6).unwrap()),
        }
    }

    #[test]
    fn a_written_file_reads_back_as_the_same_model() {
        let file = HysteresisFile::new("test", "a unit test", &model(), (-50.0, 500.0));
        let text = file.to_toml().unwrap();
        let spec = load_hysteresis(&Source::embedded("<test>", &text)).unwrap();
        assert_eq!(spec.model, model());
        assert_eq!(spec.range_v, (-50.0, 500.0));
    }

    #[test]
    fn a_bad_model_is_refused_naming_the_file_and_key() {
        let file = HysteresisFile::new("test", "a unit test", &model(), (-50.0, 500.0));
        let text = file.to_toml().unwrap();
        let falling = text.replace("poly = [0.01, 0.00001]", "poly = [-2.0]");
        assert_ne!(falling, text);
        let err = load_hysteresis(&Source::embedded("<f>", &falling))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("<f>")
                && err.contains("hysteresis.poly")
                && err.contains("not invertible"),
            "{err}"
        );
        let negative = text.replace("weights = [0.6, 0.1, 0.05]", "weights = [0.6, -0.7, 0.05]");
        assert_ne!(negative, text);
        let err = load_hysteresis(&Source::embedded("<f>", &negative))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("hysteresis.weights") && err.contains("partial sum"),
            "{err}"
        );
        let range = text.replace("range_v = [-50.0, 500.0]", "range_v = [500.0, -50.0]");
        let err = load_hysteresis(&Source::embedded("<f>", &range))
            .unwrap_err()
            .to_string();
        assert!(err.contains("range_v"), "{err}");
    }

    #[test]
    fn what_the_model_maps_is_read_and_a_position_model_is_converted() {
        let mut file = HysteresisFile::new("test", "a unit test", &model(), (-50.0, 500.0));
        let plain = load_hysteresis(&Source::embedded("<a>", &file.to_toml().unwrap())).unwrap();
        assert_eq!(plain.output, ModelOutput::EffectiveV);
        file.hysteresis.output = Some(ModelOutput::PositionUm);
        let text = file.to_toml().unwrap();
        assert!(text.contains("output = \"position_um\""), "{text}");
        let src = Source::embedded("<b>", &text);
        let m = load_model(&src, 20e-6).unwrap();
        assert_eq!(m.output, ModelOutput::PositionUm);
        let w = m.effective_v(-0.05, "<b>").unwrap();
        assert!((w.pi.weights()[0] - 0.6 / 0.05).abs() < 1e-12);
        let e = m.effective_v(0.0, "<b>").unwrap_err().to_string();
        assert!(e.contains("<b>") && e.contains("DC gain"), "{e}");
        // A quasi-static file written before the key: its [fit] is in um.
        file.hysteresis.output = None;
        file.fit = Some(FitTable {
            loop_width_percent: 15.0,
            fit_percent: 99.0,
            rms_error: 0.01,
            output_unit: "um".into(),
        });
        let old = load_hysteresis(&Source::embedded("<c>", &file.to_toml().unwrap())).unwrap();
        assert_eq!(old.output, ModelOutput::PositionUm);
    }
}
