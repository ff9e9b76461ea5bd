//! `piezoctl budget`: the noise budget of the sampled loop (Fleming 2014): each noise
//! source of the plant file through its path to the position, in nm RMS, the total and
//! the 6-sigma resolution, the cumulative RMS against frequency. The budget itself is
//! the library's ([`control::budget`]); this module reads the files and renders it.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use control::budget::limit_cycle::{self, HuntingOptions, LimitCycle};
use control::budget::{Budget, BudgetLoop, budget};
use control::loops::Cut;
use control::sampled::LoopConfig;
use control::sampled::general::GeneralLoop;
use control::sampled::margins::SampledLoop;

use crate::args::loops::load_loop_plant;
use crate::plot::{self, Panel, Scale};
use crate::render::emit;
use crate::units;
use piezo_io::controller_file::{self, ControllerLaw};

/// Arguments of `piezoctl budget`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::BUDGET)]
pub struct BudgetArgs {
    /// Plant file (TOML), or `thesis` / `thesis-bj`. Default: the embedded thesis plant;
    /// its [noise], [disturbance], [dac], [decoder] and [adc] tables are the sources.
    pub model: Option<PathBuf>,
    /// Controller: a file (PID family, or a general one: 2-DOF, notch-PI, IRC-PI, PPF-PI,
    /// budgeted through its Cy) or an embedded one (zn-pi, ise-pi, pi-d). Default: zn-pi.
    #[arg(long, default_value = "zn-pi")]
    pub controller: String,
    /// Controller rate with unit (`50kHz`) or its period (`20us`).
    #[arg(long, default_value = "50kHz", value_parser = units::loop_rate_hz)]
    pub rate: f64,
    /// Leave out the plant file's amplifier.
    #[arg(long)]
    pub no_amplifier: bool,
    /// Print the budget as JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Draw the cumulative RMS against frequency, per source and in total (.png/.svg).
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Run `piezoctl budget`.
pub fn run(a: &BudgetArgs) -> Result<()> {
    let lp = load_loop_plant(a.model.as_deref(), a.no_amplifier)?;
    let src = controller_file::controller_source(&a.controller)?;
    let c = controller_file::load_any_controller(&src)?;
    let ts = 1.0 / a.rate;
    c.check_rate(ts, "--rate")?;
    let context = || format!("{} under {}", lp.spec.source_name, c.source_name);
    // A PID-family file through its own law (derivative on the measurement included); a
    // general one (2-DOF, notch-PI, IRC-PI, PPF-PI) through its Cy.
    let bl = match &c.law {
        ControllerLaw::Pid(pid) => {
            let s = SampledLoop::new(&lp.rig.p_ss, lp.rig.sensor_gain, pid, Cut::Error, ts)
                .with_context(context)?;
            BudgetLoop::of_sampled(&s)?
        }
        ControllerLaw::General(g) => {
            let law = g.realise(ts).with_context(context)?;
            let gl =
                GeneralLoop::new(&lp.rig.p_ss, lp.rig.sensor_gain, &law).with_context(context)?;
            BudgetLoop::of_general(&gl)?
        }
    };
    let sources = lp
        .spec
        .noise_sources(&lp.rig.p_ss, lp.rig.sensor_gain, lp.rig.converters, ts)?;
    if sources.is_empty() {
        bail!(
            "{}: the plant file has no noise source ([noise], [disturbance], [dac], [decoder] or [adc]): there is nothing to budget",
            lp.spec.source_name
        );
    }
    let b = budget(&bl, &sources)
        .with_context(|| format!("{} under {}", lp.spec.source_name, c.name))?;
    // A DAC the white model flags: the loop's hunting, by quasi-static averaging.
    let cfg = LoopConfig {
        noise: lp.spec.sensor_noise(ts)?,
        disturbance: lp.spec.disturbance,
        amplifier_v_per_rthz: lp.spec.amplifier_v_per_rthz,
        ..lp.rig.loop_config(ts)
    };
    let opts = HuntingOptions::default();
    let (b, lc) =
        limit_cycle::budget(&bl, &sources, b, &cfg, &c.drive(), &opts).with_context(|| {
            format!(
                "{} under {}: the DAC's hunting",
                lp.spec.source_name, c.name
            )
        })?;
    if a.json {
        let mut j = json(&b, &c.law, &c.name, ts);
        j["limit_cycle"] = lc
            .as_ref()
            .map_or(serde_json::Value::Null, |l| lc_json(l, &cfg));
        emit(&format!("{}\n", serde_json::to_string_pretty(&j)?))?;
    } else {
        let mut t = text(&b, &lp.spec.name, &c.name, ts);
        if let Some(l) = &lc {
            t += &lc_text(l, &cfg);
        }
        emit(&t)?;
    }
    if let Some(p) = &a.plot {
        figure(p, &b, &c.name)?;
        if !a.json {
            emit(&format!("plot written to {}\n", p.display()))?;
        }
    }
    Ok(())
}

/// The lowest frequency below which `share` of the total variance lies (Hz).
fn below(b: &Budget, share: f64) -> Option<f64> {
    let total = b.cumulative_um.last()?.powi(2);
    b.freqs_hz
        .iter()
        .zip(&b.cumulative_um)
        .find(|(_, c)| c.powi(2) >= share * total)
        .map(|(f, _)| *f)
}

fn text(b: &Budget, plant: &str, controller: &str, ts: f64) -> String {
    let mut s = format!(
        "piezoctl budget: position noise of the sampled loop at {} kHz\n  plant:      {plant}\n  controller: {controller}\n\n",
        1e-3 / ts
    );
    s += &format!(
        "  {:<52} {:>5}  {:>9}  {:>6}\n",
        "source", "path", "RMS (nm)", "share"
    );
    let var = b.total_rms_um.powi(2);
    for src in &b.sources {
        let share = if var > 0.0 {
            100.0 * src.rms_um.powi(2) / var
        } else {
            0.0
        };
        s += &format!(
            "  {:<52} {:>5}  {:>9.4}  {:>5.1} %\n",
            src.name,
            src.path.transfer(),
            src.rms_um * 1e3,
            share
        );
    }
    s += &format!(
        "  {:<52} {:>5}  {:>9.4}  {:>5.1} %\n",
        "total (independent sources)",
        "",
        b.total_rms_um * 1e3,
        100.0
    );
    s += &format!(
        "\n  resolution (6 sigma, Fleming 2014): {:.4} nm\n",
        b.resolution_6sigma_um() * 1e3
    );
    if let (Some(f50), Some(f90)) = (below(b, 0.5), below(b, 0.9)) {
        s += &format!(
            "  half of the variance lies below {}, 90 % below {}\n",
            hz(f50),
            hz(f90)
        );
    }
    for (name, steps) in &b.doubtful {
        s += &format!(
            "  warning: {name}: the signal it quantises moves by {steps:.3} steps RMS, too little for white quantisation error; the figure above is then not a prediction (the error may be a constant or a limit cycle: run simulate --noise --quantization)\n"
        );
    }
    s += "  the floor disturbance is its expected power over the amplitude and frequency it is drawn with; a converter's steps are taken as white, lsb^2/12, unless a limit cycle is named below\n";
    s
}

/// The hunting's lines of the text report.
fn lc_text(l: &LimitCycle, cfg: &LoopConfig) -> String {
    let h = &l.table;
    let mut s = format!(
        "  the DAC hunts between two levels (a limit cycle, {:.1} nm steps): its share is the loop's orbit at constant level averaged over the floor disturbance ({} levels, build-up {:.1} ms",
        h.step_um * 1e3,
        h.levels.len(),
        h.build_up_s * 1e3
    );
    if let Some(d) = &cfg.disturbance {
        s += &format!(
            ", the level moves {:.2} steps/s, {:.3} crossings per build-up",
            h.level_speed(d),
            h.crossings_per_build_up(d)
        );
    }
    s += ")\n";
    if let Some(why) = &l.not_valid {
        s += &format!("  warning: DAC limit cycle: {why}; the total is then not a prediction\n");
    }
    s
}

/// The hunting's JSON object.
fn lc_json(l: &LimitCycle, cfg: &LoopConfig) -> serde_json::Value {
    let h = &l.table;
    serde_json::json!({
        "dac_rms_nm": l.dac_rms_um * 1e3,
        "step_nm": h.step_um * 1e3,
        "levels": h.levels.len(),
        "build_up_s": h.build_up_s,
        "level_speed_steps_per_s": cfg.disturbance.as_ref().map(|d| h.level_speed(d)),
        "crossings_per_build_up": cfg.disturbance.as_ref().map(|d| h.crossings_per_build_up(d)),
        "table_error": h.table_error,
        "quasi_static": l.not_valid.is_none(),
        "not_valid": l.not_valid,
    })
}

fn hz(f: f64) -> String {
    if f >= 1e3 {
        format!("{:.3} kHz", f / 1e3)
    } else {
        format!("{f:.3} Hz")
    }
}

fn json(b: &Budget, law: &ControllerLaw, name: &str, ts: f64) -> serde_json::Value {
    let controller = match law {
        ControllerLaw::Pid(pid) => {
            serde_json::json!({ "name": name, "kp": pid.kp, "ki": pid.ki, "kd": pid.kd })
        }
        ControllerLaw::General(_) => serde_json::json!({ "name": name, "kind": "general" }),
    };
    serde_json::json!({
        "ts_s": ts,
        "controller": controller,
        "total_rms_nm": b.total_rms_um * 1e3,
        // False when a quantiser is too coarse for the white model: the figures are then
        // the white model's, not a prediction of the loop.
        "prediction": b.doubtful.is_empty(),
        "resolution_6sigma_nm": b.resolution_6sigma_um() * 1e3,
        "half_variance_below_hz": below(b, 0.5),
        "command_rms_v": b.command_rms_v,
        "doubtful_quantisers": b.doubtful.iter().map(|(n, steps)| serde_json::json!({"name": n, "rms_steps": steps})).collect::<Vec<_>>(),
        "sources": b.sources.iter().map(|s| serde_json::json!({
            "name": s.name,
            "path": s.path.transfer(),
            "rms_nm": s.rms_um * 1e3,
        })).collect::<Vec<_>>(),
    })
}

fn figure(path: &std::path::Path, b: &Budget, controller: &str) -> Result<()> {
    let nm = |v: &[f64]| v.iter().map(|x| x * 1e3).collect::<Vec<_>>();
    let curves: Vec<Vec<f64>> = b.sources.iter().map(|s| nm(&s.cumulative_um)).collect();
    let total = nm(&b.cumulative_um);
    // A quantiser too coarse for the white model makes the total no prediction: say so.
    let caveat = if b.doubtful.is_empty() {
        String::new()
    } else {
        format!(
            "; not a prediction ({} quantiser(s) not white)",
            b.doubtful.len()
        )
    };
    let mut p = Panel::new(
        format!(
            "{controller}: {:.3} nm RMS, 6 sigma {:.3} nm{caveat}",
            b.total_rms_um * 1e3,
            b.resolution_6sigma_um() * 1e3
        ),
        "frequency (Hz)",
        "cumulative RMS position noise (nm)",
    )
    .line("total", &b.freqs_hz, &total, 0);
    for (i, (s, c)) in b.sources.iter().zip(&curves).enumerate() {
        p = p.dashed(s.name.clone(), &b.freqs_hz, c, 1 + i);
    }
    p.x_scale = Scale::Log;
    plot::draw(path, &[p])
}
