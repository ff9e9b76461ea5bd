//! `piezoctl noise FILE..`: thesis 2.7 on sine-driven records: amplitude spectrum,
//! reference peak, largest noise component and its frequency, SNAR mean and worst case
//! (noise mean + 2 sd over all records), and the smallest displacement with SNAR >= 10.
//! With `--fit` or `-o`: the noise model as spectra from one record ([`fit`]).

mod fit;

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use sysid::noise::{Snar, Stats, analyze_sine_record};
use sysid::spectra::Window;

use crate::units;
use piezo_io::record::{Channel, Record};

/// Arguments of `piezoctl noise`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::NOISE)]
pub struct NoiseArgs {
    /// Sine-driven records (.mcap or .csv).
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// Output (displacement) channel. Without it: the only channel of a file, or the
    /// second of two (the output, as `identify` takes it, said on stdout); a file with
    /// more channels needs it.
    #[arg(long = "output-channel", alias = "output", value_name = "CHANNEL")]
    pub output: Option<String>,
    /// Reference frequency with unit (default 210Hz, the thesis's).
    #[arg(long, default_value = "210Hz", value_parser = units::positive_frequency_hz)]
    pub freq: f64,
    /// Half-width of the band around the reference that is not noise (default 2Hz).
    #[arg(long, default_value = "2Hz", value_parser = units::positive_frequency_hz)]
    pub band: f64,
    /// Sample rate with unit: needed for CSV files without `time_s`; otherwise it must
    /// agree with the rate the file gives.
    #[arg(long, value_parser = units::positive_frequency_hz)]
    pub sample_rate: Option<f64>,
    /// Target SNAR for the smallest displacement (default 10).
    #[arg(long, default_value_t = 10.0)]
    pub target: f64,
    /// Print the result as JSON instead of text (amplitudes in the channel's `unit`).
    #[arg(long)]
    pub json: bool,
    /// Fit the noise model as spectra to the record (one record: white level, 1/f
    /// corner, the --floor-band's RMS; the --freq +- --band range left out) and report
    /// it and its fit quality, instead of the SNAR analysis.
    #[arg(long)]
    pub fit: bool,
    /// Write the fitted model as the `[noise]` table (spectrum form) into this plant
    /// file: an existing one has its [noise] table (and, with a band, its
    /// [disturbance]) replaced, the rest kept; a new one is --plant with the table.
    /// Implies --fit.
    #[arg(short = 'o', long = "out", value_name = "PLANT.toml")]
    pub out: Option<PathBuf>,
    /// The plant file a new -o file is made from (default: the embedded thesis plant).
    #[arg(long, value_name = "PLANT")]
    pub plant: Option<PathBuf>,
    /// Frequency resolution of the fit's Welch estimate with unit (default 0.05Hz: the
    /// record must be at least two segments of 1/resolution long).
    #[arg(long, default_value = "0.05Hz", value_parser = units::positive_frequency_hz)]
    pub resolution: f64,
    /// The disturbance band whose RMS the fit estimates, `LO..HI` with units, or `none`
    /// (default the thesis's floor, 2.7: 0.1Hz..0.5Hz).
    #[arg(long, default_value = "0.1Hz..0.5Hz", value_parser = floor_band)]
    pub floor_band: FloorBand,
    /// Fit the sensor noise as white alone (no 1/f corner).
    #[arg(long)]
    pub no_corner: bool,
}

/// A disturbance band (Hz), or none.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FloorBand(pub Option<(f64, f64)>);

/// `LO..HI` with units, or `none`.
fn floor_band(s: &str) -> Result<FloorBand, String> {
    if s.trim() == "none" {
        return Ok(FloorBand(None));
    }
    let (lo, hi) = s
        .split_once("..")
        .ok_or_else(|| format!("expected LO..HI (e.g. 0.1Hz..0.5Hz) or none, found {s:?}"))?;
    let (lo, hi) = (
        units::positive_frequency_hz(lo)?,
        units::positive_frequency_hz(hi)?,
    );
    if hi <= lo {
        return Err(format!(
            "the band's upper edge {hi} Hz is not above its lower {lo} Hz"
        ));
    }
    Ok(FloorBand(Some((lo, hi))))
}

/// The displacement channel of `rec`: `--output-channel`, the only one, or the second
/// of two (said on stdout, or stderr under --json).
fn channel<'a>(a: &NoiseArgs, f: &std::path::Path, rec: &'a Record) -> Result<&'a Channel> {
    Ok(match &a.output {
        Some(name) => rec.find(name, "--output-channel")?,
        None if rec.channels.len() == 1 => &rec.channels[0],
        None if rec.channels.len() == 2 => {
            // On stderr under --json, where stdout is the JSON alone (which names it too).
            let note = format!(
                "{}: took {} as the displacement channel (the second of two, the output as \
                 identify takes it; override with --output-channel)",
                f.display(),
                rec.channels[1].name
            );
            if a.json {
                eprintln!("{note}");
            } else {
                println!("{note}");
            }
            &rec.channels[1]
        }
        None => {
            let names: Vec<&str> = rec.channels.iter().map(|c| c.name.as_str()).collect();
            let more = names.len().saturating_sub(8);
            bail!(
                "{}: name the displacement channel with --output-channel; the file has {} \
                 channels: {}{}",
                f.display(),
                names.len(),
                names[..names.len().min(8)].join(", "),
                if more > 0 {
                    format!(" and {more} more")
                } else {
                    String::new()
                }
            );
        }
    })
}

/// Run `piezoctl noise`.
pub fn run(a: &NoiseArgs) -> Result<()> {
    if a.fit || a.out.is_some() {
        return fit::run(a);
    }
    let mut refs = Vec::new();
    let mut noises = Vec::new();
    let mut unit = String::new();
    let mut found: Vec<serde_json::Value> = Vec::new();
    for f in &a.files {
        let rec = Record::read(f, None, a.sample_rate)?;
        let ch = channel(a, f, &rec)?;
        let r = analyze_sine_record(&ch.values, ch.sample_rate_hz, a.freq, a.band, Window::Hann)
            .map_err(|e| anyhow::anyhow!("{}: channel {}: {e}", f.display(), ch.name))?;
        unit = ch.unit.clone().unwrap_or_default();
        found.push(serde_json::json!({
            "file": f.display().to_string(),
            "channel": ch.name,
            "unit": unit,
            "reference_amplitude": r.reference.amplitude,
            "reference_f_hz": r.reference.f_hz,
            "noise_amplitude": r.noise.amplitude,
            "noise_f_hz": r.noise.f_hz,
            "resolution_hz": r.df_hz,
        }));
        if !a.json {
            println!(
                "{} ({}): reference {:.4} {unit} at {:.3} Hz; largest noise {:.4} {unit} at {:.3} Hz (resolution {:.3} Hz)",
                f.display(),
                ch.name,
                r.reference.amplitude,
                r.reference.f_hz,
                r.noise.amplitude,
                r.noise.f_hz,
                r.df_hz
            );
        }
        refs.push(r.reference.amplitude);
        noises.push(r.noise.amplitude);
    }
    let snar = Snar::new(Stats::of(&noises));
    if a.json {
        for (v, r) in found.iter_mut().zip(&refs) {
            v["snar_mean_case"] = snar.mean_case(*r).into();
            v["snar_worst_case"] = snar.worst_case(*r).into();
        }
        let v = serde_json::json!({
            "records": found,
            "unit": unit,
            "noise_mean": snar.noise.mean,
            "noise_sd": snar.noise.sd,
            "worst_noise": snar.worst_noise,
            "target_snar": a.target,
            "min_displacement": snar.min_displacement(a.target),
        });
        return crate::render::emit(&format!("{}\n", serde_json::to_string_pretty(&v)?));
    }
    println!(
        "noise over {} records: mean {:.4} {unit}, sd {:.4} {unit}; worst case (mean + 2 sd) {:.4} {unit}",
        noises.len(),
        snar.noise.mean,
        snar.noise.sd,
        snar.worst_noise
    );
    for (f, r) in a.files.iter().zip(&refs) {
        println!(
            "  {}: SNAR mean case {:.2}, worst case {:.2}",
            f.display(),
            snar.mean_case(*r),
            snar.worst_case(*r)
        );
    }
    println!(
        "smallest displacement with worst-case SNAR >= {}: {:.4} {unit}",
        a.target,
        snar.min_displacement(a.target)
    );
    Ok(())
}
