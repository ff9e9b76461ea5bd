//! `analyze --controller FILE` for a general controller: the sampled loop's figures
//! (margins, Ms, Mt, closed-loop poles), its bandwidth and the step.

use anyhow::Result;
use control::controller::Controller;
use control::freqgrid::GridOptions;
use control::reference::Reference;
use control::sampled::general::{bandwidth_hz, sampled_margins_general};
use control::sampled::{self, Drive, LoopConfig};
use control::stepinfo::StepInfoOptions;
use serde_json::json;

use super::AnalyzeArgs;
use crate::args::loops::LoopPlant;
use crate::outcome::Failed;
use crate::render::emit;
use piezo_io::controller_file::AnyController;

fn db(x: Option<f64>, unit: &str) -> String {
    x.map_or("infinite".into(), |v| format!("{v:.2} {unit}"))
}

/// Analyse the sampled loop of `lp` under the general controller `c` of file `any`.
pub(super) fn run(
    lp: &LoopPlant,
    any: &AnyController,
    c: &Controller,
    args: &AnalyzeArgs,
) -> Result<()> {
    let ts = args.common.ts_s();
    let rig = &lp.rig;
    let law = c.realise(ts)?;
    let m = sampled_margins_general(
        &rig.p_ss,
        rig.sensor_gain,
        &law,
        args.common.cut.into(),
        &GridOptions::default(),
    )?;
    let bw = bandwidth_hz(&rig.p_ss, rig.sensor_gain, &law)?;
    let cfg = LoopConfig::ideal(rig.p_ss.clone(), rig.sensor_gain, ts, Some(rig.u_limits_v));
    let step = Reference::Step {
        amplitude_um: args.common.step,
        t0_s: 0.0,
    };
    let run = sampled::simulate_metrics(
        &cfg,
        &Drive::General(Box::new(c.clone())),
        &step,
        0.05,
        &StepInfoOptions::default(),
    )?;
    if args.common.json {
        emit(&format!(
            "{}\n",
            serde_json::to_string_pretty(&json!({
                "plant": lp.spec.source_name,
                "controller": any.name,
                "controller_source": any.source_name,
                "controller_form": "general",
                "unstable_sections": any.unstable_sections,
                "sampled": m,
                "bandwidth_hz": bw,
                "step": run,
            }))?
        ))?;
    } else {
        let mut s = format!(
            "piezoctl analyze: {} under {} ({})\n  loop: {:.0} Hz sampled, ZOH plant, u = Cr(z) r - Cy(z) y\n",
            lp.spec.source_name,
            any.name,
            any.source_name,
            1.0 / ts
        );
        s += &format!(
            "  bandwidth (-3 dB of r -> y)  {}\n",
            bw.map_or("above Nyquist".into(), |b| format!("{b:.2} Hz"))
        );
        s += &format!(
            "  gain margin                  {} at {}\n",
            db(m.gain_margin_db, "dB"),
            db(m.gain_margin_f_hz, "Hz")
        );
        s += &format!(
            "  phase margin                 {} at {}\n",
            db(m.phase_margin_deg, "deg"),
            db(m.phase_margin_f_hz, "Hz")
        );
        s += &format!(
            "  Ms, Mt                       {:.3}, {:.3}\n",
            m.ms.value, m.mt.value
        );
        s += &format!(
            "  closed loop                  {} (largest |z| = {:.6})\n",
            if m.closed_loop.stable {
                "stable"
            } else {
                "UNSTABLE"
            },
            m.closed_loop.max_abs
        );
        if let Some(si) = &run.step {
            s += &format!(
                "  {} um step                   settling (2 %) {}, overshoot {:.2} %, voltage {:.1} .. {:.1} V\n",
                args.common.step,
                si.settling_time_s
                    .map_or("does not settle within the run".into(), |t| format!(
                        "{:.3} ms",
                        t * 1e3
                    )),
                si.overshoot_pct,
                run.u_min_v,
                run.u_max_v
            );
        }
        for w in &any.unstable_sections {
            s += &format!("  note: {w}\n");
        }
        emit(&s)?;
    }
    match sampled::margins::instability(Some(&m.closed_loop), Some(&run.status)) {
        Some(why) => Err(Failed::new(format!("{}: {why}", lp.spec.source_name)).into()),
        None => Ok(()),
    }
}
