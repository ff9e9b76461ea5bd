//! `piezoctl hysteresis REC`: hysteresis and creep identified in front of a plant file's
//! linear dynamics (a Hammerstein chain, docs/hysteresis.md) from a recorded excitation
//! (triangles or decaying sines over the range, as `excite` writes them): play
//! thresholds spread over the voltage range, weights by non-negative least squares
//! (`sysid::hysteresis::identify`); the loop width in % of range, the fit in % and RMS
//! nm, a y-versus-u plot; `-o` writes the plant file with its `[hysteresis]` and
//! `[creep]` tables (a hysteresis file with `--quasi-static`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args};
use serde::Serialize;
use sysid::hysteresis::{HysteresisFit, HysteresisOptions, identify, orient};

use crate::args::channels::ChannelArgs;
use crate::plot::{self, Panel};
use crate::units;
use piezo_io::hysteresis_file::{FitTable, HysteresisFile, ModelOutput, write_hysteresis};
use piezo_io::plant_file::{
    PlantHysteresis, actuator_model, load_plant, plant_source, with_hysteresis,
};

/// Arguments of `piezoctl hysteresis`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::HYSTERESIS)]
#[command(group(ArgGroup::new("linear").args(["plant", "quasi_static"]).required(true)))]
pub struct HysteresisArgs {
    /// Record (.csv, .mcap, ...) of the excitation voltage and the position (um); its
    /// channels by --input-channel/--output-channel, else a `simulate -o` trace's
    /// `voltage_v` and `measured_um`, else as `identify` chooses.
    pub data: PathBuf,
    #[command(flatten)]
    pub channels: ChannelArgs,
    /// The linear dynamics the hysteresis drives: a plant file (as `identify -o` writes
    /// from a small-signal chirp, or any other), `thesis`, `thesis-bj` or
    /// `thesis-hysteresis`; its actuator
    /// is simulated at the record's rate (behind a zero-order hold when continuous). A
    /// record in the sensor's frame (as `simulate -o` writes) is recognised by its sign
    /// and the sensor gain applied.
    #[arg(long, value_name = "FILE")]
    pub plant: Option<PathBuf>,
    /// No linear dynamics: the record is quasi-static, position = H[v] directly (the
    /// model's output in the record's unit); `-o` then writes a hysteresis file.
    #[arg(long)]
    pub quasi_static: bool,
    /// Voltage range the thresholds span and the model is invertible over, `LOW,HIGH`
    /// with units (default: the plant file's operating range; the record's own range
    /// with --quasi-static).
    #[arg(long, value_name = "LOW,HIGH", allow_hyphen_values = true)]
    pub limits: Option<String>,
    /// Number of play operators, 1..=200.
    #[arg(long, default_value_t = 12)]
    pub plays: usize,
    /// Degree of the output polynomial for asymmetric loops, 0..=3 (0: the classical
    /// Prandtl-Ishlinskii model).
    #[arg(long, default_value_t = 0)]
    pub poly_degree: usize,
    /// Creep lag time constants with units, e.g. `50ms,500ms` (default: no creep).
    #[arg(long, value_delimiter = ',', value_parser = units::positive_time_s)]
    pub creep: Vec<f64>,
    /// Samples at the start left out of the fit (the model still runs through them).
    #[arg(long, default_value_t = 0)]
    pub skip: usize,
    /// Write the plant file with the identified [hysteresis] and [creep] tables (`.toml`;
    /// a hysteresis file with --quasi-static).
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Draw position against voltage, data and model: `.svg` or `.png`.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Print the result as JSON instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Serialize)]
struct Out {
    data: String,
    samples: usize,
    sample_rate_hz: f64,
    input: String,
    output: String,
    linear: String,
    notes: Vec<String>,
    range_v: [f64; 2],
    plays: usize,
    poly_degree: usize,
    creep_taus_s: Vec<f64>,
    loop_width_pct_of_range: f64,
    fit_pct: f64,
    rms_error_nm: f64,
    solver: String,
    output_file: Option<String>,
}

fn parse_limits(text: &str) -> Result<(f64, f64)> {
    let (a, b) = text.split_once(',').with_context(|| {
        format!("--limits '{text}': expected LOW,HIGH with units, e.g. -50V,500V")
    })?;
    let lo = units::voltage_v(a).map_err(|e| anyhow::anyhow!("--limits: {e}"))?;
    let hi = units::voltage_v(b).map_err(|e| anyhow::anyhow!("--limits: {e}"))?;
    if !(lo < hi) {
        bail!("--limits {text}: the lower limit {lo} V must be below the upper limit {hi} V");
    }
    Ok((lo, hi))
}

/// Run `piezoctl hysteresis`.
pub fn run(a: &HysteresisArgs) -> Result<()> {
    let inputs: Vec<&Path> = [Some(a.data.as_path()), a.plant.as_deref()]
        .into_iter()
        .flatten()
        .filter(|p| p.exists())
        .collect();
    if let Some(o) = &a.out {
        piezo_io::atomic::check_output(o, "-o", &["toml"], &inputs)?;
    }
    if let Some(p) = &a.plot {
        piezo_io::atomic::check_output(p, "--plot", &["svg", "png"], &inputs)?;
    }
    let limits = a.limits.as_deref().map(parse_limits).transpose()?;
    let plant = match &a.plant {
        Some(p) => {
            let src = plant_source(Some(p))?;
            Some((load_plant(&src)?, src))
        }
        None => None,
    };
    // A simulate trace's columns unless the channels are named; else identify's choice.
    let rec = if a.channels.input.is_none() && a.channels.output.is_none() {
        let trace = ChannelArgs {
            input: Some("voltage_v".into()),
            output: Some("measured_um".into()),
            ..a.channels.clone()
        };
        trace.read(&a.data).or_else(|_| a.channels.read(&a.data))?
    } else {
        a.channels.read(&a.data)?
    };
    let data = rec.data;
    let mut notes = rec.notes;
    if let Some(u) = data.output().unit.as_deref().filter(|u| *u != "um") {
        notes.push(format!(
            "the output's unit is {u}: the model's output and RMS error are taken as um"
        ));
    }
    let linear = match &plant {
        Some((spec, _)) => {
            let (m, note) = actuator_model(spec, data.ts_s(), data.sample_rate_hz())?;
            notes.extend(note);
            if (m.ts_s - data.ts_s()).abs() > 1e-9 * m.ts_s {
                bail!(
                    "{}: sample rate {} Hz differs from the actuator model's {} Hz ({})",
                    a.data.display(),
                    data.sample_rate_hz(),
                    1.0 / m.ts_s,
                    spec.source_name
                );
            }
            let (m, reversed) = orient(&m, &data, spec.sensor_gain);
            if reversed {
                notes.push(format!(
                    "the record's output moves against the actuator model's DC gain: it is in the sensor's frame, the actuator taken times the sensor gain {}",
                    spec.sensor_gain
                ));
            }
            Some(m)
        }
        None => None,
    };
    let range_v = limits.or(plant.as_ref().map(|(s, _)| s.operating_v));
    let opts = HysteresisOptions {
        plays: a.plays,
        poly_degree: a.poly_degree,
        creep_taus_s: a.creep.clone(),
        range_v,
        skip: a.skip,
    };
    let fit = identify(&data, linear.as_ref(), &opts)
        .with_context(|| format!("{}: hysteresis identification", a.data.display()))?;
    let linear_name = plant.as_ref().map_or_else(
        || "none (--quasi-static)".to_string(),
        |(s, _)| format!("{} ({})", s.name, s.source_name),
    );
    if let Some(o) = &a.out {
        write_output(a, o, &fit, plant.as_ref().map(|(_, s)| s), &inputs)?;
    }
    if let Some(p) = &a.plot {
        draw(p, &data, &fit)?;
    }
    let out = Out {
        data: a.data.display().to_string(),
        samples: data.len(),
        sample_rate_hz: data.sample_rate_hz(),
        input: data.input().name.clone(),
        output: data.output().name.clone(),
        linear: linear_name,
        notes,
        range_v: [fit.range_v.0, fit.range_v.1],
        plays: a.plays,
        poly_degree: a.poly_degree,
        creep_taus_s: a.creep.clone(),
        loop_width_pct_of_range: fit.loop_width_percent,
        fit_pct: fit.fit_percent,
        rms_error_nm: 1e3 * fit.rms_error,
        solver: fit.solver.clone(),
        output_file: a.out.as_ref().map(|p| p.display().to_string()),
    };
    if a.json {
        return crate::render::emit(&format!("{}\n", serde_json::to_string_pretty(&out)?));
    }
    print_text(&out);
    Ok(())
}

fn write_output(
    a: &HysteresisArgs,
    o: &Path,
    fit: &HysteresisFit,
    plant: Option<&piezo_io::source::Source>,
    inputs: &[&Path],
) -> Result<()> {
    let source = format!(
        "identified by piezoctl hysteresis from {} ({} plays{}{}): loop {:.2} % of range, fit {:.2} %",
        a.data.display(),
        a.plays,
        if a.poly_degree > 0 {
            format!(", output polynomial of degree {}", a.poly_degree)
        } else {
            String::new()
        },
        if a.creep.is_empty() {
            String::new()
        } else {
            format!(", {} creep lags", a.creep.len())
        },
        fit.loop_width_percent,
        fit.fit_percent
    );
    match plant {
        Some(src) => {
            let chain = PlantHysteresis::from_model(&fit.model, fit.range_v, &source);
            let text = with_hysteresis(src, &chain)?;
            piezo_io::atomic::write_atomic(o, inputs, |w| Ok(w.write_all(text.as_bytes())?))?;
        }
        None => {
            let mut file = HysteresisFile::new(
                &format!("hysteresis of {}", a.data.display()),
                &source,
                &fit.model,
                fit.range_v,
            );
            file.hysteresis.output = Some(ModelOutput::PositionUm);
            file.fit = Some(FitTable {
                loop_width_percent: fit.loop_width_percent,
                fit_percent: fit.fit_percent,
                rms_error: fit.rms_error,
                output_unit: "um".into(),
            });
            write_hysteresis(o, inputs, &file)?;
        }
    }
    Ok(())
}

fn draw(path: &Path, data: &sysid::IoData, fit: &HysteresisFit) -> Result<()> {
    let p = Panel::new(
        format!(
            "Hysteresis: loop {:.2} % of range, fit {:.2} %, RMS {:.1} nm",
            fit.loop_width_percent,
            fit.fit_percent,
            1e3 * fit.rms_error
        ),
        format!("{} (V)", data.input().name),
        format!("{} (um)", data.output().name),
    )
    .line("measured", data.u(), data.y(), 0)
    .dashed("model", data.u(), &fit.simulated, 1);
    plot::draw(path, &[p])
}

fn print_text(o: &Out) {
    println!(
        "piezoctl hysteresis: {} ({} samples at {} Hz, {} -> {})",
        o.data, o.samples, o.sample_rate_hz, o.input, o.output
    );
    println!("  linear part:  {}", o.linear);
    for n in &o.notes {
        println!("  note:         {n}");
    }
    println!(
        "  model:        {} plays over {} .. {} V{}{}",
        o.plays,
        o.range_v[0],
        o.range_v[1],
        if o.poly_degree > 0 {
            format!(", output polynomial of degree {}", o.poly_degree)
        } else {
            String::new()
        },
        if o.creep_taus_s.is_empty() {
            String::new()
        } else {
            format!(
                ", creep lags of {} s",
                o.creep_taus_s
                    .iter()
                    .map(|t| format!("{t}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    println!();
    println!(
        "  loop width                   {:.3} % of range",
        o.loop_width_pct_of_range
    );
    println!("  fit                          {:.3} %", o.fit_pct);
    println!("  RMS error                    {:.2} nm", o.rms_error_nm);
    println!("  weights (clarabel NNLS)      {}", o.solver);
    if let Some(f) = &o.output_file {
        println!("  written                      {f}");
    }
}
