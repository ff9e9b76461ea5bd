//! Plant files (TOML, format version 1; documented in `data/plant/thesis.toml`) and the
//! embedded default plants.
//!
//! Every error names the file, the line and the key, says what was expected and what
//! was found.

use std::path::Path;

use anyhow::{Result, anyhow};
use control::sampled::{Disturbance, Quantizer, SensorNoise};
use num_complex::Complex64;
use plant::discretize::{self, Method};
use plant::{Ss, Tf, Timebase, Zpk};
use serde::Deserialize;

use crate::source::{Source, parse_toml};

/// The embedded default plant: the thesis's complete loop (Eq 5.3).
pub const DEFAULT_PLANT: (&str, &str) = (
    "<embedded data/plant/thesis.toml>",
    include_str!("../../../data/plant/thesis.toml"),
);
/// The thesis actuator straight from the Box-Jenkins model (Eq 3.12).
pub const BJ_PLANT: (&str, &str) = (
    "<embedded data/plant/thesis_bj.toml>",
    include_str!("../../../data/plant/thesis_bj.toml"),
);
#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct PlantToml {
    version: u32,
    name: String,
    actuator: ActuatorToml,
    amplifier: Option<AmplifierToml>,
    sensor: SensorToml,
    dac: Option<DacToml>,
    adc: Option<AdcToml>,
    limits: LimitsToml,
    disturbance: Option<DisturbanceToml>,
    noise: Option<NoiseToml>,
    /// Where an identified model came from (`piezoctl identify -o`): kept in the file
    /// for the reader, not used by the loader.
    identification: Option<toml::Table>,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct ActuatorToml {
    #[serde(default)]
    source: String,
    form: String,
    ts_s: Option<f64>,
    num: Option<Vec<f64>>,
    den: Option<Vec<f64>>,
    zeros_re: Option<Vec<f64>>,
    zeros_im: Option<Vec<f64>>,
    poles_re: Option<Vec<f64>>,
    poles_im: Option<Vec<f64>>,
    gain: Option<f64>,
    b: Option<Vec<f64>>,
    f: Option<Vec<f64>>,
    c: Option<Vec<f64>>,
    d: Option<Vec<f64>>,
    noise_sd_um: Option<f64>,
    continuous: Option<String>,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct AmplifierToml {
    #[serde(default)]
    source: String,
    num: Vec<f64>,
    den: Vec<f64>,
    gain_v_per_v: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct SensorToml {
    #[serde(default)]
    source: String,
    gain: f64,
    scale_um_per_v: Option<f64>,
    resolution_um: Option<f64>,
    range_um: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct DacToml {
    #[serde(default)]
    source: String,
    bits: u32,
    range_v: [f64; 2],
    amplifier_gain_v_per_v: f64,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct AdcToml {
    #[serde(default)]
    source: String,
    bits: u32,
    range_v: [f64; 2],
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct LimitsToml {
    #[serde(default)]
    source: String,
    operating_v: [f64; 2],
    absolute_v: Option<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct DisturbanceToml {
    #[serde(default)]
    source: String,
    freq_hz: [f64; 2],
    amplitude_mean_um: f64,
    amplitude_sd_um: f64,
}

#[derive(Debug, Deserialize)]
#[allow(dead_code)] // `source` fields are informative: read so that unknown keys can be refused
#[serde(deny_unknown_fields)]
struct NoiseToml {
    #[serde(default)]
    source: String,
    sd_um: f64,
    c: Vec<f64>,
    d: Vec<f64>,
}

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
    #[allow(dead_code)] // kept for reports and identification against the source model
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
    /// Sensor noise.
    pub noise: Option<SensorNoise>,
    /// The Box-Jenkins model itself, when the actuator was given in form "bj".
    pub actuator_bj: Option<BjActuator>,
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

fn need<T: Clone>(src: &Source, table: &str, key: &str, v: &Option<T>, form: &str) -> Result<T> {
    v.clone().ok_or_else(|| {
        src.err_at(
            table,
            key,
            format!("missing: form = \"{form}\" needs `{key}`"),
        )
    })
}

fn finite_vec(src: &Source, table: &str, key: &str, v: &[f64]) -> Result<()> {
    if v.is_empty() {
        return Err(src.err_at(
            table,
            key,
            "expected at least one coefficient, found an empty list",
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(src.err_at(
            table,
            key,
            format!("entry {i} is {}, expected a finite number", v[i]),
        ));
    }
    Ok(())
}

fn range(src: &Source, table: &str, key: &str, r: [f64; 2]) -> Result<(f64, f64)> {
    if !(r[0].is_finite() && r[1].is_finite() && r[0] < r[1]) {
        return Err(src.err_at(
            table,
            key,
            format!(
                "expected [min, max] with min < max, found [{}, {}]",
                r[0], r[1]
            ),
        ));
    }
    Ok((r[0], r[1]))
}

fn continuous_method(src: &Source, m: Option<&str>) -> Result<Option<Method>> {
    match m.unwrap_or("matched") {
        "matched" => Ok(None),
        "zoh" => Ok(Some(Method::Zoh)),
        "tustin" => Ok(Some(Method::Tustin { prewarp_hz: None })),
        other => Err(src.err_at(
            "actuator",
            "continuous",
            format!("expected \"matched\", \"zoh\" or \"tustin\", found \"{other}\""),
        )),
    }
}

/// The continuous equivalent of a discrete actuator. A pure delay (poles at `z = 0`:
/// an input delay of more than one sample) has no continuous equivalent by any of the
/// maps; it is split off first and put back as its (2,2) Padé approximant, so the
/// loop keeps the delay's phase lag.
fn to_continuous(src: &Source, d: &Tf, method: Option<Method>) -> Result<Zpk> {
    let z = d.to_zpk().map_err(|e| src.err_at("actuator", "form", e))?;
    let c = discretize::split_delay(&z).and_then(|(rest, delay)| {
        let c = match method {
            None => discretize::d2c_matched(&rest),
            Some(m) => Ss::from_zpk(&rest)
                .and_then(|s| discretize::d2c(&s, m))
                .and_then(|s| s.to_zpk()),
        }?;
        if delay == 0 {
            return Ok(c);
        }
        let ts = z.timebase.ts_s().unwrap_or(0.0);
        c.series(&Zpk::pade_delay(delay as f64 * ts)?)
    });
    c.map_err(|e| src.err_at("actuator", "continuous", e))
}

fn roots(src: &Source, re_key: &str, re: &[f64], im: &Option<Vec<f64>>) -> Result<Vec<Complex64>> {
    let im = im.clone().unwrap_or_else(|| vec![0.0; re.len()]);
    if im.len() != re.len() {
        return Err(src.err_at(
            "actuator",
            re_key,
            format!("{} real parts but {} imaginary parts", re.len(), im.len()),
        ));
    }
    Ok(re
        .iter()
        .zip(&im)
        .map(|(a, b)| Complex64::new(*a, *b))
        .collect())
}

/// Parse and assemble a plant file.
pub fn load_plant(src: &Source) -> Result<PlantSpec> {
    let p: PlantToml = parse_toml(&src.name, &src.text)?;
    if p.version != 1 {
        return Err(src.err_at(
            "",
            "version",
            format!("expected version 1, found {}", p.version),
        ));
    }
    let a = &p.actuator;
    let tb = match a.ts_s {
        None => Timebase::Continuous,
        Some(ts) => Timebase::discrete(ts).map_err(|e| src.err_at("actuator", "ts_s", e))?,
    };
    let method = continuous_method(src, a.continuous.as_deref())?;
    let mut bj = None;
    let (actuator, actuator_discrete) = match a.form.as_str() {
        "tf" => {
            let num = need(src, "actuator", "num", &a.num, "tf")?;
            let den = need(src, "actuator", "den", &a.den, "tf")?;
            finite_vec(src, "actuator", "num", &num)?;
            finite_vec(src, "actuator", "den", &den)?;
            let tf = Tf::new(num, den, tb).map_err(|e| src.err_at("actuator", "den", e))?;
            if !tf.is_proper() {
                let (m, n) = tf.degrees();
                return Err(src.err_at("actuator", "num", format!("improper model: numerator degree {m} exceeds denominator degree {n}; a proper model is needed")));
            }
            if tb.is_continuous() {
                (
                    tf.to_zpk().map_err(|e| src.err_at("actuator", "den", e))?,
                    None,
                )
            } else {
                (to_continuous(src, &tf, method)?, Some(tf))
            }
        }
        "zpk" => {
            let zr = a.zeros_re.clone().unwrap_or_default();
            let pr = need(src, "actuator", "poles_re", &a.poles_re, "zpk")?;
            let k = need(src, "actuator", "gain", &a.gain, "zpk")?;
            let z = Zpk::new(
                roots(src, "zeros_re", &zr, &a.zeros_im)?,
                roots(src, "poles_re", &pr, &a.poles_im)?,
                k,
                tb,
            )
            .map_err(|e| src.err_at("actuator", "poles_re", e))?;
            if !z.is_proper() {
                return Err(src.err_at(
                    "actuator",
                    "zeros_re",
                    format!(
                        "improper model: {} zeros, {} poles",
                        z.zeros.len(),
                        z.poles.len()
                    ),
                ));
            }
            if tb.is_continuous() {
                (z, None)
            } else {
                let tf = z.to_tf();
                (to_continuous(src, &tf, method)?, Some(tf))
            }
        }
        "bj" => {
            let ts = a.ts_s.ok_or_else(|| {
                src.err_at("actuator", "form", "missing: form = \"bj\" needs `ts_s`")
            })?;
            let b = need(src, "actuator", "b", &a.b, "bj")?;
            let f = need(src, "actuator", "f", &a.f, "bj")?;
            finite_vec(src, "actuator", "b", &b)?;
            finite_vec(src, "actuator", "f", &f)?;
            if f[0] != 1.0 {
                return Err(src.err_at(
                    "actuator",
                    "f",
                    format!("F(q) must be monic (start with 1), found {}", f[0]),
                ));
            }
            let tf = Tf::from_q_inverse(&b, &f, ts).map_err(|e| src.err_at("actuator", "f", e))?;
            let mut cd = Vec::new();
            for (key, v) in [("c", &a.c), ("d", &a.d)] {
                let v = v.clone().unwrap_or_else(|| vec![1.0]);
                finite_vec(src, "actuator", key, &v)?;
                if v[0] != 1.0 {
                    return Err(src.err_at(
                        "actuator",
                        key,
                        format!("{key} must be monic (start with 1), found {}", v[0]),
                    ));
                }
                cd.push(v);
            }
            let dz = Tf::from_q_inverse(&cd[0], &cd[1], ts)
                .and_then(|t| t.to_zpk())
                .map_err(|e| src.err_at("actuator", "d", e))?;
            if !dz.is_stable() {
                return Err(src.err_at("actuator", "d", "the noise filter C/D is unstable"));
            }
            if let Some(sd) = a.noise_sd_um {
                if !(sd >= 0.0 && sd.is_finite()) {
                    return Err(src.err_at(
                        "actuator",
                        "noise_sd_um",
                        format!("expected a non-negative sd, found {sd}"),
                    ));
                }
            }
            bj = Some(BjActuator {
                b,
                f,
                d: cd.pop().unwrap_or_default(),
                c: cd.pop().unwrap_or_default(),
                ts_s: ts,
                noise_sd_um: a.noise_sd_um,
            });
            (to_continuous(src, &tf, method)?, Some(tf))
        }
        other => {
            return Err(src.err_at(
                "actuator",
                "form",
                format!("expected \"tf\", \"zpk\" or \"bj\", found \"{other}\""),
            ));
        }
    };
    let amplifier = match &p.amplifier {
        None => None,
        Some(am) => {
            finite_vec(src, "amplifier", "num", &am.num)?;
            finite_vec(src, "amplifier", "den", &am.den)?;
            let tf = Tf::new(am.num.clone(), am.den.clone(), Timebase::Continuous)
                .map_err(|e| src.err_at("amplifier", "den", e))?;
            if !tf.is_proper() {
                return Err(src.err_at(
                    "amplifier",
                    "num",
                    "improper amplifier model: a proper one is needed",
                ));
            }
            let z = tf.to_zpk().map_err(|e| src.err_at("amplifier", "den", e))?;
            if !z.is_stable() {
                return Err(src.err_at("amplifier", "den", "the amplifier model is unstable"));
            }
            let _ = am.gain_v_per_v;
            Some(z)
        }
    };
    let loop_plant = match &amplifier {
        Some(am) => am
            .series(&actuator)
            .map_err(|e| anyhow!("{}: {e}", src.name))?,
        None => actuator.clone(),
    };
    let loop_ss = loop_plant
        .to_ss()
        .map_err(|e| src.err_at("actuator", "form", e))?;
    let s = &p.sensor;
    if !s.gain.is_finite() || s.gain == 0.0 {
        return Err(src.err_at(
            "sensor",
            "gain",
            format!("expected a finite nonzero gain, found {}", s.gain),
        ));
    }
    let scale = s.scale_um_per_v.unwrap_or(1.0);
    if !(scale > 0.0 && scale.is_finite()) {
        return Err(src.err_at(
            "sensor",
            "scale_um_per_v",
            format!("expected a positive scale, found {scale}"),
        ));
    }
    let decoder = match (s.resolution_um, s.range_um) {
        (Some(res), rng) => {
            if !(res > 0.0 && res.is_finite()) {
                return Err(src.err_at(
                    "sensor",
                    "resolution_um",
                    format!("expected a positive resolution, found {res}"),
                ));
            }
            let (lo, hi) = match rng {
                Some(r) => range(src, "sensor", "range_um", r)?,
                None => (f64::NEG_INFINITY, f64::INFINITY),
            };
            Some(Quantizer {
                lsb: res,
                min: lo,
                max: hi,
            })
        }
        (None, _) => None,
    };
    let dac = match &p.dac {
        None => None,
        Some(d) => {
            let (lo, hi) = range(src, "dac", "range_v", d.range_v)?;
            if !(d.amplifier_gain_v_per_v > 0.0 && d.amplifier_gain_v_per_v.is_finite()) {
                return Err(src.err_at(
                    "dac",
                    "amplifier_gain_v_per_v",
                    "expected a positive gain",
                ));
            }
            let g = d.amplifier_gain_v_per_v;
            Some(
                Quantizer::bits(d.bits, lo * g, hi * g)
                    .map_err(|e| src.err_at("dac", "bits", e))?,
            )
        }
    };
    let adc = match &p.adc {
        None => None,
        Some(d) => {
            let (lo, hi) = range(src, "adc", "range_v", d.range_v)?;
            Some(
                Quantizer::bits(d.bits, lo * scale, hi * scale)
                    .map_err(|e| src.err_at("adc", "bits", e))?,
            )
        }
    };
    let operating_v = range(src, "limits", "operating_v", p.limits.operating_v)?;
    let absolute_v = match p.limits.absolute_v {
        Some(r) => {
            let r = range(src, "limits", "absolute_v", r)?;
            if operating_v.0 < r.0 || operating_v.1 > r.1 {
                return Err(src.err_at(
                    "limits",
                    "operating_v",
                    format!(
                        "operating range [{}, {}] V exceeds the absolute range [{}, {}] V",
                        operating_v.0, operating_v.1, r.0, r.1
                    ),
                ));
            }
            Some(r)
        }
        None => None,
    };
    let disturbance = match &p.disturbance {
        None => None,
        Some(d) => {
            let f = range(src, "disturbance", "freq_hz", d.freq_hz)?;
            if f.0 < 0.0 {
                return Err(src.err_at(
                    "disturbance",
                    "freq_hz",
                    "frequencies must be non-negative",
                ));
            }
            if !(d.amplitude_mean_um >= 0.0 && d.amplitude_sd_um >= 0.0) {
                return Err(src.err_at(
                    "disturbance",
                    "amplitude_mean_um",
                    "amplitudes must be non-negative",
                ));
            }
            Some(Disturbance {
                freq_hz: f,
                amplitude_mean_um: d.amplitude_mean_um,
                amplitude_sd_um: d.amplitude_sd_um,
            })
        }
    };
    let noise = match &p.noise {
        None => None,
        Some(n) => {
            if !(n.sd_um >= 0.0 && n.sd_um.is_finite()) {
                return Err(src.err_at(
                    "noise",
                    "sd_um",
                    format!("expected a non-negative sd, found {}", n.sd_um),
                ));
            }
            finite_vec(src, "noise", "c", &n.c)?;
            finite_vec(src, "noise", "d", &n.d)?;
            if n.c[0] != 1.0 || n.d[0] != 1.0 {
                return Err(src.err_at("noise", "c", "C(q) and D(q) must be monic (start with 1)"));
            }
            let dz = Tf::from_q_inverse(&n.c, &n.d, 1.0)
                .and_then(|t| t.to_zpk())
                .map_err(|e| src.err_at("noise", "d", e))?;
            if !dz.is_stable() {
                return Err(src.err_at("noise", "d", "the noise filter 1/D is unstable"));
            }
            Some(SensorNoise {
                sd_um: n.sd_um,
                c: n.c.clone(),
                d: n.d.clone(),
            })
        }
    };
    let _ = (&a.source, &s.source, &p.limits.source);
    Ok(PlantSpec {
        source_name: src.name.clone(),
        name: p.name,
        actuator,
        actuator_discrete,
        amplifier,
        loop_plant,
        loop_ss,
        sensor_gain: s.gain,
        dac,
        decoder,
        adc,
        operating_v,
        absolute_v,
        disturbance,
        noise,
        actuator_bj: bj,
    })
}

/// Resolve a plant argument: `thesis` / `thesis-bj` (embedded) or a file; `None` is the default.
pub fn plant_source(arg: Option<&Path>) -> Result<Source> {
    match arg {
        None => Ok(Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)),
        Some(p) if p == Path::new("thesis") => {
            Ok(Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1))
        }
        Some(p) if p == Path::new("thesis-bj") => Ok(Source::embedded(BJ_PLANT.0, BJ_PLANT.1)),
        Some(p) => Source::read(p),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_files_load() {
        let p = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
        assert_eq!(p.loop_plant.poles.len(), 6);
        assert_eq!(p.operating_v, (-50.0, 500.0));
        assert!((p.dac.unwrap().lsb - 20_000.0 / 65536.0).abs() < 1e-12);
        assert!((p.adc.unwrap().lsb - 40.0 / 65536.0).abs() < 1e-12);
        let bj = load_plant(&Source::embedded(BJ_PLANT.0, BJ_PLANT.1)).unwrap();
        assert!(bj.actuator_discrete.is_some());
        // DC gain of the matched d2c of Eq 3.12: -26.28 dB (SPEC.md).
        let g = bj.actuator.dcgain().unwrap();
        assert!((20.0 * g.abs().log10() + 26.28).abs() < 0.01);
    }

    #[test]
    fn bj_actuator_keeps_the_box_jenkins_model() {
        let text = include_str!("../../../data/plant/actuator_bj.toml");
        let p = load_plant(&Source::embedded("actuator_bj.toml", text)).unwrap();
        let bj = p.actuator_bj.expect("form bj");
        assert_eq!(bj.b, [0.0, -0.0199, 0.03581, -0.02098, 0.0006357]);
        assert_eq!(bj.c, [1.0, 0.5793]);
        assert_eq!(bj.d, [1.0, -0.4078]);
        assert_eq!(bj.ts_s, 20e-6);
        assert_eq!(bj.noise_sd_um, Some(0.097));
        assert!(p.amplifier.is_none());
        // Without c and d the noise model is white; a non-monic c and a negative sd are
        // refused, naming the key.
        let white = text
            .replace("c = [1.0, 0.5793]\n", "")
            .replace("d = [1.0, -0.4078]\n", "");
        let bj = load_plant(&Source::embedded("w", &white))
            .unwrap()
            .actuator_bj
            .unwrap();
        assert_eq!((bj.c, bj.d), (vec![1.0], vec![1.0]));
        let bad = text.replace("c = [1.0, 0.5793]", "c = [2.0, 0.5793]");
        let e = load_plant(&Source::embedded("bad", &bad))
            .unwrap_err()
            .to_string();
        assert!(e.contains("monic"), "{e}");
        let bad = text.replace("noise_sd_um = 0.097", "noise_sd_um = -1.0");
        let e = load_plant(&Source::embedded("bad", &bad))
            .unwrap_err()
            .to_string();
        assert!(e.contains("noise_sd_um"), "{e}");
        // The plant files with an amplifier have no direct BJ path but keep the model.
        let t = load_plant(&Source::embedded(BJ_PLANT.0, BJ_PLANT.1)).unwrap();
        assert!(t.actuator_bj.is_some() && t.amplifier.is_some());
    }

    #[test]
    fn embedded_default_is_the_printed_thesis_plant() {
        let p = load_plant(&Source::embedded(DEFAULT_PLANT.0, DEFAULT_PLANT.1)).unwrap();
        let want = plant::thesis::plant_eq_5_3();
        let w: Vec<f64> = plant::freq::logspace(1.0, 1e5, 50)
            .iter()
            .map(|f| 2.0 * std::f64::consts::PI * f)
            .collect();
        for (a, b) in p.loop_plant.freqresp(&w).iter().zip(want.freqresp(&w)) {
            assert!((a - b).norm() <= 1e-12 * b.norm());
        }
        assert_eq!(p.sensor_gain, plant::thesis::SENSOR_GAIN);
    }

    fn err(text: &str) -> String {
        load_plant(&Source::embedded("p.toml", text))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn errors_name_file_line_and_key() {
        let base = DEFAULT_PLANT.1;
        let e = err(&base.replace(
            "operating_v = [-50.0, 500.0]",
            "operating_v = [500.0, -50.0]",
        ));
        assert!(
            e.contains("p.toml, line")
                && e.contains("limits.operating_v")
                && e.contains("min < max"),
            "{e}"
        );
        let e = err(&base.replace("gain = -1.0", "gian = -1.0"));
        assert!(e.contains("p.toml, line") && e.contains("gian"), "{e}");
        let e = err(&base.replace(
            "num = [-307.4, -5.294e7, -1.867e11, -3.105e16]",
            "num = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]",
        ));
        assert!(e.contains("improper"), "{e}");
        let e = err(&base.replace("form = \"tf\"", "form = \"ss\""));
        assert!(e.contains("actuator.form") && e.contains("\"ss\""), "{e}");
        let e = err(&base.replace("version = 1", "version = 7"));
        assert!(e.contains("version 1"), "{e}");
        let e = err(&base.replace("den = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]\n", ""));
        assert!(e.contains("actuator.den") && e.contains("missing"), "{e}");
        let e = err(&base.replace(
            "bits = 16\nrange_v = [-10.0, 10.0]\namplifier",
            "bits = \"sixteen\"\nrange_v = [-10.0, 10.0]\namplifier",
        ));
        assert!(e.contains("p.toml, line"), "{e}");
        let e = err("version = 1\nname = [");
        assert!(e.contains("p.toml, line"), "{e}");
    }
}
