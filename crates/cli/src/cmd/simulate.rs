//! `piezoctl simulate`: the sampled-data loop of thesis 5.1/5.3 (or the open loop) on a
//! plant file and a controller file, with a reference given with its unit.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args};
use control::reference::Reference;
use control::sampled::{self, Drive, LoopConfig, RunMetrics, Trace};
use serde_json::json;

use sysid::model::{PolyModel, Structure};
use sysid::validate::InitialState;

use crate::io::model_file::{self, BjActuator, ControllerSpec, PlantSpec};
use crate::io::record::Record;
use crate::io::{atomic, csv_in, csv_out, mcap_out};
use crate::plot::{self, Panel};
use crate::units;

/// Arguments of `piezoctl simulate`.
#[derive(Debug, Args)]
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

    /// Channel of an MCAP --input file (default: `/u`, else `/voltage`, else the only
    /// channel).
    #[arg(long, value_name = "TOPIC", requires = "input")]
    pub input_channel: Option<String>,

    /// Plant file (TOML, see data/plant/thesis.toml), or `thesis` (the default, Eq 5.3)
    /// or `thesis-bj` (actuator from the Box-Jenkins model Eq 3.12).
    #[arg(long, value_name = "FILE")]
    pub plant: Option<PathBuf>,

    /// Controller: `zn-pi` (default, thesis Eq 5.6), `ise-pi` (Eq 4.6), `pi-d`
    /// (Eqs 4.9-4.10) or a controller file (TOML, as written by `piezoctl tune`).
    #[arg(long, default_value = "zn-pi")]
    pub controller: String,

    /// Open loop: the reference scaled by the inverse DC gain of the plant drives it.
    #[arg(long, conflicts_with = "input")]
    pub open_loop: bool,

    /// Length of the run, with unit (default: 100 ms for a step, the natural length of
    /// other references).
    #[arg(long, value_parser = units::positive_time_s)]
    pub duration: Option<f64>,

    /// Controller (sampling) rate, with unit.
    #[arg(long, value_parser = units::positive_frequency_hz, default_value = "50kHz")]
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

    /// Quantise as the hardware does: the DAC (16 bit, 0.305 V at the actuator), the
    /// displacement decoder (8 nm steps) and the ADC (16 bit, 0.61 nm). Off by default,
    /// as in the thesis's model simulations (Table 5.3).
    #[arg(long)]
    pub quantization: bool,

    /// Add the plant file's low-frequency disturbance and sensor noise.
    #[arg(long)]
    pub noise: bool,

    /// Seed of the disturbance and noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,

    /// Settling band in percent.
    #[arg(long, default_value_t = 2.0)]
    pub settling_pct: f64,

    /// Write the time series: `.csv` (header with units) or `.mcap`.
    #[arg(short = 'o', long = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// In MCAP output, one message per sample (for Foxglove's plot panel) instead of blocks.
    #[arg(long)]
    pub mcap_per_sample: bool,

    /// Draw position and voltage against time: `.svg` or `.png`.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,

    /// Print the metrics as one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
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

struct Setup {
    plant: PlantSpec,
    controller: Option<ControllerSpec>,
    reference: Reference,
    reference_label: String,
    drive: Drive,
    duration_s: f64,
    cfg: LoopConfig,
    inputs: Vec<PathBuf>,
}

fn setup(args: &SimulateArgs) -> Result<Setup> {
    let ts_s = 1.0 / args.rate;
    let plant = model_file::load_plant(&model_file::plant_source(args.plant.as_deref())?)?;
    let mut inputs: Vec<PathBuf> = args.plant.iter().filter(|p| p.exists()).cloned().collect();
    let (reference, label) = if let Some(a) = args.staircase {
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
        let span = col.t_s[col.t_s.len() - 1] - col.t_s[0];
        let n = (span / ts_s).floor() as usize + 1;
        (
            Reference::Samples {
                values_um: csv_in::hold_resample(&col, ts_s, n),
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
    };
    let mut duration_s = args
        .duration
        .or(reference.natural_duration_s(ts_s))
        .unwrap_or(0.1);
    let (drive, controller) = if let Some(path) = &args.input {
        inputs.push(path.clone());
        let col = read_input_voltage(path, args.input_channel.as_deref())?;
        let span = col.t_s[col.t_s.len() - 1] - col.t_s[0];
        if args.duration.is_none() {
            duration_s = span + ts_s;
        }
        let n = (duration_s / ts_s).round() as usize;
        (
            Drive::OpenVoltage(csv_in::hold_resample(&col, ts_s, n)),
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
        let src = model_file::controller_source(&args.controller)?;
        if let Some(p) = &src.path {
            inputs.push(p.clone());
        }
        let c = model_file::load_controller(&src)?;
        (Drive::Closed(c.pid), Some(c))
    };
    let u_limits_v = if args.no_limits {
        None
    } else if let Some(text) = &args.limits {
        Some(parse_limits(text)?)
    } else {
        Some(plant.operating_v)
    };
    if let (Some((lo, hi)), Some((alo, ahi))) = (u_limits_v, plant.absolute_v) {
        if lo < alo || hi > ahi {
            bail!(
                "--limits [{lo}, {hi}] V exceed the absolute range [{alo}, {ahi}] V of {}",
                plant.source_name
            );
        }
    }
    let q = args.quantization;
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
            plant.noise.clone()
        } else {
            None
        },
        seed: args.seed,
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

/// The recorded voltage of `--input`: the `voltage_v` column of a CSV file, or a
/// channel of an MCAP record (`channel`, else `/u`, `/voltage` or the only one).
fn read_input_voltage(path: &Path, channel: Option<&str>) -> Result<csv_in::Column> {
    let is_mcap = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mcap"));
    if !is_mcap {
        if channel.is_some() {
            bail!(
                "--input-channel applies to MCAP input; {} is read as CSV (column voltage_v)",
                path.display()
            );
        }
        return csv_in::read_column(path, &["voltage_v"]);
    }
    // A named channel is the only one decoded.
    let rec = match channel {
        Some(name) => Record::read_only(path, None, None, Some(&[name]))?,
        None => Record::read(path, None, None)?,
    };
    let ch = match channel {
        Some(name) => rec.find(name, "--input-channel")?,
        None => match ["/u", "/voltage"].iter().find_map(|n| rec.find(n, "").ok()) {
            Some(c) => c,
            None if rec.channels.len() == 1 => &rec.channels[0],
            None => rec.find("/u", "--input-channel (default /u)")?,
        },
    };
    if let Some(u) = ch.unit.as_deref() {
        if u != "V" {
            bail!(
                "{}: channel {} is in {u}, expected a voltage in V",
                path.display(),
                ch.name
            );
        }
    }
    if ch.values.is_empty() {
        bail!("{}: channel {} has no samples", path.display(), ch.name);
    }
    let ts = 1.0 / ch.sample_rate_hz;
    Ok(csv_in::Column {
        t_s: (0..ch.values.len())
            .map(|k| ch.t0_s + k as f64 * ts)
            .collect(),
        values: ch.values.clone(),
    })
}

/// Whether `--input` drives the plant file's discrete Box-Jenkins actuator directly.
fn direct_bj(plant: &PlantSpec, args: &SimulateArgs) -> Option<BjActuator> {
    let bj = plant.actuator_bj.as_ref()?;
    let ts = 1.0 / args.rate;
    (args.input.is_some() && plant.amplifier.is_none() && (bj.ts_s - ts).abs() <= 1e-9 * ts)
        .then(|| bj.clone())
}

/// A run of the discrete Box-Jenkins model on a recorded input.
struct BjRun {
    u_v: Vec<f64>,
    y_um: Vec<f64>,
    noise_sd_um: f64,
    fit_zero_pct: Option<f64>,
    fit_estimate_pct: Option<f64>,
}

/// `y = B/F u + C/D e` on the recorded input (limits, then DAC, applied to u; decoder
/// and ADC to y), with the fit % (Eq 3.13) of the noise-free model on the result.
fn run_bj(bj: &BjActuator, plant: &PlantSpec, args: &SimulateArgs) -> Result<BjRun> {
    let path = args.input.as_deref().expect("direct_bj checked --input");
    if args.oversample != 1 {
        bail!("--oversample: the discrete Box-Jenkins actuator has no state between samples");
    }
    let ts = 1.0 / args.rate;
    let col = read_input_voltage(path, args.input_channel.as_deref())?;
    let n = match args.duration {
        Some(d) => (d / ts).round() as usize,
        None => ((col.t_s[col.t_s.len() - 1] - col.t_s[0]) / ts).round() as usize + 1,
    };
    if n < 2 {
        bail!("{}: the input is too short to simulate", path.display());
    }
    let limits = if args.no_limits {
        None
    } else if let Some(text) = &args.limits {
        Some(parse_limits(text)?)
    } else {
        Some(plant.operating_v)
    };
    let mut u = csv_in::hold_resample(&col, ts, n);
    for v in &mut u {
        if let Some((lo, hi)) = limits {
            *v = v.clamp(lo, hi);
        }
        if let (true, Some(q)) = (args.quantization, plant.dac) {
            *v = q.apply(*v);
        }
    }
    let nk = bj.b.iter().take_while(|x| **x == 0.0).count();
    if nk == bj.b.len() {
        bail!("{}: the actuator's B(q) is zero", plant.source_name);
    }
    let model = PolyModel::new(
        Structure::Bj,
        &[],
        &bj.b[nk..],
        &bj.c[1..],
        &bj.d[1..],
        &bj.f[1..],
        nk,
        bj.ts_s,
    );
    let sd = if args.noise {
        bj.noise_sd_um.with_context(|| {
            format!(
                "{}: --noise with a Box-Jenkins actuator needs `noise_sd_um` in [actuator]",
                plant.source_name
            )
        })?
    } else {
        0.0
    };
    let e = if sd > 0.0 {
        sysid::signals::white_noise(n, sd, args.seed)
    } else {
        vec![0.0; n]
    };
    let mut y = model.simulate_with_noise(&u, &e);
    if args.quantization {
        for v in &mut y {
            if let Some(q) = plant.decoder {
                *v = q.apply(*v);
            }
            if let Some(q) = plant.adc {
                *v = q.apply(*v);
            }
        }
    }
    let fit = |init| {
        sysid::validate::compare(&model, &u, &y, init)
            .ok()
            .map(|c| c.fit_percent)
    };
    Ok(BjRun {
        fit_zero_pct: fit(InitialState::Zero),
        fit_estimate_pct: fit(InitialState::Estimate),
        u_v: u,
        y_um: y,
        noise_sd_um: sd,
    })
}

fn run_direct(args: &SimulateArgs, plant: &PlantSpec, bj: &BjActuator) -> Result<()> {
    let r = run_bj(bj, plant, args)?;
    let input = args.input.as_deref().expect("direct_bj checked --input");
    let mut inputs = vec![input];
    if let Some(p) = args.plant.as_deref().filter(|p| p.exists()) {
        inputs.push(p);
    }
    let n = r.u_v.len();
    let ts = 1.0 / args.rate;
    if let Some(o) = &args.output {
        let ext = ext_of(o, &["csv", "mcap"], "-o")?;
        atomic::write_atomic(o, &inputs, |w| {
            if ext == "csv" {
                let t: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
                csv_out::write(
                    w,
                    &[
                        ("time_s", &t),
                        ("voltage_v", &r.u_v),
                        ("output_um", &r.y_um),
                    ],
                )
            } else {
                let signals = [
                    mcap_out::Signal {
                        topic: "/u",
                        unit: "V",
                        quantity: "actuator voltage (input)",
                        values: &r.u_v,
                    },
                    mcap_out::Signal {
                        topic: "/y",
                        unit: "um",
                        quantity: "recorded displacement (Box-Jenkins output)",
                        values: &r.y_um,
                    },
                ];
                let layout = if args.mcap_per_sample {
                    mcap_out::Layout::PerSample
                } else {
                    mcap_out::Layout::Block(1000)
                };
                mcap_out::write(w, &signals, args.rate, layout)
            }
        })?;
    }
    if let Some(p) = &args.plot {
        ext_of(p, &["svg", "png"], "--plot")?;
        let t_ms: Vec<f64> = (0..n).map(|k| k as f64 * ts * 1e3).collect();
        let (t, cols) = decimate(&t_ms, &[&r.y_um, &r.u_v], 6000);
        let panels = [
            Panel::new(
                format!("{} on {}", plant.name, input.display()),
                "time (ms)",
                "output (um)",
            )
            .line("y", &t, &cols[0], 2),
            Panel::new("Input voltage", "time (ms)", "voltage (V)").line("u", &t, &cols[1], 3),
        ];
        plot::draw(p, &panels)?;
    }
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    if args.json {
        let v = json!({
            "mode": "discrete box-jenkins",
            "plant": plant.name,
            "plant_source": plant.source_name,
            "input": input.display().to_string(),
            "samples": n,
            "rate_hz": args.rate,
            "duration_s": n as f64 * ts,
            "noise": args.noise,
            "noise_sd_um": r.noise_sd_um,
            "seed": args.seed,
            "quantization": args.quantization,
            "u_rms_v": rms(&r.u_v),
            "y_rms_um": rms(&r.y_um),
            "true_fit_zero_pct": r.fit_zero_pct,
            "true_fit_estimate_pct": r.fit_estimate_pct,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "piezoctl simulate: {} driving the discrete Box-Jenkins actuator, {n} samples at {} kHz ({:.4} s)",
            input.display(),
            args.rate / 1e3,
            n as f64 * ts
        );
        println!("  plant:  {} ({})", plant.name, plant.source_name);
        println!(
            "  noise:  {}",
            if args.noise {
                format!(
                    "C/D e, innovation sd {} um (seed {})",
                    r.noise_sd_um, args.seed
                )
            } else {
                "off".into()
            }
        );
        println!("  rms:    u {:.4} V, y {:.4} um", rms(&r.u_v), rms(&r.y_um));
        let f = |x: Option<f64>| x.map_or("undefined".into(), |v| format!("{v:.2} %"));
        println!(
            "  true model's fit (Eq 3.13) on this output: {} (zero initial state), {} (estimated)",
            f(r.fit_zero_pct),
            f(r.fit_estimate_pct)
        );
    }
    Ok(())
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
    }
    if let Some(p) = &args.plot {
        ext_of(p, &["svg", "png"], "--plot")?;
    }
    if args.input.is_some() {
        let plant = model_file::load_plant(&model_file::plant_source(args.plant.as_deref())?)?;
        if let Some(bj) = direct_bj(&plant, args) {
            return run_direct(args, &plant, &bj);
        }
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
        write_trace(
            o,
            &inputs,
            trace,
            args.rate * args.oversample as f64,
            args.mcap_per_sample,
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
    Ok(())
}

fn ext_of(p: &Path, allowed: &[&str], flag: &str) -> Result<String> {
    let e = p
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default();
    if !allowed.contains(&e.as_str()) {
        bail!(
            "{flag} {}: unknown extension '{e}', expected one of .{}",
            p.display(),
            allowed.join(", .")
        );
    }
    Ok(e)
}

fn write_trace(
    path: &Path,
    inputs: &[&Path],
    tr: &Trace,
    rate_hz: f64,
    per_sample: bool,
) -> Result<()> {
    let ext = ext_of(path, &["csv", "mcap"], "-o")?;
    atomic::write_atomic(path, inputs, |w| {
        if ext == "csv" {
            csv_out::write(
                w,
                &[
                    ("time_s", &tr.t_s),
                    ("reference_um", &tr.reference_um),
                    ("position_um", &tr.position_um),
                    ("measured_um", &tr.measured_um),
                    ("voltage_v", &tr.voltage_v),
                    ("command_v", &tr.command_v),
                    ("error_um", &tr.error_um),
                ],
            )
        } else {
            let signals = [
                mcap_out::Signal {
                    topic: "/reference",
                    unit: "um",
                    quantity: "reference position (sensor frame)",
                    values: &tr.reference_um,
                },
                mcap_out::Signal {
                    topic: "/position",
                    unit: "um",
                    quantity: "true position (sensor frame)",
                    values: &tr.position_um,
                },
                mcap_out::Signal {
                    topic: "/measured",
                    unit: "um",
                    quantity: "measured position after noise, decoder and ADC",
                    values: &tr.measured_um,
                },
                mcap_out::Signal {
                    topic: "/voltage",
                    unit: "V",
                    quantity: "actuator voltage after saturation and DAC",
                    values: &tr.voltage_v,
                },
                mcap_out::Signal {
                    topic: "/command",
                    unit: "V",
                    quantity: "controller output before saturation",
                    values: &tr.command_v,
                },
                mcap_out::Signal {
                    topic: "/error",
                    unit: "um",
                    quantity: "reference minus true position",
                    values: &tr.error_um,
                },
            ];
            let layout = if per_sample {
                mcap_out::Layout::PerSample
            } else {
                mcap_out::Layout::Block(1000)
            };
            mcap_out::write(w, &signals, rate_hz, layout)
        }
    })
}

/// Min/max decimation to at most about `max_points` points (keeps peaks visible).
fn decimate(t: &[f64], ys: &[&[f64]], max_points: usize) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = t.len();
    if n <= max_points {
        return (t.to_vec(), ys.iter().map(|y| y.to_vec()).collect());
    }
    let bucket = n.div_ceil(max_points / 2);
    let mut tt = Vec::new();
    let mut out: Vec<Vec<f64>> = vec![Vec::new(); ys.len()];
    let mut start = 0;
    while start < n {
        let end = (start + bucket).min(n);
        tt.push(t[start]);
        tt.push(t[end - 1]);
        for (o, y) in out.iter_mut().zip(ys) {
            let seg = &y[start..end];
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            let (mut klo, mut khi) = (0, 0);
            for (k, v) in seg.iter().enumerate() {
                if *v < lo {
                    lo = *v;
                    klo = k;
                }
                if *v > hi {
                    hi = *v;
                    khi = k;
                }
            }
            if klo <= khi {
                o.push(lo);
                o.push(hi);
            } else {
                o.push(hi);
                o.push(lo);
            }
        }
        start = end;
    }
    (tt, out)
}

fn draw(path: &Path, tr: &Trace, s: &Setup) -> Result<()> {
    let t_ms: Vec<f64> = tr.t_s.iter().map(|t| t * 1e3).collect();
    let (t, cols) = decimate(
        &t_ms,
        &[
            &tr.reference_um,
            &tr.position_um,
            &tr.measured_um,
            &tr.voltage_v,
        ],
        6000,
    );
    let ctrl = s
        .controller
        .as_ref()
        .map_or("open loop".to_string(), |c| c.name.clone());
    let title = match s.cfg.u_limits_v {
        Some((lo, hi)) => format!("Actuator voltage (limits {lo} .. {hi} V)"),
        None => "Actuator voltage (no limits)".to_string(),
    };
    let mut volts = Panel::new(title, "time (ms)", "voltage (V)").line("voltage", &t, &cols[3], 3);
    if let Some((lo, hi)) = s.cfg.u_limits_v {
        // Draw a limit only when the voltage comes near it, so small voltages stay legible.
        let vmin = cols[3].iter().copied().fold(f64::INFINITY, f64::min);
        let vmax = cols[3].iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = 0.25 * (vmax - vmin).max(1.0);
        for l in [lo, hi] {
            if l >= vmin - pad && l <= vmax + pad {
                volts.hlines.push((l, format!("limit {l} V")));
            }
        }
    }
    let panels = [
        Panel::new(
            format!("{}: {}", s.reference_label, ctrl),
            "time (ms)",
            "position (um)",
        )
        .dashed("reference", &t, &cols[0], 5)
        .line("measured", &t, &cols[2], 2)
        .line("true position", &t, &cols[1], 0),
        volts,
    ];
    plot::draw(path, &panels)
}

fn ms(v: Option<f64>) -> String {
    v.map_or("not reached".into(), |x| format!("{:.3} ms", x * 1e3))
}

fn describe_loop(s: &Setup, args: &SimulateArgs) -> String {
    let mut parts = vec![format!("{} kHz sampled, ZOH plant", args.rate / 1e3)];
    match s.cfg.u_limits_v {
        Some((lo, hi)) => parts.push(format!("limits {lo}..{hi} V")),
        None => parts.push("no voltage limits".into()),
    }
    if let Some(q) = s.cfg.dac {
        parts.push(format!("DAC step {:.3} V", q.lsb));
    }
    if let Some(q) = s.cfg.decoder {
        parts.push(format!("decoder step {:.1} nm", q.lsb * 1e3));
    }
    if let Some(q) = s.cfg.adc {
        parts.push(format!("ADC step {:.2} nm", q.lsb * 1e3));
    }
    if !args.quantization {
        parts.push("ideal converters".into());
    }
    parts.push(if args.noise {
        format!("noise on (seed {})", args.seed)
    } else {
        "noise off".into()
    });
    parts.join(", ")
}

fn print_report(s: &Setup, m: &RunMetrics, args: &SimulateArgs) {
    let ctrl = s.controller.as_ref().map_or("open loop".to_string(), |c| {
        format!("{} ({})", c.name, c.source_name)
    });
    println!(
        "piezoctl simulate: {} for {:.1} ms",
        s.reference_label,
        s.duration_s * 1e3
    );
    println!("  plant:      {} ({})", s.plant.name, s.plant.source_name);
    println!("  controller: {ctrl}");
    println!("  loop:       {}", describe_loop(s, args));
    println!();
    let row = |k: &str, v: String| println!("  {k:<28} {v}");
    if let Some(i) = &m.step {
        row("rise time (10-90 %)", ms(i.rise_time_s));
        row("rise time (0-90 %)", ms(i.rise_time_0_s));
        row(
            &format!("settling time ({} %)", i.settling_pct),
            ms(i.settling_time_s),
        );
        row("overshoot", format!("{:.3} %", i.overshoot_pct));
        row("undershoot", format!("{:.3} %", i.undershoot_pct));
        row(
            "peak",
            format!("{:.4} um at {:.3} ms", i.peak, i.peak_time_s * 1e3),
        );
    }
    row(
        "steady-state error",
        format!("{:.4} um", m.steady_state_error_um),
    );
    row(
        "voltage range",
        format!("{:.2} .. {:.2} V", m.u_min_v, m.u_max_v),
    );
    row(
        "time in saturation",
        format!("{:.2} %", 100.0 * m.saturation_fraction),
    );
    row("IAE", format!("{:.4e} um s", m.iae_um_s));
    row("ISE", format!("{:.4e} um^2 s", m.ise_um2_s));
    row(
        "max |error| (after 10 %)",
        format!("{:.4} um", m.max_abs_error_um),
    );
}

fn json_report(s: &Setup, m: &RunMetrics, args: &SimulateArgs) -> serde_json::Value {
    let st = m.step.as_ref();
    json!({
        "reference": s.reference_label,
        "plant": s.plant.name,
        "plant_source": s.plant.source_name,
        "controller": s.controller.as_ref().map(|c| c.name.clone()),
        "controller_source": s.controller.as_ref().map(|c| c.source_name.clone()),
        "open_loop": s.controller.is_none(),
        "rate_hz": args.rate,
        "duration_s": s.duration_s,
        "limits_v": s.cfg.u_limits_v.map(|(a, b)| [a, b]),
        "quantization": args.quantization,
        "noise": args.noise,
        "seed": args.seed,
        "rise_time_s": st.and_then(|i| i.rise_time_s),
        "rise_time_0_90_s": st.and_then(|i| i.rise_time_0_s),
        "settling_time_s": st.and_then(|i| i.settling_time_s),
        "settling_pct": st.map(|i| i.settling_pct),
        "overshoot_pct": st.map(|i| i.overshoot_pct),
        "undershoot_pct": st.map(|i| i.undershoot_pct),
        "peak_um": st.map(|i| i.peak),
        "peak_time_s": st.map(|i| i.peak_time_s),
        "steady_state_error_um": m.steady_state_error_um,
        "u_max_v": m.u_max_v,
        "u_min_v": m.u_min_v,
        "saturation_fraction": m.saturation_fraction,
        "iae_um_s": m.iae_um_s,
        "ise_um2_s": m.ise_um2_s,
        "max_abs_error_um": m.max_abs_error_um,
    })
}
