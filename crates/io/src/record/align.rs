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

/// `c`'s stamps (shifted by `start_s`) against a grid of period `ts_s`.
pub fn fit(c: &Channel, start_s: f64, ts_s: f64) -> Fit {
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
