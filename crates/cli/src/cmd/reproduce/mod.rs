//! `piezoctl reproduce`: the whole thesis workflow on the embedded defaults, with every
//! figure of docs/golden.md 2 printed beside piezoctl's own.
//!
//! The workflow: a synthetic chirp experiment on the thesis's Box-Jenkins model (Eq 3.12,
//! with its noise model C/D at a seeded innovation), the Welch frequency response and its
//! peaks, the ARX order/delay procedure, the BJ fit [nb4 nc1 nd1 nf4 nk1] and its
//! validation on a second record, then the chapter 4 and 5.3 analysis (margins, root
//! locus, Ziegler-Nichols, ISE, step tests) twice: on the embedded thesis models and on
//! the model just identified.

use std::io::IsTerminal;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use control::margins::Margins;
use control::reference::Reference;
use control::report::{self, ContinuousStep};
use control::sampled::simulate_metrics;
use control::stepinfo::StepInfoOptions;
use control::tuning::ise::{IseOptions, IseStructure};
use control::tuning::{ise, zn};
use control::{Drive, LoopConfig, Pid, RunMetrics};
use plant::{Mode, Zpk};
use serde::Serialize;
use sysid::PolyModel;
use sysid::arx::{ArxProcedure, arx_procedure};
use sysid::pem::{PemOptions, bj};
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{WelchOptions, welch};
use sysid::validate::{InitialState, compare};

use crate::args::loops::{self, CutArg, LoopArgs, LoopPlant, load_loop_plant};
use crate::render::emit;
use piezo_io::controller_file;

/// Arguments of `piezoctl reproduce`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::REPRODUCE)]
pub struct ReproduceArgs {
    /// Seed of the innovation noise (the validation record uses seed + 1).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Samples per record at 50 kHz (thesis 3.1: 2^19, 10.486 s).
    #[arg(long, default_value_t = 1 << 19, value_parser = clap::value_parser!(u64).range(16384..))]
    pub samples: u64,
    /// Print the figures as JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

const NAN: f64 = f64::NAN;

/// Innovation standard deviation (um): gives the true model a validation fit of ~82 %,
/// the thesis's 82.2 % (docs/golden.md 2, last row).
const NOISE_SD_UM: f64 = 0.098;
/// Thesis 3.1: linear chirp 100 Hz - 10 kHz, 6 V peak (mid 3-9 V), 50 kHz.
const CHIRP: (f64, f64, f64) = (100.0, 10e3, 6.0);

/// Each row of docs/golden.md 2: key, figure, thesis value, the independent reproduction.
#[rustfmt::skip]
const ROWS: [(&str, &str, &str, &str); 19] = [
    ("eq315_num", "Eq 3.15 numerator (matched d2c of Eq 3.12)",
     "-307.4, -5.294e7, -1.867e11, -3.105e16",
     "-307.4, -5.294e7, -1.868e11, -3.108e16"),
    ("eq315_den", "Eq 3.15 denominator (matched d2c of Eq 3.12)",
     "1, 1552, 2.953e9, 1.487e12, 6.37e17",
     "1, 1554, 2.953e9, 1.536e12, 6.407e17"),
    ("poles", "Table 4.2 poles",
     "-226+-15300i (2435 Hz, 0.015); -550+-52100i (8292 Hz, 0.011)",
     "-226.1+-15307i; -549.9+-52133i"),
    ("zeros", "Table 4.2 zeros",
     "-60+-24230i (3856 Hz); -172070",
     "-59.4+-24226i; -172100"),
    ("dc_gain", "DC gain of G",
     "-26.2 dB",
     "-26.24 dB (Eq 3.15), -26.28 dB (BJ)"),
    ("p_margins", "P, K = 1 on G H: margins",
     "PM 73.5 deg at 2450 Hz, GM inf",
     "73.44 deg at 2450.7 Hz; 120 deg at 2419.6 Hz; GM inf"),
    ("ise_pi_margins", "ISE-PI 3030.85 + 0.10/s on G H: margins",
     "PM 47.7 deg at 3840 Hz, GM inf",
     "47.60 deg at 3843.9 Hz; more at 3867.8 Hz, 151 kHz"),
    ("ise_pi_step", "ISE-PI unit step (continuous)",
     "overshoot 10.2 %, settling 0.012 ms, peak u 3000 V",
     "10.25 %, 0.0116 ms, 3030.8 V"),
    ("ise_pi_sat", "ISE-PI unit step with -50..500 V (continuous)",
     "not given",
     "overshoot 77 %, settling 0.048 ms"),
    ("pid_margins", "PI-D, C2 = 0.0165 s on y: PM (both cuts)",
     "48.8 deg",
     "48.90 deg (outer loop); 55.5 deg (plant input)"),
    ("pid_step", "PI-D unit step (continuous)",
     "~no overshoot, 0.02 ms, u < 500 V",
     "0.087 %, 0.0199 ms, u in [-47.9, 499.1] V"),
    ("zn_critical", "ZN critical point on L = A G H",
     "Kcr 1.92 at ~2.5 kHz (Pcr 0.4 ms); 2.68",
     "Kcr 1.9218 at 2497.8 Hz (Pcr 0.4004 ms); 2.682 at 8284 Hz"),
    ("zn_forms", "ZN-PI forms",
     "0.864 (1 + 1/(3.46e-4 s)) \"=\" 0.864 + 2894/s",
     "standard form gives Ki 2497; Table 5.2: Kp 0.8648, Ti 3.323e-4"),
    ("zn_margins", "ZN-PI 0.864 + 2894/s: margins",
     "PM 92 deg at 22.5 Hz, GM 4.1 dB at 2480 Hz",
     "92.14 deg at 22.47 Hz, 4.13 dB at 2476 Hz"),
    ("zn_closed_loop", "ZN-PI closed loop: bandwidth, peak",
     "21.4 Hz; 8 dB at 2.46 kHz",
     "21.63 Hz; 7.98 dB at 2461 Hz"),
    ("zn_step", "ZN-PI unit step, continuous (Table 5.3)",
     "overshoot ~0, settling 29 ms, rise 16 ms, ess 0",
     "0.002 %, 29.33 ms, 15.89 (10-90) / 16.43 (0-90) ms, 1e-7 um"),
    ("zn_step_sampled", "ZN-PI unit step, 50 kHz sampled loop (ideal converters)",
     "Table 5.3 (the row above)",
     "not given (the reproduction is of the continuous loop)"),
    ("ise_optimum", "ISE-optimal PI on A G H (unconstrained)",
     "\"negative gains\"",
     "Kp -3.312, Ki +31317, ISE 4.79e-4 um^2 s"),
    ("bj_fit", "BJ validation fit (true model | identified)",
     "82.2 %",
     "needs the measured data (82.06 % on synthetic)"),
];

/// One computed figure: what a person reads and the numbers behind it.
#[derive(Debug, Clone, Serialize)]
struct Cell {
    text: String,
    values: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct Row {
    key: &'static str,
    figure: &'static str,
    thesis: &'static str,
    /// The independent reproduction (docs/golden.md 2); the JSON key keeps its old name.
    spec: &'static str,
    piezoctl: Cell,
    /// The same analysis on the simulation's true model, Eq 3.12 as printed.
    true_bj: Cell,
    identified: Cell,
}

#[derive(Debug, Serialize)]
struct Experiment {
    seed: u64,
    samples: usize,
    noise_sd_um: f64,
    resonances_hz: Vec<f64>,
    antiresonances_hz: Vec<f64>,
    arx_delay: usize,
    arx_suggested_order: usize,
    bj_status: String,
    bj_iterations: usize,
    bj_b: Vec<f64>,
    bj_c: Vec<f64>,
    bj_d: Vec<f64>,
    bj_f: Vec<f64>,
}

#[derive(Debug, Serialize)]
struct Output {
    experiment: Experiment,
    rows: Vec<Row>,
    wall_time_s: f64,
}

/// Thesis Eq 3.12 with its noise model (docs/golden.md 1).
fn thesis_bj() -> PolyModel {
    PolyModel::thesis_eq_3_12()
}

/// Five significant digits, exponent form for very large or small values.
fn g(x: f64) -> String {
    let a = x.abs();
    if x.fract() == 0.0 && a < 1e6 {
        format!("{x:.0}")
    } else if !(1e-3..1e6).contains(&a) {
        format!("{x:.4e}")
    } else {
        let d = (4 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.d$}")
    }
}

fn cell(values: Vec<f64>, text: String) -> Cell {
    Cell { text, values }
}

fn coeffs(values: &[f64]) -> Cell {
    cell(
        values.to_vec(),
        values.iter().map(|&x| g(x)).collect::<Vec<_>>().join(", "),
    )
}

fn modes(list: &[Mode]) -> Cell {
    let mut v = Vec::new();
    let mut t = Vec::new();
    let mut list: Vec<&Mode> = list.iter().filter(|m| m.s.im >= 0.0).collect();
    list.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
    for m in list {
        v.extend([m.s.re, m.s.im, m.f_hz, m.damping]);
        t.push(if m.s.im > 0.0 {
            format!(
                "{}+-{}i ({} Hz, {:.4})",
                g(m.s.re),
                g(m.s.im),
                g(m.f_hz),
                m.damping
            )
        } else {
            g(m.s.re)
        });
    }
    cell(v, t.join("; "))
}

fn margins(m: &Margins) -> Cell {
    let mut v = Vec::new();
    let mut t = Vec::new();
    for c in &m.gain_crossovers {
        v.extend([c.phase_margin_deg, c.f_hz]);
        t.push(format!(
            "PM {} deg at {} Hz",
            g(c.phase_margin_deg),
            g(c.f_hz)
        ));
    }
    if m.phase_crossovers.is_empty() {
        t.push("GM inf".into());
    }
    for c in &m.phase_crossovers {
        v.extend([c.gain_margin_db, c.f_hz]);
        t.push(format!("GM {} dB at {} Hz", g(c.gain_margin_db), g(c.f_hz)));
    }
    cell(v, t.join("; "))
}

/// `label value unit, ...`; the values (in the units shown) go to the JSON.
fn kv(parts: &[(&str, f64, &str)]) -> Cell {
    let text = parts
        .iter()
        .map(|(l, v, u)| match v.is_finite() {
            true => format!("{l} {}{u}", g(*v)),
            false => format!("{l} -"),
        })
        .collect::<Vec<_>>()
        .join(", ");
    cell(parts.iter().map(|p| p.1).collect(), text)
}

fn sampled(m: &RunMetrics) -> Cell {
    let ms = |t: Option<f64>| t.map_or(NAN, |t| t * 1e3);
    let i = m.step.as_ref();
    kv(&[
        ("overshoot", i.map_or(NAN, |i| i.overshoot_pct), " %"),
        ("settling", ms(i.and_then(|i| i.settling_time_s)), " ms"),
        ("rise 10-90", ms(i.and_then(|i| i.rise_time_s)), " ms"),
        ("u min", m.u_min_v, " V"),
        ("u max", m.u_max_v, " V"),
        ("ess", m.steady_state_error_um, " um"),
    ])
}

/// Unit step of the continuous loop (no limits, no converters): metrics, final error
/// and the control voltage's range (u jumps to kp at t = 0+: the feedthrough counts).
fn continuous_step(lp: &LoopPlant, pid: &Pid, duration_s: f64) -> Result<ContinuousStep> {
    Ok(report::continuous_step(
        &lp.rig.p_ss,
        lp.rig.sensor_gain,
        pid,
        1.0,
        duration_s,
    )?)
}

/// Unit step of the sampled loop at period `ts_s` with the -50..500 V limits and ideal
/// converters. At 50 MHz it stands for the continuous saturated loop of thesis chapter 4.
fn limited_step(lp: &LoopPlant, pid: &Pid, ts_s: f64, duration_s: f64) -> Result<RunMetrics> {
    let cfg = LoopConfig {
        dac: None,
        decoder: None,
        adc: None,
        ..lp.rig.loop_config(ts_s)
    };
    let r = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let opts = StepInfoOptions {
        final_value: Some(1.0),
        ..Default::default()
    };
    let d = Drive::Closed(*pid);
    let m = simulate_metrics(&cfg, &d, &r, duration_s, &opts)?;
    m.status.check()?;
    Ok(m)
}

fn within(lp: &LoopPlant, lo: f64, hi: f64) -> &'static str {
    let (a, b) = lp.spec.operating_v;
    match lo >= a && hi <= b {
        true => " V (within the voltage limits: no saturation)",
        false => " V (beyond the voltage limits, which are not applied here)",
    }
}

fn embedded_controller(name: &str) -> Result<Pid> {
    Ok(controller_file::load_controller(&controller_file::controller_source(name)?)?.pid)
}

/// Every figure of one branch, in the order of [`ROWS`]: `d2c` the continuous actuator
/// from the matched d2c, `gh` the chapter 4 loop G H, `agh` the chapter 5.3 loop A G H.
fn figures(d2c: &Zpk, gh: &LoopPlant, agh: &LoopPlant, fit_percent: f64) -> Result<Vec<Cell>> {
    let report = |lp: &LoopPlant, c: Option<(&str, Pid)>, cut| {
        loops::analyze(lp, c, None, &LoopArgs::defaults(cut)).map(|b| b.report)
    };
    let tf = d2c.to_tf();
    let norm = |v: &[f64]| v.iter().map(|x| x / tf.den[0]).collect::<Vec<_>>();
    let dc_db = gh.rig.p.dcgain().map_or(NAN, |k| 20.0 * k.abs().log10());
    let p = report(gh, None, CutArg::Error)?;
    let (ise_pi, pid) = (embedded_controller("ise-pi")?, embedded_controller("pi-d")?);
    let ise_r = report(gh, Some(("ise-pi", ise_pi)), CutArg::Error)?;
    let ise = continuous_step(gh, &ise_pi, 5e-4)?;
    let (ise_step, ise_u) = (ise.info, ise.u_max_v);
    let pd = continuous_step(gh, &pid, 5e-4)?;
    let (pid_step, pid_lo, pid_hi) = (pd.info, pd.u_min_v, pd.u_max_v);
    let pm = |cut| -> Result<f64> {
        let r = report(gh, Some(("pi-d", pid)), cut)?;
        Ok(r.margins.phase.map_or(NAN, |c| c.phase_margin_deg))
    };
    let h = agh.spec.sensor_gain;
    let z = zn::zn(&agh.rig.hp(), 0.0).context("Ziegler-Nichols on A G H")?;
    let c = &z.critical;
    let second = z
        .crossings
        .iter()
        .filter(|x| x.gain > c.gain * (1.0 + 1e-9))
        .min_by(|a, b| a.gain.total_cmp(&b.gain))
        .map_or((NAN, NAN), |x| (x.gain, x.f_hz));
    let zn_pi = z.thesis_printed;
    let zn_r = report(agh, Some(("zn-pi", zn_pi)), CutArg::Error)?;
    let zs = continuous_step(agh, &zn_pi, 0.1)?;
    let (zn_step, zn_ess) = (zs.info, zs.final_error_um);
    let opts = IseOptions {
        structure: IseStructure::Pi,
        start: Some(z.pi),
        ..Default::default()
    };
    let opt = ise::ise(&agh.rig.p_ss, h, &opts)?;
    let ti = z.pi.standard().and_then(|s| s.ti_s).unwrap_or(NAN);
    let m = &zn_r.margins;
    let ms = |t: Option<f64>| t.map_or(NAN, |t| t * 1e3);
    Ok(vec![
        coeffs(&norm(&tf.num)),
        coeffs(&norm(&tf.den)),
        modes(&gh.rig.p.pole_modes()),
        modes(&gh.rig.p.zero_modes()),
        kv(&[("DC gain", dc_db, " dB")]),
        margins(&p.margins),
        margins(&ise_r.margins),
        kv(&[
            ("overshoot", ise_step.overshoot_pct, " %"),
            ("settling", ms(ise_step.settling_time_s), " ms"),
            ("peak u", ise_u, " V"),
        ]),
        sampled(&limited_step(gh, &ise_pi, 2e-8, 5e-4)?),
        kv(&[
            (
                "PM cut at the error (outer loop)",
                pm(CutArg::Error)?,
                " deg",
            ),
            ("at the plant input", pm(CutArg::PlantInput)?, " deg"),
        ]),
        kv(&[
            ("overshoot", pid_step.overshoot_pct, " %"),
            ("settling", ms(pid_step.settling_time_s), " ms"),
            ("u min", pid_lo, " V"),
            ("u max", pid_hi, within(gh, pid_lo, pid_hi)),
        ]),
        kv(&[
            ("Kcr", c.gain, ""),
            ("at", c.f_hz, " Hz"),
            ("Pcr", ms(c.period_s), " ms"),
            ("second crossing K", second.0, ""),
            ("at", second.1, " Hz"),
        ]),
        kv(&[
            ("printed kp", zn_pi.kp, ""),
            ("ki", zn_pi.ki, ""),
            ("its standard form's ki", z.thesis_printed_standard.ki, ""),
            ("Table 5.2 kp", z.pi.kp, ""),
            ("Ti", ti * 1e3, " ms"),
            ("ki", z.pi.ki, ""),
        ]),
        margins(m),
        kv(&[
            ("bandwidth", m.bandwidth_hz.unwrap_or(NAN), " Hz"),
            ("peak", m.mt.db, " dB"),
            ("at", m.mt.f_hz, " Hz"),
        ]),
        kv(&[
            ("overshoot", zn_step.overshoot_pct, " %"),
            ("settling", ms(zn_step.settling_time_s), " ms"),
            ("rise 10-90", ms(zn_step.rise_time_s), " ms"),
            ("0-90", ms(zn_step.rise_time_0_s), " ms"),
            ("ess", zn_ess, " um"),
        ]),
        sampled(&limited_step(agh, &zn_pi, plant::thesis::TS_S, 0.1)?),
        kv(&[
            ("kp", opt.pid.kp, ""),
            ("ki", opt.pid.ki, ""),
            ("exact ISE", opt.ise_um2_s, " um^2 s"),
            ("wrong-signed gains", opt.wrong_sign.len() as f64, ""),
        ]),
        kv(&[("fit", fit_percent, " %")]),
    ])
}

/// The identified actuator put into the embedded plant's loop (amplifier, sensor,
/// converters and limits unchanged).
fn identified_plants(base: &LoopPlant, g: &Zpk, gd: plant::Tf) -> Result<(LoopPlant, LoopPlant)> {
    let mut spec = base.spec.clone();
    spec.source_name = "<identified in piezoctl reproduce>".into();
    spec.name = "BJ identified from the synthetic chirp experiment".into();
    spec.actuator = g.clone();
    spec.actuator_discrete = Some(gd);
    let amp = spec
        .amplifier
        .clone()
        .context("the embedded plant has an amplifier")?;
    spec.loop_plant = amp.series(g)?;
    spec.loop_ss = spec.loop_plant.to_ss()?;
    let gh = LoopPlant::new(spec.clone(), false)?;
    let agh = LoopPlant::new(spec, true)?;
    Ok((gh, agh))
}

/// Run `piezoctl reproduce`.
pub fn run(args: &ReproduceArgs) -> Result<()> {
    let start = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let progress = |msg: &str| {
        if tty {
            eprintln!("[{:6.2} s] {msg}", start.elapsed().as_secs_f64());
        }
    };
    let n = usize::try_from(args.samples).context("--samples")?;
    let ts = plant::thesis::TS_S;
    progress("synthetic chirp experiment on the thesis BJ model (Eq 3.12)");
    let truth = thesis_bj();
    let u = chirp(n, ts, CHIRP.0, CHIRP.1, CHIRP.2, Sweep::Linear)?;
    let y = truth.simulate_with_noise(&u, &white_noise(n, NOISE_SD_UM, args.seed));
    let yv = truth.simulate_with_noise(&u, &white_noise(n, NOISE_SD_UM, args.seed.wrapping_add(1)));
    progress("Welch frequency response and its peaks");
    let est = sysid::IoData::new(u.clone(), y, plant::Timebase::discrete(ts)?)?;
    let val = sysid::IoData::new(u.clone(), yv, est.timebase())?;
    let sp = welch(&est, &WelchOptions::default())?;
    progress("ARX delay and order procedure (thesis 3.2.2)");
    let arx = arx_procedure(
        &est,
        &ArxProcedure {
            max_order: 6,
            ..Default::default()
        },
    )?;
    progress("Box-Jenkins [nb4 nc1 nd1 nf4 nk1] by prediction-error minimisation");
    let fit = bj(&est, 4, 1, 1, 4, 1, &PemOptions::default())?;
    let true_fit = compare(&truth, &val, InitialState::Estimate)?.fit_percent;
    let id_fit = compare(&fit.model, &val, InitialState::Estimate)?.fit_percent;
    progress("analysis on the embedded models and on the identified one");
    let gh = load_loop_plant(None, true)?;
    let agh = load_loop_plant(None, false)?;
    let d2c = plant::discretize::d2c_matched(&plant::thesis::bj_eq_3_12().to_zpk()?)?;
    let g_id = fit.model.g_continuous()?;
    let (id_gh, id_agh) = identified_plants(&agh, &g_id, fit.model.g_tf()?)?;
    let embedded = figures(&d2c, &gh, &agh, true_fit)?;
    let bj_plant = |no_amp| load_loop_plant(Some(std::path::Path::new("thesis-bj")), no_amp);
    let true_bj = figures(&d2c, &bj_plant(true)?, &bj_plant(false)?, true_fit)?;
    let identified = figures(&g_id, &id_gh, &id_agh, id_fit)?;
    let cells = embedded.into_iter().zip(true_bj).zip(identified);
    let rows: Vec<Row> = ROWS
        .iter()
        .zip(cells)
        .map(
            |(&(key, figure, thesis, spec), ((piezoctl, true_bj), identified))| Row {
                key,
                figure,
                thesis,
                spec,
                piezoctl,
                true_bj,
                identified,
            },
        )
        .collect();
    let experiment = Experiment {
        seed: args.seed,
        samples: n,
        noise_sd_um: NOISE_SD_UM,
        resonances_hz: sp.resonances.iter().map(|p| p.f_hz).collect(),
        antiresonances_hz: sp.antiresonances.iter().map(|p| p.f_hz).collect(),
        arx_delay: arx.nk,
        arx_suggested_order: arx.suggested_order,
        bj_status: crate::render::json_name(&fit.status),
        bj_iterations: fit.iterations,
        bj_b: fit.model.b.clone(),
        bj_c: fit.model.c.clone(),
        bj_d: fit.model.d.clone(),
        bj_f: fit.model.f.clone(),
    };
    let out = Output {
        experiment,
        rows,
        wall_time_s: start.elapsed().as_secs_f64(),
    };
    if args.json {
        return emit(&format!("{}\n", serde_json::to_string_pretty(&out)?));
    }
    emit(&text(&out))
}

fn text(o: &Output) -> String {
    let e = &o.experiment;
    let list = |v: &[f64]| v.iter().map(|&x| g(x)).collect::<Vec<_>>().join(", ");
    let mut s = format!(
        "thesis reproduction: chirp {}-{} Hz, {} V, {} samples at 50 kHz; BJ Eq 3.12 with \
         C/D noise, innovation sd {} um, seed {} (validation seed {})\n",
        CHIRP.0,
        CHIRP.1,
        CHIRP.2,
        e.samples,
        e.noise_sd_um,
        e.seed,
        e.seed.wrapping_add(1)
    );
    s.push_str(&format!(
        "  Welch H1: resonances {} Hz; anti-resonances {} Hz\n",
        list(&e.resonances_hz),
        list(&e.antiresonances_hz)
    ));
    s.push_str(&format!(
        "  ARX procedure: delay nk = {} (thesis 1), {} poles after cancellations (thesis 4)\n",
        e.arx_delay, e.arx_suggested_order
    ));
    s.push_str(&format!(
        "  BJ [4 1 1 4 1]: {} after {} iterations; B = [{}], F = [{}], C = [{}], D = [{}]\n\n",
        e.bj_status.replace('_', " "),
        e.bj_iterations,
        list(&e.bj_b),
        list(&e.bj_f),
        list(&e.bj_c),
        list(&e.bj_d)
    ));
    for r in &o.rows {
        s.push_str(&format!("{}\n", r.figure));
        s.push_str(&format!("  thesis      {}\n", r.thesis));
        s.push_str(&format!("  reproduced  {}\n", r.spec));
        s.push_str(&format!("  piezoctl    {}\n", r.piezoctl.text));
        s.push_str(&format!("  Eq 3.12 BJ  {}\n", r.true_bj.text));
        s.push_str(&format!("  identified  {}\n", r.identified.text));
    }
    s.push_str(&format!(
        "\npiezoctl: the embedded thesis models (Eq 3.15 rows: matched d2c of Eq 3.12); \
         Eq 3.12 BJ: the same analysis on the simulation's true model, \
         Eq 3.12 as printed (4-digit F), which the identified model should match; identified: \
         the BJ model fitted above. ZN-PI rows use the thesis's 0.864 + 2894/s throughout. \
         Wall time {:.2} s\n",
        o.wall_time_s
    ));
    s
}

#[cfg(test)]
mod tests;
