//! Reading a plant file: the schema's tables checked one by one and assembled into a
//! [`PlantSpec`]. Every error names the file, the line and the key, says what was
//! expected and what was found.

use control::sampled::{Disturbance, Quantizer};
use num_complex::Complex64;
use plant::discretize::{self, Method};
use plant::{Ss, Tf, Timebase, Zpk};

use super::schema::{
    ActuatorToml, AdcToml, AmplifierToml, DacToml, DisturbanceToml, LimitsToml, PlantToml,
    SensorToml,
};
use super::schema::{MAX_AMPLITUDE_UM, MAX_MODEL_ORDER, MAX_ROOT, SENSOR_GAIN_RANGE};
use super::{BjActuator, PlantSpec};
use crate::error::{Error, Result};
use crate::source::{Source, parse_toml};

fn need<T: Clone>(src: &Source, table: &str, key: &str, v: &Option<T>, form: &str) -> Result<T> {
    v.clone().ok_or_else(|| {
        src.err_at(
            table,
            key,
            format!("missing: form = \"{form}\" needs `{key}`"),
        )
    })
}

pub(super) fn finite_vec(src: &Source, table: &str, key: &str, v: &[f64]) -> Result<()> {
    if v.is_empty() {
        return Err(src.err_at(
            table,
            key,
            "expected at least one coefficient, found an empty list",
        ));
    }
    order_limit(src, table, key, v.len())?;
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(src.err_at(
            table,
            key,
            format!("entry {i} is {}, expected a finite number", v[i]),
        ));
    }
    Ok(())
}

/// At most [`MAX_MODEL_ORDER`]` + 1` coefficients or roots: a model's order is refused
/// before the Schur decomposition that its conversions run (2001 coefficients hung
/// every command that read them).
fn order_limit(src: &Source, table: &str, key: &str, n: usize) -> Result<()> {
    if n > MAX_MODEL_ORDER + 1 {
        return Err(src.err_at(
            table,
            key,
            format!(
                "{n} entries: models of order up to {MAX_MODEL_ORDER} are accepted ({} entries)",
                MAX_MODEL_ORDER + 1
            ),
        ));
    }
    Ok(())
}

/// A finite number within `lo..=hi` in magnitude (0 allowed when `zero_ok`).
pub(crate) fn magnitude(
    src: &Source,
    table: &str,
    key: &str,
    v: f64,
    (lo, hi): (f64, f64),
    zero_ok: bool,
) -> Result<()> {
    let ok = v.is_finite() && ((zero_ok && v == 0.0) || (lo..=hi).contains(&v.abs()));
    if !ok {
        return Err(src.err_at(
            table,
            key,
            format!(
                "{v:e} is outside the accepted range: {}magnitudes {lo:e} to {hi:e}",
                if zero_ok { "0 or " } else { "" }
            ),
        ));
    }
    Ok(())
}

/// A `[min, max]` with min < max, both finite and at most 1e9 in magnitude (volts,
/// micrometres or hertz: a range of 1e308 overflowed the quantisers).
fn range(src: &Source, table: &str, key: &str, r: [f64; 2]) -> Result<(f64, f64)> {
    let bounded = |v: f64| v.is_finite() && v.abs() <= 1e9;
    if !(bounded(r[0]) && bounded(r[1]) && r[0] < r[1]) {
        return Err(src.err_at(
            table,
            key,
            format!(
                "expected [min, max] with min < max, each at most 1e9 in magnitude, found [{}, {}]",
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

/// A sample period `ts_s` within the sample rates accepted, 1 mHz to 1 GHz
/// ([`crate::record::SAMPLE_RATE_RANGE_HZ`]).
pub(crate) fn sample_period(src: &Source, table: &str, key: &str, ts: f64) -> Result<()> {
    let (lo, hi) = crate::record::SAMPLE_RATE_RANGE_HZ;
    if !(ts.is_finite() && ts >= 1.0 / hi && ts <= 1.0 / lo) {
        return Err(src.err_at(
            table,
            key,
            format!(
                "sample period {ts:e} s is outside the accepted {:e} to {:e} s (1 GHz to 1 mHz)",
                1.0 / hi,
                1.0 / lo
            ),
        ));
    }
    Ok(())
}

fn roots(src: &Source, re_key: &str, re: &[f64], im: &Option<Vec<f64>>) -> Result<Vec<Complex64>> {
    let im_key = re_key.replace("_re", "_im");
    order_limit(src, "actuator", re_key, re.len())?;
    let im = im.clone().unwrap_or_else(|| vec![0.0; re.len()]);
    for (key, v) in [(re_key, re), (im_key.as_str(), &im[..])] {
        if let Some(i) = v
            .iter()
            .position(|x| !(x.is_finite() && x.abs() <= MAX_ROOT))
        {
            return Err(src.err_at(
                "actuator",
                key,
                format!(
                    "entry {i} is {:e}, expected a finite number of magnitude at most {MAX_ROOT:e}",
                    v[i]
                ),
            ));
        }
    }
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

/// The actuator model: continuous, the discrete one it came from, and the Box-Jenkins
/// model itself for `form = "bj"`.
struct Actuator {
    continuous: Zpk,
    discrete: Option<Tf>,
    bj: Option<BjActuator>,
}

fn actuator(src: &Source, a: &ActuatorToml) -> Result<Actuator> {
    if let Some(ts) = a.ts_s {
        sample_period(src, "actuator", "ts_s", ts)?;
    }
    let tb = match a.ts_s {
        None => Timebase::Continuous,
        Some(ts) => Timebase::discrete(ts).map_err(|e| src.err_at("actuator", "ts_s", e))?,
    };
    let method = continuous_method(src, a.continuous.as_deref())?;
    match a.form.as_str() {
        "tf" => actuator_tf(src, a, tb, method),
        "zpk" => actuator_zpk(src, a, tb, method),
        "bj" => actuator_bj(src, a, method),
        other => Err(src.err_at(
            "actuator",
            "form",
            format!("expected \"tf\", \"zpk\" or \"bj\", found \"{other}\""),
        )),
    }
}

fn actuator_tf(
    src: &Source,
    a: &ActuatorToml,
    tb: Timebase,
    method: Option<Method>,
) -> Result<Actuator> {
    let num = need(src, "actuator", "num", &a.num, "tf")?;
    let den = need(src, "actuator", "den", &a.den, "tf")?;
    finite_vec(src, "actuator", "num", &num)?;
    finite_vec(src, "actuator", "den", &den)?;
    let tf = Tf::new(num, den, tb).map_err(|e| src.err_at("actuator", "den", e))?;
    if !tf.is_proper() {
        let (m, n) = tf.degrees();
        return Err(src.err_at(
            "actuator",
            "num",
            format!(
                "improper model: numerator degree {m} exceeds denominator degree {n}; a proper model is needed"
            ),
        ));
    }
    Ok(if tb.is_continuous() {
        Actuator {
            continuous: tf.to_zpk().map_err(|e| src.err_at("actuator", "den", e))?,
            discrete: None,
            bj: None,
        }
    } else {
        Actuator {
            continuous: to_continuous(src, &tf, method)?,
            discrete: Some(tf),
            bj: None,
        }
    })
}

fn actuator_zpk(
    src: &Source,
    a: &ActuatorToml,
    tb: Timebase,
    method: Option<Method>,
) -> Result<Actuator> {
    let zr = a.zeros_re.clone().unwrap_or_default();
    let pr = need(src, "actuator", "poles_re", &a.poles_re, "zpk")?;
    let k = need(src, "actuator", "gain", &a.gain, "zpk")?;
    magnitude(src, "actuator", "gain", k, (1e-300, 1e300), false)?;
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
    Ok(if tb.is_continuous() {
        Actuator {
            continuous: z,
            discrete: None,
            bj: None,
        }
    } else {
        let tf = z.to_tf();
        Actuator {
            continuous: to_continuous(src, &tf, method)?,
            discrete: Some(tf),
            bj: None,
        }
    })
}

/// A monic polynomial at `actuator.key` (`[1]` when absent), checked.
fn monic(src: &Source, key: &str, v: &Option<Vec<f64>>) -> Result<Vec<f64>> {
    let v = v.clone().unwrap_or_else(|| vec![1.0]);
    finite_vec(src, "actuator", key, &v)?;
    if v[0] != 1.0 {
        return Err(src.err_at(
            "actuator",
            key,
            format!("{key} must be monic (start with 1), found {}", v[0]),
        ));
    }
    Ok(v)
}

fn actuator_bj(src: &Source, a: &ActuatorToml, method: Option<Method>) -> Result<Actuator> {
    let ts = a
        .ts_s
        .ok_or_else(|| src.err_at("actuator", "form", "missing: form = \"bj\" needs `ts_s`"))?;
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
    let c = monic(src, "c", &a.c)?;
    let d = monic(src, "d", &a.d)?;
    let dz = Tf::from_q_inverse(&c, &d, ts)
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
    Ok(Actuator {
        continuous: to_continuous(src, &tf, method)?,
        discrete: Some(tf),
        bj: Some(BjActuator {
            b,
            f,
            c,
            d,
            ts_s: ts,
            noise_sd_um: a.noise_sd_um,
        }),
    })
}

fn amplifier(src: &Source, am: &AmplifierToml) -> Result<Zpk> {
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
    Ok(z)
}

/// The sensor's scale (um per ADC volt) and its decoder as a quantiser in um.
fn sensor(src: &Source, s: &SensorToml) -> Result<(f64, Option<Quantizer>)> {
    magnitude(src, "sensor", "gain", s.gain, SENSOR_GAIN_RANGE, false)?;
    let scale = s.scale_um_per_v.unwrap_or(1.0);
    if !(scale > 0.0 && scale <= 1e9) {
        return Err(src.err_at(
            "sensor",
            "scale_um_per_v",
            format!("expected a positive scale, found {scale}"),
        ));
    }
    let Some(res) = s.resolution_um else {
        return Ok((scale, None));
    };
    if !(res > 0.0 && res <= 1e9) {
        return Err(src.err_at(
            "sensor",
            "resolution_um",
            format!("expected a positive resolution, found {res}"),
        ));
    }
    let (lo, hi) = match s.range_um {
        Some(r) => range(src, "sensor", "range_um", r)?,
        None => (f64::NEG_INFINITY, f64::INFINITY),
    };
    Ok((
        scale,
        Some(Quantizer {
            lsb: res,
            min: lo,
            max: hi,
        }),
    ))
}

/// The DAC as a quantiser of the actuator voltage.
fn dac(src: &Source, d: &DacToml) -> Result<Quantizer> {
    let (lo, hi) = range(src, "dac", "range_v", d.range_v)?;
    magnitude(
        src,
        "dac",
        "amplifier_gain_v_per_v",
        d.amplifier_gain_v_per_v,
        (1e-6, 1e6),
        false,
    )?;
    if d.amplifier_gain_v_per_v < 0.0 {
        return Err(src.err_at("dac", "amplifier_gain_v_per_v", "expected a positive gain"));
    }
    let g = d.amplifier_gain_v_per_v;
    Quantizer::bits(d.bits, lo * g, hi * g).map_err(|e| src.err_at("dac", "bits", e))
}

/// The ADC as a quantiser in um (`scale` um per volt).
fn adc(src: &Source, d: &AdcToml, scale: f64) -> Result<Quantizer> {
    let (lo, hi) = range(src, "adc", "range_v", d.range_v)?;
    Quantizer::bits(d.bits, lo * scale, hi * scale).map_err(|e| src.err_at("adc", "bits", e))
}

/// A voltage range `(min, max)`.
type Range = (f64, f64);

/// The operating and absolute voltage ranges.
fn limits(src: &Source, l: &LimitsToml) -> Result<(Range, Option<Range>)> {
    let operating_v = range(src, "limits", "operating_v", l.operating_v)?;
    let Some(r) = l.absolute_v else {
        return Ok((operating_v, None));
    };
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
    Ok((operating_v, Some(r)))
}

fn disturbance(src: &Source, d: &DisturbanceToml) -> Result<Disturbance> {
    let f = range(src, "disturbance", "freq_hz", d.freq_hz)?;
    if f.0 < 0.0 {
        return Err(src.err_at("disturbance", "freq_hz", "frequencies must be non-negative"));
    }
    if f.1 > 1e9 {
        return Err(src.err_at("disturbance", "freq_hz", "frequencies above 1 GHz"));
    }
    for (key, v) in [
        ("amplitude_mean_um", d.amplitude_mean_um),
        ("amplitude_sd_um", d.amplitude_sd_um),
    ] {
        if !(0.0..=MAX_AMPLITUDE_UM).contains(&v) {
            return Err(src.err_at(
                "disturbance",
                key,
                format!("expected an amplitude from 0 to {MAX_AMPLITUDE_UM:e} um, found {v}"),
            ));
        }
    }
    Ok(Disturbance {
        freq_hz: f,
        amplitude_mean_um: d.amplitude_mean_um,
        amplitude_sd_um: d.amplitude_sd_um,
    })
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
    let act = actuator(src, &p.actuator)?;
    let amplifier = p
        .amplifier
        .as_ref()
        .map(|a| amplifier(src, a))
        .transpose()?;
    let loop_plant = match &amplifier {
        Some(am) => am.series(&act.continuous).map_err(|e| Error::Model {
            file: src.name.clone(),
            message: e.to_string(),
        })?,
        None => act.continuous.clone(),
    };
    let loop_ss = loop_plant
        .to_ss()
        .map_err(|e| src.err_at("actuator", "form", e))?;
    let (scale, decoder) = sensor(src, &p.sensor)?;
    let dac = p.dac.as_ref().map(|d| dac(src, d)).transpose()?;
    let adc = p.adc.as_ref().map(|d| adc(src, d, scale)).transpose()?;
    let (operating_v, absolute_v) = limits(src, &p.limits)?;
    let disturbance = p
        .disturbance
        .as_ref()
        .map(|d| disturbance(src, d))
        .transpose()?;
    let read = super::noise::read(src, p.noise.as_ref(), disturbance, &loop_ss)?;
    let (noise, noise_spectrum, disturbance) = (read.noise, read.spectrum, read.disturbance);
    let hysteresis =
        super::hysteresis::read(src, p.hysteresis.as_ref(), p.creep.as_ref(), operating_v)?;
    Ok(PlantSpec {
        source_name: src.name.clone(),
        name: p.name,
        actuator: act.continuous,
        actuator_discrete: act.discrete,
        amplifier,
        loop_plant,
        loop_ss,
        sensor_gain: p.sensor.gain,
        dac,
        decoder,
        adc,
        operating_v,
        absolute_v,
        disturbance,
        noise,
        noise_spectrum,
        amplifier_v_per_rthz: read.amplifier_v_per_rthz,
        actuator_bj: act.bj,
        hysteresis,
    })
}
