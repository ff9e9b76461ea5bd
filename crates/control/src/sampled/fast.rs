//! The tight loop for the common case: closed loop, ideal converters, no noise, metrics
//! only. A test checks it gives the same metrics as the general loop in `run`.

use super::discrete_plant::{FastPlant, MAX_BLOCKS};
use super::metrics::Acc;
use super::{LoopConfig, RunMetrics};
use crate::discrete::{DiscretePid, PidState};
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

/// The closed loop with ideal converters and no noise, metrics only: the same arithmetic
/// as the general loop in [`run`] (the one law, [`DiscretePid::step`]), with everything
/// else in locals. `None` when the run diverged: the general loop then finds where.
#[inline(never)]
pub(super) fn fast_closed_loop(
    plant: &FastPlant,
    c: &DiscretePid,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n: usize,
) -> Option<RunMetrics> {
    // A step is evaluated in the loop itself: a call there (`Reference::at` need not be
    // inlined) makes every live register spill around it, about 20 % of the loop's time.
    match *reference {
        Reference::Step { amplitude_um, t0_s } => {
            let r = move |t: f64, _: usize| if t >= t0_s { amplitude_um } else { 0.0 };
            by_blocks(plant, c, cfg, reference, opts, n, r)
        }
        _ => by_blocks(plant, c, cfg, reference, opts, n, |t, k| reference.at(t, k)),
    }
}

/// Dispatch on the number of blocks in use, so that the block loops unroll exactly.
#[inline(always)]
fn by_blocks(
    plant: &FastPlant,
    c: &DiscretePid,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n: usize,
    r: impl Fn(f64, usize) -> f64 + Copy,
) -> Option<RunMetrics> {
    match plant.blocks {
        0 | 1 => fast_closed_loop_n::<1>(plant, c, cfg, reference, opts, n, r),
        2 => fast_closed_loop_n::<2>(plant, c, cfg, reference, opts, n, r),
        3 => fast_closed_loop_n::<3>(plant, c, cfg, reference, opts, n, r),
        _ => fast_closed_loop_n::<MAX_BLOCKS>(plant, c, cfg, reference, opts, n, r),
    }
}

fn fast_closed_loop_n<const NB: usize>(
    plant: &FastPlant,
    c: &DiscretePid,
    cfg: &LoopConfig,
    reference: &Reference,
    opts: &StepInfoOptions,
    n: usize,
    reference_at: impl Fn(f64, usize) -> f64,
) -> Option<RunMetrics> {
    let ts = cfg.ts_s;
    let hgain = cfg.sensor_gain;
    let (lo, hi) = cfg.u_limits_v.unwrap_or((f64::NEG_INFINITY, f64::INFINITY));
    let (a, b, ca, g) = (plant.a, plant.b, plant.ca, plant.g);
    let mut x = [0.0f64; 2 * MAX_BLOCKS];
    // The law's constants in a local copy, not behind the reference.
    let law = *c;
    let mut st = PidState::default();
    // The output C x + D u_prev, computed one step ahead (see FastPlant::advance).
    let mut y = 0.0f64;
    let mut acc = Acc::new(reference, opts, n, ts);
    let mut step_acc = acc.step.take();
    let (tail_start, skip) = (acc.tail_start, acc.skip);
    let (mut iae, mut ise, mut tail_sum, mut max_err) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    let (mut u_max, mut u_min) = (f64::NEG_INFINITY, f64::INFINITY);
    let mut saturated = 0usize;
    let mut last_pos = 0.0f64;
    for k in 0..n {
        let t = k as f64 * ts;
        let r = reference_at(t, k);
        let pos = hgain * y;
        last_pos = pos;
        let e = r - pos;
        let (command, usat) = law.step(&mut st, k == 0, e, pos, lo, hi);
        if usat != command {
            saturated += 1;
        }
        iae += e.abs();
        ise += e * e;
        if k >= tail_start {
            tail_sum += pos;
        }
        if k >= skip && e.abs() > max_err {
            max_err = e.abs();
        }
        if usat > u_max {
            u_max = usat;
        }
        if usat < u_min {
            u_min = usat;
        }
        if let Some(s) = step_acc.as_mut() {
            s.push(t, pos);
        }
        let mut q = 0.0;
        for i in 0..NB {
            q += ca[i][0] * x[2 * i] + ca[i][1] * x[2 * i + 1];
        }
        y = q + g * usat;
        for i in 0..NB {
            let (x0, x1) = (x[2 * i], x[2 * i + 1]);
            x[2 * i] = a[i][0] * x0 + a[i][1] * x1 + b[i][0] * usat;
            x[2 * i + 1] = a[i][2] * x0 + a[i][3] * x1 + b[i][1] * usat;
        }
    }
    // A non-finite position makes the sums non-finite: one check at the end suffices.
    if !(iae.is_finite() && ise.is_finite() && tail_sum.is_finite()) {
        return None;
    }
    acc.k = n;
    acc.iae = iae;
    acc.ise = ise;
    acc.tail_sum = tail_sum;
    acc.max_err = max_err;
    acc.u_max = u_max;
    acc.u_min = u_min;
    acc.last_y = last_pos;
    acc.last_r = reference.at((n - 1) as f64 * ts, n - 1);
    acc.step = step_acc;
    Some(acc.finish(saturated, n))
}
