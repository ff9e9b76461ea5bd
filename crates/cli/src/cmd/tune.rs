//! `piezoctl tune --method zn|ise|ms|manual`: design a PID-family controller for the
//! plant (default: the thesis's complete 6th-order loop, Eq 5.3), print it in parallel
//! and standard form with its margins, closed-loop bandwidth and the step of the
//! sampled-data loop at the voltage limits, and write it as a controller file that
//! `simulate` reads.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use control::tuning::ise::{IseOptions, IseReport, IseStatus, IseStructure, VoltageCheck};
use control::tuning::ms::{MsOptions, MsReport, MsStatus, MsStructure};
use control::tuning::{ise, loop_sign, ms, zn};
use control::{AntiWindup, DerivativeOn, Pid, rootlocus};
use num_complex::Complex64;
use plant::{Frf, Zpk};
use serde::Serialize;

use crate::cmd::analyze::{
    self, Built, LoopArgs, LoopPlant, controller_lines, emit, load_loop_plant, print_report,
};
use crate::units;
use piezo_io::atomic::write_atomic;
use piezo_io::controller_file;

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
pub struct TuneArgs {
    /// Tuning method.
    #[arg(long, value_enum)]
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
    /// ms: design from this measured frequency response of H P (CSV `f_hz,re,im`,
    /// volts to measured micrometres) instead of the model; the step test still runs on
    /// the plant model.
    #[arg(long)]
    pub frf: Option<PathBuf>,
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
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Plant, loop and step-test options.
    #[command(flatten)]
    pub common: LoopArgs,
}

/// The JSON of `tune`.
#[derive(Debug, Serialize)]
struct TuneJson<'a> {
    method: Method,
    controller: Pid,
    report: &'a analyze::LoopReport,
    zn: Option<&'a zn::ZnReport>,
    zn_thesis_printed: Option<&'a analyze::LoopReport>,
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
        .unwrap_or(if on_meas { 0.0 } else { args.common.ts })
}

fn with_aw(p: Pid) -> Pid {
    Pid {
        anti_windup: AntiWindup::Clamping,
        ..p
    }
}

fn ise_text(label: &str, r: &IseReport) -> String {
    let mut s = format!(
        "{label}: kp {:.6}, ki {:.6}, kd {:.6e}; exact ISE {:.5e} um^2 s ({:?}, {} iterations)\n",
        r.pid.kp, r.pid.ki, r.pid.kd, r.ise_um2_s, r.status, r.iterations
    );
    if !r.wrong_sign.is_empty() {
        s.push_str(&format!(
            "  gains of the wrong sign: {}{}\n",
            r.wrong_sign.join(", "),
            if r.wrong_sign.iter().any(|g| g == "kp") && r.pid.kp != 0.0 {
                format!(
                    " (controller zero at s = {:.1} rad/s, in the right half plane)",
                    -r.pid.ki / r.pid.kp
                )
            } else {
                String::new()
            }
        ));
    }
    if r.status == IseStatus::Unbounded {
        s.push_str(
            "  the ISE keeps falling as the gains grow: the optimum is unbounded \
             (it lies at the search bound)\n",
        );
    }
    if let Some((lo, hi)) = r.voltage_range_v {
        s.push_str(&format!(
            "  admissible: sampled loop within the limits, u in [{lo:.2}, {hi:.2}] V\n"
        ));
    }
    s
}

fn run_ise(
    args: &TuneArgs,
    lp: &LoopPlant,
    text: &mut String,
) -> Result<(Pid, IseReport, IseReport)> {
    let h = lp.spec.sensor_gain;
    let structure = match args.structure {
        Structure::Pi => IseStructure::Pi,
        Structure::Pid => IseStructure::Pid {
            tf_s: tf_for(args, false),
        },
        Structure::PiD => IseStructure::PiD {
            tf_s: tf_for(args, true),
        },
        Structure::P => bail!(
            "--method ise needs integral action: use --structure pi, pid or pi-d (a P \
             controller leaves a steady-state error and an infinite ISE)"
        ),
    };
    // Start from the ZN-PI where ZN applies (a stabilising, right-signed start).
    let start = zn::zn(&lp.p.scaled(h), 0.0).ok().map(|z| z.pi);
    let base = IseOptions {
        structure,
        start,
        ..Default::default()
    };
    let free = ise::ise(&lp.p_ss, h, &base)?;
    let cfg = analyze::loop_config(lp, args.common.ts);
    let cons = ise::ise(
        &lp.p_ss,
        h,
        &IseOptions {
            sign_constraint: true,
            voltage: Some(VoltageCheck {
                cfg,
                step_um: args.common.step,
                duration_s: args.common.duration.unwrap_or(0.05),
            }),
            ..base
        },
    )?;
    text.push_str(&ise_text("unconstrained ISE optimum", &free));
    text.push_str(&ise_text(
        &format!(
            "constrained ISE optimum (right-signed gains, limits {}..{} V for a {} um step)",
            lp.spec.operating_v.0, lp.spec.operating_v.1, args.common.step
        ),
        &cons,
    ));
    let chosen = if args.unconstrained { &free } else { &cons };
    Ok((with_aw(chosen.pid), free, cons))
}

/// Gains of `pid` whose sign is opposite to `sign` (the sign of the loop's DC gain).
fn wrong_signed(pid: &Pid, sign: f64) -> Vec<String> {
    [("kp", pid.kp), ("ki", pid.ki), ("kd", pid.kd)]
        .iter()
        .filter(|(_, g)| sign * g < 0.0)
        .map(|(n, _)| n.to_string())
        .collect()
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

fn run_ms(args: &TuneArgs, lp: &LoopPlant, text: &mut String) -> Result<(Pid, MsReport)> {
    let structure = match args.structure {
        Structure::Pi => MsStructure::Pi,
        Structure::Pid => MsStructure::Pid {
            tf_s: tf_for(args, false),
        },
        other => bail!("--method ms designs pi or pid, not {other:?}"),
    };
    let opts = MsOptions {
        ms: args.ms,
        mt: args.mt,
        structure,
        sign_constraint: args.sign_constraint,
        ..Default::default()
    };
    let hp = lp.p.scaled(lp.spec.sensor_gain);
    let r = match &args.frf {
        Some(p) => ms::ms_design_frf(&analyze::read_frf(p)?, &opts)?,
        None => ms::ms_design(&hp, &opts)?,
    };
    if let MsStatus::Infeasible(why) = &r.status {
        bail!(
            "the bounds Ms <= {} and Mt <= {} cannot be met by a {:?} controller with \
             integral action on this plant: {why}",
            args.ms,
            args.mt,
            args.structure
        );
    }
    text.push_str(&format!(
        "Ms/Mt design ({}): Ms <= {}, Mt <= {}; {:?} after {} linear programs on {} frequencies; \
         achieved Ms {:.4}, Mt {:.4}{}\n",
        if args.frf.is_some() {
            "from the measured frequency response"
        } else {
            "from the model"
        },
        args.ms,
        args.mt,
        r.status,
        r.iterations,
        r.grid_points,
        r.ms_achieved,
        r.mt_achieved,
        // Against the model's H P, the loop that the report analyses (the design from
        // --frf signs its gains by the data's DC sign, which may differ).
        match dc_sign(&hp).map(|sg| wrong_signed(&r.pid, sg)) {
            Some(w) if !w.is_empty() => format!(
                "; wrong-signed gains (against the sign of the model's H P(0)): {}",
                w.join(", ")
            ),
            Some(_) => String::new(),
            None if !r.wrong_sign.is_empty() => {
                format!("; wrong-signed gains: {}", r.wrong_sign.join(", "))
            }
            None => String::new(),
        }
    ));
    Ok((with_aw(r.pid), r))
}

fn run_manual(args: &TuneArgs) -> Result<Pid> {
    if let Some(c) = &args.controller {
        let src = controller_file::controller_source(c)?;
        return Ok(controller_file::load_controller(&src)?.pid);
    }
    if args.kp.is_none() && args.ki.is_none() && args.kd.is_none() {
        bail!("--method manual needs gains (--kp, --ki, --kd) or --controller FILE");
    }
    let on_meas = args.derivative_on == DerivArg::Measurement;
    let p = Pid {
        kp: args.kp.unwrap_or(0.0),
        ki: args.ki.unwrap_or(0.0),
        kd: args.kd.unwrap_or(0.0),
        tf_s: if args.kd.unwrap_or(0.0) != 0.0 {
            tf_for(args, on_meas)
        } else {
            0.0
        },
        derivative_on: if on_meas {
            DerivativeOn::Measurement
        } else {
            DerivativeOn::Error
        },
        anti_windup: AntiWindup::Clamping,
    };
    p.validate()?;
    Ok(p)
}

/// Coefficients in powers of z^-1 of the controller as `control::sampled` runs it:
/// integrator `Ki Ts z^-1 / (1 - z^-1)`, derivative `Kd (1 - z^-1) / ((Tf + Ts) - Tf z^-1)`.
/// Numerator and denominator in powers of z^-1.
type ZPoly = (Vec<f64>, Vec<f64>);

fn discrete(pid: &Pid, ts: f64) -> (Vec<f64>, Vec<f64>, Option<ZPoly>) {
    let mul = |a: &[f64], b: &[f64]| {
        let mut o = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                o[i + j] += x * y;
            }
        }
        o
    };
    let add = |a: &[f64], b: &[f64]| {
        let mut o = vec![0.0; a.len().max(b.len())];
        for (i, x) in a.iter().enumerate() {
            o[i] += x;
        }
        for (i, x) in b.iter().enumerate() {
            o[i] += x;
        }
        o
    };
    let diff = [1.0, -1.0];
    let dden = [pid.tf_s + ts, -pid.tf_s];
    let d_num = mul(&[pid.kd], &diff);
    let (mut num, mut den) = if pid.ki != 0.0 {
        (
            add(&mul(&[pid.kp], &diff), &[0.0, pid.ki * ts]),
            diff.to_vec(),
        )
    } else {
        (vec![pid.kp], vec![1.0])
    };
    let on_err = pid.kd != 0.0 && pid.derivative_on == DerivativeOn::Error;
    if on_err {
        num = add(&mul(&num, &dden), &mul(&d_num, &den));
        den = mul(&den, &dden);
    }
    let norm = |n: Vec<f64>, d: Vec<f64>| {
        let a = d[0];
        (
            n.iter().map(|x| x / a).collect::<Vec<_>>(),
            d.iter().map(|x| x / a).collect::<Vec<_>>(),
        )
    };
    let (num, den) = norm(num, den);
    let meas = (pid.kd != 0.0 && pid.derivative_on == DerivativeOn::Measurement)
        .then(|| norm(d_num.clone(), dden.to_vec()));
    (num, den, meas)
}

fn toml_list(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The controller file text (format of data/controllers/zn_pi.toml).
pub fn controller_toml(pid: &Pid, name: &str, source: &str, ts: f64) -> String {
    let (num, den, meas) = discrete(pid, ts);
    let esc = |s: &str| s.replace('\\', "\\\\").replace('"', "\\\"");
    let mut s = String::new();
    s.push_str("# piezoctl controller file, format version 1 (see data/controllers/zn_pi.toml).\n");
    s.push_str("# Written by `piezoctl tune`; [discrete] records the discretisation that\n");
    s.push_str("# `simulate` applies itself at the controller rate (informative).\n");
    s.push_str("version = 1\n");
    s.push_str(&format!("name = \"{}\"\n", esc(name)));
    s.push_str(&format!("source = \"{}\"\n\n", esc(source)));
    s.push_str("[pid]\n");
    s.push_str(&format!("kp = {:?}\n", pid.kp));
    s.push_str(&format!("ki = {:?}\n", pid.ki));
    s.push_str(&format!("kd = {:?}\n", pid.kd));
    s.push_str(&format!("tf_s = {:?}\n", pid.tf_s));
    s.push_str(&format!(
        "derivative_on = \"{}\"\n",
        match pid.derivative_on {
            DerivativeOn::Error => "error",
            DerivativeOn::Measurement => "measurement",
        }
    ));
    s.push_str(&match pid.anti_windup {
        AntiWindup::None => "anti_windup = { kind = \"none\" }\n".to_string(),
        AntiWindup::Clamping => "anti_windup = { kind = \"clamping\" }\n".to_string(),
        AntiWindup::BackCalculation { tt_s } => {
            format!("anti_windup = {{ kind = \"back_calculation\", tt_s = {tt_s:?} }}\n")
        }
    });
    s.push_str("\n[discrete]\n");
    s.push_str(&format!("ts_s = {ts:?}\n"));
    s.push_str("integrator = \"forward_euler\"  # Ki Ts z^-1 / (1 - z^-1)\n");
    s.push_str("derivative = \"backward_euler\"  # Kd (1 - z^-1) / ((Tf + Ts) - Tf z^-1)\n");
    s.push_str("# error path C1(z) = num_z / den_z, coefficients of z^0, z^-1, ...\n");
    s.push_str(&format!("num_z = {}\n", toml_list(&num)));
    s.push_str(&format!("den_z = {}\n", toml_list(&den)));
    if let Some((n, d)) = meas {
        s.push_str("# derivative on the measurement C2(z) (subtracted from u)\n");
        s.push_str(&format!("measurement_num_z = {}\n", toml_list(&n)));
        s.push_str(&format!("measurement_den_z = {}\n", toml_list(&d)));
    }
    s
}

/// Why Ziegler-Nichols does not apply to `lp`, when the loop `H P` is stable but no
/// positive gain puts poles on the imaginary axis above 0 Hz (`None` otherwise: `zn`'s
/// own message is right then). The actuator alone (thesis G H) has an infinite gain
/// margin for K > 0; the critical point of the thesis's Table 5.2 comes from the
/// amplifier's poles (A G H, Eq 5.3). The sensor's sign is named only when the DC loop
/// gain is negative.
fn zn_no_critical_point(lp: &LoopPlant, hp: &Zpk) -> Option<String> {
    if !hp.is_stable() {
        return None;
    }
    let crossings = rootlocus::axis_crossings(hp).ok()?;
    if crossings
        .iter()
        .any(|c| c.gain > 0.0 && c.omega_rad_s > 0.0)
    {
        return None;
    }
    let mut s = format!(
        "Ziegler-Nichols does not apply to {}{}: no positive gain K puts closed-loop poles \
         of 1 + K H P on the imaginary axis at a frequency above 0, so there is no critical \
         gain and period",
        lp.spec.source_name,
        if lp.amplifier {
            ""
        } else {
            " (the actuator alone)"
        }
    );
    match hp.dcgain().filter(|g| g.is_finite() && *g < 0.0) {
        Some(dc) => {
            s.push_str(&format!(
                "; the DC loop gain H P(0) = {dc:.4} is negative (positive feedback at DC: a \
                 real closed-loop pole enters the right half plane at K = {:.4}): check the \
                 sign of the sensor gain (H = {})",
                -1.0 / dc,
                lp.spec.sensor_gain
            ));
            if let Some(c) = crossings
                .iter()
                .find(|c| c.gain < 0.0 && c.omega_rad_s > 0.0)
            {
                s.push_str(&format!(
                    "; with the sign reversed the locus would cross at K = {:.4}, {:.1} Hz",
                    -c.gain, c.f_hz
                ));
            }
        }
        None if !lp.amplifier => {
            s.push_str(
                ": the gain margin is infinite for K > 0, as it is for the actuator alone \
                 (G H; thesis: P control K = 1 on G H, GM inf), and the critical point of \
                 Table 5.2 comes from the amplifier's poles (A G H, Eq 5.3)",
            );
            if lp.spec.amplifier.is_some() {
                s.push_str("; drop --no-amplifier to include the file's [amplifier]");
            } else {
                s.push_str(
                    "; add the amplifier to the plant file as an [amplifier] table (format in \
                     data/plant/thesis.toml), or tune the actuator alone with another method, \
                     e.g. --method ms",
                );
            }
        }
        None => s.push_str(
            " (the gain margin is infinite for K > 0); use another method, e.g. --method ms",
        ),
    }
    Some(s)
}

fn zn_text(z: &zn::ZnReport) -> String {
    let c = &z.critical;
    let mut s = format!(
        "Ziegler-Nichols critical point (first root-locus crossing for K > 0): Kcr = {:.5} at {:.2} Hz, Pcr = {:.5} ms\n",
        c.gain,
        c.f_hz,
        c.period_s.unwrap_or(f64::NAN) * 1e3
    );
    s.push_str("  every imaginary-axis crossing of 1 + K H P = 0:\n");
    for x in &z.crossings {
        s.push_str(&format!(
            "    K = {:<12.5} at {:>10.2} Hz\n",
            x.gain, x.f_hz
        ));
    }
    s.push_str("  thesis Table 5.2 on this critical point:\n");
    for (name, p) in [("P  ", &z.p), ("PI ", &z.pi), ("PID", &z.pid)] {
        let st = p.standard();
        s.push_str(&format!(
            "    {name}: K {:.5}, Ti {}, Td {}  (kp {:.5}, ki {:.2}, kd {:.4e})\n",
            p.kp,
            st.and_then(|x| x.ti_s)
                .map_or("inf".into(), |t| format!("{t:.4e} s")),
            st.map_or("0".into(), |x| format!("{:.4e} s", x.td_s)),
            p.kp,
            p.ki,
            p.kd
        ));
    }
    s.push_str(&format!("  note: {}\n", zn::THESIS_FORMS_NOTE));
    s
}

/// Run `piezoctl tune`.
pub fn run(args: &TuneArgs) -> Result<()> {
    let lp = load_loop_plant(args.plant.as_deref(), args.common.no_amplifier)?;
    let h = lp.spec.sensor_gain;
    let mut text = String::new();
    let mut zn_report = None;
    let mut zn_thesis: Option<Built> = None;
    let mut ise_reports = None;
    let mut ms_report = None;
    let (pid, name, source) = match args.method {
        Method::Zn => {
            let hp = lp.p.scaled(h);
            let z = zn::zn(&hp, tf_for(args, false)).map_err(|e| {
                match zn_no_critical_point(&lp, &hp) {
                    Some(why) => anyhow::anyhow!(why),
                    None => anyhow::anyhow!(
                        "Ziegler-Nichols does not apply to {}{}: {e}",
                        lp.spec.source_name,
                        if lp.amplifier {
                            ""
                        } else {
                            " (the actuator alone)"
                        }
                    ),
                }
            })?;
            text.push_str(&zn_text(&z));
            let rule = match args.structure {
                Structure::P => z.p,
                Structure::Pi => z.pi,
                Structure::Pid => z.pid,
                Structure::PiD => bail!("Table 5.2 has P, PI and PID rules, not PI-D"),
            };
            let thesis = with_aw(z.thesis_printed);
            zn_thesis = Some(analyze::build_report(
                &lp,
                Some(("ZN-PI, thesis Eq 5.6 as printed", thesis)),
                None,
                &args.common,
            )?);
            zn_report = Some(z);
            if args.thesis_variant {
                (
                    thesis,
                    "ZN-PI, thesis Eq 5.6 as printed".to_string(),
                    "thesis Eq 5.6: C(s) = 0.864 + 2894/s".to_string(),
                )
            } else {
                (
                    with_aw(rule),
                    format!("ZN-{} (thesis Table 5.2)", structure_name(args.structure)),
                    format!(
                        "piezoctl tune --method zn on {}: Kcr and Pcr from the first root-locus crossing",
                        lp.spec.source_name
                    ),
                )
            }
        }
        Method::Ise => {
            let (p, free, cons) = run_ise(args, &lp, &mut text)?;
            ise_reports = Some((free, cons));
            (
                p,
                format!(
                    "ISE-optimal {}{}",
                    structure_name(args.structure),
                    if args.unconstrained {
                        " (unconstrained)"
                    } else {
                        " (right-signed, within the voltage limits)"
                    }
                ),
                format!(
                    "piezoctl tune --method ise on {}: exact ISE of a {} um step via the Lyapunov equation",
                    lp.spec.source_name, args.common.step
                ),
            )
        }
        Method::Ms => {
            let (p, r) = run_ms(args, &lp, &mut text)?;
            ms_report = Some(r);
            (
                p,
                format!(
                    "Ms/Mt-constrained {} (Ms {}, Mt {})",
                    structure_name(args.structure),
                    args.ms,
                    args.mt
                ),
                format!(
                    "piezoctl tune --method ms on {}: max ki s.t. |S| <= {}, |T| <= {} \
                     (Hast, Astrom, Bernhardsson, Boyd, ECC 2013)",
                    args.frf
                        .as_ref()
                        .map_or(lp.spec.source_name.clone(), |p| p.display().to_string()),
                    args.ms,
                    args.mt
                ),
            )
        }
        Method::Manual => (
            run_manual(args)?,
            "manual".to_string(),
            "piezoctl tune --method manual".to_string(),
        ),
    };
    let frf = match (&args.frf, args.method) {
        (Some(p), Method::Ms) => Some(analyze::read_frf(p)?),
        _ => None,
    };
    let built = analyze::build_report(&lp, Some((&name, pid)), None, &args.common)?;
    let frf_margins = match &frf {
        Some(f) => Some(analyze::build_report(
            &lp,
            Some((&name, pid)),
            Some(f),
            &args.common,
        )?),
        None => None,
    };
    let mut written = None;
    if let Some(out) = &args.output {
        let inputs: Vec<&Path> = [args.plant.as_deref(), args.frf.as_deref()]
            .into_iter()
            .flatten()
            .collect();
        let body = controller_toml(&pid, &name, &source, args.common.ts);
        write_atomic(out, &inputs, |w: &mut dyn Write| {
            w.write_all(body.as_bytes())?;
            Ok(())
        })?;
        written = Some(out.display().to_string());
    }
    let unstable = built
        .report
        .margins
        .closed_loop
        .as_ref()
        .is_some_and(|c| !c.stable);
    let hp = lp.p.scaled(h);
    let dc = hp.dcgain().filter(|g| g.is_finite());
    let wrong_sign = dc_sign(&hp)
        .map(|sg| wrong_signed(&pid, sg))
        .unwrap_or_default();
    let mut warnings = Vec::new();
    if let (Some(f), Some(path)) = (&frf, &args.frf) {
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
    if unstable {
        let rhp = built
            .report
            .margins
            .closed_loop
            .as_ref()
            .map_or(0, |c| c.poles.iter().filter(|m| m.s.re >= 0.0).count());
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
    }
    if args.common.json {
        let j = TuneJson {
            method: args.method,
            controller: pid,
            report: &built.report,
            zn: zn_report.as_ref(),
            zn_thesis_printed: zn_thesis.as_ref().map(|b| &b.report),
            zn_note: zn_report.as_ref().map(|_| zn::THESIS_FORMS_NOTE),
            ise_unconstrained: ise_reports.as_ref().map(|r| &r.0),
            ise_constrained: ise_reports.as_ref().map(|r| &r.1),
            ms: ms_report.as_ref(),
            output: written.clone(),
            wrong_sign: wrong_sign.clone(),
            warnings: warnings.clone(),
        };
        emit(&format!("{}\n", serde_json::to_string_pretty(&j)?))?;
    } else {
        let mut out = text;
        out.push_str(&format!("--- {name} ---\n"));
        out.push_str(&print_report(&built.report));
        if unstable {
            out.push_str("warning: this controller gives an UNSTABLE continuous closed loop\n");
        }
        if let Some(f) = &frf_margins {
            out.push_str(
                "--- margins of the same controller on the measured frequency response ---\n",
            );
            out.push_str(&analyze::margins_text(&f.report.margins));
        }
        if let Some(t) = &zn_thesis {
            if !args.thesis_variant {
                out.push_str("--- the thesis's printed ZN-PI, Eq 5.6 (0.864 + 2894/s) ---\n");
                out.push_str(&controller_lines(
                    &t.report.controller.as_ref().map_or(pid, |c| c.pid),
                ));
                out.push_str(&analyze::margins_text(&t.report.margins));
                if let Some(st) = &t.report.step {
                    out.push_str(&analyze::step_text(st));
                }
            }
        }
        match &written {
            Some(p) => out.push_str(&format!("controller written to {p}\n")),
            None => out.push_str("(controller not written: give --output FILE.toml)\n"),
        }
        emit(&out)?;
    }
    if let Some(p) = &args.common.plot {
        analyze::plot_report(p, &built)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    // Last, on stderr: seen on a terminal after the report, and with --json or a
    // redirected report too.
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use piezo_io::controller_file::load_controller;
    use piezo_io::source::Source;

    #[test]
    fn written_controller_reads_back() {
        let p = Pid {
            kp: 0.5,
            ki: 2000.0,
            kd: 1e-5,
            tf_s: 1e-4,
            derivative_on: DerivativeOn::Measurement,
            anti_windup: AntiWindup::Clamping,
        };
        let text = controller_toml(&p, "a \"test\"", "here", 2e-5);
        let c = load_controller(&Source::embedded("t.toml", &text)).unwrap();
        assert_eq!(c.pid, p);
        assert_eq!(c.name, "a \"test\"");
    }

    #[test]
    fn discrete_pi_matches_the_loop() {
        // Kp + Ki Ts z^-1 / (1 - z^-1) = (Kp + (Ki Ts - Kp) z^-1) / (1 - z^-1).
        let (n, d, m) = discrete(&Pid::pi(0.864, 2894.0), 2e-5);
        assert_eq!(d, vec![1.0, -1.0]);
        assert!((n[0] - 0.864).abs() < 1e-15 && (n[1] - (2894.0 * 2e-5 - 0.864)).abs() < 1e-15);
        assert!(m.is_none());
    }
}
