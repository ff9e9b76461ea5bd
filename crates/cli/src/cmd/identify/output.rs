//! What `piezoctl identify` writes besides its report: the frequency response as CSV
//! (`--frf-out`), the chosen model as a plant file (`-o`), and the Bode plot (`--plot`).

use std::f64::consts::PI;
use std::path::Path;

use anyhow::{Result, bail};
use num_complex::Complex64;

use sysid::procedure;

use super::report::{Report, RootOut};
use crate::plot::{self, Panel, Scale};
use crate::units;
use piezo_io::plant_file::schema::FitToml;
use piezo_io::plant_file::{Identified, IdentifiedChannel, Rig, plant_toml};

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
    Ok(piezo_io::frf_file::write_frf(path, inputs, &out)?)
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

/// The chosen model as a piezoctl plant file ([`piezo_io::plant_file::plant_toml`]
/// says what it holds) in the rest of the rig `rig`, with the channels' units
/// converted to volts in and micrometres out where they say how.
pub(super) fn plant_file(r: &Report, tf: Option<&plant::Zpk>, rig: Option<Rig>) -> Result<String> {
    let channel = |name: &str, unit: &Option<String>, output: bool| IdentifiedChannel {
        name: name.to_string(),
        unit: unit.clone(),
        to_file_unit: to_unit(unit.as_deref(), output),
    };
    let roots = |v: &[RootOut]| v.iter().map(|z| Complex64::new(z.re, z.im)).collect();
    let id = Identified {
        data: r.file.clone(),
        input: channel(&r.input, &r.input_unit, false),
        output: channel(&r.output, &r.output_unit, true),
        validation: r.validation.clone(),
        initial_state: r.initial_state.clone(),
        chosen: r.chosen.clone(),
        fits: r
            .candidates
            .iter()
            .map(|c| FitToml {
                model: c.name.clone(),
                fit_percent: c.fit_percent,
            })
            .collect(),
        model: r.model.clone(),
        params_sd: r.params_sd.clone(),
        innovation_sd: r.innovation_sd,
        continuous_fit: tf.cloned(),
        dc_gain: r.dc_gain,
        continuous_zeros: roots(&r.continuous_zeros),
        continuous_poles: roots(&r.continuous_poles),
        continuous_gain: r.continuous_gain,
        rig,
    };
    Ok(plant_toml(&id)?)
}

/// Bode magnitude and phase of the H1 estimate and of the model, with the coherence
/// beneath. Bins where the input had no power (below 1e-3 of its peak density, e.g.
/// outside a chirp's band) are left blank: H1 there is noise over noise.
pub(super) fn bode_plot(
    path: &Path,
    record: &Path,
    found: &procedure::IdentifyReport,
    model_h: &dyn Fn(&[f64]) -> Result<Vec<Complex64>>,
) -> Result<()> {
    let spectra = &found.spectra;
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
    let fit = found.candidates.iter().find(|c| c.name == found.chosen);
    let title = format!(
        "{}: H1 estimate and {}{}",
        record.display(),
        found.chosen,
        fit.map_or(String::new(), |c| format!(", fit {:.1} %", c.fit_percent))
    );
    let mut p1 = Panel::new(title, "frequency (Hz)", "magnitude (dB re 1 um/V)")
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
