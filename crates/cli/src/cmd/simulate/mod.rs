//! `piezoctl simulate`: the sampled-data loop of thesis 5.1/5.3 (or the open loop) on a
//! plant file and a controller file, with a reference given with its unit.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args};
use control::reference::{Reference, reference_in_range};
use control::sampled::{self, Drive, LoopConfig, RunMetrics, Trace};
use serde_json::json;

use sysid::model::{PolyModel, Structure};
use sysid::validate::InitialState;

use crate::plot::{self, Panel};
use crate::units;
use piezo_io::controller_file::{self, AnyController};
use piezo_io::plant_file::{self, BjActuator, PlantSpec};
use piezo_io::{atomic, csv_in, csv_out, mcap_out};

mod compensation;
mod direct;
mod feedforward;
mod output;

use direct::{direct_bj, read_input_voltage, run_direct};
use output::{
    Column, decimate, draw, ext_of, json_report, print_report, trace_columns, write_columns,
};

/// Arguments of `piezoctl simulate`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::SIMULATE)]
#[command(group(ArgGroup::new("reference").args(["step", "staircase", "triangle", "sine", "doublet", "reference_file", "input"])))]
pub struct SimulateArgs {
    /// Step reference with its unit, e.g. `1um`, `250nm` (the default is a 1 um step).
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true)]
    pub step: Option<f64>,

    /// Staircase reference: the height of one step with its unit (thesis Fig 5.14:
    /// `0.25um`, four steps up and back).
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true)]
    pub staircase: Option<f64>,

    /// Number of staircase steps up.
    #[arg(long, default_value_t = 4, requires = "staircase")]
    pub steps: usize,

    /// Time each staircase level is held, with unit.
    #[arg(long, value_parser = units::positive_time_s, default_value = "100ms")]
    pub dwell: f64,

    /// Staircase goes up only, without coming back down.
    #[arg(long, requires = "staircase")]
    pub no_return: bool,

    /// Triangle scan between 0 and this peak, with unit (thesis Fig 1.4 b).
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true)]
    pub triangle: Option<f64>,

    /// Period of the triangle scan, with unit.
    #[arg(long, value_parser = units::positive_time_s, default_value = "100ms")]
    pub period: f64,

    /// Sine reference amplitude with unit (see --freq and --offset).
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true)]
    pub sine: Option<f64>,

    /// Sine frequency, with unit.
    #[arg(long, value_parser = units::positive_frequency_hz, default_value = "10Hz")]
    pub freq: f64,

    /// Offset added to the sine, with unit.
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true, default_value = "0um")]
    pub offset: f64,

    /// Doublet reference amplitude with unit (+a then -a, each for --width).
    #[arg(long, value_parser = units::length_um, allow_hyphen_values = true)]
    pub doublet: Option<f64>,

    /// Width of each half of the doublet, with unit.
    #[arg(long, value_parser = units::positive_time_s, default_value = "20ms")]
    pub width: f64,

    /// Reference read from a CSV file with columns `time_s` and `reference_um`,
    /// held between samples.
    #[arg(long = "reference", value_name = "FILE")]
    pub reference_file: Option<PathBuf>,

    /// Drive the plant open loop with a recorded voltage: a CSV file with columns
    /// `time_s` and `voltage_v`, or an MCAP record (channel --input-channel), held
    /// between samples. With a plant file whose actuator is discrete Box-Jenkins
    /// (form = "bj") at the controller period and which has no [amplifier], the samples
    /// drive the BJ model itself, `y = B/F u + C/D e` (e of sd `noise_sd_um` with
    /// --noise), and the output has the input /u (V) and the recorded output /y (um).
    #[arg(long, value_name = "FILE")]
    pub input: Option<PathBuf>,

    /// Channel of the --input record (MCAP topic or CSV column), chosen as `identify`
    /// chooses its input: default `/u`, `u`, `voltage_v`, `/voltage` or `voltage`, else
    /// the only channel, else the first of two.
    #[arg(long, value_name = "CHANNEL", requires = "input")]
    pub input_channel: Option<String>,

    /// JSON field path of the sample value in per-sample MCAP --input messages
    /// (default `value`).
    #[arg(long, requires = "input")]
    pub field: Option<String>,

    /// Sample rate of the --input record, with unit (e.g. `50kHz`): needed for a CSV
    /// file without a time column; for any other it must agree with the file's rate.
    #[arg(long, value_parser = units::positive_frequency_hz, requires = "input")]
    pub sample_rate: Option<f64>,

    /// Plant file (TOML, see data/plant/thesis.toml), or `thesis` (the default, Eq 5.3)
    /// or `thesis-bj` (actuator from the Box-Jenkins model Eq 3.12).
    #[arg(long, value_name = "FILE")]
    pub plant: Option<PathBuf>,

    /// Controller: `zn-pi` (default, thesis Eq 5.6), `ise-pi` (Eq 4.6), `pi-d`
    /// (Eqs 4.9-4.10) or a controller file (TOML, as written by `piezoctl tune`).
    #[arg(long, default_value = "zn-pi")]
    pub controller: String,

    /// Add a feedforward voltage to the command before the limits: a file written by
    /// `scan --feedforward-out` (its rate must be --rate; a periodic one is repeated).
    /// Without another reference, the file's own reference is run.
    #[arg(long, value_name = "FILE", conflicts_with = "input")]
    pub feedforward: Option<PathBuf>,

    /// Open loop: the reference scaled by the inverse DC gain of the plant drives it.
    #[arg(long, conflicts_with = "input")]
    pub open_loop: bool,

    /// Length of the run, with unit (default: 100 ms for a step, the natural length of
    /// other references).
    #[arg(long, value_parser = units::positive_time_s)]
    pub duration: Option<f64>,

    /// Controller (sampling) rate, with unit (thesis 2.6.2: 50kHz on dSPACE); a period
    /// (`20us`) is taken as its rate.
    #[arg(long, value_parser = units::loop_rate_hz, default_value = "50kHz")]
    pub rate: f64,

    /// Output trace samples per controller period (finer trace of the continuous plant).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub oversample: u32,

    /// Voltage limits `LOW,HIGH` with units (default: the plant file's operating range,
    /// thesis -50V,500V).
    #[arg(long, value_name = "LOW,HIGH", allow_hyphen_values = true)]
    pub limits: Option<String>,

    /// No voltage saturation at all.
    #[arg(long, conflicts_with = "limits")]
    pub no_limits: bool,

    /// Quantise as the plant file's converters do (the thesis rig's: DAC 16 bit, 0.305 V
    /// at the actuator; displacement decoder 8 nm; ADC 16 bit, 0.61 nm), with the
    /// voltage limits taken as the DAC levels inside them. Off by default in every
    /// command (`simulate`, `analyze`, `tune`), as in the thesis's model simulations
    /// (Table 5.3); a plant file without converters has none to model.
    #[arg(long)]
    pub quantization: bool,

    /// Add the plant file's low-frequency disturbance, sensor noise and amplifier noise.
    #[arg(long)]
    pub noise: bool,

    /// Seed of the disturbance and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Settling band in percent.
    #[arg(long, default_value_t = 2.0)]
    pub settling_pct: f64,

    /// Write the time series: `.csv` (header with units) or `.mcap`.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,

    #[command(flatten)]
    pub mcap: crate::args::mcap::McapOutArgs,

    /// Draw position and voltage against time: `.svg` or `.png`.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,

    /// Print the metrics as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,

    /// Run the loop without and with the inverse of a hysteresis model (and of the linear
    /// part) as feedforward and compare; FILE: a hysteresis or plant file (default: --plant's).
    #[arg(long, value_name = "FILE", num_args = 0..=1)]
    pub compensate_hysteresis: Option<Option<PathBuf>>,
    /// With --compensate-hysteresis: the linear part's inverse, `zpetc` (previewed) or `dc-gain`.
    #[arg(long, value_parser = ["zpetc", "dc-gain"], default_value = "zpetc", requires = "compensate_hysteresis")]
    pub linear_inverse: String,
}

/// The voltage limits: none (`--no-limits`), `--limits`, or the plant file's operating
/// range.
fn u_limits(args: &SimulateArgs, plant: &PlantSpec) -> Result<Option<(f64, f64)>> {
    Ok(if args.no_limits {
        None
    } else if let Some(text) = &args.limits {
        Some(parse_limits(text)?)
    } else {
        Some(plant.operating_v)
    })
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

/// A number as a person reads it: plain when moderate, else in exponent form.
fn human(v: f64) -> String {
    if v == 0.0 || (1e-4..1e7).contains(&v.abs()) {
        format!("{}", (v * 1e9).round() / 1e9)
    } else {
        format!("{v:.4e}")
    }
}

/// A length flag's value checked where it is read: finite, within the loop's range.
fn length_flag(flag: &str, v: f64) -> Result<f64> {
    if !control::reference::reference_in_range(v) {
        bail!(
            "{flag} {}um: a reference must be finite and at most {} um (1 m) in magnitude",
            human(v),
            control::reference::MAX_REFERENCE_UM
        );
    }
    Ok(v)
}

/// The number of controller periods `span_s` covers, checked against the limit of held
/// samples before anything is allocated; `what` names the file or flag it comes from.
pub(super) fn held_samples(span_s: f64, ts_s: f64, what: &str) -> Result<usize> {
    let max = control::reference::MAX_HELD_SAMPLES;
    let n = (span_s / ts_s).round() + 1.0;
    if !(n <= max as f64) {
        bail!(
            "{what}: {} s at the controller period {} us is {} samples, more than the limit \
             of {max} ({} s at this rate): shorten it (--duration) or lower --rate",
            human(span_s),
            human(ts_s * 1e6),
            human(n),
            human(max as f64 * ts_s)
        );
    }
    Ok(n as usize)
}

struct Setup {
    plant: PlantSpec,
    controller: Option<AnyController>,
    reference: Reference,
    reference_label: String,
    drive: Drive,
    duration_s: f64,
    cfg: LoopConfig,
    inputs: Vec<PathBuf>,
}

/// The reference the flags ask for, with its label; a `--reference` file is added to
/// `inputs`. Every length is checked where it is read.
fn reference_of(
    args: &SimulateArgs,
    ts_s: f64,
    inputs: &mut Vec<PathBuf>,
) -> Result<(Reference, String)> {
    for (flag, v) in [
        ("--step", args.step),
        ("--staircase", args.staircase),
        ("--triangle", args.triangle),
        ("--sine", args.sine),
        ("--offset", Some(args.offset)),
        ("--doublet", args.doublet),
    ] {
        if let Some(v) = v {
            length_flag(flag, v)?;
        }
    }
    if let Some(a) = args.staircase {
        let top = a * args.steps as f64;
        if !reference_in_range(top) {
            bail!(
                "--staircase {}um x --steps {}: the top level {}um is beyond the {} um (1 m) a \
                 reference may reach",
                human(a),
                args.steps,
                human(top),
                control::reference::MAX_REFERENCE_UM
            );
        }
    }
    Ok(if let Some(a) = args.staircase {
        (
            Reference::Staircase {
                step_um: a,
                steps: args.steps,
                dwell_s: args.dwell,
                back: !args.no_return,
            },
            format!("staircase of {} x {} um", args.steps, a),
        )
    } else if let Some(a) = args.triangle {
        (
            Reference::Triangle {
                amplitude_um: a,
                period_s: args.period,
            },
            format!("triangle scan 0..{a} um, period {} ms", args.period * 1e3),
        )
    } else if let Some(a) = args.sine {
        (
            Reference::Sine {
                amplitude_um: a,
                freq_hz: args.freq,
                offset_um: args.offset,
            },
            format!("sine {a} um at {} Hz", args.freq),
        )
    } else if let Some(a) = args.doublet {
        (
            Reference::Doublet {
                amplitude_um: a,
                t0_s: 0.0,
                width_s: args.width,
            },
            format!("doublet {a} um, {} ms each", args.width * 1e3),
        )
    } else if let Some(path) = &args.reference_file {
        inputs.push(path.clone());
        let col = csv_in::read_column(path, &["reference_um"])?;
        if let Some(k) = col.values.iter().position(|v| !reference_in_range(*v)) {
            bail!(
                "{}: reference_um in data row {} is {} um: a reference must be finite and at \
                 most {} um (1 m) in magnitude",
                path.display(),
                k + 1,
                human(col.values[k]),
                control::reference::MAX_REFERENCE_UM
            );
        }
        let n = csv_in::held_samples(path, &col, ts_s)?;
        (
            Reference::Samples {
                values_um: csv_in::hold_resample(&col, ts_s, n)?,
            },
            format!("reference from {}", path.display()),
        )
    } else if args.input.is_some() {
        (
            Reference::Step {
                amplitude_um: 0.0,
                t0_s: 0.0,
            },
            "recorded input voltage".to_string(),
        )
    } else {
        let a = args.step.unwrap_or(1.0);
        if a == 0.0 {
            bail!("--step 0um: a step needs a nonzero amplitude");
        }
        (
            Reference::Step {
                amplitude_um: a,
                t0_s: 0.0,
            },
            format!("{a} um step"),
        )
    })
}

fn setup(args: &SimulateArgs) -> Result<Setup> {
    let ts_s = 1.0 / args.rate;
    let plant = plant_file::load_plant(&plant_file::plant_source(args.plant.as_deref())?)?;
    let mut inputs: Vec<PathBuf> = args.plant.iter().filter(|p| p.exists()).cloned().collect();
    let (mut reference, mut label) = reference_of(args, ts_s, &mut inputs)?;
    let ff = feedforward::of(args, &mut reference, &mut label, &mut inputs)?;
    let mut duration_s = args
        .duration
        .or(reference.natural_duration_s(ts_s))
        .unwrap_or(0.1);
    let (drive, controller) = if let Some(path) = &args.input {
        inputs.push(path.clone());
        let col = read_input_voltage(args, path)?;
        let span = col.t_s[col.t_s.len() - 1] - col.t_s[0];
        if args.duration.is_none() {
            duration_s = span + ts_s;
        }
        csv_in::held_samples(path, &col, ts_s)?;
        let what = match args.duration {
            Some(_) => "--duration".to_string(),
            None => format!("--input {}: its time span", path.display()),
        };
        let n = held_samples(duration_s - ts_s, ts_s, &what)?;
        (
            Drive::OpenVoltage(csv_in::hold_resample(&col, ts_s, n)?),
            None,
        )
    } else if args.open_loop {
        if !plant.loop_plant.is_stable() {
            bail!(
                "{}: the plant is unstable: open-loop simulation needs a stable plant",
                plant.source_name
            );
        }
        (Drive::OpenFeedforward, None)
    } else {
        let src = controller_file::controller_source(&args.controller)?;
        if let Some(p) = &src.path {
            inputs.push(p.clone());
        }
        let c = controller_file::load_any_controller(&src)?;
        c.check_rate(ts_s, "--rate")?;
        for w in &c.unstable_sections {
            eprintln!("note: {}: {w}", c.source_name);
        }
        (c.drive(), Some(c))
    };
    let u_limits_v = u_limits(args, &plant)?;
    if let (Some((lo, hi)), Some((alo, ahi))) = (u_limits_v, plant.absolute_v) {
        if lo < alo || hi > ahi {
            bail!(
                "--limits [{lo}, {hi}] V exceed the absolute range [{alo}, {ahi}] V of {}",
                plant.source_name
            );
        }
    }
    let q = args.quantization;
    if q && !has_converters(&plant) {
        eprintln!("warning: {}", no_converters(&plant));
    }
    let cfg = LoopConfig {
        plant: plant.loop_ss.clone(),
        sensor_gain: plant.sensor_gain,
        ts_s,
        oversample: args.oversample as usize,
        u_limits_v,
        dac: if q { plant.dac } else { None },
        decoder: if q { plant.decoder } else { None },
        adc: if q { plant.adc } else { None },
        disturbance: if args.noise { plant.disturbance } else { None },
        noise: if args.noise {
            plant.sensor_noise(ts_s)?
        } else {
            None
        },
        amplifier_v_per_rthz: if args.noise {
            plant.amplifier_v_per_rthz
        } else {
            None
        },
        seed: args.seed,
        feedforward_v: match ff {
            Some(f) => Some(f.over(held_samples(duration_s, ts_s, "--duration")?)),
            None => None,
        },
        // The plant file's [hysteresis]/[creep] chain, its lags discretised at the rate.
        hysteresis: plant
            .hysteresis
            .as_ref()
            .map(|h| h.at_period(ts_s))
            .transpose()
            .with_context(|| format!("{}: [creep] at --rate", plant.source_name))?,
        repetitive: None,
    };
    Ok(Setup {
        plant,
        controller,
        reference,
        reference_label: label,
        drive,
        duration_s,
        cfg,
        inputs,
    })
}

/// Whether the plant file declares any converter to quantise with.
pub(super) fn has_converters(plant: &PlantSpec) -> bool {
    plant.dac.is_some() || plant.decoder.is_some() || plant.adc.is_some()
}

/// What `--quantization` does on a plant file without converters.
pub(super) fn no_converters(plant: &PlantSpec) -> String {
    format!(
        "--quantization: {} declares no converters ([dac], [adc], [sensor] resolution_um): \
         nothing is quantised",
        plant.source_name
    )
}

/// Run `piezoctl simulate`.
pub fn run(args: &SimulateArgs) -> Result<()> {
    if !(args.settling_pct > 0.0 && args.settling_pct < 100.0) {
        bail!(
            "--settling-pct {}: expected a percentage in (0, 100)",
            args.settling_pct
        );
    }
    // Check output extensions before the work.
    if let Some(o) = &args.output {
        ext_of(o, &["csv", "mcap"], "-o")?;
        piezo_io::atomic::check_output(o, "-o", &["csv", "mcap"], &[])?;
    }
    if let Some(p) = &args.plot {
        ext_of(p, &["svg", "png"], "--plot")?;
        piezo_io::atomic::check_output(p, "--plot", &["svg", "png"], &[])?;
    }
    if args.input.is_some() {
        let plant = plant_file::load_plant(&plant_file::plant_source(args.plant.as_deref())?)?;
        if let Some(bj) = direct_bj(&plant, args) {
            return run_direct(args, &plant, &bj);
        }
    }
    if let Some(model) = &args.compensate_hysteresis {
        return compensation::run_compensated(args, model.as_deref());
    }
    let s = setup(args)?;
    let opts = control::StepInfoOptions {
        settling_pct: args.settling_pct,
        ..Default::default()
    };
    let keep = args.output.is_some() || args.plot.is_some();
    let (trace, metrics) = if keep {
        let (t, m) = sampled::simulate_with(&s.cfg, &s.drive, &s.reference, s.duration_s, &opts)?;
        (Some(t), m)
    } else {
        (
            None,
            sampled::simulate_metrics(&s.cfg, &s.drive, &s.reference, s.duration_s, &opts)?,
        )
    };
    let inputs: Vec<&Path> = s.inputs.iter().map(|p| p.as_path()).collect();
    if let (Some(o), Some(trace)) = (&args.output, &trace) {
        write_columns(
            o,
            &inputs,
            &trace.t_s,
            &trace_columns(trace),
            args.rate * args.oversample as f64,
            &args.mcap,
        )?;
    }
    if let (Some(p), Some(trace)) = (&args.plot, &trace) {
        draw(p, trace, &s)?;
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json_report(&s, &metrics, args))?
        );
    } else {
        print_report(&s, &metrics, args);
    }
    // After the report and the outputs: an unstable sampled loop or a diverged run exits 3.
    let closed = match &s.drive {
        Drive::Closed(pid) => Some({
            if !s.plant.loop_plant.is_stable() {
                eprintln!(
                    "warning: the plant {} is unstable in open loop: only feedback can hold it",
                    s.plant.source_name
                );
            }
            sampled::margins::SampledLoop::new(
                &s.cfg.plant,
                s.cfg.sensor_gain,
                pid,
                control::Cut::Error,
                s.cfg.ts_s,
            )?
            .closed_loop()?
        }),
        Drive::General(g) => Some(sampled::general::closed_loop(
            &s.cfg.plant,
            s.cfg.sensor_gain,
            g,
            s.cfg.ts_s,
        )?),
        _ => None,
    };
    match sampled::margins::instability(closed.as_ref(), Some(&metrics.status)) {
        Some(why) => Err(crate::outcome::Failed::new(why).into()),
        None => Ok(()),
    }
}
