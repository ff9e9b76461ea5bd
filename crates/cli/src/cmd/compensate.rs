//! `piezoctl compensate --reference FILE -o voltage.csv`: the voltage that drives a
//! desired position through the inverse of the linear plant (its ZPETC, or its DC gain
//! alone) and a hysteresis model's exact inverse
//! (`control::compensation::feedforward`), as the `time_s,voltage_v` CSV that
//! `simulate --input` (and a rig's DAC) takes. A model of the position
//! (`hysteresis --quasi-static`) is divided by the plant's DC gain first.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use control::Reference;
use control::compensation::{Compensator, LinearInverse, feedforward};
use control::sampled::LoopConfig;
use serde::Serialize;

use crate::units;
use piezo_io::hysteresis_file::{ModelOutput, load_model};
use piezo_io::plant_file::{load_plant, plant_source};
use piezo_io::source::Source;
use piezo_io::{atomic, csv_in, csv_out};

/// Arguments of `piezoctl compensate`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::COMPENSATE)]
pub struct CompensateArgs {
    /// Desired position: a CSV file with columns `time_s` and `reference_um` (sensor
    /// frame, as `simulate --reference` reads), held between samples.
    #[arg(long = "reference", value_name = "FILE")]
    pub reference: PathBuf,
    /// Plant file whose linear part's DC gain maps position to effective voltage, and
    /// whose [hysteresis]/[creep] is inverted unless --hysteresis names another model.
    #[arg(long, value_name = "FILE")]
    pub plant: PathBuf,
    /// The hysteresis model to invert: a hysteresis file or a plant file with
    /// [hysteresis] (default: the --plant file's own).
    #[arg(long, value_name = "FILE")]
    pub hysteresis: Option<PathBuf>,
    /// How the linear part is inverted: `zpetc` (Tomizuka's zero-phase error tracking
    /// inverse of the sampled plant, previewing the reference a few samples) or
    /// `dc-gain` (the reference divided by the plant's DC gain, one sample ahead).
    #[arg(long, value_parser = ["zpetc", "dc-gain"], default_value = "zpetc")]
    pub linear_inverse: String,
    /// Output sample rate with unit (the creep lags are discretised at it).
    #[arg(long, value_parser = units::loop_rate_hz, default_value = "50kHz")]
    pub rate: f64,
    /// The voltage CSV (`time_s,voltage_v`).
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    pub output: PathBuf,
    /// Print the summary as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct Out {
    reference: String,
    model: String,
    samples: usize,
    sample_rate_hz: f64,
    dc_gain_um_per_v: f64,
    linear_inverse: &'static str,
    preview_samples: usize,
    model_output: &'static str,
    range_v: [f64; 2],
    voltage_min_v: f64,
    voltage_max_v: f64,
    saturated_samples: usize,
    output_file: String,
}

/// Run `piezoctl compensate`.
pub fn run(a: &CompensateArgs) -> Result<()> {
    let ts_s = 1.0 / a.rate;
    let mut inputs: Vec<&Path> = vec![a.reference.as_path()];
    inputs.extend(
        [Some(a.plant.as_path()), a.hysteresis.as_deref()]
            .into_iter()
            .flatten()
            .filter(|p| p.exists()),
    );
    atomic::check_output(&a.output, "-o", &["csv"], &inputs)?;
    let plant_src = plant_source(Some(&a.plant))?;
    let plant = load_plant(&plant_src)?;
    let model_src = match &a.hysteresis {
        Some(p) => Source::read(p)?,
        None => plant_src,
    };
    let loaded = load_model(&model_src, ts_s)?;
    let range_v = loaded.range_v;
    let (lo, hi) = (
        range_v.0.max(plant.operating_v.0),
        range_v.1.min(plant.operating_v.1),
    );
    if !(hi > lo) {
        bail!(
            "{}: the model's range {} .. {} V and the plant's operating range {} .. {} V do not overlap",
            model_src.name,
            range_v.0,
            range_v.1,
            plant.operating_v.0,
            plant.operating_v.1
        );
    }
    let col = csv_in::read_column(&a.reference, &["reference_um"])?;
    if let Some(k) = col
        .values
        .iter()
        .position(|v| !control::reference::reference_in_range(*v))
    {
        bail!(
            "{}: reference_um in data row {} is {} um: a reference must be finite and at most {} um (1 m) in magnitude",
            a.reference.display(),
            k + 1,
            col.values[k],
            control::reference::MAX_REFERENCE_UM
        );
    }
    let n = csv_in::held_samples(&a.reference, &col, ts_s)?;
    let reference = Reference::Samples {
        values_um: csv_in::hold_resample(&col, ts_s, n)?,
    };
    let cfg = LoopConfig::ideal(
        plant.loop_ss.clone(),
        plant.sensor_gain,
        ts_s,
        Some((lo, hi)),
    );
    let dc = plant.loop_ss.dcgain().unwrap_or(f64::NAN) * plant.sensor_gain;
    let comp = Compensator {
        linear: linear_inverse(&a.linear_inverse),
        ..Compensator::new(loaded.effective_v(dc, &model_src.name)?, range_v)
    };
    let ff = feedforward(&cfg, &comp, (lo, hi), &reference, n)
        .with_context(|| format!("{}: the inverse", model_src.name))?;
    let t: Vec<f64> = (0..n).map(|k| col.t_s[0] + k as f64 * ts_s).collect();
    atomic::write_atomic(&a.output, &inputs, |w| {
        Ok(csv_out::write(
            w,
            &[("time_s", &t), ("voltage_v", &ff.voltage_v)],
        )?)
    })?;
    let (vmin, vmax) = ff
        .voltage_v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let out = Out {
        reference: a.reference.display().to_string(),
        model: model_src.name.clone(),
        samples: n,
        sample_rate_hz: a.rate,
        dc_gain_um_per_v: ff.dc_gain_um_per_v,
        linear_inverse: ff.linear.label(),
        preview_samples: ff.preview_samples,
        model_output: match loaded.output {
            ModelOutput::PositionUm => "position_um (divided by the DC gain)",
            _ => "effective_v",
        },
        range_v: [lo, hi],
        voltage_min_v: vmin,
        voltage_max_v: vmax,
        saturated_samples: ff.saturated,
        output_file: a.output.display().to_string(),
    };
    if a.json {
        crate::render::emit(&format!("{}\n", serde_json::to_string_pretty(&out)?))?;
    } else {
        println!(
            "piezoctl compensate: {} through the inverse of {} ({} samples at {} Hz)",
            out.reference, out.model, n, a.rate
        );
        println!(
            "  DC gain of the linear part   {:.6} um/V",
            out.dc_gain_um_per_v
        );
        println!(
            "  linear inverse               {} ({} samples of preview)",
            out.linear_inverse, out.preview_samples
        );
        println!("  model output                 {}", out.model_output);
        println!("  voltage                      {vmin:.3} .. {vmax:.3} V (limits {lo} .. {hi} V)");
        println!("  out of reach                 {} samples", ff.saturated);
        println!("  written                      {}", out.output_file);
    }
    if ff.saturated > 0 {
        return Err(crate::outcome::Failed::new(format!(
            "{} of {n} reference samples are out of reach within {lo} .. {hi} V: the voltage is held at the limit there",
            ff.saturated
        ))
        .into());
    }
    Ok(())
}

/// `--linear-inverse` (clap has checked the value).
fn linear_inverse(name: &str) -> LinearInverse {
    match name {
        "dc-gain" => LinearInverse::DcGain,
        _ => LinearInverse::Zpetc,
    }
}
