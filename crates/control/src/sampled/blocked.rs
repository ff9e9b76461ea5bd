//! The general loop at the controller rate, in blocks: what `general_loop` computes, bit
//! for bit, when the trace is at the controller rate (no oversampling), there is no
//! hysteresis and the plant is in block form (the common case: every scan and ILC run,
//! `simulate` with converters or noise or a kept trace).
//!
//! The signals that do not depend on the loop (the reference, the disturbance's sine,
//! the filtered sensor noise from the seeded stream, the feedforward) are computed first
//! for a block of samples, in the same order and with the same arithmetic (the sine and
//! the noise by [`super::inputs`], on a second thread for a long run); the loop over
//! the block then has no call in it (libm's `sin`, `ln` and `round`, and the reference's
//! `at`, made the compiler spill every register around them at each sample), the
//! plant's blocks are a fixed number of local arrays, the quantisers divide by a
//! multiplication ([`super::quantizer::FastQuantizer`], exact), and the kept trace is
//! copied out once per block. A test (`blocked/tests.rs`) checks the traces and the
//! metrics against `general_loop` bit for bit over converters, noise, feedforward,
//! limits, controllers, references and plants.

use plant::signal::{Iir, Rng};

use super::amplifier::AmplifierDraw;
use super::discrete_plant::{FastPlant, MAX_BLOCKS};
use super::inputs::{Maker, Source};
use super::metrics::Acc;
use super::quantizer::FastQuantizer;
use super::{Divergence, Kept, Law, LoopConfig, Trace, clamp, draw_disturbance};
use crate::controller::LawState;
use crate::discrete::{DiscretePid, PidState};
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
        amplifier_v_per_rthz: _,
        seed: _,
        feedforward_v: _,
        hysteresis,
        repetitive,
    } = cfg;
    *oversample == 1 && hysteresis.is_none() && repetitive.is_none() && fast.dense.is_none()
}

/// The run of `general_loop` when [`applies`] holds; `None` when the command became
/// infinite or NaN (no limits): `FastPlant`'s zero padding blocks would then turn NaN and
/// change the diverging samples, so such a run goes through `general_loop` again.
/// `amp` draws the amplifier noise, as there.
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    fast: &FastPlant,
    law: &Law<'_>,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n_ctrl: usize,
    tr: Option<Kept>,
    amp: Option<AmplifierDraw>,
) -> Option<(Trace, Acc, usize, Option<Divergence>)> {
    let a = amp;
    match fast.blocks {
        0 | 1 => run_n::<1>(fast, law, cfg, reference, opts, n_ctrl, tr, a),
        2 => run_n::<2>(fast, law, cfg, reference, opts, n_ctrl, tr, a),
        3 => run_n::<3>(fast, law, cfg, reference, opts, n_ctrl, tr, a),
        _ => run_n::<MAX_BLOCKS>(fast, law, cfg, reference, opts, n_ctrl, tr, a),
    }
}

/// The reference and feedforward of one block (the disturbance and noise come in
/// chunks from [`Source`]).
struct Inputs {
    r: [f64; BLOCK],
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

/// How the law makes the command from `r`, the measurement and the feedforward.
trait Command {
    fn command(&mut self, k: usize, r: f64, meas: f64, uff: f64, lo: f64, hi: f64) -> f64;
}

/// The PID law with its state, held by value in the loop.
#[derive(Clone, Copy)]
struct ClosedLaw {
    c: DiscretePid,
    st: PidState,
}

impl Command for ClosedLaw {
    #[inline(always)]
    fn command(&mut self, k: usize, r: f64, meas: f64, uff: f64, lo: f64, hi: f64) -> f64 {
        uff + self
            .c
            .step(&mut self.st, k == 0, r - meas, meas, lo - uff, hi - uff)
            .0
    }
}

/// The other laws, as `general_loop` steps them.
struct OtherLaw<'l, 'a> {
    law: &'l Law<'a>,
    gst: LawState,
}

impl Command for OtherLaw<'_, '_> {
    #[inline(always)]
    fn command(&mut self, k: usize, r: f64, meas: f64, uff: f64, _: f64, _: f64) -> f64 {
        uff + match self.law {
            Law::Closed(_) => unreachable!("a PID runs as ClosedLaw"),
            Law::General(g) => g.step(&mut self.gst, r, meas),
            Law::Feedforward(g) => r * g,
            Law::Voltage(v) => *v.get(k).or(v.last()).unwrap_or(&0.0),
        }
    }
}

/// What the loop carries from sample to sample, moved into each block's loop and out
/// again, so that it lives in registers there.
struct Hot<const NB: usize, L> {
    plant: Blocks<NB>,
    law: L,
    acc: Acc,
    saturated: usize,
    diverged: Option<Divergence>,
}

/// The constants of the loop.
#[derive(Clone, Copy)]
struct Ctx {
    ts: f64,
    hgain: f64,
    lo: f64,
    hi: f64,
    decoder: Option<FastQuantizer>,
    adc: Option<FastQuantizer>,
    dac: Option<FastQuantizer>,
}

/// The loop over one block from sample `k0`: `r`, `ff`, `d` of the block's length, `nz`
/// and `am` (the amplifier noise's share of the position) the same or empty (none).
/// `None` when the command became non-finite.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
fn block<const NB: usize, L: Command>(
    mut h: Hot<NB, L>,
    ctx: Ctx,
    k0: usize,
    r: &[f64],
    ff: &[f64],
    d: &[f64],
    nz: &[f64],
    am: &[f64],
    col: &mut Columns,
) -> Option<Hot<NB, L>> {
    let Ctx {
        ts,
        hgain,
        lo,
        hi,
        decoder,
        adc,
        dac,
    } = ctx;
    let len = r.len();
    let (ff, d) = (&ff[..len], &d[..len]);
    let nz = if nz.is_empty() { nz } else { &nz[..len] };
    let am = if am.is_empty() { am } else { &am[..len] };
    let col_pos = &mut col.pos[..len];
    let col_meas = &mut col.meas[..len];
    let col_u = &mut col.u[..len];
    let col_command = &mut col.command[..len];
    for i in 0..len {
        let k = k0 + i;
        let t = k as f64 * ts;
        let r = r[i];
        let mut y = h.plant.y + d[i];
        if !am.is_empty() {
            y += am[i];
        }
        let pos = hgain * y;
        let mut meas = pos;
        if !nz.is_empty() {
            meas += nz[i];
        }
        if let Some(q) = &decoder {
            meas = q.apply(meas);
        }
        if let Some(q) = &adc {
            meas = q.apply(meas);
        }
        let command = h.law.command(k, r, meas, ff[i], lo, hi);
        // `clamp` by branches on the limits (taken rarely, and predicted), not by a
        // select in the chain of the value; the same values.
        let mut u = command;
        if !(command >= lo && command <= hi) {
            u = clamp_cold(command, lo, hi);
            if u != command {
                h.saturated += 1;
            }
        }
        if let Some(q) = &dac {
            let v = q.apply(u);
            u = if v >= lo && v <= hi {
                v
            } else {
                clamp_cold(v, lo, hi)
            };
        }
        if !u.is_finite() {
            return None;
        }
        // general_loop's output sample time `t + 0 h` is `t` (t >= 0).
        if !pos.is_finite() && h.diverged.is_none() {
            h.diverged = Some(Divergence {
                sample: k,
                t_s: t,
                position_um: pos,
            });
        }
        h.acc.push(t, r, pos, u);
        col_pos[i] = pos;
        col_meas[i] = meas;
        col_u[i] = u;
        col_command[i] = command;
        h.plant.advance(u);
    }
    Some(h)
}

/// [`clamp`] out of the loop's line.
#[cold]
#[inline(never)]
fn clamp_cold(x: f64, lo: f64, hi: f64) -> f64 {
    clamp(x, lo, hi)
}

#[allow(clippy::too_many_arguments)]
fn run_n<const NB: usize>(
    fast: &FastPlant,
    law: &Law<'_>,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n_ctrl: usize,
    tr: Option<Kept>,
    amp: Option<AmplifierDraw>,
) -> Option<(Trace, Acc, usize, Option<Divergence>)> {
    let acc = Acc::new(reference, opts, n_ctrl, cfg.ts_s);
    let plant = Blocks::<NB>::new(fast);
    match law {
        Law::Closed(c) => {
            let law = ClosedLaw {
                c: *c,
                st: PidState::default(),
            };
            run_with(Hot::new(plant, law, acc), cfg, reference, n_ctrl, tr, amp)
        }
        _ => {
            let gst = match law {
                Law::General(g) => g.rest(),
                _ => LawState::default(),
            };
            let law = OtherLaw { law, gst };
            run_with(Hot::new(plant, law, acc), cfg, reference, n_ctrl, tr, amp)
        }
    }
}

impl<const NB: usize, L> Hot<NB, L> {
    fn new(plant: Blocks<NB>, law: L, acc: Acc) -> Self {
        Hot {
            plant,
            law,
            acc,
            saturated: 0,
            diverged: None,
        }
    }
}

/// The reference and the feedforward of the block of `len` samples from `k0`, as
/// `general_loop` takes them (`Reference::at`, the feedforward's sample `k` or its last):
/// a periodic reference and a feedforward that covers the block are copied as slices.
fn fill(
    inp: &mut Inputs,
    reference: &Reference,
    ff: Option<&[f64]>,
    ts: f64,
    k0: usize,
    len: usize,
) {
    match reference {
        Reference::Periodic { values_um } if !values_um.is_empty() => {
            let n = values_um.len();
            let (mut i, mut j) = (0, k0 % n);
            while i < len {
                let take = (len - i).min(n - j);
                inp.r[i..i + take].copy_from_slice(&values_um[j..j + take]);
                i += take;
                j = 0;
            }
        }
        _ => {
            for (i, r) in inp.r[..len].iter_mut().enumerate() {
                let k = k0 + i;
                *r = reference.at(k as f64 * ts, k);
            }
        }
    }
    match ff {
        Some(v) if k0 + len <= v.len() => inp.ff[..len].copy_from_slice(&v[k0..k0 + len]),
        _ => {
            for (i, f) in inp.ff[..len].iter_mut().enumerate() {
                let k = k0 + i;
                *f = ff.map_or(0.0, |v| *v.get(k).or(v.last()).unwrap_or(&0.0));
            }
        }
    }
}

fn run_with<const NB: usize, L: Command>(
    mut h: Hot<NB, L>,
    cfg: &LoopConfig,
    reference: &Reference,
    n_ctrl: usize,
    tr: Option<Kept>,
    amp: Option<AmplifierDraw>,
) -> Option<(Trace, Acc, usize, Option<Divergence>)> {
    let ts = cfg.ts_s;
    let mut rng = Rng::new(cfg.seed);
    let dist = draw_disturbance(cfg, &mut rng);
    let noise = cfg.noise.as_ref().map(|n| (n.sd_um, Iir::new(&n.c, &n.d)));
    let (has_noise, has_amp) = (noise.is_some(), amp.is_some());
    let maker = Maker::new(dist, noise, rng, ts, n_ctrl).with_amplifier(amp);
    let (keep, all) = (tr.is_some(), tr.as_ref().is_some_and(|k| !k.lean));
    let mut tr = tr.map_or_else(Trace::default, |k| k.trace);
    let ff = cfg.feedforward_v.as_deref();
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let (lo, hi) = cfg.dac.map_or((lo, hi), |q| q.levels_within(lo, hi));
    let ctx = Ctx {
        ts,
        hgain: cfg.sensor_gain,
        lo,
        hi,
        decoder: cfg.decoder.map(FastQuantizer::new),
        adc: cfg.adc.map(FastQuantizer::new),
        dac: cfg.dac.map(FastQuantizer::new),
    };
    let mut inp = Box::new(Inputs {
        r: [0.0; BLOCK],
        ff: [0.0; BLOCK],
    });
    let mut col = Box::new(Columns {
        pos: [0.0; BLOCK],
        meas: [0.0; BLOCK],
        u: [0.0; BLOCK],
        command: [0.0; BLOCK],
    });
    Source::with(maker, move |src| {
        let mut k0 = 0;
        while k0 < n_ctrl {
            let chunk = src.next();
            // Only a panic of the input thread leaves a chunk empty (it is re-raised).
            assert!(!chunk.d.is_empty(), "the loop's input thread stopped early");
            let mut off = 0;
            while off < chunk.d.len() {
                let len = BLOCK.min(chunk.d.len() - off);
                fill(&mut inp, reference, ff, ts, k0, len);
                let nz = if has_noise {
                    &chunk.noise[off..off + len]
                } else {
                    &[][..]
                };
                let am = if has_amp {
                    &chunk.amp[off..off + len]
                } else {
                    &[][..]
                };
                h = block(
                    h,
                    ctx,
                    k0,
                    &inp.r[..len],
                    &inp.ff[..len],
                    &chunk.d[off..off + len],
                    nz,
                    am,
                    &mut col,
                )?;
                if keep {
                    tr.reference_um.extend_from_slice(&inp.r[..len]);
                    tr.position_um.extend_from_slice(&col.pos[..len]);
                    tr.measured_um.extend_from_slice(&col.meas[..len]);
                }
                if all {
                    tr.t_s.extend((k0..k0 + len).map(|k| k as f64 * ts));
                    tr.voltage_v.extend_from_slice(&col.u[..len]);
                    tr.command_v.extend_from_slice(&col.command[..len]);
                    tr.error_um
                        .extend(inp.r[..len].iter().zip(&col.pos[..len]).map(|(r, p)| r - p));
                }
                off += len;
                k0 += len;
            }
        }
        Some((tr, h.acc, h.saturated, h.diverged))
    })
}

#[cfg(test)]
mod tests;
