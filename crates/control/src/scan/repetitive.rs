//! Repetitive control: an internal model of the period in the loop, where the period is
//! known (`N` controller samples).
//!
//! The plug-in form: a delay line of one period adds, to the error the feedback
//! controller sees, what the error of the periods before asks for,
//!
//! ```text
//! u = C (e + v),   v = RC(z) e,   RC(z) = kr z^(m - N) Q(z) / (1 - Q(z) z^-N)
//! ```
//!
//! (M. Tomizuka, T.-C. Tsao, K.-K. Chew, "Analysis and synthesis of discrete-time
//! repetitive controllers", ASME J. Dyn. Sys. Meas. Control 111, 1989). `kr` is the
//! learning gain, `m` a phase lead of whole samples (possible because the delay line
//! holds the last period: `v(k)` uses `e(k - N + m + i)`), and `Q` a zero-phase FIR
//! low-pass of `2h + 1` taps, a sampled Gaussian normalised to unit DC gain. Its taps
//! are positive, so `|Q| <= Q(1) = 1` at every frequency; it is one half at the cut-off.
//! With `u = C1 (e + v) - C2 y` as the loop runs the law, `v` is a change of the
//! reference the controller sees, and with the complementary sensitivity of the sampled
//! loop `T = C1 H P_d / (1 + (C1 + C2) H P_d)` the error obeys
//!
//! ```text
//! e (1 + T RC) = (1 - T) r,   1 + T RC = (1 - Q z^-N (1 - kr z^m T)) / (1 - Q z^-N)
//! ```
//!
//! so the loop with the RC is stable (the feedback loop being stable) when
//!
//! ```text
//! |Q(e^jw) (1 - kr e^{j w m} T(e^jw))| < 1   at every frequency w in [0, pi]
//! ```
//!
//! (the small-gain condition of Tomizuka et al.), and at the harmonics of the period the
//! error shrinks by that factor from one period to the next. The check is made before
//! running on a dense grid of `[0, Nyquist]` (8192 points and the period's harmonics),
//! with the plant off by a stated gain and phase band as for the ILC
//! ([`super::ilc`]), and its worst value is reported. `m` is chosen, unless given, among
//! the leads whose check holds as the one that minimises the error predicted after the
//! periods run, `sum_h |(1 - T) R_h|^2 |Q (1 - kr e^{j w_h m} T)|^(2 P)` over the
//! harmonics `w_h` of the reference's period (`R_h` its DFT, `P` periods).

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use super::ilc::{LearningSource, hp_of};
use super::model::LoopModel;
use super::spectrum::{Spectrum, bin_hz};
use crate::error::{ControlError, Result};

mod run;
pub use run::{RepetitiveRun, RepetitiveStatus, run};

/// Settings of the repetitive controller and of its stability check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RepetitiveOptions {
    /// Learning gain `kr`, in (0, 2].
    pub gain: f64,
    /// Phase lead `m` (samples); `None`: chosen (the module's documentation says how).
    pub lead: Option<usize>,
    /// Frequency where `Q` is one half (Hz).
    pub q_cutoff_hz: f64,
    /// Relative gain uncertainty of the plant in the check (0.2: -20 % .. +20 %).
    pub gain_band: f64,
    /// Phase uncertainty of the plant in the check (degrees).
    pub phase_band_deg: f64,
}

impl Default for RepetitiveOptions {
    fn default() -> RepetitiveOptions {
        RepetitiveOptions {
            gain: 1.0,
            lead: None,
            q_cutoff_hz: 1000.0,
            gain_band: 0.2,
            phase_band_deg: 20.0,
        }
    }
}

impl RepetitiveOptions {
    /// Check the settings.
    pub fn validate(&self) -> Result<()> {
        let bad = |name: &'static str, reason: String| {
            Err(ControlError::InvalidParameter { name, reason })
        };
        if !(self.gain > 0.0 && self.gain <= 2.0) {
            return bad(
                "repetitive gain",
                format!("{} must be in (0, 2]", self.gain),
            );
        }
        super::ilc::check_q_and_band(self.q_cutoff_hz, self.gain_band, self.phase_band_deg)
    }
}

/// A zero-phase FIR filter `Q(z) = sum_{i=-h}^{h} q_i z^-i`, `q_-i = q_i`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ZeroPhaseFir {
    /// `q_-h, ..., q_0, ..., q_h`.
    pub taps: Vec<f64>,
}

impl ZeroPhaseFir {
    /// A sampled Gaussian, one half at `cutoff_hz` (at period `ts_s`), cut at four
    /// standard deviations, normalised to unit DC gain.
    pub fn gaussian(cutoff_hz: f64, ts_s: f64) -> Result<ZeroPhaseFir> {
        let a = 2.0 * std::f64::consts::PI * cutoff_hz * ts_s;
        if !(a > 0.0 && a < 0.5 * std::f64::consts::PI) {
            return Err(ControlError::InvalidParameter {
                name: "Q cut-off",
                reason: format!(
                    "{cutoff_hz} Hz must be positive and below a quarter of the rate ({} Hz)",
                    0.25 / ts_s
                ),
            });
        }
        // exp(-sigma^2 a^2 / 2) = 1/2 at the cut-off.
        let sigma = (2.0 * std::f64::consts::LN_2).sqrt() / a;
        let h = (4.0 * sigma).ceil().max(1.0) as usize;
        let mut taps: Vec<f64> = (0..=2 * h)
            .map(|j| {
                let i = j as f64 - h as f64;
                (-0.5 * i * i / (sigma * sigma)).exp()
            })
            .collect();
        let s: f64 = taps.iter().sum();
        taps.iter_mut().for_each(|t| *t /= s);
        Ok(ZeroPhaseFir { taps })
    }

    /// `h`: the filter looks `h` samples ahead and behind.
    pub fn half_width(&self) -> usize {
        self.taps.len() / 2
    }

    /// `Q(e^{j w})` (real: zero phase), `w` in rad/sample.
    pub fn response(&self, w: f64) -> f64 {
        let h = self.half_width();
        self.taps[h]
            + 2.0
                * (1..=h)
                    .map(|i| self.taps[h + i] * (w * i as f64).cos())
                    .sum::<f64>()
    }
}

/// The repetitive controller as the loop steps it (`LoopConfig::repetitive`).
#[derive(Debug, Clone, PartialEq)]
pub struct Repetitive {
    /// `N`: samples per period.
    pub period: usize,
    /// `m`: phase lead (samples).
    pub lead: usize,
    /// `kr`.
    pub gain: f64,
    /// `Q`.
    pub q: ZeroPhaseFir,
}

/// The delay line of a run: the last `N + h + 1` errors and outputs.
#[derive(Debug, Clone)]
pub struct RepetitiveState<'a> {
    f: &'a Repetitive,
    e: Vec<f64>,
    v: Vec<f64>,
    k: usize,
}

impl Repetitive {
    /// The controller, checked: `N >= m + h` and `N > h` (causal), a finite gain.
    pub fn new(period: usize, lead: usize, gain: f64, q: ZeroPhaseFir) -> Result<Repetitive> {
        let h = q.half_width();
        if q.taps.len() != 2 * h + 1 || q.taps.iter().any(|t| !t.is_finite()) {
            return Err(ControlError::BadModel(
                "Q needs an odd number of finite taps".into(),
            ));
        }
        if period <= h || period < lead + h {
            return Err(ControlError::InvalidParameter {
                name: "repetitive lead",
                reason: format!(
                    "a period of {period} samples cannot hold a lead of {lead} and Q's {h} samples of look-ahead: \
                     lower the lead or raise the Q cut-off"
                ),
            });
        }
        if !gain.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "repetitive gain",
                reason: format!("{gain} must be finite"),
            });
        }
        Ok(Repetitive {
            period,
            lead,
            gain,
            q,
        })
    }

    /// The delay line at rest (zeros), for one run.
    pub fn start(&self) -> RepetitiveState<'_> {
        let len = self.period + self.q.half_width() + 1;
        RepetitiveState {
            f: self,
            e: vec![0.0; len],
            v: vec![0.0; len],
            k: 0,
        }
    }

    /// `RC(e^{jw})`, `w` in rad/sample (infinite where `Q z^-N = 1`).
    pub fn response(&self, w: f64) -> Complex64 {
        let q = self.q.response(w);
        let zn = Complex64::from_polar(1.0, -w * self.period as f64);
        self.gain * Complex64::from_polar(1.0, w * self.lead as f64) * zn * q / (1.0 - q * zn)
    }
}

impl RepetitiveState<'_> {
    /// One controller period: the measured error `e(k)` in, `v(k)` out,
    /// `v(k) = sum_i q_i (v(k - N + i) + kr e(k - N + m + i))`.
    #[inline]
    pub fn step(&mut self, e: f64) -> f64 {
        let f = self.f;
        let len = self.e.len();
        let k = self.k;
        self.e[k % len] = e;
        let h = f.q.half_width();
        let mut acc = 0.0;
        for (j, q) in f.q.taps.iter().enumerate() {
            // i = j - h; v at k - N + i, e at k - N + m + i (both in the line, zero before 0).
            if let Some(jv) = (k + j).checked_sub(f.period + h) {
                let ee = self.e[(jv + f.lead) % len];
                acc += q * (self.v[jv % len] + f.gain * ee);
            } else if let Some(je) = (k + j + f.lead).checked_sub(f.period + h) {
                acc += q * f.gain * self.e[je % len];
            }
        }
        self.v[k % len] = acc;
        self.k += 1;
        acc
    }
}

/// The stability check, made before the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StabilityCheck {
    /// Worst `|Q (1 - kr e^{jwm} T)|` over the frequencies and the uncertainty band.
    pub worst: f64,
    /// The frequency of the worst value (Hz).
    pub worst_f_hz: f64,
    /// Worst value with the nominal plant.
    pub nominal_worst: f64,
    /// The contraction per period at the period's first harmonic, nominal plant.
    pub first_harmonic_factor: f64,
    /// The gain band checked (fraction).
    pub gain_band: f64,
    /// The phase band checked (degrees).
    pub phase_band_deg: f64,
    /// Number of frequencies checked.
    pub frequencies: usize,
    /// With a measured FRF: its highest frequency; above it `T` is taken as zero (Hz).
    pub known_up_to_hz: Option<f64>,
    /// Whether `worst < 1`.
    pub holds: bool,
}

/// The designed controller and its check.
#[derive(Debug, Clone)]
pub struct RcDesign {
    /// The controller.
    pub filter: Repetitive,
    /// Whether the lead was chosen (not given).
    pub lead_automatic: bool,
    /// `|Q|` at the cut-off asked for (one half, up to the sampling of the Gaussian).
    pub q_at_cutoff: f64,
    /// The check.
    pub check: StabilityCheck,
    /// `(f_hz, nominal, worst)` of the condition on the grid (to draw).
    pub curve: Vec<(f64, f64, f64)>,
}

/// The points of the uncertainty band: 9 gains by 9 phases, corners included.
fn band(opts: &RepetitiveOptions) -> Vec<Complex64> {
    let m = 9;
    let mut v = Vec::with_capacity(m * m);
    for i in 0..m {
        let d = -opts.gain_band + 2.0 * opts.gain_band * i as f64 / (m - 1) as f64;
        for j in 0..m {
            let th = (-opts.phase_band_deg + 2.0 * opts.phase_band_deg * j as f64 / (m - 1) as f64)
                .to_radians();
            v.push(Complex64::from_polar(1.0 + d, th));
        }
    }
    v
}

/// The check's frequencies (Hz): 8192 steps of `[0, Nyquist]` and the period's harmonics.
fn grid(n: usize, ts_s: f64) -> Vec<f64> {
    let ny = 0.5 / ts_s;
    let g = 8192;
    let mut f: Vec<f64> = (0..=g).map(|i| ny * i as f64 / g as f64).collect();
    f.extend((1..=n / 2).map(|k| k as f64 / (n as f64 * ts_s)));
    f.sort_by(|a, b| a.total_cmp(b));
    f.dedup_by(|a, b| (*a - *b).abs() <= 1e-9 * ny);
    f
}

/// `C1 H P` and `(C1 + C2) H P` of the loop at `f_hz` from the source (`None` where the
/// FRF does not reach); at DC, a thousandth of a hertz (the integrator's limit).
fn loop_at(model: &LoopModel, src: &LearningSource, f_hz: f64) -> Option<(Complex64, Complex64)> {
    let f = if f_hz > 0.0 { f_hz } else { 1e-3 };
    let hp = hp_of(model, src, f)?;
    Some((model.c_error_at(f) * hp, model.c_at(f) * hp))
}

type Point = (f64, f64, Option<(Complex64, Complex64)>);

/// `|Q (1 - kr e^{jwm} T)|` at one point with the plant scaled by `p` (`|Q|` where the
/// loop is unknown).
fn value(kr: f64, m: usize, p: Complex64, (w, qv, l): &Point) -> f64 {
    l.map_or(qv.abs(), |(c1hp, chp)| {
        let t = c1hp * p / (1.0 + chp * p);
        qv.abs() * (1.0 - kr * Complex64::from_polar(1.0, w * m as f64) * t).norm()
    })
}

/// The worst value over the points and the band, and where; `None` as soon as a value
/// reaches `stop`.
fn worst_of(
    kr: f64,
    m: usize,
    pts: &[Point],
    fs: &[f64],
    band: &[Complex64],
    stop: f64,
) -> Option<(f64, f64)> {
    let mut w = (0.0f64, 0.0);
    for (f, p) in fs.iter().zip(pts) {
        for b in band {
            let v = value(kr, m, *b, p);
            if v >= stop {
                return None;
            }
            if v > w.0 {
                w = (v, *f);
            }
        }
    }
    Some(w)
}

/// The lead that minimises the predicted error after `periods` periods,
/// `sum_h |(1 - T) R_h|^2 |Q (1 - kr e^{jwm} T)|^(2 periods)` over the harmonics `h` of the
/// period, among the leads whose check holds (the first in that order); when none holds,
/// the best by that measure.
fn choose_lead(
    model: &LoopModel,
    src: &LearningSource,
    q: &ZeroPhaseFir,
    period_um: &[f64],
    periods: usize,
    opts: &RepetitiveOptions,
    check: (&[Point], &[f64], &[Complex64]),
) -> usize {
    let n = period_um.len();
    let ts = model.ts_s;
    let spectrum = Spectrum::new(n).forward(period_um);
    let one = Complex64::new(1.0, 0.0);
    // The harmonics that carry error and that Q lets through.
    let harm: Vec<(Point, f64)> = (1..=n / 2)
        .filter_map(|k| {
            let f = bin_hz(k, n, ts);
            let w = 2.0 * std::f64::consts::PI * f * ts;
            let qv = q.response(w);
            let l = loop_at(model, src, f)?;
            let t = l.0 / (1.0 + l.1);
            let e = ((one - t) * spectrum[k]).norm_sqr();
            (qv.abs() > 1e-6 && e > 0.0).then_some(((w, qv, Some(l)), e))
        })
        .collect();
    let top = (n - q.half_width()).min(1000);
    let exp = 2.0 * periods.max(1) as f64;
    let mut by: Vec<(f64, usize)> = (0..=top)
        .map(|m| {
            let j = harm
                .iter()
                .map(|(p, e)| e * value(opts.gain, m, one, p).powf(exp))
                .sum::<f64>();
            (j, m)
        })
        .collect();
    by.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let (pts, fs, band) = check;
    by.iter()
        .find(|(_, m)| worst_of(opts.gain, *m, pts, fs, band, 1.0).is_some())
        .map_or(by[0].1, |b| b.1)
}

/// Design the repetitive controller for one period of the reference (`period_um`, one
/// sample per controller period) run for `periods` periods, and check its stability.
pub fn design(
    model: &LoopModel,
    src: &LearningSource,
    period_um: &[f64],
    periods: usize,
    opts: &RepetitiveOptions,
) -> Result<RcDesign> {
    opts.validate()?;
    let n = period_um.len();
    let ts = model.ts_s;
    let q = ZeroPhaseFir::gaussian(opts.q_cutoff_hz, ts)?;
    let h = q.half_width();
    if n <= h || n < 4 {
        return Err(ControlError::InvalidParameter {
            name: "Q cut-off",
            reason: format!(
                "Q at {} Hz looks {h} samples ahead, the period has only {n}: raise the cut-off",
                opts.q_cutoff_hz
            ),
        });
    }
    let fs = grid(n, ts);
    let w_of = |f: f64| 2.0 * std::f64::consts::PI * f * ts;
    // Per frequency: w, Q, and the loop's C1 H P and C H P (None: unknown, T taken as 0).
    let pts: Vec<Point> = fs
        .iter()
        .map(|&f| (w_of(f), q.response(w_of(f)), loop_at(model, src, f)))
        .collect();
    let band_pts = band(opts);
    let (lead, lead_automatic) = match opts.lead {
        Some(m) => (m, false),
        None => (
            choose_lead(
                model,
                src,
                &q,
                period_um,
                periods,
                opts,
                (&pts, &fs, &band_pts),
            ),
            true,
        ),
    };
    let filter = Repetitive::new(n, lead, opts.gain, q)?;
    let one = Complex64::new(1.0, 0.0);
    let (worst, worst_f) =
        worst_of(opts.gain, lead, &pts, &fs, &band_pts, f64::INFINITY).unwrap_or((f64::NAN, 0.0));
    let mut nominal_worst = 0.0f64;
    let curve: Vec<(f64, f64, f64)> = fs
        .iter()
        .zip(&pts)
        .map(|(f, p)| {
            let nom = value(opts.gain, lead, one, p);
            nominal_worst = nominal_worst.max(nom);
            let wc = band_pts
                .iter()
                .map(|b| value(opts.gain, lead, *b, p))
                .fold(nom, f64::max);
            (*f, nom, wc)
        })
        .collect();
    let f1 = 1.0 / (n as f64 * ts);
    let first = (
        w_of(f1),
        filter.q.response(w_of(f1)),
        loop_at(model, src, f1),
    );
    let first_harmonic_factor = value(opts.gain, lead, one, &first);
    let known_up_to_hz = match src {
        LearningSource::Frf(f) => f.f_hz.last().copied(),
        LearningSource::Model => None,
    };
    Ok(RcDesign {
        q_at_cutoff: filter.q.response(w_of(opts.q_cutoff_hz)),
        filter,
        lead_automatic,
        check: StabilityCheck {
            worst,
            worst_f_hz: worst_f,
            nominal_worst,
            first_harmonic_factor,
            gain_band: opts.gain_band,
            phase_band_deg: opts.phase_band_deg,
            frequencies: fs.len(),
            known_up_to_hz,
            holds: worst < 1.0,
        },
        curve,
    })
}

#[cfg(test)]
mod tests;
