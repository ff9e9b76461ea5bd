//! `piezoctl noise REC --fit` / `-o plant.toml`: the noise model as spectra, estimated
//! from a record (a sensor on the stage at rest, or a sine-driven record whose reference
//! band is left out): the Welch PSD of the record (sysid), the model fitted to it
//! ([`control::budget::fit_psd`]), the fit quality, and the `[noise]` table written into
//! a plant file ([`piezo_io::plant_file::noise`]).

use std::path::Path;

use anyhow::{Result, bail};
use control::budget::{FitOptions, SpectrumFit, fit_psd};
use plant::Timebase;
use sysid::IoData;
use sysid::spectra::{WelchOptions, welch};

use super::NoiseArgs;
use crate::render::emit;
use piezo_io::atomic::write_atomic;
use piezo_io::plant_file::{self, load_plant, noise as noise_file};
use piezo_io::record::Channel;
use piezo_io::source::Source;

/// Micrometres per unit of the channel.
fn um_per_unit(ch: &Channel, file: &Path) -> Result<f64> {
    Ok(match ch.unit.as_deref().map(str::trim) {
        None | Some("") | Some("um") | Some("µm") | Some("μm") => 1.0,
        Some("nm") => 1e-3,
        Some("mm") => 1e3,
        Some("m") => 1e6,
        Some(u) => bail!(
            "{}: channel {} is in {u}: the noise model needs a displacement in um, nm, mm or m",
            file.display(),
            ch.name
        ),
    })
}

/// Fit the model to one record's channel; `(fit, record RMS outside the left-out band
/// (um), segments)`.
pub(super) fn fit(a: &NoiseArgs, file: &Path, ch: &Channel) -> Result<(SpectrumFit, f64, usize)> {
    let scale = um_per_unit(ch, file)?;
    let fs = ch.sample_rate_hz;
    let nperseg = (fs / a.resolution).ceil() as usize;
    let n = ch.values.len();
    if n < 2 * nperseg {
        bail!(
            "{}: {} samples ({:.3} s) are too short for a {} Hz resolution with two segments (needs {:.3} s): give a coarser --resolution",
            file.display(),
            n,
            n as f64 / fs,
            a.resolution,
            2.0 * nperseg as f64 / fs
        );
    }
    let y: Vec<f64> = ch.values.iter().map(|v| v * scale).collect();
    let data = IoData::new(y.clone(), y.clone(), Timebase::discrete(1.0 / fs)?)?;
    let opts = WelchOptions {
        nperseg,
        ..WelchOptions::default()
    };
    let s = welch(&data, &opts)?;
    let exclude = vec![(a.freq - a.band, a.freq + a.band)];
    let fopts = FitOptions {
        bands_hz: a.floor_band.0.iter().copied().collect(),
        exclude_hz: exclude.clone(),
        corner: !a.no_corner,
    };
    let r = fit_psd(&s.frf.f_hz, &s.pyy, s.df_hz, &fopts)?;
    // The record's variance less what the left-out bins hold (the reference sine).
    let mean = y.iter().sum::<f64>() / n as f64;
    let var = y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
    let left_out: f64 = s
        .frf
        .f_hz
        .iter()
        .zip(&s.pyy)
        .filter(|(f, _)| exclude.iter().any(|(lo, hi)| **f >= *lo && **f <= *hi))
        .map(|(_, p)| p)
        .sum::<f64>()
        * s.df_hz;
    Ok((r, (var - left_out).max(0.0).sqrt(), s.segments))
}

/// Report the fit and write the table.
pub(super) fn run(a: &NoiseArgs) -> Result<()> {
    let [file] = a.files.as_slice() else {
        bail!("--fit and -o take one record, found {}", a.files.len());
    };
    let rec = piezo_io::record::Record::read(file, None, a.sample_rate)?;
    let ch = super::channel(a, file, &rec)?;
    let (r, record_rms, segments) = fit(a, file, ch)?;
    let sp = &r.spectrum;
    let source = format!(
        "piezoctl noise {} (channel {}): Welch {} segments at {} Hz resolution, fitted: residual {:.2} dB RMS over {} bins; model RMS {:.4} nm vs the record's {:.4} nm",
        file.display(),
        ch.name,
        segments,
        a.resolution,
        r.residual_db,
        r.bins,
        r.model_rms_um * 1e3,
        record_rms * 1e3
    );
    let mut written = None;
    if let Some(out) = &a.out {
        let mut table = noise_file::noise_table(sp, &source);
        let base = if out.exists() {
            Source::read(out)?
        } else {
            plant_file::plant_source(a.plant.as_deref())?
        };
        if table.amplifier_v_per_rthz.is_none() {
            // A position record does not separate the amplifier's noise: the level the
            // base file gives is kept, not dropped with the table it was in.
            table.amplifier_v_per_rthz = load_plant(&base)?.amplifier_v_per_rthz;
        }
        let text = noise_file::replace_noise_table(&base.text, &table)?;
        // The result must load as a plant file before it is written.
        load_plant(&Source::embedded(&out.display().to_string(), &text))?;
        write_atomic(out, &[file.as_path()], |w| {
            w.write_all(text.as_bytes())?;
            Ok(())
        })?;
        written = Some(out.display().to_string());
    }
    if a.json {
        let v = serde_json::json!({
            "file": file.display().to_string(),
            "channel": ch.name,
            "segments": segments,
            "resolution_hz": a.resolution,
            "white_um_per_rthz": sp.white_um_per_rthz,
            "corner_hz": sp.corner_hz,
            "lowest_hz": sp.lowest(),
            "bands": sp.bands.iter().map(|b| serde_json::json!({
                "lo_hz": b.lo_hz, "hi_hz": b.hi_hz, "rms_nm": b.rms_um * 1e3,
            })).collect::<Vec<_>>(),
            "residual_db": r.residual_db,
            "bins": r.bins,
            "psd_rms_nm": r.psd_rms_um * 1e3,
            "model_rms_nm": r.model_rms_um * 1e3,
            "record_rms_nm": record_rms * 1e3,
            "written": written,
        });
        return emit(&format!("{}\n", serde_json::to_string_pretty(&v)?));
    }
    let mut s = format!(
        "piezoctl noise: noise model of {} ({}), Welch {} segments, {} Hz resolution\n",
        file.display(),
        ch.name,
        segments,
        a.resolution
    );
    s += &format!(
        "  sensor noise: white {:.4} pm/rtHz",
        sp.white_um_per_rthz * 1e6
    );
    s += &match sp.corner_hz {
        Some(fc) => format!(", 1/f corner {fc:.4} Hz (flat below {:.4} Hz)\n", fc / 10.0),
        None => ", no 1/f corner\n".into(),
    };
    for b in &sp.bands {
        s += &format!(
            "  disturbance band {}-{} Hz: {:.4} nm RMS\n",
            b.lo_hz,
            b.hi_hz,
            b.rms_um * 1e3
        );
    }
    s += &format!(
        "  fit: {:.2} dB RMS log residual over {} bins; the model integrates to {:.4} nm RMS, the record holds {:.4} nm ({:+.2} %; {:.0}-{:.0} Hz left out)\n",
        r.residual_db,
        r.bins,
        r.model_rms_um * 1e3,
        record_rms * 1e3,
        100.0 * (r.model_rms_um / record_rms - 1.0),
        a.freq - a.band,
        a.freq + a.band
    );
    if let Some(w) = &written {
        s += &format!("  [noise] table written to {w}\n");
    }
    emit(&s)
}
