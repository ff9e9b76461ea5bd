//! `piezoctl scan`: a periodic scan on the sampled loop, with feedback alone, with the
//! model-inverse feedforward and with iterative learning (control::scan).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{ArgGroup, Args};
use control::Reference;
use control::scan::{self, IlcOptions, InverseMethod, InverseOptions, LearningSource, LoopModel};
use control::scan::{ScanPlan, Trial};
use piezo_io::{controller_file, csv_in, frf_file, plant_file};

use crate::units;

mod output;
mod repetitive;

/// Arguments of `piezoctl scan`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::SCAN)]
#[command(group(ArgGroup::new("profile").args(["triangle", "sine", "raster", "reference_file"])))]
pub struct ScanArgs {
    /// Triangle scan from 0 to this peak, with unit (the default: 1um).
    #[arg(long, value_parser = units::length_um)]
    pub triangle: Option<f64>,
    /// Sine scan of this amplitude about 0, with unit.
    #[arg(long, value_parser = units::length_um)]
    pub sine: Option<f64>,
    /// Raster frame: each line a triangle (trace and retrace) of this amplitude, with
    /// unit (see --lines, --step-over, --slow-axis).
    #[arg(long, value_parser = units::length_um)]
    pub raster: Option<f64>,
    /// One period of a user profile: a CSV file with columns `time_s` and
    /// `reference_um`, held between samples, repeated.
    #[arg(long = "reference", value_name = "FILE")]
    pub reference_file: Option<PathBuf>,
    /// Scan frequency with unit: of the triangle or the sine, of a raster's lines.
    #[arg(long, value_parser = units::positive_frequency_hz, default_value = "100Hz")]
    pub freq: f64,
    /// Fraction of each half period spent turning around, in percent (0% a sharp
    /// triangle), with a raised-cosine velocity.
    #[arg(long, value_parser = percent, default_value = "10%")]
    pub rounding: f64,
    /// Lines of a raster frame.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub lines: u32,
    /// Step between raster lines (the slow axis), with unit.
    #[arg(long, value_parser = units::length_um, default_value = "0.1um")]
    pub step_over: f64,
    /// Run the raster's slow axis (its steps) instead of its fast axis.
    #[arg(long, requires = "raster")]
    pub slow_axis: bool,
    /// Plant file (TOML), `thesis` (default) or `thesis-bj`.
    #[arg(long, value_name = "FILE")]
    pub plant: Option<PathBuf>,
    /// Feedback controller: `zn-pi` (default), `ise-pi`, `pi-d` or a controller file.
    #[arg(long, default_value = "zn-pi")]
    pub controller: String,
    /// Controller rate, with unit.
    #[arg(long, value_parser = units::loop_rate_hz, default_value = "50kHz")]
    pub rate: f64,
    /// The plant file's converters (DAC, decoder, ADC), limits at the DAC's levels.
    #[arg(long)]
    pub quantization: bool,
    /// The plant file's floor disturbance and sensor noise (new noise each period run).
    #[arg(long)]
    pub noise: bool,
    /// Seed of the disturbance and noise (iteration k runs with seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run the loop on the plant with its gain off by this much, in percent (e.g.
    /// `-20%`), the feedforward still designed on the file's plant: a robustness check.
    #[arg(long, value_parser = signed_percent, allow_hyphen_values = true, default_value = "0%")]
    pub plant_gain_error: f64,
    /// Add the model-inverse feedforward (ZPETC); with --ilc, learning starts from it.
    #[arg(long)]
    pub inverse: bool,
    /// The inverse: `zpetc` (Tomizuka's zero-phase error tracking) or `exact` (periodic
    /// stable inversion).
    #[arg(long, value_parser = ["zpetc", "exact"], default_value = "zpetc")]
    pub inverse_method: String,
    /// Iterations of learning control (0: none).
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=10000))]
    pub ilc: u32,
    /// Learn with L from a measured FRF of H P (CSV `f_hz,re,im[,coherence]`, as
    /// `identify --frf-out` writes) instead of the model.
    #[arg(long, value_name = "FILE")]
    pub frf: Option<PathBuf>,
    /// Learning gain alpha of L = alpha / T.
    #[arg(long, default_value_t = 0.5)]
    pub learning_gain: f64,
    /// Cut-off of the zero-phase low-pass Q, with unit.
    #[arg(long, value_parser = units::positive_frequency_hz, default_value = "1kHz")]
    pub q_cutoff: f64,
    /// Order of Q.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=8))]
    pub q_order: u32,
    /// Plant gain uncertainty of the convergence check, in percent (+- this).
    #[arg(long, value_parser = percent, default_value = "20%")]
    pub gain_band: f64,
    /// Plant phase uncertainty of the convergence check, in degrees (`20deg`).
    #[arg(long, value_parser = degrees, default_value = "20deg")]
    pub phase_band: f64,
    /// Repetitive control: a delay line of one period in the loop (plug-in form,
    /// `u = C (e + RC e)`, `RC = kr z^(m-N) Q / (1 - Q z^-N)`), run from rest for
    /// --rc-periods periods after its stability check (the band of --gain-band and
    /// --phase-band, Q one half at --q-cutoff); with --inverse, on top of it.
    #[arg(long)]
    pub repetitive: bool,
    /// Learning gain kr of the repetitive controller, in (0, 2].
    #[arg(long, default_value_t = 1.0)]
    pub rc_gain: f64,
    /// Phase lead m of the repetitive controller: `auto` (the lead that minimises the
    /// check's nominal worst value) or a whole number of controller samples.
    #[arg(long, default_value = "auto")]
    pub rc_lead: String,
    /// Periods run under the repetitive controller (its result: the last --periods).
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=10000))]
    pub rc_periods: u32,
    /// Learn even when the convergence check fails (the exit code then follows the run).
    #[arg(long)]
    pub force: bool,
    /// Time run before the measured periods (rounded up to whole periods), with unit.
    #[arg(long, value_parser = units::time_s, default_value = "100ms")]
    pub warmup: f64,
    /// Periods measured in each run (the learning averages their error).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=10000))]
    pub periods: u32,
    /// The central part of each line that the metrics count, in percent.
    #[arg(long, value_parser = percent, default_value = "80%")]
    pub central: f64,
    /// Per-iteration traces (reference, position, error, feedforward, voltage): `.mcap`.
    #[arg(short = 'o', long = "out", value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// The learnt (or inverse) feedforward, one period: CSV that `simulate
    /// --feedforward` replays.
    #[arg(long, value_name = "FILE")]
    pub feedforward_out: Option<PathBuf>,
    /// Error per iteration and the last period's tracking: `.svg` or `.png`.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
}

fn percent(s: &str) -> Result<f64, String> {
    let v = signed_percent(s)?;
    if v < 0.0 {
        return Err(format!("'{s}': expected a percentage of at least 0%"));
    }
    Ok(v)
}

fn signed_percent(s: &str) -> Result<f64, String> {
    let num = s
        .trim()
        .strip_suffix('%')
        .ok_or_else(|| format!("'{s}': expected a percentage with its sign, e.g. 10%"))?;
    let v: f64 = num
        .trim()
        .parse()
        .map_err(|_| format!("'{s}': '{num}' is not a number"))?;
    if !v.is_finite() || v.abs() > 1000.0 {
        return Err(format!("'{s}': expected a percentage within +-1000%"));
    }
    Ok(v / 100.0)
}

fn degrees(s: &str) -> Result<f64, String> {
    let num = s
        .trim()
        .strip_suffix("deg")
        .ok_or_else(|| format!("'{s}': expected an angle in degrees, e.g. 20deg"))?;
    num.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("'{s}': '{num}' is not a number"))
}

/// What a scan ran, for the report.
pub(super) struct Scan {
    plant_name: String,
    controller_name: String,
    profile: String,
    plan: ScanPlan,
    model: LoopModel,
    limits_v: Option<(f64, f64)>,
    feedback: Trial,
    inverse: Option<InverseRun>,
    design: Option<scan::IlcDesign>,
    learning: Option<scan::Learning>,
    repetitive: Option<repetitive::RcRun>,
    inputs: Vec<PathBuf>,
}

pub(super) struct InverseRun {
    method: InverseMethod,
    zpetc: Option<scan::Zpetc>,
    feedforward_v: Vec<f64>,
    trial: Trial,
    /// Fraction of the period's samples beyond the limits (alone, before the feedback).
    beyond_limits: f64,
}

/// The reference the flags ask for, with its label.
fn profile(args: &ScanArgs, ts_s: f64, inputs: &mut Vec<PathBuf>) -> Result<(Reference, String)> {
    let period_s = 1.0 / args.freq;
    if args.rounding >= 1.0 {
        bail!("--rounding {}%: must be below 100%", args.rounding * 100.0);
    }
    let r = args.rounding;
    Ok(if let Some(a) = args.sine {
        let r = Reference::Sine {
            amplitude_um: a,
            freq_hz: args.freq,
            offset_um: 0.0,
        };
        (r, format!("sine {a} um at {} Hz", args.freq))
    } else if let Some(a) = args.raster {
        let lines = args.lines as usize;
        let label = if args.slow_axis {
            format!(
                "raster slow axis, {lines} lines, step {} um",
                args.step_over
            )
        } else {
            format!("raster fast axis, {lines} lines of 0..{a} um")
        };
        let r = Reference::Raster {
            line_um: a,
            line_period_s: period_s,
            lines,
            step_um: args.step_over,
            rounding: r,
            slow: args.slow_axis,
        };
        (r, format!("{label} at {} Hz", args.freq))
    } else if let Some(path) = &args.reference_file {
        inputs.push(path.clone());
        let col = csv_in::read_column(path, &["reference_um"])?;
        if let Some(k) = col
            .values
            .iter()
            .position(|v| !control::reference::reference_in_range(*v))
        {
            bail!(
                "{}: reference_um in data row {} is {} um: expected a finite value of at most 1e6 um",
                path.display(),
                k + 1,
                col.values[k]
            );
        }
        let n = csv_in::held_samples(path, &col, ts_s)?;
        let v = csv_in::hold_resample(&col, ts_s, n)?;
        let label = format!(
            "profile from {} ({:.4} ms period)",
            path.display(),
            v.len() as f64 * ts_s * 1e3
        );
        (Reference::Periodic { values_um: v }, label)
    } else {
        let a = args.triangle.unwrap_or(1.0);
        let r = Reference::ScanTriangle {
            amplitude_um: a,
            period_s,
            rounding: r,
        };
        let label = format!(
            "triangle 0..{a} um at {} Hz, {} % turn-around",
            args.freq,
            args.rounding * 100.0
        );
        (r, label)
    })
}

fn options(args: &ScanArgs) -> IlcOptions {
    IlcOptions {
        learning_gain: args.learning_gain,
        q_cutoff_hz: args.q_cutoff,
        q_order: args.q_order,
        gain_band: args.gain_band,
        phase_band_deg: args.phase_band,
    }
}

/// The loop the scan runs on (the plant off by --plant-gain-error), refused when the
/// nominal sampled loop is unstable.
fn loop_config(
    args: &ScanArgs,
    plant: &plant_file::PlantSpec,
    c: &controller_file::ControllerSpec,
    ts_s: f64,
) -> Result<control::LoopConfig> {
    let q = args.quantization;
    let mut cfg = control::LoopConfig::ideal(
        scan::scaled_plant(&plant.loop_ss, 1.0 + args.plant_gain_error),
        plant.sensor_gain,
        ts_s,
        Some(plant.operating_v),
    );
    cfg.dac = if q { plant.dac } else { None };
    cfg.decoder = if q { plant.decoder } else { None };
    cfg.adc = if q { plant.adc } else { None };
    if args.noise {
        cfg.disturbance = plant.disturbance;
        cfg.noise = plant.sensor_noise(cfg.ts_s)?;
        cfg.amplifier_v_per_rthz = plant.amplifier_v_per_rthz;
    }
    cfg.seed = args.seed;
    let closed = control::sampled::margins::SampledLoop::new(
        &plant.loop_ss,
        plant.sensor_gain,
        &c.pid,
        control::Cut::Error,
        ts_s,
    )?
    .closed_loop()?;
    if !closed.stable {
        return Err(crate::outcome::Failed::new(format!(
            "the sampled loop of {} under {} is unstable (largest |z| = {:.6}): no scan can run on it",
            plant.source_name, c.name, closed.max_abs
        ))
        .into());
    }
    Ok(cfg)
}

/// Design the learning, print its check, and learn unless the check fails (and
/// --force is not given): `s.learning` stays `None` then.
fn learn(s: &mut Scan, args: &ScanArgs, opts: &IlcOptions, n: usize) -> Result<()> {
    let keep = args.output.is_some() || args.plot.is_some();
    let src = match &args.frf {
        Some(p) => {
            s.inputs.push(p.clone());
            LearningSource::Frf(frf_file::read_frf(p)?)
        }
        None => LearningSource::Model,
    };
    let d = scan::ilc::design(&s.model, &src, n, opts)?;
    if !args.json {
        output::print_head(s, args);
        output::print_check(&d.check, args);
    }
    let holds = d.check.holds;
    s.design = Some(d);
    if !holds && !args.force {
        return Ok(());
    }
    let u0 = s
        .inverse
        .as_ref()
        .map_or_else(|| vec![0.0; n], |i| i.feedforward_v.clone());
    let json = args.json;
    let iters = args.ilc as usize;
    let l = scan::learn(
        &s.plan,
        s.design.as_ref().expect("designed above"),
        iters,
        u0,
        keep,
        &mut |f| {
            if !json {
                output::print_iteration(f, iters);
            }
        },
    )?;
    s.learning = Some(l);
    Ok(())
}

/// Run `piezoctl scan`.
pub fn run(args: &ScanArgs) -> Result<()> {
    output::check_outputs(args)?;
    if !(args.central > 0.0 && args.central <= 1.0) {
        bail!("--central {}%: expected (0%, 100%]", args.central * 100.0);
    }
    if !(args.plant_gain_error > -1.0) {
        bail!(
            "--plant-gain-error {}%: must be above -100%",
            args.plant_gain_error * 100.0
        );
    }
    let opts = options(args);
    opts.validate()
        .map_err(|e| anyhow::anyhow!("--learning-gain/--gain-band/--phase-band: {e}"))?;
    let ts_s = 1.0 / args.rate;
    let plant = plant_file::load_plant(&plant_file::plant_source(args.plant.as_deref())?)?;
    let mut inputs: Vec<PathBuf> = args.plant.iter().filter(|p| p.exists()).cloned().collect();
    let src = controller_file::controller_source(&args.controller)?;
    if let Some(p) = &src.path {
        inputs.push(p.clone());
    }
    let c = controller_file::load_controller(&src)?;
    c.check_rate(ts_s, "--rate")?;
    let (reference, label) = profile(args, ts_s, &mut inputs)?;
    let (period_um, lines) = scan::period_of(&reference, ts_s).context("the scan profile")?;
    let n = period_um.len();
    repetitive::check_args(args, n, ts_s)?;
    let warmup_periods = (args.warmup / (n as f64 * ts_s) - 1e-9).ceil().max(0.0) as usize;
    let total = n.saturating_mul(warmup_periods + args.periods as usize);
    if total > control::reference::MAX_HELD_SAMPLES {
        bail!(
            "--warmup/--periods: {total} samples a run, more than {}: fewer periods or a lower --rate",
            control::reference::MAX_HELD_SAMPLES
        );
    }
    let cfg = loop_config(args, &plant, &c, ts_s)?;
    let model = LoopModel::new(&plant.loop_ss, plant.sensor_gain, &c.pid, ts_s)?;
    let plan = ScanPlan {
        cfg,
        pid: c.pid,
        period_um,
        lines,
        warmup_periods,
        periods: args.periods as usize,
        central: args.central,
    };
    let keep = args.output.is_some() || args.plot.is_some();
    let feedback = plan.trial(None, 0, keep)?;
    let limits_v = plant.operating_v;
    let inverse = if args.inverse {
        let method = if args.inverse_method == "exact" {
            InverseMethod::Exact
        } else {
            InverseMethod::Zpetc
        };
        let io = InverseOptions {
            method,
            ..Default::default()
        };
        let (u, z) = scan::inverse_feedforward(&model, &plan.period_um, &io)?;
        let beyond = u
            .iter()
            .filter(|v| **v < limits_v.0 || **v > limits_v.1)
            .count() as f64
            / u.len() as f64;
        let trial = plan.trial(Some(&u), 0, keep)?;
        Some(InverseRun {
            method,
            zpetc: z,
            feedforward_v: u,
            trial,
            beyond_limits: beyond,
        })
    } else {
        None
    };
    let mut s = Scan {
        plant_name: plant.name.clone(),
        controller_name: c.name.clone(),
        profile: label,
        plan,
        model,
        limits_v: Some(limits_v),
        feedback,
        inverse,
        design: None,
        learning: None,
        repetitive: None,
        inputs,
    };
    if args.ilc > 0 {
        learn(&mut s, args, &opts, n)?;
        if s.learning.is_none() {
            return output::finish(&s, args);
        }
    } else if !args.json {
        output::print_head(&s, args);
    }
    if args.repetitive {
        s.repetitive = Some(repetitive::run(&mut s, args)?);
    }
    output::finish(&s, args)
}
