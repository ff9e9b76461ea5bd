//! What a design is made on: the modes to treat, the scales, and the responses with
//! their bounds (the model, the model with its modes shifted, measured responses and
//! their shifts).

use plant::{Frf, Zpk};

use super::DesignOptions;
use super::judge::Rig;
use super::responses::{self, ModalModel, Response};
use super::structures::{ModeTarget, Scales};
use crate::error::{ControlError, Result};

/// The shifts of issue 13: every mode -15 % and +15 %.
pub const SHIFTS: [f64; 2] = [0.85, 1.15];

/// The lightly damped modes of a model (pole pairs with damping below 0.2), by
/// increasing frequency.
pub fn model_modes(actuator: &Zpk) -> Vec<ModeTarget> {
    let mut m: Vec<ModeTarget> = actuator
        .pole_modes()
        .iter()
        .filter(|p| p.s.im > 0.0 && p.damping < 0.2 && p.damping > 0.0)
        .map(|p| ModeTarget {
            f_hz: p.f_hz,
            damping: p.damping,
        })
        .collect();
    m.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
    m
}

/// The scales of a design treating the first `n` of `modes`, with `H P(0) = dc`.
pub fn scales(dc: f64, modes: &[ModeTarget], n: usize) -> Result<Scales> {
    if !(dc.is_finite() && dc != 0.0) {
        return Err(ControlError::BadModel(format!(
            "the loop's static gain H P(0) = {dc} must be finite and nonzero"
        )));
    }
    if modes.is_empty() {
        return Err(ControlError::NotApplicable(
            "the plant has no lightly damped mode to treat (damping below 0.2)".into(),
        ));
    }
    Ok(Scales {
        g0: dc.abs(),
        s0: dc.signum(),
        modes: modes.iter().take(n.max(1)).copied().collect(),
    })
}

/// The coarse (design) and dense (verification) responses of the rig's model, as it
/// stands and with the modes shifted by [`SHIFTS`].
pub fn model_responses(rig: &Rig, opts: &DesignOptions) -> Result<(Vec<Response>, Vec<Response>)> {
    let mut coarse = Vec::new();
    let mut dense = Vec::new();
    for (alpha, b) in [(1.0, opts.nominal)]
        .into_iter()
        .chain(SHIFTS.iter().map(|&a| (a, opts.perturbed)))
    {
        for (dst, d) in [(&mut coarse, false), (&mut dense, true)] {
            dst.push(responses::from_model(
                &rig.actuator,
                rig.amplifier.as_ref(),
                rig.sensor_gain,
                rig.ts_s,
                alpha,
                b,
                d,
            )?);
        }
    }
    Ok((coarse, dense))
}

/// The responses of one measured `H P` (named `name`), as measured and shifted by
/// [`SHIFTS`], with `amplifier` multiplied in (the record taken without it), each with
/// the modal fit `modal` (shifted alike) for its closed-loop poles.
pub fn frf_responses(
    name: &str,
    frf: &Frf,
    amplifier: Option<&Zpk>,
    modal: &ModalModel,
    ts_s: f64,
    opts: &DesignOptions,
) -> Result<Vec<Response>> {
    let mut out = Vec::new();
    for (alpha, b) in [(1.0, opts.nominal)]
        .into_iter()
        .chain(SHIFTS.iter().map(|&a| (a, opts.perturbed)))
    {
        let model = responses::modal_plant(modal, amplifier, 1.0, ts_s, alpha)?;
        out.push(responses::from_frf(
            name,
            frf,
            amplifier,
            ts_s,
            alpha,
            b,
            Some(model),
        )?);
    }
    Ok(out)
}
