//! Channels stamped sample by sample (ROS 2 bags: `/u` and `/y` published and logged
//! independently; CSV time columns with jitter), put on one uniform grid.
//!
//! How: nearest sample. The grid's period is `--sample-rate` when given (the nominal
//! rate), else the least-squares slope of every stamp against its sample index, pooled
//! over both channels (rounded to a whole number of hertz when that lies within three
//! standard errors of it). Each channel's grid is placed by the mean of its stamps'
//! offsets from it; the output's grid must lie a whole number of samples from the
//! input's (to [`MAX_FRACTION`] of a sample), and every stamp within [`MAX_JITTER`] of a
//! period of its grid point. Sample `j` of a channel is then the grid point nearest its
//! stamp, and the values are kept as recorded: in a bag the stamps are when a message
//! was published or logged, not when the sample was taken, so interpolating between
//! samples by their stamps would filter the signal by the jitter instead of removing
//! it. The jitter (each stamp's distance from its grid point, max and RMS, in % of a
//! period) is measured and reported.

use super::{Channel, par, round_rate};

/// The most a stamp may be from its grid point, in periods: twice the +-5 % of the
/// recorders this is for; a dropped or duplicated sample (a whole period) stays an error.
pub const MAX_JITTER: f64 = 0.10;

/// The most the output's grid may be from a whole number of samples after the input's.
pub const MAX_FRACTION: f64 = 0.25;

/// A channel's stamps against a grid: where its grid starts and how far they stray.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fit {
    /// Start of the channel's grid, in seconds from the input's first stamp.
    pub a_s: f64,
    /// Largest |stamp - grid point|, in periods.
    pub max: f64,
    /// Its sample index.
    pub at: usize,
    /// RMS of stamp - grid point, in periods.
    pub rms: f64,
}

/// Samples of `c` (its stamps', which may stand alone).
fn len(c: &Channel) -> usize {
    c.stamps_s.as_ref().map_or(c.values.len(), |s| s.len())
}

/// The stamp of sample `j` of `c`, in seconds from its first sample.
fn stamp(c: &Channel, j: usize) -> f64 {
    match &c.stamps_s {
        Some(s) => s[j],
        None => j as f64 / c.sample_rate_hz,
    }
}

/// Start of `c` after `first`'s, in seconds (exact in ns when both keep log times).
pub fn start_after(c: &Channel, first: &Channel) -> f64 {
    match (c.t0_ns, first.t0_ns) {
        (Some(a), Some(b)) => (i128::from(a) - i128::from(b)) as f64 * 1e-9,
        _ => c.t0_s - first.t0_s,
    }
}

/// Residuals computed side by side before they are taken in order, in [`fit`].
const BLOCK: usize = 256;

/// `c`'s stamps (shifted by `start_s`) against a grid of period `ts_s`.
///
/// The residuals are computed a block at a time (independent of one another, so side by
/// side), then taken in order for the largest and the sum of squares: the same numbers
/// as one residual at a time.
pub fn fit(c: &Channel, start_s: f64, ts_s: f64) -> Fit {
    let n = len(c);
    let a_s = start_s + (0..n).map(|j| stamp(c, j) - j as f64 * ts_s).sum::<f64>() / n as f64;
    let (mut max, mut at, mut ss) = (0.0f64, 0, 0.0);
    let mut r = [0.0f64; BLOCK];
    for j0 in (0..n).step_by(BLOCK) {
        let r = &mut r[..BLOCK.min(n - j0)];
        let res = |j: usize, s: f64| (start_s + s - a_s - j as f64 * ts_s) / ts_s;
        match &c.stamps_s {
            Some(s) => {
                for (i, (x, &s)) in r.iter_mut().zip(&s[j0..]).enumerate() {
                    *x = res(j0 + i, s);
                }
            }
            None => {
                for (i, x) in r.iter_mut().enumerate() {
                    *x = res(j0 + i, stamp(c, j0 + i));
                }
            }
        }
        for (i, &x) in r.iter().enumerate() {
            if x.abs() > max {
                (max, at) = (x.abs(), j0 + i);
            }
            ss += x * x;
        }
    }
    Fit {
        a_s,
        max,
        at,
        rms: (ss / n as f64).sqrt(),
    }
}

/// Whether the work on `chans` is worth a thread per channel.
fn big(chans: &[(&Channel, f64)]) -> bool {
    chans.iter().map(|(c, _)| len(c)).sum::<usize>() >= par::PAR_MIN
}

/// [`fit`] of each of `chans` (shifted by its start) to the grid of period `ts_s`, one
/// channel per core.
pub fn fits(chans: &[(&Channel, f64)], ts_s: f64) -> Vec<Fit> {
    par::map(big(chans), chans.to_vec(), |(c, start)| fit(c, start, ts_s))
}

/// The period that fits the stamps of `chans` (each shifted by its start) best, pooled
/// over the channels, and its standard error, both in seconds. The channels' mean
/// stamps and fits are computed one channel per core; the pooled sums run over the
/// channels in order, as one sum each.
pub fn pooled_period(chans: &[(&Channel, f64)]) -> (f64, f64) {
    let sbars = par::map(big(chans), chans.to_vec(), |(c, _)| {
        let n = len(c);
        (0..n).map(|j| stamp(c, j)).sum::<f64>() / n as f64
    });
    let (mut sxy, mut sxx, mut m) = (0.0, 0.0, 0usize);
    for ((c, _), sbar) in chans.iter().zip(sbars) {
        let n = len(c);
        let jbar = (n as f64 - 1.0) / 2.0;
        for j in 0..n {
            let dj = j as f64 - jbar;
            sxy += dj * (stamp(c, j) - sbar);
            sxx += dj * dj;
        }
        m += n;
    }
    let ts = sxy / sxx;
    let mut ss = 0.0;
    for ((c, _), f) in chans.iter().zip(fits(chans, ts)) {
        ss += f.rms * f.rms * (len(c) as f64) * ts * ts;
    }
    let dof = m.saturating_sub(chans.len() + 1).max(1) as f64;
    (ts, (ss / dof / sxx).sqrt())
}

/// The grid rate for `chans`: `nominal_hz` when given; else the pooled slope's, a whole
/// number of hertz when within three standard errors. With the rate's source, for the
/// report.
pub fn grid_rate(chans: &[(&Channel, f64)], nominal_hz: Option<f64>) -> (f64, String) {
    if let Some(fs) = nominal_hz {
        return (fs, "--sample-rate".into());
    }
    let (ts, se) = pooled_period(chans);
    let fs = 1.0 / ts;
    let se_hz = se / (ts * ts);
    let whole = round_rate(fs).round();
    if (whole - fs).abs() <= (3.0 * se_hz).max(1e-9 * fs) {
        (
            whole,
            format!(
                "the stamps give {fs:.4} +- {se_hz:.4} Hz: the whole number within 3 standard errors"
            ),
        )
    } else {
        (
            fs,
            format!(
                "the stamps' least-squares rate, +- {se_hz:.4} Hz (give the nominal rate with --sample-rate)"
            ),
        )
    }
}

/// `x` periods in % with three significant digits.
pub fn pct(x: f64) -> String {
    format!("{:.3} %", x * 100.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// [`fit`] one residual at a time, as it was written first: the reference.
    fn fit_one_by_one(c: &Channel, start_s: f64, ts_s: f64) -> Fit {
        let n = len(c);
        let a_s = start_s + (0..n).map(|j| stamp(c, j) - j as f64 * ts_s).sum::<f64>() / n as f64;
        let (mut max, mut at, mut ss) = (0.0f64, 0, 0.0);
        for j in 0..n {
            let r = (start_s + stamp(c, j) - a_s - j as f64 * ts_s) / ts_s;
            if r.abs() > max {
                (max, at) = (r.abs(), j);
            }
            ss += r * r;
        }
        Fit {
            a_s,
            max,
            at,
            rms: (ss / n as f64).sqrt(),
        }
    }

    fn bits(f: &Fit) -> [u64; 4] {
        [
            f.a_s.to_bits(),
            f.max.to_bits(),
            f.at as u64,
            f.rms.to_bits(),
        ]
    }

    #[test]
    fn the_fit_by_blocks_is_the_fit_one_residual_at_a_time() {
        let mut g = plant::signal::Rng::new(24);
        for (k, n) in [1usize, 2, 255, 256, 257, 1000, 4097]
            .into_iter()
            .enumerate()
        {
            let jitter = [0.0, 1e-7, 2e-6][k % 3];
            let stamps: Vec<f64> = (0..n)
                .map(|j| j as f64 * 2e-5 + jitter * (g.uniform() - 0.5))
                .collect();
            let mut c = Channel {
                name: "/y".into(),
                unit: None,
                sample_rate_hz: 50_000.0,
                t0_s: 0.0,
                t0_ns: None,
                values: vec![0.0; n],
                stamps_s: Some(stamps),
            };
            for (start, ts) in [(0.0, 2e-5), (3.3e-6, 1.0 / 49_999.7), (-1e-3, 2.000001e-5)] {
                assert_eq!(
                    bits(&fit(&c, start, ts)),
                    bits(&fit_one_by_one(&c, start, ts))
                );
            }
            // Ties: the first of equal largest residuals, as one at a time.
            if n > 300 {
                let s = c.stamps_s.as_mut().unwrap();
                s[10] += 1e-6;
                s[290] += 1e-6;
            }
            c.stamps_s = c.stamps_s.take().filter(|_| k % 2 == 0);
            let (f, r) = (fit(&c, 0.0, 2e-5), fit_one_by_one(&c, 0.0, 2e-5));
            assert_eq!(bits(&f), bits(&r), "n {n}");
        }
    }
}
