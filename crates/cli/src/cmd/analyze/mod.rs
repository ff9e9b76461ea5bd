//! `piezoctl analyze`: poles and zeros (thesis Table 4.2), DC gain, every gain and phase
//! crossover with its margin, delay margin, Ms, Mt, closed-loop poles, bandwidth,
//! resonant peak, the root locus's imaginary-axis crossings and, with a controller, the
//! step of the sampled-data loop at the voltage limits. The loop report built here is
//! shared with `piezoctl tune`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, ValueEnum};
use control::freqgrid::GridOptions;
use control::loops::{Cut, closed_loop_ss, open_loop};
use control::margins::{Margins, margins_frf, margins_with};
use control::reference::Reference;
use control::rootlocus::{AxisCrossing, axis_crossings};
use control::sampled::{Drive, LoopConfig, RunMetrics, Trace, simulate};
use control::stepinfo::{StepInfo, StepInfoOptions, step_info};
use control::{Pid, StandardForm};
use num_complex::Complex64;
use plant::{Frf, Mode, Ss, Zpk};
use serde::Serialize;

use crate::plot::{self, Legend, Panel, Scale};
use crate::units;
use piezo_io::controller_file;
use piezo_io::plant_file::{self, PlantSpec};

mod figure;
mod text;

pub use figure::plot_report;
pub use text::{controller_lines, emit, margins_text, print_report, step_text};

/// Where the loop is cut (`--cut`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum CutArg {
    /// At the error signal (outer loop): L = C1 H P / (1 + C2 H P).
    Error,
    /// At the plant input: L = (C1 + C2) H P.
    PlantInput,
}

impl From<CutArg> for Cut {
    fn from(c: CutArg) -> Cut {
        match c {
            CutArg::Error => Cut::Error,
            CutArg::PlantInput => Cut::PlantInput,
        }
    }
}

/// Options shared by `analyze` and `tune`: the plant, the loop and the step test.
#[derive(Debug, Clone, Args)]
pub struct LoopArgs {
    /// Analyse the actuator alone, leaving out the plant file's [amplifier] table (the
    /// thesis's chapter 4 loop G H).
    #[arg(long)]
    pub no_amplifier: bool,
    /// Where the loop is cut for the margins (the closed-loop poles do not depend on it).
    #[arg(long, value_enum, default_value = "error")]
    pub cut: CutArg,
    /// Step size of the sampled-data step test, with unit (e.g. 1um, 250nm).
    #[arg(long, default_value = "1um", value_parser = units::length_um)]
    pub step: f64,
    /// Controller period of the sampled-data loop, with unit (thesis 2.2: 20us, 50 kHz).
    #[arg(long, default_value = "20us", value_parser = units::positive_time_s)]
    pub ts: f64,
    /// Length of the step test, with unit (default: 2 / bandwidth, between 5 ms and 2 s).
    #[arg(long, value_parser = units::positive_time_s)]
    pub duration: Option<f64>,
    /// Density of the model's frequency grid in points per decade (a band around every
    /// lightly damped pole and zero is always added).
    #[arg(long, default_value_t = 200)]
    pub points_per_decade: usize,
    /// Highest frequency of the model's grid, with unit (default: 1000 x the fastest root).
    /// A crossing above it is not found: the report then warns.
    #[arg(long, value_parser = units::positive_frequency_hz)]
    pub f_max: Option<f64>,
    /// Print the figures as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,
    /// Draw the open-loop Bode diagram with the margins marked, the Nyquist plot and the
    /// step response with the control voltage into this file (.svg or .png).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Arguments of `piezoctl analyze`.
#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Plant file (TOML, format in data/plant/thesis.toml), or `thesis` / `thesis-bj` for
    /// the embedded models. Default: the embedded thesis plant (Eq 5.3).
    pub model: Option<PathBuf>,
    /// Controller: a file (TOML, format in data/controllers/zn_pi.toml) or an embedded one
    /// (zn-pi, ise-pi, pi-d). Default: the unit proportional gain K = 1.
    #[arg(long)]
    pub controller: Option<String>,
    /// Measured frequency response of H P (volts to measured micrometres, sensor
    /// included) as CSV with a header `f_hz,re,im` (optionally `,coherence`): the margins
    /// are computed on these data instead of the model.
    #[arg(long)]
    pub frf: Option<PathBuf>,
    /// Plant, loop and step-test options.
    #[command(flatten)]
    pub common: LoopArgs,
}

/// A pole or zero as thesis Table 4.2 lists it.
#[derive(Debug, Clone, Serialize)]
pub struct ModeRow {
    /// Real part (rad/s).
    pub re: f64,
    /// Imaginary part (rad/s).
    pub im: f64,
    /// Natural frequency (Hz).
    pub f_hz: f64,
    /// Damping ratio.
    pub damping: f64,
}

fn rows(modes: &[Mode]) -> Vec<ModeRow> {
    modes
        .iter()
        .map(|m| ModeRow {
            re: m.s.re,
            im: m.s.im,
            f_hz: m.f_hz,
            damping: m.damping,
        })
        .collect()
}

/// The plant as analysed.
#[derive(Debug, Clone, Serialize)]
pub struct PlantSummary {
    /// Name in the file.
    pub name: String,
    /// Where it came from.
    pub source: String,
    /// Whether the amplifier is part of the loop.
    pub amplifier: bool,
    /// Sensor gain H.
    pub sensor_gain: f64,
    /// Poles of P.
    pub poles: Vec<ModeRow>,
    /// Zeros of P.
    pub zeros: Vec<ModeRow>,
    /// DC gain of H P (um/V).
    pub dc_gain_um_per_v: Option<f64>,
    /// DC gain of P in dB.
    pub dc_gain_db: Option<f64>,
    /// Whether P is stable.
    pub stable: bool,
}

/// A controller with both forms.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerSummary {
    /// Name.
    pub name: String,
    /// Parallel form.
    pub pid: Pid,
    /// Standard form (`None` when kp = 0).
    pub standard: Option<StandardForm>,
}

/// The sampled-data step test.
#[derive(Debug, Clone, Serialize)]
pub struct StepReport {
    /// Step size (um).
    pub step_um: f64,
    /// Controller period (s).
    pub ts_s: f64,
    /// Simulated time (s).
    pub duration_s: f64,
    /// Voltage limits (V).
    pub u_limits_v: (f64, f64),
    /// Metrics.
    pub metrics: RunMetrics,
    /// Step metrics of the continuous loop with no limits or converters (the thesis's
    /// and SPEC.md's definition), sampled exactly on a fine grid.
    pub continuous: Option<StepInfo>,
}

/// Step metrics of the continuous closed loop `r -> y_m` (no limits, no converters).
pub fn continuous_step(
    lp: &LoopPlant,
    pid: &Pid,
    step_um: f64,
    duration_s: f64,
) -> Option<StepInfo> {
    let cl = closed_loop_ss(&lp.p_ss, lp.spec.sensor_gain, pid).ok()?;
    if !cl.is_stable().ok()? {
        return None;
    }
    let y = Ss::new(
        cl.a.clone(),
        cl.b.clone(),
        -&cl.c_e,
        1.0 - cl.d_e,
        plant::Timebase::Continuous,
    )
    .ok()?;
    let n = 40_000;
    let dt = duration_s / n as f64;
    let resp = y.step(step_um, dt, n + 1).ok()?;
    let t: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    let opts = StepInfoOptions {
        final_value: Some(step_um),
        ..Default::default()
    };
    step_info(&t, &resp, 0.0, 0.0, &opts).ok()
}

/// Everything `analyze` finds for one loop.
#[derive(Debug, Clone, Serialize)]
pub struct LoopReport {
    /// The plant.
    pub plant: PlantSummary,
    /// The controller (`None`: unit gain).
    pub controller: Option<ControllerSummary>,
    /// Where the loop was cut.
    pub cut: Cut,
    /// In words.
    pub cut_description: String,
    /// Whether the margins come from measured data.
    pub from_measured_frf: bool,
    /// The margins.
    pub margins: Margins,
    /// Root-locus imaginary-axis crossings of 1 + K L = 0 (models only).
    pub root_locus: Vec<AxisCrossing>,
    /// The step test (with a controller).
    pub step: Option<StepReport>,
}

/// The plant of the loop, resolved from a plant file.
pub struct LoopPlant {
    /// The file's content.
    pub spec: PlantSpec,
    /// P (amplifier x actuator, or the actuator alone).
    pub p: Zpk,
    /// Its state space.
    pub p_ss: Ss,
    /// Whether the amplifier is included.
    pub amplifier: bool,
}

/// Load the plant (default: the embedded thesis plant).
pub fn load_loop_plant(model: Option<&Path>, no_amplifier: bool) -> Result<LoopPlant> {
    let src = plant_file::plant_source(model)?;
    let spec = plant_file::load_plant(&src)?;
    let (p, amplifier) = if no_amplifier || spec.amplifier.is_none() {
        (spec.actuator.clone(), false)
    } else {
        (spec.loop_plant.clone(), true)
    };
    if p.poles.is_empty() {
        bail!(
            "{}: the plant has no poles (a static gain): there is no loop dynamics to analyse",
            spec.source_name
        );
    }
    let p_ss = p
        .to_ss()
        .map_err(|e| anyhow!("{}: {e}", spec.source_name))?;
    Ok(LoopPlant {
        spec,
        p,
        p_ss,
        amplifier,
    })
}

/// Read a frequency response CSV (`f_hz,re,im[,coherence]`).
pub fn read_frf(path: &Path) -> Result<Frf> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let headers = rdr
        .headers()
        .with_context(|| format!("{}: no header line", path.display()))?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let (Some(cf), Some(cr), Some(ci)) = (col("f_hz"), col("re"), col("im")) else {
        bail!(
            "{}: expected a header with columns f_hz, re, im (and optionally coherence), found {:?}",
            path.display(),
            headers.iter().collect::<Vec<_>>()
        );
    };
    let cc = col("coherence");
    let (mut f, mut h, mut coh) = (Vec::new(), Vec::new(), Vec::new());
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}, line {}", path.display(), i + 2))?;
        let num = |c: usize, what: &str| -> Result<f64> {
            let t = rec.get(c).unwrap_or("");
            t.parse::<f64>().map_err(|_| {
                anyhow!(
                    "{}, line {}, column {what}: expected a number, found '{t}'",
                    path.display(),
                    i + 2
                )
            })
        };
        f.push(num(cf, "f_hz")?);
        h.push(Complex64::new(num(cr, "re")?, num(ci, "im")?));
        if let Some(c) = cc {
            coh.push(num(c, "coherence")?);
        }
    }
    if f.is_empty() {
        bail!("{}: no data rows", path.display());
    }
    Frf::new(f, h, cc.map(|_| coh)).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// The sampled-data loop of the plant file at its voltage limits and converters
/// (no disturbance or noise: the step metrics are deterministic).
pub fn loop_config(lp: &LoopPlant, ts_s: f64) -> LoopConfig {
    LoopConfig {
        plant: lp.p_ss.clone(),
        sensor_gain: lp.spec.sensor_gain,
        ts_s,
        oversample: 1,
        u_limits_v: Some(lp.spec.operating_v),
        dac: lp.spec.dac,
        decoder: lp.spec.decoder,
        adc: lp.spec.adc,
        disturbance: None,
        noise: None,
        seed: 1,
    }
}

fn plant_summary(lp: &LoopPlant) -> PlantSummary {
    let dc = lp.p.dcgain().filter(|g| g.is_finite());
    PlantSummary {
        name: lp.spec.name.clone(),
        source: lp.spec.source_name.clone(),
        amplifier: lp.amplifier,
        sensor_gain: lp.spec.sensor_gain,
        poles: rows(&lp.p.pole_modes()),
        zeros: rows(&lp.p.zero_modes()),
        dc_gain_um_per_v: dc.map(|g| g * lp.spec.sensor_gain),
        dc_gain_db: dc.map(|g| 20.0 * g.abs().log10()),
        stable: lp.p.is_stable(),
    }
}

/// What a report computes besides the margins.
pub struct Built {
    /// The report.
    pub report: LoopReport,
    /// The loop model (for plots).
    pub l: Option<Zpk>,
    /// The measured loop (for plots).
    pub l_frf: Option<Frf>,
    /// The step trace.
    pub trace: Option<Trace>,
}

/// Analyse plant + controller: margins on the model (or on `frf`, the measured `H P`),
/// root locus, closed loop and the sampled step test.
pub fn build_report(
    lp: &LoopPlant,
    controller: Option<(&str, Pid)>,
    frf: Option<&Frf>,
    args: &LoopArgs,
) -> Result<Built> {
    let pid = controller.map_or(Pid::pi(1.0, 0.0), |c| c.1);
    let cut: Cut = args.cut.into();
    let ol = open_loop(&lp.p, lp.spec.sensor_gain, &pid, cut)?;
    let (margins, l_frf) = match frf {
        None => {
            let opts = GridOptions {
                points_per_decade: args.points_per_decade.max(2),
                omega_max: args.f_max.map(|f| f * 2.0 * std::f64::consts::PI),
                ..Default::default()
            };
            (margins_with(&ol.l, &opts)?, None)
        }
        Some(m) => {
            if pid.derivative_on == control::DerivativeOn::Measurement
                && pid.kd != 0.0
                && cut == Cut::Error
            {
                bail!(
                    "margins of a measured response with the derivative on the measurement \
                     need the loop cut at the plant input (--cut plant-input)"
                );
            }
            let c = pid.to_zpk();
            let h: Vec<Complex64> = m
                .f_hz
                .iter()
                .zip(&m.h)
                .map(|(&f, &p)| c.eval(Complex64::new(0.0, 2.0 * std::f64::consts::PI * f)) * p)
                .collect();
            let l = Frf::new(m.f_hz.clone(), h, m.coherence.clone())?;
            (margins_frf(&l)?, Some(l))
        }
    };
    let root_locus = if frf.is_none() {
        axis_crossings(&ol.l)?
    } else {
        Vec::new()
    };
    let (step, trace) = match controller {
        None => (None, None),
        Some(_) => {
            let duration = args.duration.unwrap_or_else(|| {
                margins
                    .bandwidth_hz
                    .map_or(0.1, |bw| (2.0 / bw).clamp(5e-3, 2.0))
            });
            let cfg = loop_config(lp, args.ts);
            let r = Reference::Step {
                amplitude_um: args.step,
                t0_s: 0.0,
            };
            let (tr, m) = simulate(&cfg, &Drive::Closed(pid), &r, duration)?;
            (
                Some(StepReport {
                    step_um: args.step,
                    ts_s: args.ts,
                    duration_s: duration,
                    u_limits_v: lp.spec.operating_v,
                    metrics: m,
                    continuous: continuous_step(lp, &pid, args.step, duration),
                }),
                Some(tr),
            )
        }
    };
    let report = LoopReport {
        plant: plant_summary(lp),
        controller: controller.map(|(name, pid)| ControllerSummary {
            name: name.to_string(),
            pid,
            standard: pid.standard(),
        }),
        cut,
        cut_description: cut.describe().to_string(),
        from_measured_frf: frf.is_some(),
        margins,
        root_locus,
        step,
    };
    Ok(Built {
        report,
        l: frf.is_none().then_some(ol.l),
        l_frf,
        trace,
    })
}

/// Run `piezoctl analyze`.
pub fn run(args: &AnalyzeArgs) -> Result<()> {
    let lp = load_loop_plant(args.model.as_deref(), args.common.no_amplifier)?;
    let controller = match &args.controller {
        None => None,
        Some(c) => {
            let src = controller_file::controller_source(c)?;
            Some(controller_file::load_controller(&src)?)
        }
    };
    let frf = args.frf.as_deref().map(read_frf).transpose()?;
    let built = build_report(
        &lp,
        controller.as_ref().map(|c| (c.name.as_str(), c.pid)),
        frf.as_ref(),
        &args.common,
    )?;
    if args.common.json {
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&built.report)?
        ))?;
    } else {
        emit(&print_report(&built.report))?;
    }
    if let Some(p) = &args.common.plot {
        plot_report(p, &built)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    Ok(())
}
