//! The figures a microscopist reads off a scan: the error over the central part of each
//! line, and how straight the line was.
//!
//! For each line (a triangle's rise or fall, a raster plateau) only its central part
//! counts (80 % by default, the turn-arounds left out): there the RMS and the peak of
//! the tracking error `r - y`, and the linearity error, the largest distance of the
//! position from its best straight line against the reference (least squares
//! `y = a + b r` over the central part) in % of the scan's range. A lag or a gain error
//! moves the line, it does not bend it: they count in the tracking error, not in the
//! linearity. The same figures are given for each period, and over all of them.

use serde::{Deserialize, Serialize};

use super::profile::Lines;
use crate::error::{ControlError, Result};

/// The figures of a set of lines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineFigures {
    /// RMS of `r - y` over the central parts (um).
    pub rms_error_um: f64,
    /// Largest `|r - y|` over the central parts (um).
    pub peak_error_um: f64,
    /// Largest distance from the best straight line, in % of the range.
    pub linearity_pct: f64,
}

/// The figures of one period of a scan.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeriodFigures {
    /// Index of the period in the run (0: the first measured one).
    pub period: usize,
    /// Its figures.
    #[serde(flatten)]
    pub figures: LineFigures,
}

/// Scan metrics of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanMetrics {
    /// The fraction of each line that counts (0.8: its central 80 %).
    pub central_fraction: f64,
    /// The reference's range, max - min over a period (um).
    pub range_um: f64,
    /// Over every line of every measured period.
    #[serde(flatten)]
    pub all: LineFigures,
    /// RMS error in % of the range.
    pub rms_error_pct_of_range: f64,
    /// The same figures period by period.
    pub periods: Vec<PeriodFigures>,
}

impl ScanMetrics {
    /// The metrics of a run that diverged: every figure infinite.
    pub fn diverged(central: f64) -> ScanMetrics {
        let inf = LineFigures {
            rms_error_um: f64::INFINITY,
            peak_error_um: f64::INFINITY,
            linearity_pct: f64::INFINITY,
        };
        ScanMetrics {
            central_fraction: central,
            range_um: f64::NAN,
            all: inf,
            rms_error_pct_of_range: f64::INFINITY,
            periods: Vec::new(),
        }
    }
}

/// Running sums of one set of lines.
#[derive(Default, Clone, Copy)]
struct Sums {
    n: usize,
    sq: f64,
    peak: f64,
    lin: f64,
}

impl Sums {
    fn add_line(&mut self, r: &[f64], y: &[f64]) {
        let n = r.len();
        if n == 0 {
            return;
        }
        // The sums in sample order; the maxima (of values >= +0, NaN ignored: the same
        // whatever the order) in four lanes, so that no chain of `max` sets the pace.
        let mut lin_fit = LineFit::default();
        let mut sq = self.sq;
        let mut peak = [self.peak; 4];
        let (rc, yc) = (r.chunks_exact(4), y.chunks_exact(4));
        let (rt, yt) = (rc.remainder(), yc.remainder());
        for (r4, y4) in rc.zip(yc) {
            for j in 0..4 {
                let e = r4[j] - y4[j];
                sq += e * e;
                peak[j] = peak[j].max(e.abs());
                lin_fit.push(r4[j], y4[j]);
            }
        }
        for (j, (&r, &y)) in rt.iter().zip(yt).enumerate() {
            let e = r - y;
            sq += e * e;
            peak[j] = peak[j].max(e.abs());
            lin_fit.push(r, y);
        }
        self.sq = sq;
        self.peak = peak.into_iter().fold(self.peak, f64::max);
        self.n += n;
        let (a, b) = lin_fit.solve();
        let mut dev = [0.0f64; 4];
        for (r4, y4) in r.chunks_exact(4).zip(y.chunks_exact(4)) {
            for j in 0..4 {
                dev[j] = dev[j].max((y4[j] - a - b * r4[j]).abs());
            }
        }
        for (j, (&r, &y)) in rt.iter().zip(yt).enumerate() {
            dev[j] = dev[j].max((y - a - b * r).abs());
        }
        let dev = dev.into_iter().fold(0.0, f64::max);
        self.lin = self.lin.max(dev);
    }

    fn figures(&self, range: f64) -> LineFigures {
        LineFigures {
            rms_error_um: if self.n > 0 {
                (self.sq / self.n as f64).sqrt()
            } else {
                f64::NAN
            },
            peak_error_um: self.peak,
            linearity_pct: 100.0 * self.lin / range,
        }
    }

    fn merge(&mut self, o: &Sums) {
        self.n += o.n;
        self.sq += o.sq;
        self.peak = self.peak.max(o.peak);
        self.lin = self.lin.max(o.lin);
    }
}

/// Least squares `y = a + b x`, centred for accuracy.
#[derive(Default)]
struct LineFit {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    sxy: f64,
}

impl LineFit {
    fn push(&mut self, x: f64, y: f64) {
        self.n += 1.0;
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
    }

    fn solve(&self) -> (f64, f64) {
        let mx = self.sx / self.n;
        let my = self.sy / self.n;
        let vxx = self.sxx / self.n - mx * mx;
        let vxy = self.sxy / self.n - mx * my;
        // A flat line (a raster plateau): its deviation from its mean.
        let b = if vxx > 1e-24 * (1.0 + mx * mx) {
            vxy / vxx
        } else {
            0.0
        };
        (my - b * mx, b)
    }
}

/// The scan metrics of the reference `r` and position `y` (one sample per controller
/// period), over the whole periods from sample `skip` on (a warm-up before it is left
/// out), with the lines `lines` of each period and the central fraction `central`.
pub fn scan_metrics(
    r: &[f64],
    y: &[f64],
    skip: usize,
    lines: &Lines,
    central: f64,
) -> Result<ScanMetrics> {
    if !(central > 0.0 && central <= 1.0) {
        return Err(ControlError::InvalidParameter {
            name: "central fraction",
            reason: format!("{central} must be in (0, 1]"),
        });
    }
    if r.len() != y.len() || lines.period == 0 || r.len() < skip + lines.period {
        return Err(ControlError::BadSignal(format!(
            "scan metrics need at least one whole period of {} samples after {skip}, got {}",
            lines.period,
            r.len()
        )));
    }
    let n = lines.period;
    let first = &r[skip..skip + n];
    let (lo, hi) = first
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    let range = hi - lo;
    if !(range > 0.0) {
        return Err(ControlError::BadSignal(
            "the reference does not move: a scan needs a range".into(),
        ));
    }
    let periods = (r.len() - skip) / n;
    let mut all = Sums::default();
    let mut per = Vec::with_capacity(periods);
    for p in 0..periods {
        let mut s = Sums::default();
        for &(start, len) in &lines.lines {
            let cut = ((1.0 - central) * 0.5 * len as f64).round() as usize;
            let a = skip + p * n + start + cut;
            let b = (skip + p * n + start + len).saturating_sub(cut);
            if b > r.len() || b <= a {
                continue;
            }
            s.add_line(&r[a..b], &y[a..b]);
        }
        all.merge(&s);
        per.push(PeriodFigures {
            period: p,
            figures: s.figures(range),
        });
    }
    let figures = all.figures(range);
    Ok(ScanMetrics {
        central_fraction: central,
        range_um: range,
        all: figures,
        rms_error_pct_of_range: 100.0 * figures.rms_error_um / range,
        periods: per,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scan::profile::rounded_triangle;

    #[test]
    fn lag_counts_as_error_not_as_nonlinearity() {
        let n: usize = 1000;
        let r: Vec<f64> = (0..2 * n)
            .map(|i| rounded_triangle(i as f64 / n as f64, 0.0))
            .collect();
        // A position lagging by 5 samples and scaled by 0.9: a straight line.
        let y: Vec<f64> = (0..2 * n).map(|i| 0.9 * r[i.saturating_sub(5)]).collect();
        let lines = Lines::between_extremes(&r[..n]);
        let m = scan_metrics(&r, &y, 0, &lines, 0.8).unwrap();
        assert_eq!(m.periods.len(), 2);
        assert!((m.range_um - 1.0).abs() < 1e-12);
        assert!(m.all.linearity_pct < 1e-9, "{}", m.all.linearity_pct);
        // The error on the rise is 0.1 r + 0.9 * 5 * slope: exact at the central ends.
        assert!(m.all.peak_error_um > 0.09 && m.all.peak_error_um < 0.1 + 0.01);
        // A bow of 1 % of the range in the middle of each line.
        let bow: Vec<f64> = (0..2 * n)
            .map(|i| {
                r[i] + 0.01
                    * (std::f64::consts::PI * 2.0 * i as f64 / n as f64)
                        .sin()
                        .abs()
            })
            .collect();
        let m = scan_metrics(&r, &bow, 0, &lines, 0.8).unwrap();
        assert!(m.all.linearity_pct > 0.3 && m.all.linearity_pct < 1.0);
        assert!((m.all.peak_error_um - 0.01).abs() < 1e-4);
    }

    #[test]
    fn central_fraction_and_input_checked() {
        let r = vec![0.0, 1.0, 0.0, 1.0];
        let lines = Lines::between_extremes(&r[..2]);
        assert!(scan_metrics(&r, &r, 0, &lines, 0.0).is_err());
        assert!(scan_metrics(&r, &r[..3], 0, &lines, 0.8).is_err());
        assert!(scan_metrics(&[1.0; 4], &[1.0; 4], 0, &lines, 0.8).is_err());
    }
}
