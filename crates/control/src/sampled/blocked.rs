//! The general loop at the controller rate, in blocks: what `general_loop` computes, bit
//! for bit, when the trace is at the controller rate (no oversampling), there is no
//! hysteresis and the plant is in block form (the common case: every scan and ILC run,
//! `simulate` with converters or noise or a kept trace).
//!
//! The signals that do not depend on the loop (the reference, the disturbance's sine,
//! the filtered sensor noise from the seeded stream, the feedforward) are computed first
//! for a block of samples, in the same order and with the same arithmetic; the loop over
//! the block then has no call in it (libm's `sin`, `ln` and `round`, and the reference's
//! `at`, made the compiler spill every register around them at each sample), the
//! plant's blocks are a fixed number of local arrays, the quantisers divide by a
//! multiplication ([`super::quantizer::FastQuantizer`], exact), and the kept trace is
//! copied out once per block. A test (`blocked/tests.rs`) checks the traces and the
//! metrics against `general_loop` bit for bit over converters, noise, feedforward,
//! limits, controllers, references and plants.

use plant::signal::{Iir, Rng};

use super::discrete_plant::{FastPlant, MAX_BLOCKS};
use super::metrics::Acc;
use super::quantizer::FastQuantizer;
use super::{Divergence, Law, LoopConfig, Trace, clamp, draw_disturbance};
use crate::discrete::PidState;
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

/// Samples per block: the block's buffers (about 20 kB) stay in the L1 cache.
const BLOCK: usize = 256;

/// Whether the blocked loop computes this run. Every field of [`LoopConfig`] is named
/// here: a new one must either be handled by [`run`] or send the run to `general_loop`.
pub(super) fn applies(cfg: &LoopConfig, fast: &FastPlant) -> bool {
    let LoopConfig {
        plant: _,
        sensor_gain: _,
        ts_s: _,
        oversample,
        u_limits_v: _,
        dac: _,
        decoder: _,
        adc: _,
        disturbance: _,
        noise: _,
        seed: _,
        feedforward_v: _,
        hysteresis,
    } = cfg;
    *oversample == 1 && hysteresis.is_none() && fast.dense.is_none()
}

/// The run of `general_loop` when [`applies`] holds; `None` when the command became
/// infinite or NaN (no limits): `FastPlant`'s zero padding blocks would then turn NaN and
/// change the diverging samples, so such a run goes through `general_loop` again.
pub(super) fn run(
    fast: &FastPlant,
    law: &Law<'_>,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n_ctrl: usize,
    keep: bool,
) -> Option<(Trace, Acc, usize, Option<Divergence>)> {
    match fast.blocks {
        0 | 1 => run_n::<1>(fast, law, cfg, reference, opts, n_ctrl, keep),
        2 => run_n::<2>(fast, law, cfg, reference, opts, n_ctrl, keep),
        3 => run_n::<3>(fast, law, cfg, reference, opts, n_ctrl, keep),
        _ => run_n::<MAX_BLOCKS>(fast, law, cfg, reference, opts, n_ctrl, keep),
    }
}

/// The loop-independent signals of one block.
struct Inputs {
    r: [f64; BLOCK],
    d: [f64; BLOCK],
    noise: [f64; BLOCK],
    ff: [f64; BLOCK],
}

/// The trace columns of one block (the error is `r - position`, made when copied out).
struct Columns {
    pos: [f64; BLOCK],
    meas: [f64; BLOCK],
    u: [f64; BLOCK],
    command: [f64; BLOCK],
}

/// The plant's blocks as locals: `FastPlant::output` and `FastPlant::advance` with `NB`
/// blocks (the zero padding of `FastPlant` left out: its terms add `+0` to a sum that
/// starts at `+0`, which changes no bit).
#[derive(Clone, Copy)]
struct Blocks<const NB: usize> {
    a: [[f64; 4]; NB],
    b: [[f64; 2]; NB],
    ca: [[f64; 2]; NB],
    g: f64,
    x: [[f64; 2]; NB],
    y: f64,
}

impl<const NB: usize> Blocks<NB> {
    fn new(p: &FastPlant) -> Self {
        let mut s = Blocks {
            a: [[0.0; 4]; NB],
            b: [[0.0; 2]; NB],
            ca: [[0.0; 2]; NB],
            g: p.g,
            x: [[0.0; 2]; NB],
            y: p.y,
        };
        for i in 0..NB {
            s.a[i] = p.a[i];
            s.b[i] = p.b[i];
            s.ca[i] = p.ca[i];
            s.x[i] = [p.xb[2 * i], p.xb[2 * i + 1]];
        }
        s
    }

    #[inline(always)]
    fn advance(&mut self, u: f64) {
        let mut q = 0.0;
        for i in 0..NB {
            q += self.ca[i][0] * self.x[i][0] + self.ca[i][1] * self.x[i][1];
        }
        self.y = q + self.g * u;
        for i in 0..NB {
            let [x0, x1] = self.x[i];
            let a = &self.a[i];
            self.x[i][0] = a[0] * x0 + a[1] * x1 + self.b[i][0] * u;
            self.x[i][1] = a[2] * x0 + a[3] * x1 + self.b[i][1] * u;
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn run_n<const NB: usize>(
    fast: &FastPlant,
    law: &Law<'_>,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n_ctrl: usize,
    keep: bool,
) -> Option<(Trace, Acc, usize, Option<Divergence>)> {
    let ts = cfg.ts_s;
    let hgain = cfg.sensor_gain;
    let mut rng = Rng::new(cfg.seed);
    let dist = draw_disturbance(cfg, &mut rng);
    let mut noise = cfg.noise.as_ref().map(|n| (n.sd_um, Iir::new(&n.c, &n.d)));
    let mut tr = Trace::with_capacity(if keep { n_ctrl } else { 0 });
    let mut acc = Acc::new(reference, opts, n_ctrl, ts);
    let mut plant = Blocks::<NB>::new(fast);
    let mut st = PidState::default();
    let mut gst = match law {
        Law::General(g) => g.rest(),
        _ => Default::default(),
    };
    let ff = cfg.feedforward_v.as_deref();
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let (lo, hi) = cfg.dac.map_or((lo, hi), |q| q.levels_within(lo, hi));
    let decoder = cfg.decoder.map(FastQuantizer::new);
    let adc = cfg.adc.map(FastQuantizer::new);
    let dac = cfg.dac.map(FastQuantizer::new);
    let mut saturated = 0usize;
    let mut diverged = None;
    let mut inp = Box::new(Inputs {
        r: [0.0; BLOCK],
        d: [0.0; BLOCK],
        noise: [0.0; BLOCK],
        ff: [0.0; BLOCK],
    });
    let mut col = Box::new(Columns {
        pos: [0.0; BLOCK],
        meas: [0.0; BLOCK],
        u: [0.0; BLOCK],
        command: [0.0; BLOCK],
    });
    let mut k0 = 0;
    while k0 < n_ctrl {
        let len = BLOCK.min(n_ctrl - k0);
        // The loop-independent signals, as general_loop computes them at each sample
        // (the disturbance is `+0` when there is none, as there).
        for i in 0..len {
            let k = k0 + i;
            let t = k as f64 * ts;
            inp.r[i] = reference.at(t, k);
            inp.d[i] = dist.map_or(0.0, |(w, a, ph)| a * (w * t + ph).sin());
            inp.ff[i] = ff.map_or(0.0, |v| *v.get(k).or(v.last()).unwrap_or(&0.0));
        }
        if let Some((sd_um, iir)) = &mut noise {
            for v in &mut inp.noise[..len] {
                *v = iir.step(*sd_um * rng.normal());
            }
        }
        let has_noise = noise.is_some();
        for i in 0..len {
            let k = k0 + i;
            let t = k as f64 * ts;
            let r = inp.r[i];
            let pos = hgain * (plant.y + inp.d[i]);
            let mut meas = pos;
            if has_noise {
                meas += inp.noise[i];
            }
            if let Some(q) = &decoder {
                meas = q.apply(meas);
            }
            if let Some(q) = &adc {
                meas = q.apply(meas);
            }
            let uff = inp.ff[i];
            let command = uff
                + match law {
                    Law::Closed(c) => {
                        c.step(&mut st, k == 0, r - meas, meas, lo - uff, hi - uff)
                            .0
                    }
                    Law::General(g) => g.step(&mut gst, r, meas),
                    Law::Feedforward(g) => r * g,
                    Law::Voltage(v) => *v.get(k).or(v.last()).unwrap_or(&0.0),
                };
            let mut u = clamp(command, lo, hi);
            if u != command {
                saturated += 1;
            }
            if let Some(q) = &dac {
                u = clamp(q.apply(u), lo, hi);
            }
            if !u.is_finite() {
                return None;
            }
            // general_loop's output sample time `t + 0 h` is `t` (t >= 0).
            if !pos.is_finite() && diverged.is_none() {
                diverged = Some(Divergence {
                    sample: k,
                    t_s: t,
                    position_um: pos,
                });
            }
            acc.push(t, r, pos, u);
            col.pos[i] = pos;
            col.meas[i] = meas;
            col.u[i] = u;
            col.command[i] = command;
            plant.advance(u);
        }
        if keep {
            tr.t_s.extend((k0..k0 + len).map(|k| k as f64 * ts));
            tr.reference_um.extend_from_slice(&inp.r[..len]);
            tr.position_um.extend_from_slice(&col.pos[..len]);
            tr.measured_um.extend_from_slice(&col.meas[..len]);
            tr.voltage_v.extend_from_slice(&col.u[..len]);
            tr.command_v.extend_from_slice(&col.command[..len]);
            tr.error_um
                .extend(inp.r[..len].iter().zip(&col.pos[..len]).map(|(r, p)| r - p));
        }
        k0 += len;
    }
    Some((tr, acc, saturated, diverged))
}

#[cfg(test)]
mod tests;
