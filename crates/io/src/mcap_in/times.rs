//! A channel's sample rate from its messages' log times ([`rate_from_times`]).
//!
//! The steps between log times must increase and be uniform: every step, per sample,
//! within 25 % of the median step. For one sample per message (a 2^24-sample record
//! has 2^24 stamps) the steps are whole nanoseconds: one pass finds whether they
//! increase, the smallest and largest, and counts them in a histogram around the first
//! step, which gives the median when it lies there ([`scan`]); else a second pass counts
//! them over their whole range when it is small ([`HIST_MAX`] bins at most, and no more
//! than the steps), or, wider, selects the median in a copy. The uniformity is judged
//! from the smallest and largest step, and the first offending step is searched for
//! only when there is one.
//! Either way the numbers and messages are those of sorting the steps.

/// The most bins the histogram of per-sample steps may have (4 MiB of counts).
const HIST_MAX: u64 = 1 << 20;

/// Sample rate from the log times `t` of the messages, which hold `counts[k]` samples
/// each (one each when `counts` is empty). Steps per sample must be uniform to 25 % of
/// their median; the rate is the samples before the last message over the time span,
/// or `meta_hz` when given, which must then agree with the log times to 1 %.
pub(super) fn rate_from_times(
    t: &[u64],
    counts: &[u32],
    meta_hz: Option<f64>,
) -> Result<f64, String> {
    if t.len() < 2 {
        return match meta_hz {
            Some(r) => Ok(r),
            None => Err(format!(
                "only {} message(s) and no sample_rate_hz in the channel metadata: cannot tell the sample rate",
                t.len()
            )),
        };
    }
    let samples = if counts.is_empty() {
        per_sample_steps(t)?;
        (t.len() - 1) as f64
    } else {
        blocks_steps(t, counts)?;
        (0..t.len() - 1).map(|k| n_of(counts, k)).sum()
    };
    let from_times = 1e9 * samples / (t[t.len() - 1] - t[0]) as f64;
    match meta_hz {
        Some(r) if (from_times - r).abs() > 0.01 * r => Err(format!(
            "the channel metadata says sample_rate_hz = {r}, the log times say {from_times:.3} Hz"
        )),
        Some(r) => Ok(r),
        None => Ok(from_times),
    }
}

/// Whether `x` is further than 25 % of `med` from it.
fn off(x: f64, med: f64) -> bool {
    (x - med).abs() > 0.25 * med
}

fn not_increasing(t: &[u64], k: usize) -> String {
    format!(
        "log times do not increase at message {} ({} ns after {} ns)",
        k + 1,
        t[k + 1],
        t[k]
    )
}

/// The steps of one-sample messages (at least two): the times increase and every step
/// lies within 25 % of the median step.
///
/// The steps are whole nanoseconds and `u64 as f64` keeps their order, so the median
/// of the integer steps, as a float, is the element a sort of the float steps puts at
/// `len / 2`. `(x - med).abs()` grows with `x` above `med` and falls with it below, so
/// if the smallest and largest step pass, every step does.
fn per_sample_steps(t: &[u64]) -> Result<(), String> {
    let s = scan(t);
    if !s.up {
        let k = t.windows(2).position(|w| w[1] <= w[0]).unwrap_or(0);
        return Err(not_increasing(t, k));
    }
    let med = s.median.unwrap_or_else(|| median_step(t, s.lo, s.hi)) as f64;
    if off(s.lo as f64, med) || off(s.hi as f64, med) {
        let k = t
            .windows(2)
            .position(|w| off((w[1] - w[0]) as f64, med))
            .unwrap_or(0);
        return Err(format!(
            "non-uniform time stamps: step {} ns after message {k} (log time {} ns), the median step is {med} ns",
            t[k + 1] - t[k],
            t[k]
        ));
    }
    Ok(())
}

/// What one pass over the steps of `t` tells.
struct Scan {
    /// Every time after the one before.
    up: bool,
    /// The smallest and largest step (meaningful when `up`).
    lo: u64,
    hi: u64,
    /// The step at `len / 2` in sorted order, when it lies in the window of steps
    /// counted around the first step.
    median: Option<u64>,
}

/// Counters per bin of the window, used in turn: consecutive equal steps (a uniform
/// clock) do not wait on one counter.
const LANES: usize = 4;

/// One pass over the steps of `t`: whether they are all positive, the smallest and
/// largest, and a histogram of those within [`WINDOW`] bins around the first step (no
/// more bins than steps), with a count of those below it, which gives the median
/// when it lies in the window.
fn scan(t: &[u64]) -> Scan {
    let steps = t.len() - 1;
    let bins = (steps as u64).min(WINDOW) as usize;
    let base = t[1].wrapping_sub(t[0]).saturating_sub(bins as u64 / 2);
    let mut hist = vec![[0u32; LANES]; bins];
    let (mut lo, mut hi, mut up, mut below) = (u64::MAX, 0u64, true, 0usize);
    for (i, w) in t.windows(2).enumerate() {
        up &= w[1] > w[0];
        let d = w[1].wrapping_sub(w[0]);
        lo = lo.min(d);
        hi = hi.max(d);
        match hist.get_mut(d.wrapping_sub(base) as usize) {
            Some(h) => h[i % LANES] += 1,
            None => below += usize::from(d < base),
        }
    }
    let mut median = None;
    let mut count = below;
    let mid = steps / 2;
    if up && below <= mid && u32::try_from(steps).is_ok() {
        for (b, h) in hist.iter().enumerate() {
            count += h.iter().map(|&n| n as usize).sum::<usize>();
            if count > mid {
                median = Some(base + b as u64);
                break;
            }
        }
    }
    Scan { up, lo, hi, median }
}

/// Bins of the histogram [`scan`] counts around the first step (1 MiB of counters).
const WINDOW: u64 = 1 << 16;

/// The step at `len / 2` in sorted order of the increasing times `t`, whose steps lie
/// in `lo..=hi`: counted in a histogram when the range is small, else selected in a
/// copy.
fn median_step(t: &[u64], lo: u64, hi: u64) -> u64 {
    let steps = t.len() - 1;
    let mid = steps / 2;
    let bins = hi - lo + 1;
    if bins <= HIST_MAX.min(steps as u64) && u32::try_from(steps).is_ok() {
        let mut hist = vec![0u32; bins as usize];
        for w in t.windows(2) {
            hist[(w[1] - w[0] - lo) as usize] += 1;
        }
        let mut below = 0usize;
        for (b, &n) in hist.iter().enumerate() {
            below += n as usize;
            if below > mid {
                return lo + b as u64;
            }
        }
    }
    let mut copy: Vec<u64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    *copy.select_nth_unstable(mid).1
}

fn n_of(counts: &[u32], k: usize) -> f64 {
    counts.get(k).map_or(1.0, |&c| c as f64)
}

/// The steps per sample of messages holding `counts[k]` samples each, checked as
/// [`per_sample_steps`] checks one-sample messages.
fn blocks_steps(t: &[u64], counts: &[u32]) -> Result<(), String> {
    let mut step = Vec::with_capacity(t.len() - 1);
    for k in 0..t.len() - 1 {
        if t[k + 1] <= t[k] {
            return Err(not_increasing(t, k));
        }
        step.push((t[k + 1] - t[k]) as f64 / n_of(counts, k));
    }
    // The median: the element a full sort would put at len / 2 (the same value).
    let mut sorted = step.clone();
    let mid = sorted.len() / 2;
    let med = *sorted.select_nth_unstable_by(mid, f64::total_cmp).1;
    drop(sorted);
    if let Some(k) = step.iter().position(|&x| off(x, med)) {
        let dt = t[k + 1] - t[k];
        return Err(format!(
            "non-uniform time stamps: step {dt} ns after message {k} (log time {} ns) of {} samples, the median is {med} ns per sample",
            t[k],
            n_of(counts, k)
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests;
