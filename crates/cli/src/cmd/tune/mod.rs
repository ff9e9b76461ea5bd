//! `piezoctl tune --method zn|ise|ms|manual`: design a PID-family controller for the
//! plant (default: the thesis's complete 6th-order loop, Eq 5.3), print it in parallel
//! and standard form with its margins, closed-loop bandwidth and the step of the
//! sampled-data loop at the voltage limits, and write it as a controller file that
//! `simulate` reads.

use std::path::{Path, PathBuf};

use anyhow::Result;
use clap::{Args, ValueEnum};
use control::report::LoopReport;
use control::tuning::ise::IseReport;
use control::tuning::ms::MsReport;
use control::tuning::{loop_sign, ms, zn};
use control::{AntiWindup, Pid};
use num_complex::Complex64;
use plant::{Frf, Zpk};
use serde::Serialize;

use crate::args::loops::{self, LoopArgs, LoopPlant, load_loop_plant};
use crate::outcome::Failed;
use crate::render::{emit, loop_figure, loop_text};
use crate::units;
use piezo_io::controller_file::{ControllerFile, write_controller};
use piezo_io::frf_file::read_frf;

mod damping;
mod design;
mod noise;
mod noise_damping;
mod noise_hunting;
mod text;

/// Tuning method (`--method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Closed-loop Ziegler-Nichols from the model's critical gain and period (thesis
    /// Table 5.2), with the thesis's printed variant of Eq 5.6.
    Zn,
    /// Smallest exact integral squared error of a step (thesis Eq 4.5), unconstrained and
    /// with right-signed gains and the voltage limits.
    Ise,
    /// Largest integral gain with |S| <= Ms and |T| <= Mt (Hast et al., ECC 2013).
    Ms,
    /// Gains given on the command line (or a controller file): analyse and simulate.
    Manual,
    /// A notch per treated mode in series with a PI, optimised on the sampled loop.
    NotchPi,
    /// Integral resonant control (feed-through from the model, Aphale, Fleming &
    /// Moheimani 2007) inside an outer integral tracking loop, optimised likewise.
    IrcPi,
    /// A positive-position-feedback compensator per treated mode and an outer PI.
    PpfPi,
}

/// Controller structure (`--structure`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Structure {
    /// Proportional only (zn).
    P,
    /// Proportional-integral.
    Pi,
    /// PID with the (filtered) derivative on the error.
    Pid,
    /// PI on the error, derivative on the measurement (thesis Fig 4.16; ise).
    PiD,
}

/// Signal the derivative acts on (`--derivative-on`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum DerivArg {
    /// The error r - y_m.
    Error,
    /// The measurement y_m (no set-point kick).
    Measurement,
}

/// Arguments of `piezoctl tune`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::TUNE)]
pub struct TuneArgs {
    /// Tuning method (with --objective noise: ms, the default there).
    #[arg(
        long,
        value_enum,
        required = false,
        required_unless_present = "objective",
        default_value_if("objective", clap::builder::ArgPredicate::IsPresent, "ms")
    )]
    pub method: Method,
    /// Plant file (TOML, format in data/plant/thesis.toml), or `thesis` / `thesis-bj`.
    /// Default: the embedded thesis plant (amplifier x actuator, Eq 5.3).
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Controller structure: p, pi, pid (zn, ms), pi-d (ise). Default pi.
    #[arg(long, value_enum, default_value = "pi")]
    pub structure: Structure,
    /// Derivative filter time constant, with unit (default: the controller period for a
    /// PID on the error; 0 for the derivative on the measurement).
    #[arg(long, value_parser = units::time_s)]
    pub tf: Option<f64>,
    /// zn: report and write the thesis's printed ZN-PI (0.864 + 2894/s) as the controller
    /// instead of Table 5.2 applied to the model's critical point.
    #[arg(long)]
    pub thesis_variant: bool,
    /// ise: take the unconstrained optimum as the controller (default: the constrained
    /// one, right-signed gains and the voltage limits for --step).
    #[arg(long)]
    pub unconstrained: bool,
    /// ms: bound on the sensitivity peak max |S| (> 1).
    #[arg(long, default_value_t = 1.4)]
    pub ms: f64,
    /// ms: bound on the complementary sensitivity peak max |T| (> 1).
    #[arg(long, default_value_t = 1.4)]
    pub mt: f64,
    /// ms: keep kp (and kd) right-signed too (ki always is).
    #[arg(long)]
    pub sign_constraint: bool,
    /// ms, notch-pi, irc-pi, ppf-pi: design from this measured frequency response of H
    /// P (CSV `f_hz,re,im[,coherence]` as `identify --frf-out` writes it, volts to
    /// measured micrometres) instead of the model; the step test still runs on the
    /// plant model. notch-pi, irc-pi, ppf-pi take it repeated (`--frf A.csv --frf
    /// B.csv`): one controller meeting the bounds on every response.
    #[arg(long)]
    pub frf: Vec<PathBuf>,
    /// notch-pi, irc-pi, ppf-pi: how many modes to treat, the lowest first (default 1).
    #[arg(long, default_value_t = 1)]
    pub modes: usize,
    /// ms, notch-pi, irc-pi, ppf-pi: the --frf records were taken with the amplifier in the
    /// loop (default: without it, as thesis chapter 3 did, so the plant file's amplifier
    /// is multiplied in).
    #[arg(long)]
    pub frf_with_amplifier: bool,
    /// manual: proportional gain (V/um).
    #[arg(long, allow_negative_numbers = true)]
    pub kp: Option<f64>,
    /// manual: integral gain (V/(um s)).
    #[arg(long, allow_negative_numbers = true)]
    pub ki: Option<f64>,
    /// manual: derivative gain (V s/um).
    #[arg(long, allow_negative_numbers = true)]
    pub kd: Option<f64>,
    /// manual: which signal the derivative acts on.
    #[arg(long, value_enum, default_value = "error")]
    pub derivative_on: DerivArg,
    /// manual: take the gains from a controller file or embedded controller (zn-pi,
    /// ise-pi, pi-d) instead of --kp/--ki/--kd.
    #[arg(long)]
    pub controller: Option<String>,
    /// Write the controller here (TOML, the format of data/controllers/zn_pi.toml, with a
    /// [discrete] table at the controller rate). Never overwrites the plant file.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE.toml")]
    pub output: Option<PathBuf>,
    /// Plant, loop and step-test options.
    #[command(flatten)]
    pub common: LoopArgs,
    /// The noise objective (issue 16).
    #[command(flatten)]
    pub noise: noise::NoiseTuneArgs,
}

/// The JSON of `tune`.
#[derive(Debug, Serialize)]
struct TuneJson<'a> {
    method: Method,
    controller: Pid,
    report: &'a LoopReport,
    zn: Option<&'a zn::ZnReport>,
    zn_thesis_printed: Option<&'a LoopReport>,
    zn_note: Option<&'static str>,
    ise_unconstrained: Option<&'a IseReport>,
    ise_constrained: Option<&'a IseReport>,
    ms: Option<&'a MsReport>,
    output: Option<String>,
    /// Gains whose sign is opposite to the DC gain of the loop `H P` that the report
    /// analyses (the model's; `ms.wrong_sign` is against the `--frf` data when given).
    wrong_sign: Vec<String>,
    /// What is printed as `warning:` lines on stderr after the report (text or JSON): an
    /// unstable closed loop, a frequency response whose sign disagrees with the model's
    /// `H P`.
    warnings: Vec<String>,
}

fn structure_name(s: Structure) -> &'static str {
    match s {
        Structure::P => "P",
        Structure::Pi => "PI",
        Structure::Pid => "PID",
        Structure::PiD => "PI-D",
    }
}

fn tf_for(args: &TuneArgs, on_meas: bool) -> f64 {
    args.tf
        .unwrap_or(if on_meas { 0.0 } else { args.common.ts_s() })
}

fn with_aw(p: Pid) -> Pid {
    Pid {
        anti_windup: AntiWindup::Clamping,
        ..p
    }
}

/// The sign of the DC gain of `H P`, when it has one (no pole at s = 0).
fn dc_sign(hp: &Zpk) -> Option<f64> {
    hp.dcgain()
        .filter(|g| g.is_finite() && *g != 0.0)
        .map(loop_sign)
}

/// Whether a measured response and the model's `H P` have opposite signs: `Re(F
/// conj(H P)) < 0` (more than 90 degrees apart) at most of the measured frequencies.
/// A model and a response of the same plant agree nearly everywhere but at its
/// resonances and anti-resonances, so a majority is a robust vote.
fn frf_opposes_model(frf: &Frf, hp: &Zpk) -> Option<f64> {
    let w: Vec<f64> = frf
        .f_hz
        .iter()
        .map(|f| 2.0 * std::f64::consts::PI * f)
        .collect();
    let m = hp.freqresp(&w);
    let (mut against, mut n) = (0usize, 0usize);
    for (a, b) in frf.h.iter().zip(&m) {
        let d: Complex64 = a * b.conj();
        if d.is_finite() && d.norm() > 0.0 {
            n += 1;
            if d.re < 0.0 {
                against += 1;
            }
        }
    }
    let share = against as f64 / n.max(1) as f64;
    (n > 0 && share > 0.5).then_some(share)
}

/// The warnings printed on stderr after the report: a measured response whose sign
/// disagrees with the model's `H P`, an unstable closed loop.
fn warnings(
    lp: &LoopPlant,
    name: &str,
    report: &LoopReport,
    frf: Option<(&Frf, &Path)>,
    wrong_sign: &[String],
) -> Vec<String> {
    let hp = lp.rig.hp();
    let dc = hp.dcgain().filter(|g| g.is_finite());
    let mut warnings = Vec::new();
    if let Some((f, path)) = frf {
        if let Some(share) = frf_opposes_model(f, &hp) {
            warnings.push(format!(
                "{}: the measured response and the model's H P have opposite signs (more \
                 than 90 degrees apart at {:.0} % of its frequencies): it may be P, from the \
                 recorded input to the recorded output, without the sensor gain H = {} \
                 (negate its re and im to make it H P); the design follows the data's sign",
                path.display(),
                100.0 * share,
                lp.spec.sensor_gain
            ));
        }
    }
    let Some(cl) = report.margins.closed_loop.as_ref().filter(|c| !c.stable) else {
        return warnings;
    };
    let rhp = cl.poles.iter().filter(|m| m.s.re >= 0.0).count();
    let mut w = format!(
        "{name}: UNSTABLE closed loop on {} ({rhp} closed-loop pole(s) in the right half \
         plane); do not use this controller as it stands",
        lp.spec.source_name
    );
    if dc.is_some_and(|g| g < 0.0) {
        w.push_str(&format!(
            "; the DC loop gain H P(0) = {:.4} is negative (positive feedback at DC): \
             check the sign of the sensor gain (H = {})",
            dc.unwrap_or(f64::NAN),
            lp.spec.sensor_gain
        ));
    } else if !wrong_sign.is_empty() {
        w.push_str(&format!(
            "; wrong-signed gains against H P(0): {}",
            wrong_sign.join(", ")
        ));
    }
    warnings.push(w);
    warnings
}

/// The text report: the method's findings, the loop report, the margins on the
/// measured response and the thesis's printed ZN-PI beside the design.
fn text_report(
    args: &TuneArgs,
    d: &design::Design,
    report: &LoopReport,
    frf_report: Option<&LoopReport>,
    written: Option<&str>,
) -> String {
    let mut out = d.text.clone();
    out.push_str(&format!("--- {} ---\n", d.name));
    out.push_str(&loop_text::print_report(report));
    if report
        .margins
        .closed_loop
        .as_ref()
        .is_some_and(|c| !c.stable)
    {
        out.push_str("warning: this controller gives an UNSTABLE continuous closed loop\n");
    }
    if let Some(f) = frf_report {
        out.push_str("--- margins of the same controller on the measured frequency response ---\n");
        out.push_str(&loop_text::margins_text(&f.margins));
    }
    if let Some(t) = &d.zn_thesis {
        if !args.thesis_variant {
            out.push_str("--- the thesis's printed ZN-PI, Eq 5.6 (0.864 + 2894/s) ---\n");
            out.push_str(&loop_text::controller_lines(
                &t.report.controller.as_ref().map_or(d.pid, |c| c.pid),
            ));
            out.push_str(&loop_text::margins_text(&t.report.margins));
            if let Some(st) = &t.report.step {
                out.push_str(&loop_text::step_text(st));
            }
        }
    }
    match written {
        Some(p) => out.push_str(&format!("controller written to {p}\n")),
        None => out.push_str("(controller not written: give -o FILE.toml)\n"),
    }
    out
}

/// Run `piezoctl tune`.
pub fn run(args: &TuneArgs) -> Result<()> {
    if let Some(o) = &args.output {
        piezo_io::atomic::check_output(o, "-o", &["toml"], &[])?;
    }
    if let Some(p) = &args.common.plot {
        piezo_io::atomic::check_output(p, "--plot", &["svg", "png"], &[])?;
    }
    let lp = load_loop_plant(args.plant.as_deref(), args.common.no_amplifier)?;
    if args.noise.objective.is_some() {
        if !matches!(
            args.method,
            Method::Ms | Method::NotchPi | Method::IrcPi | Method::PpfPi
        ) || !args.frf.is_empty()
        {
            anyhow::bail!(
                "--objective noise designs on the model: give --method ms (a PI/PID, the default), notch-pi, irc-pi or ppf-pi, and no --frf"
            );
        }
        return noise::run(args, &lp);
    }
    if matches!(args.method, Method::NotchPi | Method::IrcPi | Method::PpfPi) {
        return damping::run(args, &lp);
    }
    if args.frf.len() > 1 {
        anyhow::bail!(
            "--frf: --method ms takes one measured response, got {}",
            args.frf.len()
        );
    }
    let frf = match (args.frf.first(), args.method) {
        (Some(p), Method::Ms) => {
            let f = read_frf(p)?;
            // The record taken without the amplifier (as the damping designers take it):
            // the loop's plant is A P.
            match (
                &lp.spec.amplifier,
                lp.rig.amplifier && !args.frf_with_amplifier,
            ) {
                (Some(a), true) => Some(control::design::responses::times_amplifier(&f, a)?),
                _ => Some(f),
            }
        }
        _ => None,
    };
    let d = design::design(args, &lp, frf.as_ref())?;
    let (pid, name) = (d.pid, d.name.as_str());
    let built = loops::analyze(&lp, Some((name, pid)), None, &args.common)?;
    let frf_margins = match &frf {
        Some(f) => Some(loops::analyze(
            &lp,
            Some((name, pid)),
            Some(f),
            &args.common,
        )?),
        None => None,
    };
    let mut written = None;
    if let Some(out) = &args.output {
        let inputs: Vec<&Path> = [args.plant.as_deref(), args.frf.first().map(|p| p.as_path())]
            .into_iter()
            .flatten()
            .collect();
        let file = ControllerFile::new(&pid, name, &d.source, args.common.ts_s())?;
        write_controller(out, &inputs, &file)?;
        written = Some(out.display().to_string());
    }
    let wrong_sign = dc_sign(&lp.rig.hp())
        .map(|sg| ms::wrong_sign(&pid, sg))
        .unwrap_or_default();
    let frf_path = frf.as_ref().zip(args.frf.first().map(|p| p.as_path()));
    let warnings = warnings(&lp, name, &built.report, frf_path, &wrong_sign);
    if args.common.json {
        let j = TuneJson {
            method: args.method,
            controller: pid,
            report: &built.report,
            zn: d.zn.as_ref(),
            zn_thesis_printed: d.zn_thesis.as_ref().map(|b| &b.report),
            zn_note: d.zn.as_ref().map(|_| zn::THESIS_FORMS_NOTE),
            ise_unconstrained: d.ise.as_ref().map(|r| &r.0),
            ise_constrained: d.ise.as_ref().map(|r| &r.1),
            ms: d.ms.as_ref(),
            output: written.clone(),
            wrong_sign: wrong_sign.clone(),
            warnings: warnings.clone(),
        };
        emit(&format!("{}\n", serde_json::to_string_pretty(&j)?))?;
    } else {
        let frf_report = frf_margins.as_ref().map(|f| &f.report);
        emit(&text_report(
            args,
            &d,
            &built.report,
            frf_report,
            written.as_deref(),
        ))?;
    }
    if let Some(p) = &args.common.plot {
        loop_figure::plot_report(p, &built)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    // Last, on stderr: seen on a terminal after the report, and with --json or a
    // redirected report too.
    for w in built
        .report
        .unstable_plant_warning()
        .iter()
        .chain(&warnings)
    {
        eprintln!("warning: {w}");
    }
    // The designed controller, run as the loop runs it, must hold: exit 3 otherwise
    // (the report and the controller file asked for are written).
    match built.report.instability() {
        Some(why) => Err(Failed::new(format!("{name}: {why}")).into()),
        None => Ok(()),
    }
}
