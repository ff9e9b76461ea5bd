//! `tune --method notch-pi|irc-pi|ppf-pi`: a damping and tracking controller designed
//! on the model (or on measured responses, `--frf` repeated), judged on the loop that
//! runs beside the ZN-PI, ISE-PI and Ms designs (control::design), written in the
//! general controller form.

use std::path::Path;

use anyhow::{Result, anyhow, bail};
use control::controller::Controller;
use control::design::judge::{self, Judgement, Rig};
use control::design::optimize::{Binding, binding};
use control::design::responses::ModalModel;
use control::design::structures::{Method as DMethod, ModeTarget, Scales};
use control::design::{DesignOptions, DesignReport, DesignStatus, design, plan};
use control::sampled::Trace;
use control::tuning::ms::{self, MsOptions};
use serde::Serialize;
use sysid::modal::{ModalOptions, ModalReport, modes};

use super::{Method, TuneArgs};
use crate::args::loops::LoopPlant;
use crate::outcome::Failed;
use crate::plot::{self, Panel, Scale};
use crate::render::emit;
use piezo_io::controller_file::{GeneralFile, controller_source, load_controller, write_general};
use piezo_io::frf_file::read_frf;

/// The JSON of a damping design.
#[derive(Serialize)]
struct DampingJson<'a> {
    method: &'static str,
    plant: &'a str,
    modes_from: String,
    modes: &'a [ModeTarget],
    modal_fits: &'a [ModalReport],
    design: &'a DesignReport,
    binding: &'a [Binding],
    converters: &'static str,
    /// How many modes the reported design treats.
    treated_modes: usize,
    /// Why the reported design treats more modes than asked (`--quantization`).
    preferred: Option<String>,
    step_um: f64,
    table: &'a [Judgement],
    output: Option<String>,
}

/// The modes, scales and responses from the model or the measured responses.
struct Basis {
    modes: Vec<ModeTarget>,
    modes_from: String,
    fits: Vec<ModalReport>,
    scales: control::design::structures::Scales,
    coarse: Vec<control::design::Response>,
    dense: Vec<control::design::Response>,
}

fn basis(args: &TuneArgs, lp: &LoopPlant, rig: &Rig, opts: &DesignOptions) -> Result<Basis> {
    if args.frf.is_empty() {
        let modes = plan::model_modes(&rig.actuator);
        let dc =
            lp.rig.hp().dcgain().ok_or_else(|| {
                anyhow!("{}: the plant has no finite DC gain", lp.spec.source_name)
            })?;
        let scales = plan::scales(dc, &modes, args.modes)?;
        let (coarse, dense) = plan::model_responses(rig, opts)?;
        return Ok(Basis {
            modes,
            modes_from: format!("the model ({})", lp.spec.source_name),
            fits: vec![],
            scales,
            coarse,
            dense,
        });
    }
    let amp = if args.frf_with_amplifier {
        None
    } else {
        rig.amplifier.as_ref()
    };
    let mut fits = Vec::new();
    let mut resp = Vec::new();
    for p in &args.frf {
        let frf = read_frf(p)?;
        let fit = modes(&frf, &ModalOptions::default())
            .map_err(|e| anyhow!("--frf {}: {e}", p.display()))?;
        let mm = ModalModel {
            modes: fit
                .modes
                .iter()
                .map(|m| (m.f_hz, m.damping, m.residue, m.residue_velocity))
                .collect(),
            feedthrough: fit.feedthrough,
        };
        let name = p.display().to_string();
        resp.extend(
            plan::frf_responses(&name, &frf, amp, &mm, rig.ts_s, opts)
                .map_err(|e| anyhow!("--frf {name}: {e}"))?,
        );
        fits.push(fit);
    }
    let first = &fits[0];
    let modes: Vec<ModeTarget> = first
        .modes
        .iter()
        .map(|m| ModeTarget {
            f_hz: m.f_hz,
            damping: m.damping,
        })
        .collect();
    let scales = plan::scales(first.low_frequency.re, &modes, args.modes)
        .map_err(|e| anyhow!("--frf {}: {e}", args.frf[0].display()))?;
    Ok(Basis {
        modes,
        modes_from: format!("the modal fit of {}", args.frf[0].display()),
        fits,
        scales,
        coarse: resp.clone(),
        dense: resp,
    })
}

/// The ZN-PI (Eq 5.6), ISE-PI (Eq 4.6) and Ms/Mt PI beside the design.
fn comparisons(lp: &LoopPlant) -> Result<Vec<(String, Controller)>> {
    let mut out = Vec::new();
    for name in ["zn-pi", "ise-pi"] {
        let spec = load_controller(&controller_source(name)?)?;
        out.push((spec.name, Controller::from_pid(&spec.pid)));
    }
    if let Ok(r) = ms::ms_design(&lp.rig.hp(), &MsOptions::default()) {
        out.push((
            "Ms/Mt PI (Ms 1.4, Mt 1.4)".into(),
            Controller::from_pid(&r.pid),
        ));
    }
    Ok(out)
}

fn opt(v: Option<f64>, prec: usize) -> String {
    v.map_or("inf".into(), |x| format!("{x:.prec$}"))
}

fn ms_or(v: Option<f64>) -> String {
    v.map_or("-".into(), |x| format!("{:.3}", x * 1e3))
}

/// The design table as text.
fn table_text(rows: &[Judgement]) -> String {
    let mut s = format!(
        "  {:<34} {:<12} {:>9} {:>7} {:>7} {:>6} {:>6} {:>7} {:>8} {:>9} {:>7} {:>15}\n",
        "design",
        "case",
        "bw (Hz)",
        "GM (dB)",
        "PM (deg)",
        "Ms",
        "Mt",
        "stable",
        "rise (ms)",
        "settle (ms)",
        "OS (%)",
        "voltage (V)"
    );
    for j in rows {
        for c in &j.cases {
            let st = c.step.step.as_ref();
            s.push_str(&format!(
                "  {:<34} {:<12} {:>9} {:>7} {:>7} {:>6.3} {:>6.3} {:>7} {:>8} {:>9} {:>7} {:>15}\n",
                j.name.chars().take(34).collect::<String>(),
                c.name,
                opt(c.bandwidth_hz, 1),
                opt(c.margins.gain_margin_db, 2),
                opt(c.margins.phase_margin_deg, 1),
                c.margins.ms.value,
                c.margins.mt.value,
                if c.margins.closed_loop.stable { "yes" } else { "NO" },
                ms_or(st.and_then(|x| x.rise_time_s)),
                match st {
                    Some(x) if x.settling_time_s.is_none() => "none".into(),
                    _ => ms_or(st.and_then(|x| x.settling_time_s)),
                },
                st.map_or("-".into(), |x| format!("{:.1}", x.overshoot_pct)),
                format!("{:.1}..{:.1}", c.step.u_min_v, c.step.u_max_v)
            ));
        }
    }
    if rows.iter().flat_map(|j| &j.cases).any(|c| {
        c.step
            .step
            .as_ref()
            .is_some_and(|x| x.settling_time_s.is_none())
    }) {
        s.push_str(&format!(
            "  settle none: the step does not settle within the run (outside the 2 % band within its last {:.0} %)\n",
            100.0 * control::stepinfo::SETTLED_SHARE
        ));
    }
    if rows.iter().flat_map(|j| &j.cases).any(|c| {
        c.margins.closed_loop.stable && c.margins.phase_margin_deg.is_some_and(|p| p < 0.0)
    }) {
        s.push_str(
            "  PM < 0 on a stable loop: that crossover's phase is past -180 deg, so its margin is |PM| of phase lead (the bounds are on |PM|)\n",
        );
    }
    s
}

fn crossings_text(j: &Judgement) -> String {
    let mut s = String::new();
    for c in &j.cases {
        let g: Vec<String> = c
            .margins
            .gain_crossovers
            .iter()
            .map(|x| {
                format!(
                    "{:.1} Hz ({:.1} deg)",
                    x.crossover.f_hz, x.crossover.phase_margin_deg
                )
            })
            .collect();
        let p: Vec<String> = c
            .margins
            .phase_crossovers
            .iter()
            .map(|x| format!("{:.1} Hz ({:.2} dB)", x.f_hz, x.gain_margin_db))
            .collect();
        s.push_str(&format!(
            "  {}: gain crossovers {}; phase crossovers {}\n",
            c.name,
            g.join(", "),
            p.join(", ")
        ));
    }
    s
}

fn draw(path: &Path, c: &Controller, rig: &Rig, traces: &[(String, Trace)]) -> Result<()> {
    let b = judge::bode(c, rig)?;
    let mag = Panel {
        x_scale: Scale::Log,
        ..Panel::new("Bode magnitude (sampled loop)", "frequency (Hz)", "dB")
    }
    .line("plant H P", &b.f_hz, &b.plant_db, 0)
    .line("damped plant", &b.f_hz, &b.damped_db, 1)
    .line("loop L", &b.f_hz, &b.loop_db, 2);
    let ph = Panel {
        x_scale: Scale::Log,
        ..Panel::new("loop phase", "frequency (Hz)", "deg")
    }
    .line("arg L", &b.f_hz, &b.loop_phase_deg, 2);
    let ms: Vec<Vec<f64>> = traces
        .iter()
        .map(|(_, t)| t.t_s.iter().map(|x| x * 1e3).collect())
        .collect();
    let mut step = Panel::new("1 um step (model)", "time (ms)", "position (um)");
    let mut volt = Panel::new("voltage", "time (ms)", "V");
    for (i, (name, t)) in traces.iter().enumerate() {
        step = step.line(name.clone(), &ms[i], &t.position_um, i);
        volt = volt.line(name.clone(), &ms[i], &t.voltage_v, i);
    }
    plot::draw(path, &[mag, ph, step, volt])
}

/// A design the quantised step settles with: `m` treating one more mode than `b`'s
/// scales, then two, ... (up to every lightly damped mode, at most 4), the first that
/// meets the bounds and whose step settles (docs/design.md: a one-LSB limit cycle rings
/// an untreated mode), with why it is preferred.
#[allow(clippy::type_complexity)]
fn more_modes(
    m: DMethod,
    b: &Basis,
    opts: &DesignOptions,
    rig: &Rig,
    alphas: &[f64],
    (step, dur, plot): (f64, f64, bool),
) -> Result<Option<(DesignReport, Judgement, Option<Trace>, Scales, String)>> {
    let n0 = b.scales.modes.len();
    for n in (n0 + 1)..=b.modes.len().min(4) {
        let sc = Scales {
            modes: b.modes[..n].to_vec(),
            ..b.scales.clone()
        };
        let r = design(m, &sc, &b.coarse, &b.dense, opts)?;
        if r.status != DesignStatus::Met {
            continue;
        }
        let (j, t) = judge::judge(m.name(), &r.controller, rig, alphas, step, dur, plot)?;
        if judge::settles(&j) {
            let why = format!(
                "with {n0} treated mode(s) the quantised step does not settle within the run; treating {n} settles it: that design is reported"
            );
            return Ok(Some((r, j, t, sc, why)));
        }
    }
    Ok(None)
}

/// Run a damping design.
pub(super) fn run(args: &TuneArgs, lp: &LoopPlant) -> Result<()> {
    let m = match args.method {
        Method::NotchPi => DMethod::NotchPi,
        Method::IrcPi => DMethod::IrcPi,
        Method::PpfPi => DMethod::PpfPi,
        _ => bail!("not a damping design"),
    };
    if !(1..=4).contains(&args.modes) {
        bail!("--modes: {} must be 1..=4", args.modes);
    }
    let spec = &lp.spec;
    let rig = Rig {
        actuator: spec.actuator.clone(),
        amplifier: if lp.rig.amplifier {
            spec.amplifier.clone()
        } else {
            None
        },
        sensor_gain: spec.sensor_gain,
        ts_s: args.common.ts_s(),
        u_limits_v: spec.operating_v,
        converters: if args.common.quantization {
            [spec.dac, spec.decoder, spec.adc]
        } else {
            [None; 3]
        },
    };
    let opts = DesignOptions::default();
    let mut b = basis(args, lp, &rig, &opts)?;
    let mut r = design(m, &b.scales, &b.coarse, &b.dense, &opts)?;
    let alphas = [1.0, plan::SHIFTS[0], plan::SHIFTS[1]];
    let step = args.common.step;
    let plot = args.common.plot.is_some();
    let mut rows = Vec::new();
    let mut traces = Vec::new();
    let dur = args.common.duration.unwrap_or(0.01);
    let (mut j, mut t) = judge::judge(m.name(), &r.controller, &rig, &alphas, step, dur, plot)?;
    // With the converters, a design whose step does not settle gives way to the same
    // structure treating one more mode, when that meets the bounds and settles.
    let mut preferred = None;
    if args.common.quantization && m != DMethod::IrcPi && !judge::settles(&j) {
        if let Some((r2, j2, t2, sc, why)) =
            more_modes(m, &b, &opts, &rig, &alphas, (step, dur, plot))?
        {
            (r, j, t, b.scales, preferred) = (r2, j2, t2, sc, Some(why));
        }
    }
    let bind = binding(&r, &b.dense);
    rows.push(j);
    traces.extend(t.map(|t| (m.name().to_string(), t)));
    for (name, c) in comparisons(lp)? {
        let (j, t) = judge::judge(
            &name,
            &c,
            &rig,
            &alphas,
            step,
            args.common.duration.unwrap_or(0.06),
            plot,
        )?;
        rows.push(j);
        traces.extend(t.map(|t| (name.clone(), t)));
    }
    let mut written = None;
    if let Some(out) = &args.output {
        let mut inputs: Vec<&Path> = args.frf.iter().map(|p| p.as_path()).collect();
        inputs.extend(args.plant.as_deref());
        let source = format!(
            "piezoctl tune --method {} on {} (modes from {}): largest sampled-loop bandwidth with GM >= {} dB, PM >= {} deg, Ms <= {} nominal and GM >= {} dB, PM >= {} deg with the modes shifted -15 %/+15 %",
            m.name(),
            spec.source_name,
            b.modes_from,
            opts.nominal.gm_db,
            opts.nominal.pm_deg,
            opts.nominal.ms.unwrap_or(f64::INFINITY),
            opts.perturbed.gm_db,
            opts.perturbed.pm_deg
        );
        let file = GeneralFile::new(&r.controller, m.name(), &source, rig.ts_s)?;
        write_general(out, &inputs, &file)?;
        written = Some(out.display().to_string());
    }
    let converters = if args.common.quantization {
        "the plant file's converters"
    } else {
        "ideal"
    };
    if args.common.json {
        let j = DampingJson {
            method: m.name(),
            plant: &spec.source_name,
            modes_from: b.modes_from.clone(),
            modes: &b.modes,
            modal_fits: &b.fits,
            design: &r,
            binding: &bind,
            converters,
            step_um: step,
            table: &rows,
            output: written.clone(),
            treated_modes: b.scales.modes.len(),
            preferred: preferred.clone(),
        };
        emit(&format!("{}\n", serde_json::to_string_pretty(&j)?))?;
    } else {
        emit(&text(
            m,
            args,
            &b,
            &r,
            &bind,
            &rows,
            converters,
            rig.u_limits_v,
            written.as_deref(),
            preferred.as_deref(),
        ))?;
    }
    if let Some(p) = &args.common.plot {
        draw(p, &r.controller, &rig, &traces)?;
        if !args.common.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    let unstable = rows[0].cases.iter().any(|c| !c.margins.closed_loop.stable);
    match (&r.status, unstable) {
        (DesignStatus::Met, false) => Ok(()),
        (DesignStatus::BoundsNotMet(why), _) => {
            Err(Failed::new(format!("{}: {why}", m.name())).into())
        }
        (_, true) => Err(Failed::new(format!(
            "{}: the sampled loop is UNSTABLE on one of the judged cases",
            m.name()
        ))
        .into()),
    }
}

#[allow(clippy::too_many_arguments)]
fn text(
    m: DMethod,
    args: &TuneArgs,
    b: &Basis,
    r: &DesignReport,
    bind: &[Binding],
    rows: &[Judgement],
    converters: &str,
    limits: (f64, f64),
    written: Option<&str>,
    preferred: Option<&str>,
) -> String {
    let mut s = format!("piezoctl tune --method {}\n", m.name());
    s.push_str(&format!("  modes from {}:\n", b.modes_from));
    for (i, md) in b.modes.iter().enumerate() {
        let fit = b.fits.first().and_then(|f| f.modes.get(i));
        s.push_str(&format!(
            "    mode {}: {:.1} Hz, damping {:.4}{}{}\n",
            i + 1,
            md.f_hz,
            md.damping,
            fit.map_or(String::new(), |f| format!(
                ", residue {:.4e} (um/V)(rad/s)^2, static {:.4} um/V, peak coherence {:.3}",
                f.residue, f.static_gain, f.peak_coherence
            )),
            if i < b.scales.modes.len() {
                " (treated)"
            } else {
                ""
            }
        ));
    }
    for (f, p) in b.fits.iter().zip(&args.frf) {
        s.push_str(&format!(
            "  modal fit of {}: {} modes on {} coherent bins, relative RMS error {:.3}\n",
            p.display(),
            f.modes.len(),
            f.bins_used,
            f.fit_error
        ));
    }
    s.push_str(&format!(
        "  design: {} after {} evaluations in {} round(s); responses: {}\n",
        match &r.status {
            DesignStatus::Met => "every bound met".to_string(),
            DesignStatus::BoundsNotMet(w) => format!("BOUNDS NOT MET ({w})"),
        },
        r.evaluations,
        r.rounds,
        b.dense
            .iter()
            .map(|x| x.name.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    ));
    if let Some(p) = preferred {
        s.push_str(&format!("  note: {p}\n"));
    }
    s.push_str("  parameters (start -> designed):\n");
    for ((n, v0), (_, v)) in r.start_parameters.iter().zip(&r.parameters) {
        s.push_str(&format!("    {n:<34} {v0:>14.6} -> {v:>14.6}\n"));
    }
    s.push_str("  what holds it (bounds within 3 %):\n");
    if bind.is_empty() {
        s.push_str("    none within 3 %: the optimiser stopped on the bandwidth itself\n");
    }
    for x in bind {
        s.push_str(&format!(
            "    {} {} = {:.3} (bound {}) at {:.1} Hz\n",
            x.response, x.bound, x.value, x.limit, x.f_hz
        ));
    }
    s.push_str(&format!(
        "--- design table: the sampled loop at {:.0} Hz (ZOH plant, limits {:.0}..{:.0} V, converters {}), {} um step ---\n",
        args.common.rate_hz,
        limits.0,
        limits.1,
        converters,
        args.common.step
    ));
    s.push_str(&table_text(rows));
    s.push_str(&format!("--- every crossing of {} ---\n", m.name()));
    s.push_str(&crossings_text(&rows[0]));
    match written {
        Some(p) => s.push_str(&format!("controller written to {p}\n")),
        None => s.push_str("(controller not written: give -o FILE.toml)\n"),
    }
    s
}
