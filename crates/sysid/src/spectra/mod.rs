//! Welch cross-spectra, the H1/H2 frequency-response estimates and coherence
//! (thesis 3.1.2).
//!
//! The record is cut into segments of `nperseg` samples overlapping by `noverlap`,
//! each detrended and windowed; with `U_k`, `Y_k` their DFTs,
//! `Phi_uu = c sum |U_k|^2`, `Phi_yy = c sum |Y_k|^2`, `Phi_yu = c sum conj(U_k) Y_k`
//! (one-sided densities, `c = 2 / (fs sum w^2 K)`, as `scipy.signal.csd`). Then
//!
//! ```text
//! H1 = Phi_yu / Phi_uu          H2 = Phi_yy / conj(Phi_yu)
//! coherence = |Phi_yu|^2 / (Phi_uu Phi_yy)
//! ```
//!
//! The thesis's Eq 3.2 prints `|Phi_yu| / (Phi_yy Phi_uu)`, which is not dimensionless:
//! the squared form above is the standard one (docs/golden.md 2). Bins with coherence below the
//! threshold (0.6 in the thesis, after [49]) are marked untrusted.
//!
//! Speed: one complex FFT per segment carries both real signals (`z = u + i y`,
//! `U_k = (Z_k + conj Z_{N-k}) / 2`, `Y_k = (Z_k - conj Z_{N-k}) / 2i`), planned once,
//! with buffers kept from call to call; the segments and then the bins are shared out
//! among the threads so that the result does not depend on their number (run.rs). For
//! `nperseg` a power of two from 1024 (with AVX and FMA), the FFT's last radix-8 step(s)
//! are done in split/ with rustfft's own operations (the same bits), fused with the
//! detrend and window, and the transposes skipped: the bins are paired where the row
//! FFTs leave them.

use std::f64::consts::PI;

use num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use plant::Frf;

use crate::error::{Result, SysidError, check_finite, check_io, check_lengths};
use crate::iddata::IoData;

mod bins;
mod peaks;
mod run;
mod segments;
mod split;
use run::{Bins, Finish, Pool};
use segments::Segmenter;

#[cfg(test)]
mod tests;

/// Segment windows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// Periodic Hann (`scipy.signal.get_window("hann")`).
    #[default]
    Hann,
    /// Periodic Hamming.
    Hamming,
    /// No window.
    Rectangular,
}

impl Window {
    /// The `n` window coefficients (periodic, as scipy's default for spectra).
    pub fn coefficients(&self, n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let x = 2.0 * PI * k as f64 / n as f64;
                match self {
                    Window::Hann => 0.5 - 0.5 * x.cos(),
                    Window::Hamming => 0.54 - 0.46 * x.cos(),
                    Window::Rectangular => 1.0,
                }
            })
            .collect()
    }
}

/// Detrending applied to each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Detrend {
    /// None.
    None,
    /// Subtract the mean (scipy's default).
    #[default]
    Mean,
    /// Subtract the least-squares line.
    Linear,
}

/// Options of the Welch estimate (plain data, `serde(default)`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WelchOptions {
    /// Segment length in samples.
    pub nperseg: usize,
    /// Overlap in samples (default: half a segment).
    pub noverlap: Option<usize>,
    /// Window.
    pub window: Window,
    /// Detrending per segment.
    pub detrend: Detrend,
    /// Coherence below this marks a bin as untrusted (thesis: 0.6).
    pub coherence_threshold: f64,
    /// Smallest prominence in dB for a resonance or anti-resonance to be reported.
    pub min_prominence_db: f64,
}

impl Default for WelchOptions {
    fn default() -> Self {
        WelchOptions {
            nperseg: 8192,
            noverlap: None,
            window: Window::Hann,
            detrend: Detrend::Mean,
            coherence_threshold: 0.6,
            min_prominence_db: 6.0,
        }
    }
}

impl WelchOptions {
    /// Check the options against a record of `n` samples.
    pub fn validate(&self, n: usize) -> Result<()> {
        if self.nperseg < 4 {
            return Err(SysidError::BadOption {
                name: "nperseg",
                reason: format!(
                    "segment length must be at least 4 samples, got {}",
                    self.nperseg
                ),
            });
        }
        if self.noverlap() >= self.nperseg {
            return Err(SysidError::BadOption {
                name: "noverlap",
                reason: format!(
                    "overlap {} must be below the segment length {}",
                    self.noverlap(),
                    self.nperseg
                ),
            });
        }
        if !(0.0..=1.0).contains(&self.coherence_threshold) {
            return Err(SysidError::BadOption {
                name: "coherence_threshold",
                reason: format!("must lie in [0, 1], got {}", self.coherence_threshold),
            });
        }
        if n < self.nperseg {
            return Err(SysidError::TooShort {
                what: format!("a Welch estimate with segments of {} samples", self.nperseg),
                needed: self.nperseg,
                got: n,
            });
        }
        Ok(())
    }

    fn noverlap(&self) -> usize {
        self.noverlap.unwrap_or(self.nperseg / 2)
    }
}

/// A resonance (local maximum of |H|) or anti-resonance (local minimum).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// Bin index.
    pub bin: usize,
    /// Frequency of the bin.
    pub f_hz: f64,
    /// |H| in dB.
    pub mag_db: f64,
    /// Height above (depth below) the higher of the two neighbouring valleys (ridges),
    /// as `scipy.signal.find_peaks`'s prominence.
    pub prominence_db: f64,
    /// Coherence at the bin.
    pub coherence: f64,
    /// Whether the coherence reaches the threshold there.
    pub trusted: bool,
}

/// Spectra, H1 (in the [`Frf`]), H2, coherence and what stands out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spectra {
    /// H1 with coherence.
    pub frf: Frf,
    /// H2 on the same grid.
    pub h2: Vec<Complex64>,
    /// Input auto-spectral density (units^2 / Hz).
    pub puu: Vec<f64>,
    /// Output auto-spectral density.
    pub pyy: Vec<f64>,
    /// Cross-spectral density `Phi_yu`.
    pub pyu: Vec<Complex64>,
    /// True where coherence is below the threshold (or the input has no power).
    pub low_coherence: Vec<bool>,
    /// Resonances, most prominent first.
    pub resonances: Vec<Peak>,
    /// Anti-resonances, most prominent first (often in low-coherence bins).
    pub antiresonances: Vec<Peak>,
    /// Segments averaged.
    pub segments: usize,
    /// Frequency resolution in Hz.
    pub df_hz: f64,
}

/// Reusable plan and buffers for repeated estimates with the same segment length.
pub struct Welch {
    opts: WelchOptions,
    fft: std::sync::Arc<dyn rustfft::Fft<f64>>,
    split: Option<split::Split8>,
    window: Vec<f64>,
    pool: Pool,
}

impl std::fmt::Debug for Welch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Welch").field("opts", &self.opts).finish()
    }
}

impl Welch {
    /// Plan the FFT for `opts.nperseg`.
    pub fn new(opts: WelchOptions) -> Welch {
        let n = opts.nperseg.max(1);
        let mut planner = FftPlanner::new();
        let window = opts.window.coefficients(n);
        let split = split::Split8::new(n, &window, &mut planner);
        let fft = planner.plan_fft_forward(n);
        Welch {
            window,
            opts,
            fft,
            split,
            pool: Pool::default(),
        }
    }

    /// Estimate from a record (at its [`IoData::sample_rate_hz`]).
    pub fn estimate(&mut self, data: &IoData) -> Result<Spectra> {
        self.estimate_slices(data.u(), data.y(), data.sample_rate_hz())
    }

    /// [`Welch::estimate`] on bare slices sampled at `fs_hz`.
    pub(crate) fn estimate_slices(&mut self, u: &[f64], y: &[f64], fs_hz: f64) -> Result<Spectra> {
        self.estimate_on(u, y, fs_hz, crate::par::team)
    }

    /// [`Welch::estimate_slices`] on the team `team(max)` gives.
    fn estimate_on(
        &mut self,
        u: &[f64],
        y: &[f64],
        fs_hz: f64,
        team: impl FnOnce(usize) -> crate::par::Team,
    ) -> Result<Spectra> {
        let o = self.opts.clone();
        o.validate(u.len())?;
        // The helpers wake while the input is checked and the work laid out.
        let team = team(usize::MAX);
        // With detrending, every segment's mean is computed anyway: a non-finite sample
        // makes it non-finite, so the finiteness check rides on that pass (below) and
        // only the samples after the last segment are checked here.
        if o.detrend == Detrend::None {
            check_io(u, y, o.nperseg, "a Welch estimate")?;
        } else {
            check_lengths(u, y, o.nperseg, "a Welch estimate")?;
        }
        if !(fs_hz.is_finite() && fs_hz > 0.0) {
            return Err(SysidError::BadOption {
                name: "sample rate",
                reason: format!("must be positive and finite, got {fs_hz} Hz"),
            });
        }
        let n = o.nperseg;
        let step = n - o.noverlap();
        let segments = (u.len() - n) / step + 1;
        // Segments in fixed groups, on the machine's cores (run.rs: the result depends
        // on the record only, not on the thread count).
        let seg = Segmenter {
            fft: &*self.fft,
            split: self.split.as_ref(),
            window: &self.window,
            detrend: o.detrend,
            n,
            step,
            segments,
            u,
            y,
        };
        let s2: f64 = self.window.iter().map(|w| w * w).sum();
        let df = fs_hz / n as f64;
        let fin = Finish {
            scale: 1.0 / (fs_hz * s2 * segments as f64),
            coherence_threshold: o.coherence_threshold,
            df_hz: df,
            min_prominence_db: o.min_prominence_db,
        };
        let bins = self.pool.run(&seg, &fin, team);
        if o.detrend != Detrend::None {
            // A non-finite trend, or samples no segment covers: the exact check (it
            // names the first bad sample; a finite record whose segment sums merely
            // overflowed passes it).
            let covered = (segments - 1) * step + n;
            if !bins.finite {
                check_finite("input", u)?;
                check_finite("output", y)?;
            } else {
                check_finite("input", &u[covered..])
                    .and_then(|_| check_finite("output", &y[covered..]))
                    .map_err(|e| match e {
                        SysidError::NonFinite { what, index } => SysidError::NonFinite {
                            what,
                            index: index + covered,
                        },
                        e => e,
                    })?;
            }
        }
        let Bins {
            puu,
            pyy,
            pyu,
            h1,
            h2,
            coh,
            low,
            resonances,
            antiresonances,
            ..
        } = bins;
        let f_hz: Vec<f64> = (0..puu.len()).map(|k| k as f64 * df).collect();
        Ok(Spectra {
            frf: Frf::new(f_hz, h1, Some(coh))?,
            h2,
            puu,
            pyy,
            pyu,
            low_coherence: low,
            resonances,
            antiresonances,
            segments,
            df_hz: df,
        })
    }
}

/// One-shot Welch estimate (plans the FFT each call; reuse [`Welch`] for many).
pub fn welch(data: &IoData, opts: &WelchOptions) -> Result<Spectra> {
    opts.validate(data.len())?;
    Welch::new(opts.clone()).estimate(data)
}

/// Partial sums of [`fast_sum`].
const LANES: usize = 16;

/// Sum with sixteen independent partial sums (a serial sum is latency bound).
fn fast_sum(x: &[f64]) -> f64 {
    let mut s = [0.0f64; LANES];
    let c = x.chunks_exact(LANES);
    let r = c.remainder();
    lane_sums(&mut s, &x[..x.len() - r.len()]);
    lanes_total(&s, r)
}

/// Add the whole lanes of `x` (its length a multiple of [`LANES`]) to the partial sums.
#[inline(always)]
fn lane_sums(s: &mut [f64; LANES], x: &[f64]) {
    for v in x.chunks_exact(LANES) {
        for l in 0..LANES {
            s[l] += v[l];
        }
    }
}

/// [`lane_sums`] of `x` into two sets of partial sums at once (the same additions in
/// each as two passes).
#[inline(always)]
fn lane_sums2(a: &mut [f64; LANES], b: &mut [f64; LANES], x: &[f64]) {
    for v in x.chunks_exact(LANES) {
        for l in 0..LANES {
            a[l] += v[l];
            b[l] += v[l];
        }
    }
}

/// The partial sums added up, then the rest `r` (as [`fast_sum`] ends).
#[inline(always)]
fn lanes_total(s: &[f64; LANES], r: &[f64]) -> f64 {
    s.iter().sum::<f64>() + r.iter().sum::<f64>()
}

/// Mean and slope (per sample, about the segment centre) to subtract.
fn trend(x: &[f64], d: Detrend) -> (f64, f64) {
    match d {
        Detrend::None => (0.0, 0.0),
        Detrend::Mean => (fast_sum(x) / x.len() as f64, 0.0),
        Detrend::Linear => {
            let n = x.len() as f64;
            let c = (n - 1.0) / 2.0;
            let mean = x.iter().sum::<f64>() / n;
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (k, v) in x.iter().enumerate() {
                let t = k as f64 - c;
                sxy += t * v;
                sxx += t * t;
            }
            (mean, if sxx > 0.0 { sxy / sxx } else { 0.0 })
        }
    }
}
