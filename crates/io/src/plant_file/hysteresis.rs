//! The plant file's `[hysteresis]` and `[creep]` tables: the Hammerstein chain of
//! `plant::hysteresis` in front of the file's linear dynamics (docs/hysteresis.md).
//!
//! ```toml
//! [hysteresis]               # w = offset_v + p(v) + sum_i weights[i] F_{thresholds_v[i]}[v]
//! source = "identified by piezoctl hysteresis rec.csv"
//! range_v = [-50.0, 500.0]   # the inputs it is invertible over
//! thresholds_v = [0.0, 22.9, ...]
//! weights = [0.61, 0.07, ...]
//! poly = []                  # p_1, p_2, p_3 of v, v^2, v^3 (optional)
//! offset_v = 0.0
//!
//! [creep]                    # sum_i gains[i] / (taus_s[i] s + 1), continuous: the loop
//! source = "..."             # discretises the lags at its own rate (ZOH)
//! taus_s = [0.05, 0.5]
//! gains = [0.02, 0.03]
//! ```
//!
//! `[creep]` without `[hysteresis]` is creep alone (the rate-independent part the
//! identity). Both tables are read and written exactly: every number goes through TOML
//! as the shortest decimal that reads back as the same `f64`.

use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii};
use serde::{Deserialize, Serialize};

use super::schema::PlantToml;
use crate::error::{Error, Result};
use crate::source::{Source, parse_toml};

/// `[hysteresis]` of a plant file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HysteresisToml {
    /// Where the model came from.
    #[serde(default)]
    pub source: String,
    /// Input range it is invertible over (V).
    pub range_v: [f64; 2],
    /// Play thresholds (V), the first 0, increasing.
    pub thresholds_v: Vec<f64>,
    /// Play weights, non-negative, the first positive.
    pub weights: Vec<f64>,
    /// Coefficients of `v, v^2, v^3`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub poly: Vec<f64>,
    /// Constant (V).
    #[serde(default)]
    pub offset_v: f64,
}

/// `[creep]` of a plant file: continuous lags, discretised by whoever runs them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CreepToml {
    /// Where the values came from.
    #[serde(default)]
    pub source: String,
    /// Time constants (s).
    pub taus_s: Vec<f64>,
    /// Gains (V per V).
    pub gains: Vec<f64>,
}

/// The chain of a plant file, checked: the rate-independent part and the continuous
/// creep lags, to be discretised at a loop's or a record's period ([`Self::at_period`]).
#[derive(Debug, Clone, PartialEq)]
pub struct PlantHysteresis {
    /// Plays, output polynomial and offset (no creep).
    pub model: Hysteresis,
    /// Creep lags: time constants (s) and gains.
    pub creep: Option<(Vec<f64>, Vec<f64>)>,
    /// Input range it is invertible over (V).
    pub range_v: (f64, f64),
    /// `[hysteresis] source` (or `[creep]`'s, for creep alone).
    pub source: String,
}

impl PlantHysteresis {
    /// The whole chain with its creep lags discretised (ZOH) at `ts_s`.
    pub fn at_period(&self, ts_s: f64) -> plant::Result<Hysteresis> {
        let creep = match &self.creep {
            Some((t, g)) => Some(Creep::new(t.clone(), g.clone(), ts_s)?),
            None => None,
        };
        Ok(Hysteresis {
            creep,
            ..self.model.clone()
        })
    }

    /// The chain of an identified model (its creep, if any, read back as continuous).
    pub fn from_model(model: &Hysteresis, range_v: (f64, f64), source: &str) -> PlantHysteresis {
        PlantHysteresis {
            model: Hysteresis {
                creep: None,
                ..model.clone()
            },
            creep: model
                .creep
                .as_ref()
                .map(|c| (c.taus_s().to_vec(), c.gains().to_vec())),
            range_v,
            source: source.to_string(),
        }
    }

    /// The two tables.
    pub fn tables(&self) -> (HysteresisToml, Option<CreepToml>) {
        let m = &self.model;
        (
            HysteresisToml {
                source: self.source.clone(),
                range_v: [self.range_v.0, self.range_v.1],
                thresholds_v: m.pi.thresholds().to_vec(),
                weights: m.pi.weights().to_vec(),
                poly: m.poly.clone(),
                offset_v: m.offset,
            },
            self.creep.as_ref().map(|(t, g)| CreepToml {
                source: self.source.clone(),
                taus_s: t.clone(),
                gains: g.clone(),
            }),
        )
    }
}

/// Check and assemble `[hysteresis]` and `[creep]`; `operating_v` is the file's range,
/// the default for creep alone.
pub(crate) fn read(
    src: &Source,
    h: Option<&HysteresisToml>,
    c: Option<&CreepToml>,
    operating_v: (f64, f64),
) -> Result<Option<PlantHysteresis>> {
    let creep = match c {
        Some(c) => {
            // Checked here at a nominal period: the lags themselves are continuous.
            Creep::new(c.taus_s.clone(), c.gains.clone(), 1.0).map_err(|e| {
                let key =
                    if c.taus_s.len() == c.gains.len() && c.gains.iter().all(|g| g.is_finite()) {
                        "taus_s"
                    } else {
                        "gains"
                    };
                src.err_at("creep", key, e)
            })?;
            Some((c.taus_s.clone(), c.gains.clone()))
        }
        None => None,
    };
    let Some(h) = h else {
        return Ok(creep.map(|creep| PlantHysteresis {
            model: Hysteresis::classical(
                PrandtlIshlinskii::new(vec![0.0], vec![1.0]).expect("the identity play"),
            ),
            creep: Some(creep),
            range_v: operating_v,
            source: c.map(|c| c.source.clone()).unwrap_or_default(),
        }));
    };
    let [lo, hi] = h.range_v;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(src.err_at(
            "hysteresis",
            "range_v",
            format!("expected [low, high] volts with low < high, found [{lo}, {hi}]"),
        ));
    }
    let key = if h.thresholds_v.len() == h.weights.len()
        && h.thresholds_v.iter().all(|r| r.is_finite())
    {
        "weights"
    } else {
        "thresholds_v"
    };
    let pi = PrandtlIshlinskii::new(h.thresholds_v.clone(), h.weights.clone())
        .map_err(|e| src.err_at("hysteresis", key, e))?;
    let model = Hysteresis {
        pi,
        poly: h.poly.clone(),
        offset: h.offset_v,
        creep: None,
    };
    if !h.offset_v.is_finite() {
        return Err(src.err_at(
            "hysteresis",
            "offset_v",
            "expected a finite number of volts",
        ));
    }
    model
        .check_invertible(lo, hi)
        .map_err(|e| src.err_at("hysteresis", "poly", e))?;
    Ok(Some(PlantHysteresis {
        model,
        creep,
        range_v: (lo, hi),
        source: h.source.clone(),
    }))
}

/// The plant file `src` with its `[hysteresis]` and `[creep]` tables set to `chain`
/// (every other table as it was read), as TOML with a header line.
pub fn with_hysteresis(src: &Source, chain: &PlantHysteresis) -> Result<String> {
    super::load_plant(src)?;
    let mut file: PlantToml = parse_toml(&src.name, &src.text)?;
    let (h, c) = chain.tables();
    file.hysteresis = Some(h);
    file.creep = c;
    let body = toml::to_string(&file).map_err(|e| Error::Serialize {
        what: "the plant file",
        message: e.to_string(),
    })?;
    Ok(format!(
        "# piezoctl plant file, format version 1 (described in data/plant/thesis.toml), with the\n# hysteresis and creep of `piezoctl hysteresis` in front of its actuator (docs/hysteresis.md).\n{body}"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant_file::{DEFAULT_PLANT, load_plant};

    fn chain() -> PlantHysteresis {
        let model = Hysteresis {
            pi: PrandtlIshlinskii::new(
                vec![0.0, 22.916666666666668, 45.833333333333336],
                vec![0.6123456789012345, 0.1, 1.0 / 3.0],
            )
            .unwrap(),
            poly: vec![0.01, -1e-5, 3.3e-9],
            offset: 1.5e-3,
            creep: Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], 20e-6).unwrap()),
        };
        PlantHysteresis::from_model(&model, (-50.0, 500.0), "a unit test")
    }

    #[test]
    fn a_plant_file_with_hysteresis_reads_back_exactly() {
        let base = Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1);
        let text = with_hysteresis(&base, &chain()).unwrap();
        let spec = load_plant(&Source::embedded("<t>", &text)).unwrap();
        assert_eq!(spec.hysteresis.as_ref(), Some(&chain()));
        // The linear part is untouched.
        assert_eq!(spec.actuator, load_plant(&base).unwrap().actuator);
        // At the loop's period the creep is the lags discretised there.
        let h = spec.hysteresis.unwrap().at_period(1e-4).unwrap();
        assert_eq!(h.creep.unwrap().ts_s(), 1e-4);
        // Written again, the same text.
        let again = with_hysteresis(&Source::embedded("<t>", &text), &chain()).unwrap();
        assert_eq!(again, text);
    }

    #[test]
    fn creep_alone_is_the_identity_plays_and_its_lags() {
        let base = Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1);
        let text = format!(
            "{}\n[creep]\ntaus_s = [0.1]\ngains = [0.05]\n",
            DEFAULT_PLANT.1
        );
        let spec = load_plant(&Source::embedded("<t>", &text)).unwrap();
        let h = spec.hysteresis.unwrap();
        assert_eq!(h.model.pi.weights(), &[1.0]);
        assert_eq!(h.range_v, load_plant(&base).unwrap().operating_v);
        assert_eq!(h.creep, Some((vec![0.1], vec![0.05])));
    }

    #[test]
    fn bad_tables_are_refused_naming_the_file_table_and_key() {
        let base = Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1);
        let text = with_hysteresis(&base, &chain()).unwrap();
        let err = |from: &str, to: &str| {
            let bad = text.replace(from, to);
            assert_ne!(bad, text, "{from}");
            load_plant(&Source::embedded("<f>", &bad))
                .unwrap_err()
                .to_string()
        };
        let e = err(
            "weights = [0.6123456789012345, 0.1,",
            "weights = [0.6123456789012345, -0.9,",
        );
        assert!(e.contains("<f>") && e.contains("hysteresis.weights"), "{e}");
        let e = err(
            "range_v = [-50.0, 500.0]\nthresholds_v",
            "range_v = [500.0, -50.0]\nthresholds_v",
        );
        assert!(e.contains("hysteresis.range_v"), "{e}");
        let e = err("poly = [0.01,", "poly = [-3.0,");
        assert!(
            e.contains("hysteresis.poly") && e.contains("not invertible"),
            "{e}"
        );
        let e = err("taus_s = [0.05, 0.5]", "taus_s = [0.05, -0.5]");
        assert!(e.contains("creep.taus_s"), "{e}");
        let e = err("taus_s = [0.05, 0.5]", "taus_s = [0.05, 0.5]\nts_s = 2e-5");
        assert!(e.contains("ts_s"), "{e}");
    }

    #[test]
    fn the_shipped_synthetic_actuator_has_a_loop_of_15_percent_of_range() {
        let text = include_str!("../../../../data/plant/thesis_hysteresis.toml");
        let spec = load_plant(&Source::embedded("thesis_hysteresis.toml", text)).unwrap();
        let h = spec.hysteresis.unwrap();
        assert_eq!(h.range_v, (-50.0, 500.0));
        let (w, span) = plant::hysteresis::loop_width(&h.model, -50.0, 500.0, 4096);
        assert!(
            (100.0 * w / span - 15.0).abs() < 0.01,
            "{}",
            100.0 * w / span
        );
        // Chord slope 0.95 plus creep gains 0.05: a static slope of 1.
        assert!((span / 550.0 - 0.95).abs() < 1e-4, "{}", span / 550.0);
        let (_, gains) = h.creep.unwrap();
        assert!((gains.iter().sum::<f64>() - 0.05).abs() < 1e-12);
    }
}
