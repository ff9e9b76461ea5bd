//! Resonances and anti-resonances of an estimated response: local extrema of |H| in
//! dB with their prominence.

use super::Peak;

/// One searched bin: past bin 0, excited (`Puu` within 30 dB of its peak), `|H| > 0`.
#[derive(Debug, Clone, Copy)]
pub(super) struct Point {
    pub(super) bin: usize,
    /// `20 log10 |H|`.
    pub(super) db: f64,
    pub(super) coherence: f64,
    /// Coherence below the threshold.
    pub(super) low: bool,
}

/// Local maxima (`sign` +1) or minima (`sign` -1) of |H| in dB over the searched
/// `points` (in bin order), with prominence; bins `df_hz` apart.
///
/// Anti-resonances sit where the output falls below the noise floor, so coherence is
/// low there (thesis Fig 3.4): extrema are searched on all excited bins, on |H| in dB
/// smoothed over five bins (noise in low-coherence regions then gives no spurious
/// extrema), refined to the raw extremum within two bins, and reported with their
/// coherence and whether the bin is trusted. Resonances must be trusted; an extremum
/// within 10 % in frequency of a more prominent one of its kind is dropped.
pub(super) fn pick(points: &[Point], sign: f64, df_hz: f64, min_prom: f64) -> Vec<Peak> {
    let db: Vec<f64> = points.iter().map(|p| p.db).collect();
    let half = 2usize;
    let v: Vec<f64> = (0..db.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(db.len());
            sign * (db[lo..hi].iter().sum::<f64>() / (hi - lo) as f64)
        })
        .collect();
    let (left, right) = (reach_min(v.iter().copied()), {
        let mut r = reach_min(v.iter().rev().copied());
        r.reverse();
        r
    });
    let mut out: Vec<Peak> = Vec::new();
    for i in 1..v.len().saturating_sub(1) {
        if !(v[i] > v[i - 1] && v[i] >= v[i + 1]) {
            continue;
        }
        // Prominence: the lowest value on each side out to the nearest higher point.
        let (left_min, right_min) = (left[i], right[i]);
        let prom = v[i] - left_min.max(right_min);
        if prom < min_prom {
            continue;
        }
        let lo = i.saturating_sub(half);
        let hi = (i + half + 1).min(db.len());
        let best = (lo..hi)
            .max_by(|&a, &b| (sign * db[a]).total_cmp(&(sign * db[b])))
            .unwrap_or(i);
        let p = points[best];
        if out.iter().any(|q| q.bin == p.bin) {
            continue;
        }
        out.push(Peak {
            bin: p.bin,
            f_hz: p.bin as f64 * df_hz,
            mag_db: p.db,
            prominence_db: prom,
            coherence: p.coherence,
            trusted: !p.low,
        });
    }
    out.sort_by(|a, b| b.prominence_db.total_cmp(&a.prominence_db));
    let mut kept: Vec<Peak> = Vec::new();
    for p in out {
        if sign > 0.0 && !p.trusted {
            continue;
        }
        if kept.iter().all(|q| (q.f_hz - p.f_hz).abs() > 0.1 * q.f_hz) {
            kept.push(p);
        }
    }
    kept
}

/// For each `i`, the smallest of `v[j + 1 ..= i]` where `j` is the nearest index before
/// `i` with `v[j] > v[i]` (or of `v[..= i]` when there is none): the walk to the left
/// of a peak search, for every point in one pass (a stack of the points not yet
/// exceeded, each with the smallest value since the one below it).
fn reach_min(v: impl Iterator<Item = f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(v.size_hint().0);
    let mut stack: Vec<(f64, f64)> = Vec::new();
    for x in v {
        let mut m = x;
        while let Some(&(top, top_min)) = stack.last() {
            if top > x {
                break;
            }
            m = m.min(top_min);
            stack.pop();
        }
        out.push(m);
        stack.push((x, m));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The walk `reach_min` replaces, written out.
    fn walked(v: &[f64], i: usize) -> f64 {
        let mut m = v[i];
        let mut j = i;
        while j > 0 {
            j -= 1;
            if v[j] > v[i] {
                break;
            }
            m = m.min(v[j]);
        }
        m
    }

    #[test]
    fn reach_min_equals_the_walk_on_noisy_and_flat_data() {
        let noise = crate::signals::white_noise(3000, 1.0, 9);
        let steps: Vec<f64> = (0..500).map(|i| ((i / 7) % 5) as f64).collect();
        for v in [noise, steps, vec![1.0; 10], vec![]] {
            let r = reach_min(v.iter().copied());
            for i in 0..v.len() {
                assert_eq!(r[i].to_bits(), walked(&v, i).to_bits(), "at {i}");
            }
        }
    }
}
