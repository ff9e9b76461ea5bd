//! `piezoctl tune --objective noise`: the PI/PID with the smallest predicted RMS position
//! noise at a bandwidth (`--min-bandwidth`), or the largest bandwidth under a noise bound
//! (`--max-noise`), both under the Ms/Mt bounds of `--ms`/`--mt`, and the bandwidth /
//! resolution trade-off curve. The design is the library's
//! ([`control::tuning::noise`]); this module reads the flags and renders it.

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use control::tuning::ms::{self, MsOptions, MsStructure};
use control::tuning::noise::{
    NoiseDesign, NoiseObjective, NoisePoint, NoiseTuneOptions, NoiseTuneStatus, NoiseTuner,
};

use super::noise_damping::{self, Series};
use super::{Method, Structure, TuneArgs};
use crate::args::loops::LoopPlant;
use crate::outcome::Failed;
use crate::plot::{self, Panel, Scale};
use crate::render::emit;
use crate::units;
use control::budget::{BudgetLoop, Prediction, Source, predict};
use control::design::structures::Method as DMethod;
use control::sampled::general::{GeneralLoop, bandwidth_hz};
use piezo_io::controller_file::{self, ControllerFile, write_controller};

/// What `tune` optimises (`--objective`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Objective {
    /// The predicted RMS position noise of the plant file's noise sources (the budget
    /// of `piezoctl budget`), under the Ms/Mt bounds.
    Noise,
}

/// The flags of the noise objective.
#[derive(Debug, Args)]
pub struct NoiseTuneArgs {
    /// Tune for this instead of by --method (noise: the smallest predicted RMS position
    /// noise, with --min-bandwidth, or the largest bandwidth, with --max-noise).
    #[arg(long, value_enum)]
    pub objective: Option<Objective>,
    /// noise: the smallest closed-loop bandwidth of the sampled loop (-3 dB of r -> y),
    /// with unit (`30Hz`).
    #[arg(long, value_parser = units::positive_frequency_hz, requires = "objective")]
    pub min_bandwidth: Option<f64>,
    /// noise: the largest predicted RMS position noise, with unit (`0.5nm`); the
    /// bandwidth is maximised.
    #[arg(long, value_parser = units::length_um, requires = "objective", conflicts_with = "min_bandwidth")]
    pub max_noise: Option<f64>,
    /// noise: also place this controller file on the trade-off (its bandwidth and
    /// predicted noise on the same loop and sources; any form: a damping design such as
    /// `tune --method notch-pi -o notch.toml`, budgeted through its Cy). Repeatable.
    #[arg(long = "mark", value_name = "CONTROLLER", requires = "objective")]
    pub mark: Vec<String>,
    /// noise, with --method ms: also design the trade-off curves of notch-PI, IRC-PI and
    /// PPF-PI on the model (each from its bandwidth design down to 5 % of its bandwidth,
    /// under that design's bounds) and report and draw them beside the PI's.
    #[arg(long, requires = "objective")]
    pub with_damping: bool,
}

/// A controller file placed on the trade-off: name, bandwidth (Hz), prediction.
struct Marked {
    name: String,
    bandwidth_hz: Option<f64>,
    p: Prediction,
}

fn marked(args: &TuneArgs, lp: &LoopPlant, sources: &[Source]) -> Result<Vec<Marked>> {
    let ts = args.common.ts_s();
    let mut out = Vec::new();
    for m in &args.noise.mark {
        let c = controller_file::load_any_controller(&controller_file::controller_source(m)?)?;
        c.check_rate(ts, "--rate")?;
        let law = c.controller().realise(ts)?;
        let gl = GeneralLoop::new(&lp.rig.p_ss, lp.rig.sensor_gain, &law)?;
        if !gl.closed_loop()?.stable {
            bail!("--mark {m}: the sampled loop under {} is unstable", c.name);
        }
        out.push(Marked {
            name: c.name.clone(),
            bandwidth_hz: bandwidth_hz(&lp.rig.p_ss, lp.rig.sensor_gain, &law)?,
            p: predict(&BudgetLoop::of_general(&gl)?, sources)?,
        });
    }
    Ok(out)
}

/// The objective of the flags and the plant file's noise sources at the loop rate.
fn objective_and_sources(args: &TuneArgs, lp: &LoopPlant) -> Result<(NoiseObjective, Vec<Source>)> {
    let n = &args.noise;
    let objective = match (n.min_bandwidth, n.max_noise) {
        (Some(b), None) => NoiseObjective::MinNoise {
            min_bandwidth_hz: b,
        },
        (None, Some(r)) if r > 0.0 => NoiseObjective::MaxBandwidth { max_rms_um: r },
        (None, Some(r)) => bail!("--max-noise: {} nm must be positive", r * 1e3),
        _ => {
            bail!("--objective noise needs --min-bandwidth (e.g. 30Hz) or --max-noise (e.g. 0.5nm)")
        }
    };
    let ts = args.common.ts_s();
    let converters = if args.common.quantization {
        lp.rig.converters
    } else {
        [None; 3]
    };
    let sources = lp
        .spec
        .noise_sources(&lp.rig.p_ss, lp.rig.sensor_gain, converters, ts)?;
    if sources.is_empty() {
        bail!(
            "{}: the plant file has no noise source ([noise] or [disturbance]; converters with --quantization): there is no noise to tune for",
            lp.spec.source_name
        );
    }
    Ok((objective, sources))
}

/// Run `tune --objective noise`.
pub fn run(args: &TuneArgs, lp: &LoopPlant) -> Result<()> {
    let n = &args.noise;
    let ts = args.common.ts_s();
    let (objective, sources) = objective_and_sources(args, lp)?;
    let damping = match args.method {
        Method::NotchPi => Some(DMethod::NotchPi),
        Method::IrcPi => Some(DMethod::IrcPi),
        Method::PpfPi => Some(DMethod::PpfPi),
        _ => None,
    };
    if let Some(m) = damping {
        if args.noise.with_damping || !args.noise.mark.is_empty() {
            bail!("--with-damping and --mark go with the PI/PID objective (--method ms)");
        }
        return noise_damping::run(args, lp, m, objective, &sources);
    }
    let (pid_tf_s, structure) = match args.structure {
        Structure::Pi => (None, MsStructure::Pi),
        Structure::Pid => {
            let tf = args.tf.unwrap_or(args.common.ts_s());
            (Some(tf), MsStructure::Pid { tf_s: tf })
        }
        s => bail!("--objective noise designs a PI or a PID (--structure pi|pid), not {s:?}"),
    };
    let opts = NoiseTuneOptions {
        objective,
        ms: args.ms,
        mt: args.mt,
        pid_tf_s,
    };
    opts.validate()?;
    let marks = marked(args, lp, &sources)?;
    let tuner = NoiseTuner::new(&lp.rig.p_ss, lp.rig.sensor_gain, ts, sources.clone())?;
    // The Ms design of the same bounds: a start, and the design compared against.
    let ms_opts = MsOptions {
        ms: args.ms,
        mt: args.mt,
        structure,
        ..MsOptions::default()
    };
    let mut ms_point = ms::ms_design(&lp.rig.hp(), &ms_opts)
        .ok()
        .and_then(|r| tuner.evaluate(&r.pid));
    let starts: Vec<_> = ms_point.iter().map(|p| p.pid).collect();
    let mut d = tuner.design(&opts, &starts)?;
    let top = tuner.max_bandwidth(&opts);
    let mut curve = match &top {
        Some(t) => {
            let hi = t.bandwidth_hz;
            let bws: Vec<f64> = (0..12)
                .map(|i| hi * 0.05f64.powf(1.0 - i as f64 / 11.0))
                .collect();
            let mut c = tuner.tradeoff(&opts, &bws[..11], &starts)?;
            // The last point: the largest bandwidth the bounds allow, as found.
            c.push((
                hi,
                NoiseDesign {
                    best: Some(t.clone()),
                    status: NoiseTuneStatus::Converged,
                    evaluations: 0,
                },
            ));
            c
        }
        None => Vec::new(),
    };
    super::noise_hunting::rescore_all(&mut d, ms_point.as_mut(), &mut curve, lp, ts, &sources)?;
    let damped = if n.with_damping {
        [DMethod::NotchPi, DMethod::IrcPi, DMethod::PpfPi]
            .into_iter()
            .map(|m| noise_damping::structure(args, lp, m, 1, &sources))
            .collect::<Result<Vec<_>>>()?
    } else {
        Vec::new()
    };
    let name = "noise-optimal PI/PID (issue 16)";
    let mut written = None;
    if let (Some(out), Some(b)) = (&args.output, &d.best) {
        let inputs: Vec<&std::path::Path> = args.plant.as_deref().into_iter().collect();
        let source = format!(
            "piezoctl tune --objective noise: predicted {:.4} nm RMS at {:.2} Hz, Ms <= {}, Mt <= {}",
            b.rms_um * 1e3,
            b.bandwidth_hz,
            args.ms,
            args.mt
        );
        write_controller(
            out,
            &inputs,
            &ControllerFile::new(&b.pid, name, &source, ts)?,
        )?;
        written = Some(out.display().to_string());
    }
    if args.common.json {
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&json(
                &d,
                ms_point.as_ref(),
                (&curve, &damped),
                &marks,
                written.as_deref()
            ))?
        ))?;
    } else {
        emit(&text(
            &opts,
            &d,
            ms_point.as_ref(),
            &curve,
            written.as_deref(),
            args.common.quantization,
        ))?;
        for st in &damped {
            emit(&noise_damping::curve_text(st))?;
        }
        for m in &marks {
            emit(&format!(
                "  marked: {}: {} Hz bandwidth, {:.4} nm RMS predicted (6 sigma {:.4} nm){}\n",
                m.name,
                m.bandwidth_hz.map_or("no".into(), |b| format!("{b:.2}")),
                m.p.total_rms_um * 1e3,
                m.p.total_rms_um * 6e3,
                if m.p.doubtful.is_empty() {
                    ""
                } else {
                    "; not a prediction (a quantiser is not white)"
                }
            ))?;
        }
    }
    if let Some(p) = &args.common.plot {
        let sr = noise_damping::series(&damped.iter().collect::<Vec<_>>())?;
        figure(p, &d, ms_point.as_ref(), (&curve, &sr), &marks)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    match &d.best {
        None => Err(Failed::new(format!("{name}: {}", status_text(&d.status))).into()),
        Some(b) if !b.doubtful.is_empty() => Err(Failed::new(format!(
            "{name}: {} quantiser(s) too coarse for the white model: the predicted noise is no prediction (run simulate --noise --quantization)",
            b.doubtful.len()
        ))
        .into()),
        Some(_) => Ok(()),
    }
}

fn status_text(s: &NoiseTuneStatus) -> String {
    match s {
        NoiseTuneStatus::Converged => "converged".into(),
        NoiseTuneStatus::MaxIterations => {
            "stopped at the iteration limit (best feasible point kept)".into()
        }
        NoiseTuneStatus::Infeasible(why) => format!("infeasible: {why}"),
    }
}

fn point_line(p: &NoisePoint) -> String {
    format!(
        "kp {:+.6} V/um, ki {:+.3} V/(um s){}: {:.4} nm RMS (6 sigma {:.4} nm) at {:.2} Hz, Ms {:.3}, Mt {:.3}",
        p.pid.kp,
        p.pid.ki,
        if p.pid.kd != 0.0 {
            format!(", kd {:+.4e} V s/um", p.pid.kd)
        } else {
            String::new()
        },
        p.rms_um * 1e3,
        6e3 * p.rms_um,
        p.bandwidth_hz,
        p.ms,
        p.mt
    )
}

fn text(
    opts: &NoiseTuneOptions,
    d: &NoiseDesign,
    ms: Option<&NoisePoint>,
    curve: &[(f64, NoiseDesign)],
    written: Option<&str>,
    quantization: bool,
) -> String {
    let goal = match opts.objective {
        NoiseObjective::MinNoise { min_bandwidth_hz } => {
            format!("smallest predicted noise with bandwidth >= {min_bandwidth_hz:.2} Hz")
        }
        NoiseObjective::MaxBandwidth { max_rms_um } => format!(
            "largest bandwidth with predicted noise <= {:.4} nm RMS",
            max_rms_um * 1e3
        ),
    };
    let mut s = format!(
        "tune --objective noise: {goal}, Ms <= {}, Mt <= {} (sampled loop; sources: the plant file's noise and disturbance{})\n",
        opts.ms,
        opts.mt,
        if quantization {
            " and converters"
        } else {
            ", converters off (give --quantization)"
        }
    );
    s += &format!(
        "  status: {} ({} controllers evaluated)\n",
        status_text(&d.status),
        d.evaluations
    );
    if let Some(b) = &d.best {
        s += &format!("  design:    {}\n", point_line(b));
    }
    if let Some(m) = ms {
        s += &format!("  Ms design: {}\n", point_line(m));
    }
    for (name, steps) in d.best.iter().flat_map(|b| &b.doubtful) {
        s += &format!(
            "  warning: {name}: its signal moves by {steps:.3} steps RMS, too little for white quantisation error: the noise figures are no prediction\n"
        );
    }
    if !curve.is_empty() {
        s += "  trade-off (smallest predicted noise at each bandwidth):\n    bandwidth (Hz)   RMS (nm)   6 sigma (nm)   kp (V/um)   ki (V/(um s))\n";
        for (bw, c) in curve {
            match &c.best {
                Some(p) => {
                    s += &format!(
                        "    {:>14.3}   {:>8.4}   {:>12.4}   {:>+9.5}   {:>13.3}\n",
                        bw,
                        p.rms_um * 1e3,
                        6e3 * p.rms_um,
                        p.pid.kp,
                        p.pid.ki
                    )
                }
                None => s += &format!("    {:>14.3}   infeasible\n", bw),
            }
        }
    }
    match written {
        Some(p) => s += &format!("controller written to {p}\n"),
        None => s += "(controller not written: give -o FILE.toml)\n",
    }
    s
}

fn json(
    d: &NoiseDesign,
    ms: Option<&NoisePoint>,
    (curve, damped): (&[(f64, NoiseDesign)], &[noise_damping::Structure]),
    marks: &[Marked],
    written: Option<&str>,
) -> serde_json::Value {
    let point = |p: &NoisePoint| {
        serde_json::json!({
            "kp": p.pid.kp, "ki": p.pid.ki, "kd": p.pid.kd, "tf_s": p.pid.tf_s,
            "rms_nm": p.rms_um * 1e3,
            "resolution_6sigma_nm": 6e3 * p.rms_um,
            "bandwidth_hz": p.bandwidth_hz,
            "ms": p.ms, "mt": p.mt,
            "prediction": p.doubtful.is_empty(),
            "doubtful_quantisers": p.doubtful.iter().map(|(n, s)| serde_json::json!({"name": n, "rms_steps": s})).collect::<Vec<_>>(),
        })
    };
    serde_json::json!({
        "status": status_text(&d.status),
        "design": d.best.as_ref().map(point),
        "ms_design": ms.map(point),
        "tradeoff": curve.iter().map(|(bw, c)| serde_json::json!({
            "min_bandwidth_hz": bw,
            "design": c.best.as_ref().map(point),
        })).collect::<Vec<_>>(),
        "evaluations": d.evaluations,
        "damping_tradeoff": damped.iter().map(|st| serde_json::json!({
            "method": st.method.name(),
            "bandwidth_design": noise_damping::reference_json(st),
            "tradeoff": st.curve.iter().map(noise_damping::point_json).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "marked": marks.iter().map(|m| serde_json::json!({
            "name": m.name,
            "bandwidth_hz": m.bandwidth_hz,
            "rms_nm": m.p.total_rms_um * 1e3,
            "resolution_6sigma_nm": m.p.total_rms_um * 6e3,
            "prediction": m.p.doubtful.is_empty(),
        })).collect::<Vec<_>>(),
        "output": written,
    })
}

fn figure(
    path: &std::path::Path,
    d: &NoiseDesign,
    ms: Option<&NoisePoint>,
    (curve, damped): (&[(f64, NoiseDesign)], &[Series]),
    marks: &[Marked],
) -> Result<()> {
    let pts: Vec<&NoisePoint> = curve.iter().filter_map(|(_, c)| c.best.as_ref()).collect();
    if pts.is_empty() {
        bail!("--plot: no feasible design to draw");
    }
    let bw: Vec<f64> = pts.iter().map(|p| p.bandwidth_hz).collect();
    let rms: Vec<f64> = pts.iter().map(|p| p.rms_um * 1e3).collect();
    let six: Vec<f64> = pts.iter().map(|p| p.rms_um * 6e3).collect();
    let mut panel = Panel::new(
        "bandwidth / resolution trade-off (smallest predicted noise at each bandwidth)",
        "closed-loop bandwidth (Hz)",
        "position noise (nm)",
    )
    .line("PI (noise-aware), RMS", &bw, &rms, 0)
    .dashed("PI (noise-aware), 6 sigma resolution", &bw, &six, 0);
    panel.x_scale = Scale::Log;
    // The noise spans two decades between the slowest PI and the damping designs.
    panel.y_scale = Scale::Log;
    if let Some(m) = ms {
        panel.marks.push(plot::Mark {
            label: "Ms design (PI)".into(),
            at: (m.bandwidth_hz, m.rms_um * 1e3),
            color: 5,
        });
    }
    if let Some(b) = &d.best {
        panel.marks.push(plot::Mark {
            label: "PI design".into(),
            at: (b.bandwidth_hz, b.rms_um * 1e3),
            color: 3,
        });
    }
    for (i, m) in marks.iter().enumerate() {
        if let Some(bw) = m.bandwidth_hz {
            panel.marks.push(plot::Mark {
                label: m.name.clone(),
                at: (bw, m.p.total_rms_um * 1e3),
                color: 3 + i,
            });
        }
    }
    // Red, green and purple: none is the PI's blue nor a mark's colour above.
    let panel = noise_damping::add_series(panel, damped, &[1, 2, 4]);
    plot::draw(path, &[panel])
}
