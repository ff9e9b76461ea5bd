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
//! the squared form above is the standard one (SPEC.md). Bins with coherence below the
//! threshold (0.6 in the thesis, after [49]) are marked untrusted.
//!
//! Speed: one complex FFT per segment carries both real signals (`z = u + i y`,
//! `U_k = (Z_k + conj Z_{N-k}) / 2`, `Y_k = (Z_k - conj Z_{N-k}) / 2i`), planned once,
//! with buffers reused.

use std::f64::consts::PI;

use num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use plant::Frf;

use crate::error::{Result, SysidError, check_finite, check_io, check_lengths};

mod segments;
use segments::{Partial, SEGMENTS_PER_GROUP, Segmenter};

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
    window: Vec<f64>,
    buf: Vec<Complex64>,
    scratch: Vec<Complex64>,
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
        let fft = FftPlanner::new().plan_fft_forward(n);
        let scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        Welch {
            window: opts.window.coefficients(n),
            opts,
            fft,
            buf: vec![Complex64::new(0.0, 0.0); n],
            scratch,
        }
    }

    /// Estimate from input `u` and output `y` sampled at `fs_hz`.
    pub fn estimate(&mut self, u: &[f64], y: &[f64], fs_hz: f64) -> Result<Spectra> {
        let o = self.opts.clone();
        o.validate(u.len())?;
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
        let nf = n / 2 + 1;
        // Segments in fixed groups, each summed on its own (on up to as many threads
        // as the machine offers), then the group sums added in group order: the
        // result depends on the record only, not on the thread count.
        let groups = segments.div_ceil(SEGMENTS_PER_GROUP);
        let threads = std::thread::available_parallelism()
            .map_or(1, |t| t.get())
            .min(groups);
        let mut parts: Vec<Option<Partial>> = vec![None; groups];
        let seg = Segmenter {
            fft: &*self.fft,
            window: &self.window,
            detrend: o.detrend,
            n,
            step,
            segments,
            u,
            y,
        };
        if threads <= 1 {
            for (g, slot) in parts.iter_mut().enumerate() {
                *slot = Some(seg.group(g, &mut self.buf, &mut self.scratch));
            }
        } else {
            let scratch_len = self.scratch.len();
            std::thread::scope(|scope| {
                let handles: Vec<_> = (0..threads)
                    .map(|t| {
                        let seg = &seg;
                        scope.spawn(move || {
                            let mut buf = vec![Complex64::new(0.0, 0.0); n];
                            let mut scratch = vec![Complex64::new(0.0, 0.0); scratch_len];
                            (t..groups)
                                .step_by(threads)
                                .map(|g| (g, seg.group(g, &mut buf, &mut scratch)))
                                .collect::<Vec<_>>()
                        })
                    })
                    .collect();
                for h in handles {
                    for (g, part) in h.join().expect("a Welch segment group panicked") {
                        parts[g] = Some(part);
                    }
                }
            });
        }
        let mut puu = vec![0.0; nf];
        let mut pyy = vec![0.0; nf];
        let mut pyu = vec![Complex64::new(0.0, 0.0); nf];
        if o.detrend != Detrend::None {
            // A non-finite trend, or samples no segment covers: the exact check (it
            // names the first bad sample; a finite record whose segment sums merely
            // overflowed passes it).
            let covered = (segments - 1) * step + n;
            if parts.iter().flatten().any(|p| !p.finite) {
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
        for part in parts.into_iter().flatten() {
            for k in 0..nf {
                puu[k] += part.puu[k];
                pyy[k] += part.pyy[k];
                pyu[k] += part.pyu[k];
            }
        }
        let s2: f64 = self.window.iter().map(|w| w * w).sum();
        let scale = 1.0 / (fs_hz * s2 * segments as f64);
        for k in 0..nf {
            let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            puu[k] *= scale * one_sided;
            pyy[k] *= scale * one_sided;
            pyu[k] *= scale * one_sided;
        }
        let pmax = puu.iter().fold(0.0f64, |a, &b| a.max(b));
        let mut h1 = Vec::with_capacity(nf);
        let mut h2 = Vec::with_capacity(nf);
        let mut coh = Vec::with_capacity(nf);
        let mut low = Vec::with_capacity(nf);
        for k in 0..nf {
            let excited = puu[k] > 1e-14 * pmax && pyy[k] > 0.0;
            if excited {
                h1.push(pyu[k] / puu[k]);
                h2.push(if pyu[k].norm() > 0.0 {
                    pyy[k] / pyu[k].conj()
                } else {
                    Complex64::new(0.0, 0.0)
                });
                let g = (pyu[k].norm_sqr() / (puu[k] * pyy[k])).clamp(0.0, 1.0);
                coh.push(g);
                low.push(g < o.coherence_threshold);
            } else {
                h1.push(Complex64::new(0.0, 0.0));
                h2.push(Complex64::new(0.0, 0.0));
                coh.push(0.0);
                low.push(true);
            }
        }
        let df = fs_hz / n as f64;
        let f_hz: Vec<f64> = (0..nf).map(|k| k as f64 * df).collect();
        // Extrema only where the input has power (within 30 dB of its peak): outside a
        // chirp's band H1 is noise over noise.
        let excited: Vec<bool> = puu.iter().map(|&p| p >= 1e-3 * pmax).collect();
        let (resonances, antiresonances) =
            find_peaks(&f_hz, &h1, &coh, &low, &excited, o.min_prominence_db);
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
pub fn welch(u: &[f64], y: &[f64], fs_hz: f64, opts: &WelchOptions) -> Result<Spectra> {
    opts.validate(u.len())?;
    Welch::new(opts.clone()).estimate(u, y, fs_hz)
}

/// Sum with sixteen independent partial sums (a serial sum is latency bound).
fn fast_sum(x: &[f64]) -> f64 {
    let mut s = [0.0f64; 16];
    let c = x.chunks_exact(16);
    let r = c.remainder();
    for v in c {
        for l in 0..16 {
            s[l] += v[l];
        }
    }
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

/// Local maxima and minima of |H| in dB, with prominence.
///
/// Anti-resonances sit where the output falls below the noise floor, so coherence is
/// low there (thesis Fig 3.4): extrema are searched on all excited bins, on |H| in dB
/// smoothed over five bins (noise in low-coherence regions then gives no spurious
/// extrema), refined to the raw extremum within two bins, and reported with their
/// coherence and whether the bin is trusted. Resonances must be trusted; an extremum
/// within 10 % in frequency of a more prominent one of its kind is dropped.
fn find_peaks(
    f: &[f64],
    h: &[Complex64],
    coh: &[f64],
    low: &[bool],
    excited: &[bool],
    min_prom: f64,
) -> (Vec<Peak>, Vec<Peak>) {
    let idx: Vec<usize> = (1..h.len())
        .filter(|&k| excited[k] && h[k].norm() > 0.0)
        .collect();
    let db: Vec<f64> = idx.iter().map(|&k| 20.0 * h[k].norm().log10()).collect();
    let half = 2usize;
    let smooth: Vec<f64> = (0..db.len())
        .map(|i| {
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(db.len());
            db[lo..hi].iter().sum::<f64>() / (hi - lo) as f64
        })
        .collect();
    let pick = |sign: f64| -> Vec<Peak> {
        let v: Vec<f64> = smooth.iter().map(|d| sign * d).collect();
        let mut out: Vec<Peak> = Vec::new();
        for i in 1..v.len().saturating_sub(1) {
            if !(v[i] > v[i - 1] && v[i] >= v[i + 1]) {
                continue;
            }
            // Prominence: walk out until a higher point; the lowest value on each side.
            let mut left_min = v[i];
            let mut j = i;
            while j > 0 {
                j -= 1;
                if v[j] > v[i] {
                    break;
                }
                left_min = left_min.min(v[j]);
            }
            let mut right_min = v[i];
            let mut j = i;
            while j + 1 < v.len() {
                j += 1;
                if v[j] > v[i] {
                    break;
                }
                right_min = right_min.min(v[j]);
            }
            let prom = v[i] - left_min.max(right_min);
            if prom < min_prom {
                continue;
            }
            let lo = i.saturating_sub(half);
            let hi = (i + half + 1).min(db.len());
            let best = (lo..hi)
                .max_by(|&a, &b| (sign * db[a]).total_cmp(&(sign * db[b])))
                .unwrap_or(i);
            let k = idx[best];
            if out.iter().any(|p| p.bin == k) {
                continue;
            }
            out.push(Peak {
                bin: k,
                f_hz: f[k],
                mag_db: db[best],
                prominence_db: prom,
                coherence: coh[k],
                trusted: !low[k],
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
    };
    (pick(1.0), pick(-1.0))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::white_noise;

    #[test]
    fn identity_system_has_unit_response_and_coherence() {
        let u = white_noise(1 << 14, 1.0, 5);
        let s = welch(
            &u,
            &u,
            1000.0,
            &WelchOptions {
                nperseg: 512,
                ..Default::default()
            },
        )
        .unwrap();
        for k in 1..s.frf.h.len() {
            assert!((s.frf.h[k] - 1.0).norm() < 1e-12);
            assert!((s.h2[k] - 1.0).norm() < 1e-12);
            assert!((s.frf.coherence.as_ref().unwrap()[k] - 1.0).abs() < 1e-12);
        }
        assert_eq!(s.segments, (16384 - 512) / 256 + 1);
    }

    #[test]
    fn spectra_equal_a_direct_dft_of_each_segment() {
        // Brute force: each Hann-windowed, mean-removed segment transformed by the DFT
        // sum of its own, U and Y separately; the packed-FFT sums must agree for every
        // bin (both parities of the paired bins, Nyquist included).
        let (n, nseg) = (64usize, 9usize);
        let len = n / 2 * (nseg + 1);
        let u = white_noise(len, 1.0, 7);
        let e = white_noise(len, 0.3, 8);
        let y: Vec<f64> = (0..len)
            .map(|t| 0.5 * u[t] + if t > 0 { 0.3 * u[t - 1] } else { 0.0 } + e[t] + 2.0)
            .collect();
        let fs = 1000.0;
        let s = welch(
            &u,
            &y,
            fs,
            &WelchOptions {
                nperseg: n,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(s.segments, nseg);
        let w = Window::Hann.coefficients(n);
        let nf = n / 2 + 1;
        let (mut puu, mut pyy) = (vec![0.0; nf], vec![0.0; nf]);
        let mut pyu = vec![Complex64::new(0.0, 0.0); nf];
        for g in 0..nseg {
            let seg = |x: &[f64]| {
                let x = &x[g * n / 2..g * n / 2 + n];
                let m = x.iter().sum::<f64>() / n as f64;
                (0..nf)
                    .map(|k| {
                        (0..n)
                            .map(|t| {
                                let ph = -2.0 * PI * (k * t) as f64 / n as f64;
                                Complex64::from_polar((x[t] - m) * w[t], ph)
                            })
                            .sum::<Complex64>()
                    })
                    .collect::<Vec<_>>()
            };
            let (uk, yk) = (seg(&u), seg(&y));
            for k in 0..nf {
                puu[k] += uk[k].norm_sqr();
                pyy[k] += yk[k].norm_sqr();
                pyu[k] += uk[k].conj() * yk[k];
            }
        }
        let s2: f64 = w.iter().map(|v| v * v).sum();
        for k in 0..nf {
            let c = if k == 0 || k == n / 2 { 1.0 } else { 2.0 } / (fs * s2 * nseg as f64);
            let tol = 1e-12 * puu[k].max(pyy[k]).max(1.0) * c;
            assert!((s.puu[k] - c * puu[k]).abs() < tol, "Puu bin {k}");
            assert!((s.pyy[k] - c * pyy[k]).abs() < tol, "Pyy bin {k}");
            assert!((s.pyu[k] - c * pyu[k]).norm() < tol, "Pyu bin {k}");
        }
    }

    #[test]
    fn non_finite_samples_are_refused_with_their_index() {
        // 1000 samples, segments of 256 overlapping by 128: samples 896.. are in no
        // segment (the finiteness check there is separate from the segment pass).
        let u = white_noise(1000, 1.0, 3);
        let opts = WelchOptions {
            nperseg: 256,
            ..Default::default()
        };
        for detrend in [Detrend::Mean, Detrend::Linear, Detrend::None] {
            let opts = WelchOptions {
                detrend,
                ..opts.clone()
            };
            for (at, bad) in [
                (5, f64::NAN),
                (500, f64::INFINITY),
                (990, f64::NEG_INFINITY),
            ] {
                let mut y = u.clone();
                y[at] = bad;
                match welch(&u, &y, 1.0, &opts).unwrap_err() {
                    SysidError::NonFinite { what, index } => {
                        assert_eq!((what, index), ("output", at), "{detrend:?}")
                    }
                    e => panic!("{detrend:?}, {at}: {e}"),
                }
                match welch(&y, &u, 1.0, &opts).unwrap_err() {
                    SysidError::NonFinite { what, index } => {
                        assert_eq!((what, index), ("input", at), "{detrend:?}")
                    }
                    e => panic!("{detrend:?}, {at}: {e}"),
                }
            }
        }
    }

    #[test]
    fn record_shorter_than_a_segment_is_refused() {
        let u = vec![1.0; 100];
        let e = welch(&u, &u, 1.0, &WelchOptions::default()).unwrap_err();
        assert!(matches!(e, SysidError::TooShort { .. }), "{e}");
    }
}
