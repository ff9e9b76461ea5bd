//! What `piezoctl identify` writes besides its report: the frequency response as CSV
//! (`--frf-out`), the chosen model as a plant file (`-o`), and the Bode plot (`--plot`).

use std::f64::consts::PI;
use std::path::Path;

use anyhow::{Result, bail};
use num_complex::Complex64;
use serde::Serialize;

use sysid::model::PolyModel;
use sysid::spectra::Spectra;

use super::report::Report;
use crate::plot::{self, Panel, Scale};
use crate::units;

/// Write `sensor_sign * frf` (the response of H P, with the sensor gain the `-o` plant
/// file carries) as `f_hz,re,im,coherence`, skipping the DC bin and the bins with
/// coherence under `min_coherence`.
pub(super) fn write_frf_csv(
    path: &Path,
    inputs: &[&Path],
    frf: &plant::Frf,
    min_coherence: f64,
    sensor_sign: f64,
) -> Result<()> {
    let coh = frf.coherence.as_deref();
    let kept = frf
        .f_hz
        .iter()
        .enumerate()
        .filter(|&(i, f)| *f > 0.0 && coh.is_none_or(|c| c[i] >= min_coherence))
        .count();
    if kept < 3 {
        bail!(
            "--frf-out {}: only {kept} bins have coherence >= {min_coherence}: lower --frf-min-coherence or excite the plant better",
            path.display()
        );
    }
    let keep = |i: usize| frf.f_hz[i] > 0.0 && coh.is_none_or(|c| c[i] >= min_coherence);
    let idx: Vec<usize> = (0..frf.f_hz.len()).filter(|&i| keep(i)).collect();
    let out = plant::Frf::new(
        idx.iter().map(|&i| frf.f_hz[i]).collect(),
        idx.iter()
            .map(|&i| Complex64::new(sensor_sign * frf.h[i].re, sensor_sign * frf.h[i].im))
            .collect(),
        coh.map(|c| idx.iter().map(|&i| c[i]).collect()),
    )?;
    piezo_io::frf_file::write_frf(path, inputs, &out)
}

/// Factor from the record's unit to the plant file's unit (`um` for the output, `V`
/// for the input); `None` when the unit is missing or not of that kind.
fn to_unit(unit: Option<&str>, output: bool) -> Option<f64> {
    let u = unit?.trim();
    let q = format!("1{u}");
    if output {
        units::length_um(&q).ok()
    } else {
        units::voltage_v(&q).ok()
    }
}

/// The chosen model as a piezoctl plant file (format version 1, the one `simulate`,
/// `analyze`, `tune` and `compare` read with `--plant`): the discrete model in
/// Box-Jenkins form `y = B/F u + C/D e` (`[actuator] form = "bj"`; ARX and ARMAX
/// models exactly rewritten with `F = A F`, `D = A D`), or the continuous fit as
/// `form = "zpk"`; scaled to volts in and micrometres out when the channels' units
/// say how; and an `[identification]` table with what it came from (data, channels,
/// the model as estimated, parameter sd, fits, the matched-d2c continuous form). The
/// voltage limits are not identified: the file carries the thesis's operating range
/// and says so; the sensor gain is -1 when the model's DC gain is negative, so that the
/// loop's feedback is negative as with the thesis's sensor reversal.
pub(super) fn plant_file(r: &Report, tf: Option<&plant::Zpk>) -> Result<String> {
    #[derive(Serialize)]
    struct Actuator {
        source: String,
        form: &'static str,
        #[serde(skip_serializing_if = "Option::is_none")]
        ts_s: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        b: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        f: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        c: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        d: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        noise_sd_um: Option<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        continuous: Option<&'static str>,
        #[serde(skip_serializing_if = "Option::is_none")]
        zeros_re: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        zeros_im: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        poles_re: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        poles_im: Option<Vec<f64>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        gain: Option<f64>,
    }
    #[derive(Serialize)]
    struct Sensor {
        source: &'static str,
        gain: f64,
    }
    #[derive(Serialize)]
    struct Limits {
        source: &'static str,
        operating_v: [f64; 2],
    }
    #[derive(Serialize)]
    struct Fit<'a> {
        model: &'a str,
        fit_percent: f64,
    }
    #[derive(Serialize)]
    struct Identification<'a> {
        data: &'a str,
        input: &'a str,
        output: &'a str,
        units: String,
        validation: &'a str,
        initial_state: &'a str,
        chosen: &'a str,
        fits: Vec<Fit<'a>>,
        #[serde(skip_serializing_if = "Option::is_none")]
        estimated: Option<&'a PolyModel>,
        #[serde(skip_serializing_if = "Option::is_none")]
        params_sd: Option<&'a Vec<f64>>,
        continuous_zeros_re: Vec<f64>,
        continuous_zeros_im: Vec<f64>,
        continuous_poles_re: Vec<f64>,
        continuous_poles_im: Vec<f64>,
        #[serde(skip_serializing_if = "Option::is_none")]
        continuous_gain: Option<f64>,
    }
    #[derive(Serialize)]
    struct Out<'a> {
        version: u32,
        name: String,
        actuator: Actuator,
        sensor: Sensor,
        limits: Limits,
        identification: Identification<'a>,
    }
    let (ku, ky) = (
        to_unit(r.input_unit.as_deref(), false),
        to_unit(r.output_unit.as_deref(), true),
    );
    let scale = ky.unwrap_or(1.0) / ku.unwrap_or(1.0);
    let units = match (ku, ky) {
        (Some(a), Some(b)) if a == 1.0 && b == 1.0 => "recorded in V and um".to_string(),
        (Some(_), Some(_)) => format!(
            "input [{}] and output [{}] converted to V and um",
            r.input_unit.as_deref().unwrap_or(""),
            r.output_unit.as_deref().unwrap_or("")
        ),
        _ => format!(
            "input {} and output {}: not both known units, coefficients kept in the record's units (plant files assume V in, um out)",
            r.input_unit
                .as_deref()
                .map_or("without unit".to_string(), |u| format!("[{u}]")),
            r.output_unit
                .as_deref()
                .map_or("without unit".to_string(), |u| format!("[{u}]"))
        ),
    };
    let fit = r
        .candidates
        .iter()
        .find(|c| c.name == r.chosen)
        .map(|c| format!(", fit {:.2} % on {}", c.fit_percent, r.validation))
        .unwrap_or_default();
    let source = format!("piezoctl identify: {} from {}{fit}", r.chosen, r.file);
    let actuator = match (&r.model, tf) {
        (Some(m), _) => {
            let bj = m.as_bj();
            Actuator {
                source,
                form: "bj",
                ts_s: Some(m.ts_s),
                b: Some(bj.b_q().iter().map(|v| v * scale).collect()),
                f: Some(bj.f.clone()),
                c: Some(bj.c.clone()),
                d: Some(bj.d.clone()),
                noise_sd_um: r.innovation_sd.map(|s| s * ky.unwrap_or(1.0)),
                continuous: Some("matched"),
                zeros_re: None,
                zeros_im: None,
                poles_re: None,
                poles_im: None,
                gain: None,
            }
        }
        (None, Some(z)) => Actuator {
            source,
            form: "zpk",
            ts_s: None,
            b: None,
            f: None,
            c: None,
            d: None,
            noise_sd_um: None,
            continuous: None,
            zeros_re: Some(z.zeros.iter().map(|v| v.re).collect()),
            zeros_im: Some(z.zeros.iter().map(|v| v.im).collect()),
            poles_re: Some(z.poles.iter().map(|v| v.re).collect()),
            poles_im: Some(z.poles.iter().map(|v| v.im).collect()),
            gain: Some(z.gain * scale),
        },
        (None, None) => bail!("no model to write"),
    };
    let negative = r.dc_gain.is_some_and(|g| g < 0.0);
    let o = Out {
        version: 1,
        name: format!("{} identified from {}", r.chosen, r.file),
        actuator,
        sensor: Sensor {
            source: if negative {
                "the model maps the recorded input to the recorded output, whose DC gain is negative: -1 makes the loop's feedback negative, as the thesis's sensor reversal does for its Eq 3.15; set your sensor's sign"
            } else {
                "the model maps the recorded input to the recorded output: no further sensor gain"
            },
            gain: if negative { -1.0 } else { 1.0 },
        },
        limits: Limits {
            source: "not identified: the thesis's operating range (2.1); set your actuator's",
            operating_v: [-50.0, 500.0],
        },
        identification: Identification {
            data: &r.file,
            input: &r.input,
            output: &r.output,
            units,
            validation: &r.validation,
            initial_state: &r.initial_state,
            chosen: &r.chosen,
            fits: r
                .candidates
                .iter()
                .map(|c| Fit {
                    model: &c.name,
                    fit_percent: c.fit_percent,
                })
                .collect(),
            estimated: r.model.as_ref(),
            params_sd: r.params_sd.as_ref(),
            continuous_zeros_re: r.continuous_zeros.iter().map(|z| z.re).collect(),
            continuous_zeros_im: r.continuous_zeros.iter().map(|z| z.im).collect(),
            continuous_poles_re: r.continuous_poles.iter().map(|z| z.re).collect(),
            continuous_poles_im: r.continuous_poles.iter().map(|z| z.im).collect(),
            continuous_gain: r.continuous_gain,
        },
    };
    let body = toml::to_string(&o)?;
    Ok(format!(
        "# piezoctl plant file, format version 1 (written by `piezoctl identify -o`; the\n# format is described in data/plant/thesis.toml). Use it with --plant.\n{body}"
    ))
}

/// Bode magnitude and phase of the H1 estimate and of the model, with the coherence
/// beneath. Bins where the input had no power (below 1e-3 of its peak density, e.g.
/// outside a chirp's band) are left blank: H1 there is noise over noise.
pub(super) fn bode_plot(
    path: &Path,
    spectra: &Spectra,
    model_h: &dyn Fn(&[f64]) -> Result<Vec<Complex64>>,
) -> Result<()> {
    let frf = &spectra.frf;
    let pmax = spectra.puu.iter().fold(0.0f64, |a, &b| a.max(b));
    let excited: Vec<bool> = spectra.puu[1..].iter().map(|&p| p >= 1e-3 * pmax).collect();
    let mask = |v: Vec<f64>| -> Vec<f64> {
        v.into_iter()
            .zip(&excited)
            .map(|(x, &e)| if e { x } else { f64::NAN })
            .collect()
    };
    let f: Vec<f64> = frf.f_hz[1..].to_vec();
    let mag = mask(frf.mag_db()[1..].to_vec());
    let ph = frf.phase_deg()[1..].to_vec();
    let coh = mask(frf.coherence.clone().unwrap_or_default()[1..].to_vec());
    let w: Vec<f64> = f.iter().map(|x| 2.0 * PI * x).collect();
    let h = model_h(&w)?;
    let mm: Vec<f64> = h.iter().map(|z| 20.0 * z.norm().log10()).collect();
    let mp = plant::freq::unwrap_deg(&h.iter().map(|z| z.arg().to_degrees()).collect::<Vec<_>>());
    // Unwrapping a noisy estimate drifts by turns where it is not excited; draw each
    // estimated phase in the turn nearest the model's, so that the two overlay.
    let ph: Vec<f64> = if mp.len() == ph.len() {
        ph.iter()
            .zip(&mp)
            .map(|(e, m)| e - 360.0 * ((e - m) / 360.0).round())
            .collect()
    } else {
        ph
    };
    let ph = mask(ph);
    let mut p1 = Panel::new("Frequency response", "frequency (Hz)", "magnitude (dB)")
        .line("H1 estimate", &f, &mag, 0)
        .dashed("model", &f, &mm, 1);
    p1.x_scale = Scale::Log;
    let mut p2 = Panel::new("", "frequency (Hz)", "phase (deg)")
        .line("H1 estimate", &f, &ph, 0)
        .dashed("model", &f, &mp, 1);
    p2.x_scale = Scale::Log;
    let mut p3 = Panel::new("", "frequency (Hz)", "coherence").line("coherence", &f, &coh, 2);
    p3.x_scale = Scale::Log;
    p3.hlines.push((0.6, "0.6".into()));
    plot::draw(path, &[p1, p2, p3])
}
