//! `piezoctl tune --objective noise --method notch-pi|irc-pi|ppf-pi`: the damping
//! design with the smallest predicted RMS position noise at a bandwidth
//! (`--min-bandwidth`) or the largest bandwidth under a noise bound (`--max-noise`),
//! under the bounds the bandwidth design keeps (GM, PM, Ms on the model and with its
//! modes shifted), and the structure's bandwidth / resolution trade-off curve. The
//! design is the library's ([`control::design::noise`]); this module reads the flags
//! and renders it.

use anyhow::{Result, anyhow, bail};
use control::budget::Source;
use control::design::judge::Rig;
use control::design::noise::{
    NoiseDesignReport, NoiseGoal, NoisePoint, design_for_noise, noise_point, tracking_peak_of,
    tradeoff,
};
use control::design::structures::{Method as DMethod, Scales};
use control::design::{DesignOptions, DesignReport, DesignStatus, Response, design, plan};
use control::tuning::noise::NoiseObjective;

use super::TuneArgs;
use super::noise_hunting::rescore_general;
use crate::args::loops::LoopPlant;
use crate::outcome::Failed;
use crate::plot::{self, Panel, Scale};
use crate::render::emit;
use piezo_io::controller_file::{GeneralFile, write_general};

/// The trade-off's lowest bandwidth (a fraction of the bandwidth design's) and points.
pub(super) const CURVE: (f64, usize) = (0.05, 8);

/// One structure on the model: its bandwidth design and trade-off curve.
pub(super) struct Structure {
    pub method: DMethod,
    pub scales: Scales,
    pub coarse: Vec<Response>,
    pub dense: Vec<Response>,
    /// The bandwidth design and its predicted noise and bandwidth.
    pub bandwidth_design: DesignReport,
    pub reference: NoisePoint,
    /// The trade-off, highest bandwidth first.
    pub curve: Vec<NoiseDesignReport>,
}

/// The rig of the damping designs on the plant file's model.
fn rig(args: &TuneArgs, lp: &LoopPlant) -> Rig {
    let spec = &lp.spec;
    Rig {
        actuator: spec.actuator.clone(),
        amplifier: if lp.rig.amplifier {
            spec.amplifier.clone()
        } else {
            None
        },
        sensor_gain: spec.sensor_gain,
        ts_s: args.common.ts_s(),
        u_limits_v: spec.operating_v,
        converters: [None; 3],
    }
}

/// The bandwidth design of `m` treating `modes` modes and its trade-off curve.
pub(super) fn structure(
    args: &TuneArgs,
    lp: &LoopPlant,
    m: DMethod,
    modes: usize,
    sources: &[Source],
) -> Result<Structure> {
    let rig = rig(args, lp);
    let opts = DesignOptions::default();
    let dc = lp
        .rig
        .hp()
        .dcgain()
        .ok_or_else(|| anyhow!("{}: the plant has no finite DC gain", lp.spec.source_name))?;
    let scales = plan::scales(dc, &plan::model_modes(&rig.actuator), modes)?;
    let (coarse, dense) = plan::model_responses(&rig, &opts)?;
    let r = design(m, &scales, &coarse, &dense, &opts)?;
    if r.status != DesignStatus::Met {
        bail!(
            "{}: the {} bandwidth design does not meet its bounds on {}: no trade-off to start from",
            m.name(),
            m.name(),
            lp.spec.source_name
        );
    }
    let ts = args.common.ts_s();
    let mut reference = noise_point(&r, &coarse, &dense, sources)?;
    let (rms, doubtful) = (&mut reference.rms_um, &mut reference.doubtful);
    rescore_general(&r.controller, rms, doubtful, lp, ts, sources)?;
    let mut curve = tradeoff(&r, &scales, &coarse, &dense, &opts, sources, CURVE)?;
    for p in &mut curve {
        rescore_general(
            &p.design.controller,
            &mut p.rms_um,
            &mut p.doubtful,
            lp,
            ts,
            sources,
        )?;
    }
    Ok(Structure {
        method: m,
        scales,
        coarse,
        dense,
        bandwidth_design: r,
        reference,
        curve,
    })
}

/// Run the noise objective for a damping structure.
pub(super) fn run(
    args: &TuneArgs,
    lp: &LoopPlant,
    m: DMethod,
    objective: NoiseObjective,
    sources: &[Source],
) -> Result<()> {
    if !(1..=4).contains(&args.modes) {
        bail!("--modes: {} must be 1..=4", args.modes);
    }
    let s = structure(args, lp, m, args.modes, sources)?;
    // The start: the curve's point nearest the goal on its feasible side.
    let met = s
        .curve
        .iter()
        .filter(|p| p.design.status == DesignStatus::Met);
    let start = match objective {
        NoiseObjective::MinNoise { min_bandwidth_hz } => met
            .filter(|p| p.bandwidth_hz >= min_bandwidth_hz)
            .min_by(|a, b| a.bandwidth_hz.total_cmp(&b.bandwidth_hz)),
        NoiseObjective::MaxBandwidth { max_rms_um } => met
            .filter(|p| p.rms_um <= max_rms_um)
            .max_by(|a, b| a.bandwidth_hz.total_cmp(&b.bandwidth_hz)),
    }
    .map_or(s.bandwidth_design.point.clone(), |p| p.design.point.clone());
    // The tracking peak of the bandwidth design bounds the design (as on the curve).
    let peak = tracking_peak_of(m, &s.scales, &s.bandwidth_design.point, &s.dense)?.max(1.0);
    let goal = NoiseGoal {
        objective,
        sources,
        max_tracking_peak: Some(peak),
    };
    let opts = DesignOptions::default();
    let mut d = design_for_noise(m, &s.scales, &s.coarse, &s.dense, &opts, &goal, &start)?;
    let ts = args.common.ts_s();
    rescore_general(
        &d.design.controller,
        &mut d.rms_um,
        &mut d.doubtful,
        lp,
        ts,
        sources,
    )?;
    // The optimiser held a noise bound on the white figure; the hunting's may exceed it.
    let over_bound = match objective {
        NoiseObjective::MaxBandwidth { max_rms_um } => d.rms_um > max_rms_um,
        NoiseObjective::MinNoise { .. } => false,
    };
    let met = d.design.status == DesignStatus::Met && !over_bound;
    let mut written = None;
    if let (Some(out), true) = (&args.output, met) {
        let inputs: Vec<&std::path::Path> = args.plant.as_deref().into_iter().collect();
        let source = format!(
            "piezoctl tune --objective noise --method {}: predicted {:.4} nm RMS at {:.2} Hz under the bounds of the bandwidth design (GM, PM, Ms nominal and with the modes shifted -15 %/+15 %)",
            m.name(),
            d.rms_um * 1e3,
            d.bandwidth_hz
        );
        let name = format!("noise-aware {} (issue 16)", m.name());
        write_general(
            out,
            &inputs,
            &GeneralFile::new(&d.design.controller, &name, &source, ts)?,
        )?;
        written = Some(out.display().to_string());
    }
    if args.common.json {
        let v = serde_json::json!({
            "method": m.name(),
            "objective": objective_json(&objective),
            "status": status_text(&d.design.status),
            "design": point_json(&d),
            "bandwidth_design": reference_json(&s),
            "tradeoff": s.curve.iter().map(point_json).collect::<Vec<_>>(),
            "output": written,
        });
        emit(&format!("{}\n", serde_json::to_string_pretty(&v)?))?;
    } else {
        emit(&text(
            &s,
            &d,
            &objective,
            written.as_deref(),
            args.common.quantization,
        ))?;
    }
    if let Some(p) = &args.common.plot {
        let sr = series(&[&s])?;
        let mut panel = Panel::new(
            "bandwidth / resolution trade-off (smallest predicted noise at each bandwidth)",
            "closed-loop bandwidth (Hz)",
            "position noise RMS (nm)",
        );
        panel.x_scale = Scale::Log;
        let mut panel = add_series(panel, &sr, &[0]);
        panel.marks.push(plot::Mark {
            label: format!("{} design", m.name()),
            at: (d.bandwidth_hz, d.rms_um * 1e3),
            color: 3,
        });
        plot::draw(p, &[panel])?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    if over_bound {
        return Err(Failed::new(format!(
            "noise-aware {}: the DAC's hunting predicts {:.4} nm RMS, above the --max-noise bound the design held on the white model",
            m.name(),
            d.rms_um * 1e3
        ))
        .into());
    }
    if !met {
        return Err(Failed::new(format!(
            "noise-aware {}: {}",
            m.name(),
            status_text(&d.design.status)
        ))
        .into());
    }
    if !d.doubtful.is_empty() {
        return Err(Failed::new(format!(
            "noise-aware {}: {} quantiser(s) too coarse for the white model: the predicted noise is no prediction (run simulate --noise --quantization)",
            m.name(),
            d.doubtful.len()
        ))
        .into());
    }
    Ok(())
}

fn status_text(s: &DesignStatus) -> String {
    match s {
        DesignStatus::Met => "met".into(),
        DesignStatus::BoundsNotMet(why) => format!("not met: {why}"),
    }
}

fn objective_json(o: &NoiseObjective) -> serde_json::Value {
    match o {
        NoiseObjective::MinNoise { min_bandwidth_hz } => {
            serde_json::json!({"kind": "min_noise", "min_bandwidth_hz": min_bandwidth_hz})
        }
        NoiseObjective::MaxBandwidth { max_rms_um } => {
            serde_json::json!({"kind": "max_bandwidth", "max_rms_nm": max_rms_um * 1e3})
        }
    }
}

fn params_json(p: &[(String, f64)]) -> Vec<serde_json::Value> {
    p.iter()
        .map(|(n, v)| serde_json::json!({"name": n, "value": v}))
        .collect()
}

/// A point of a trade-off or a design, keys with units.
pub(super) fn point_json(d: &NoiseDesignReport) -> serde_json::Value {
    serde_json::json!({
        "bandwidth_hz": d.bandwidth_hz,
        "rms_nm": d.rms_um * 1e3,
        "resolution_6sigma_nm": d.rms_um * 6e3,
        "status": status_text(&d.design.status),
        "prediction": d.doubtful.is_empty(),
        "parameters": params_json(&d.design.parameters),
    })
}

/// The bandwidth design's point.
pub(super) fn reference_json(s: &Structure) -> serde_json::Value {
    let r = &s.reference;
    serde_json::json!({
        "bandwidth_hz": r.bandwidth_hz,
        "rms_nm": r.rms_um * 1e3,
        "resolution_6sigma_nm": r.rms_um * 6e3,
        "prediction": r.doubtful.is_empty(),
        "parameters": params_json(&s.bandwidth_design.parameters),
    })
}

/// The trade-off table of a structure as text.
pub(super) fn curve_text(s: &Structure) -> String {
    let (rms, bw) = (s.reference.rms_um, s.reference.bandwidth_hz);
    let mut out = format!(
        "  {} trade-off (smallest predicted noise at each bandwidth; its bandwidth design: {:.2} Hz, {:.4} nm RMS):\n    bandwidth (Hz)   RMS (nm)   6 sigma (nm)   status\n",
        s.method.name(),
        bw,
        rms * 1e3
    );
    for p in &s.curve {
        out += &format!(
            "    {:>14.2}   {:>8.4}   {:>12.4}   {}\n",
            p.bandwidth_hz,
            p.rms_um * 1e3,
            p.rms_um * 6e3,
            status_text(&p.design.status)
        );
    }
    out
}

fn text(
    s: &Structure,
    d: &NoiseDesignReport,
    o: &NoiseObjective,
    written: Option<&str>,
    quantization: bool,
) -> String {
    let goal = match o {
        NoiseObjective::MinNoise { min_bandwidth_hz } => {
            format!("smallest predicted noise with bandwidth >= {min_bandwidth_hz:.2} Hz")
        }
        NoiseObjective::MaxBandwidth { max_rms_um } => format!(
            "largest bandwidth with predicted noise <= {:.4} nm RMS",
            max_rms_um * 1e3
        ),
    };
    let mut out = format!(
        "tune --objective noise --method {}: {goal}, under the bandwidth design's bounds (GM >= 6 dB, PM >= 45 deg, Ms <= 1.6 nominal; GM >= 4 dB, PM >= 35 deg, Ms <= 3 with the modes shifted -15 %/+15 %; sampled loop; sources: the plant file's noise and disturbance{})\n",
        s.method.name(),
        if quantization {
            " and converters"
        } else {
            ", converters off (give --quantization)"
        }
    );
    out += &format!(
        "  status: {} ({} evaluations)\n  design: {:.4} nm RMS (6 sigma {:.4} nm) at {:.2} Hz\n",
        status_text(&d.design.status),
        d.design.evaluations,
        d.rms_um * 1e3,
        d.rms_um * 6e3,
        d.bandwidth_hz
    );
    for (n, v) in &d.design.parameters {
        out += &format!("    {n}: {v:.6}\n");
    }
    for (name, steps) in &d.doubtful {
        out += &format!(
            "  warning: {name}: its signal moves by {steps:.3} steps RMS, too little for white quantisation error: the noise figures are no prediction\n"
        );
    }
    out += &curve_text(s);
    match written {
        Some(p) => out += &format!("controller written to {p}\n"),
        None => out += "(controller not written: give -o FILE.toml)\n",
    }
    out
}

/// A structure's curve for a plot: name, bandwidths (Hz), RMS (nm), and its bandwidth
/// design's point (Hz, nm).
pub(super) type Series = (String, Vec<f64>, Vec<f64>, (f64, f64));

/// The trade-off curves of `structures`, for [`add_series`].
pub(super) fn series(structures: &[&Structure]) -> Result<Vec<Series>> {
    structures
        .iter()
        .map(|s| {
            let pts: Vec<&NoiseDesignReport> = s
                .curve
                .iter()
                .filter(|p| p.design.status == DesignStatus::Met)
                .collect();
            if pts.is_empty() {
                bail!("--plot: no {} design meets its bounds", s.method.name());
            }
            Ok((
                s.method.name().to_string(),
                pts.iter().map(|p| p.bandwidth_hz).collect(),
                pts.iter().map(|p| p.rms_um * 1e3).collect(),
                (s.reference.bandwidth_hz, s.reference.rms_um * 1e3),
            ))
        })
        .collect()
}

/// Each series as a line (RMS) and its bandwidth design as a mark.
pub(super) fn add_series<'a>(
    mut panel: Panel<'a>,
    series: &'a [Series],
    colors: &[usize],
) -> Panel<'a> {
    for (i, (name, bw, rms, at)) in series.iter().enumerate() {
        let color = colors[i % colors.len()];
        panel = panel.line(format!("{name} (noise-aware)"), bw, rms, color);
        panel.marks.push(plot::Mark {
            label: format!("{name} bandwidth design"),
            at: *at,
            color,
        });
    }
    panel
}
