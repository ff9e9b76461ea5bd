//! `tune --objective noise --quantization` on a rig whose DAC the white model flags (the
//! loop hunts between two DAC levels): the designs found are re-predicted by the
//! library's quasi-static limit-cycle average ([`control::budget::limit_cycle`]), so the
//! figures reported (and the exit status) are the hunting prediction's. The optimiser's
//! own objective stays the white model's (one hunting prediction costs ~60 ms of CPU).

use anyhow::{Context, Result};
use control::budget::limit_cycle::{self, HuntingOptions};
use control::budget::{BudgetLoop, Source};
use control::controller::Controller;
use control::loops::Cut;
use control::sampled::general::GeneralLoop;
use control::sampled::margins::SampledLoop;
use control::sampled::{Drive, LoopConfig};
use control::tuning::noise::{NoiseDesign, NoisePoint};

use crate::args::loops::LoopPlant;

/// Re-predict `p` where the white model flags the DAC.
fn rescore(p: &mut NoisePoint, lp: &LoopPlant, ts: f64, sources: &[Source]) -> Result<()> {
    if !p.doubtful.iter().any(|(n, _)| n.starts_with("DAC")) {
        return Ok(());
    }
    let sl = SampledLoop::new(&lp.rig.p_ss, lp.rig.sensor_gain, &p.pid, Cut::Error, ts)?;
    let bl = BudgetLoop::of_sampled(&sl)?;
    let (pred, _) = limit_cycle::predict(
        &bl,
        sources,
        &hunting_config(lp, ts)?,
        &Drive::Closed(p.pid),
        &HuntingOptions::default(),
    )
    .with_context(|| format!("{}: the DAC's hunting", lp.spec.source_name))?;
    p.rms_um = pred.total_rms_um;
    p.doubtful = pred.doubtful;
    Ok(())
}

/// The loop the constant-level runs simulate: the rig with its noise, disturbance and
/// amplifier noise as the plant file gives them.
fn hunting_config(lp: &LoopPlant, ts: f64) -> Result<LoopConfig> {
    Ok(LoopConfig {
        noise: lp.spec.sensor_noise(ts)?,
        disturbance: lp.spec.disturbance,
        amplifier_v_per_rthz: lp.spec.amplifier_v_per_rthz,
        ..lp.rig.loop_config(ts)
    })
}

/// Re-predict a damping design's figures (`rms_um`, `doubtful`) through its controller
/// `c` where the white model flags the DAC, as [`rescore`] does for a PID.
pub(super) fn rescore_general(
    c: &Controller,
    rms_um: &mut f64,
    doubtful: &mut Vec<(String, f64)>,
    lp: &LoopPlant,
    ts: f64,
    sources: &[Source],
) -> Result<()> {
    if !doubtful.iter().any(|(n, _)| n.starts_with("DAC")) {
        return Ok(());
    }
    let context = || format!("{}: the DAC's hunting", lp.spec.source_name);
    let law = c.realise(ts).with_context(context)?;
    let gl = GeneralLoop::new(&lp.rig.p_ss, lp.rig.sensor_gain, &law).with_context(context)?;
    let bl = BudgetLoop::of_general(&gl)?;
    let (pred, _) = limit_cycle::predict(
        &bl,
        sources,
        &hunting_config(lp, ts)?,
        &Drive::General(Box::new(c.clone())),
        &HuntingOptions::default(),
    )
    .with_context(context)?;
    *rms_um = pred.total_rms_um;
    *doubtful = pred.doubtful;
    Ok(())
}

/// Re-predict the design, the Ms design and the trade-off curve's points.
pub(super) fn rescore_all(
    d: &mut NoiseDesign,
    ms_point: Option<&mut NoisePoint>,
    curve: &mut [(f64, NoiseDesign)],
    lp: &LoopPlant,
    ts: f64,
    sources: &[Source],
) -> Result<()> {
    let points = d
        .best
        .iter_mut()
        .chain(ms_point)
        .chain(curve.iter_mut().filter_map(|(_, c)| c.best.as_mut()));
    for p in points {
        rescore(p, lp, ts, sources)?;
    }
    Ok(())
}
