//! Modes from a measured frequency response: the peaks of `|H|` where the coherence
//! holds, and a fitted modal model (frequency, damping, residue per mode).
//!
//! Peaks: local maxima of `|H|` over bins with coherence at least `min_coherence`
//! (0.6 by default, the rule of thumb of thesis 3.1.2), standing at least
//! `min_prominence_db` above the lowest magnitude between them and the next higher
//! peak on either side (or the band's end). Each is started at its frequency and at the
//! half-power damping `(f2 - f1) / (2 f_r)`.
//!
//! The modal model fitted to the coherent bins is
//!
//! ```text
//! H(jw) = sum_i (a_i + b_i jw) / (w_i^2 - w^2 + 2 j zeta_i w_i w) + d
//! ```
//!
//! (`a_i` the residue, `a_i / w_i^2` the mode's static contribution, `b_i` the part a
//! delay or a non-collocated sensor adds; `d` the feed-through of the modes outside the
//! band). It is linear in `(a, b, d)` given the modes, so the modes are refined by
//! minimising the residual of that linear least-squares problem over `(w_i, zeta_i)`
//! (variable projection), one coordinate at a time by golden-section search, with
//! relative weights `1 / |H|` so that anti-resonances count as much as peaks.

use num_complex::Complex64;
use plant::Frf;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SysidError};
use crate::lsq::qr_columns;

const TAU: f64 = 2.0 * std::f64::consts::PI;

/// Options of the modal analysis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ModalOptions {
    /// Smallest coherence of a bin used (default 0.6, thesis 3.1.2).
    pub min_coherence: f64,
    /// Smallest prominence of a peak (dB, default 6).
    pub min_prominence_db: f64,
    /// Most modes kept, the most prominent first (default 4).
    pub max_modes: usize,
    /// Passes of the coordinate-wise refinement (default 6; 0 keeps the peak estimates).
    pub refine_passes: usize,
}

impl Default for ModalOptions {
    fn default() -> Self {
        ModalOptions {
            min_coherence: 0.6,
            min_prominence_db: 6.0,
            max_modes: 4,
            refine_passes: 6,
        }
    }
}

impl ModalOptions {
    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        if !(0.0..=1.0).contains(&self.min_coherence) {
            return Err(SysidError::BadOption {
                name: "min_coherence",
                reason: format!("{} must be in [0, 1]", self.min_coherence),
            });
        }
        if !(self.min_prominence_db >= 0.0 && self.min_prominence_db.is_finite()) {
            return Err(SysidError::BadOption {
                name: "min_prominence_db",
                reason: format!("{} dB must be >= 0", self.min_prominence_db),
            });
        }
        if self.max_modes == 0 || self.max_modes > 32 {
            return Err(SysidError::BadOption {
                name: "max_modes",
                reason: format!("{} must be in 1..=32", self.max_modes),
            });
        }
        Ok(())
    }
}

/// One fitted mode.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// Natural frequency (Hz).
    pub f_hz: f64,
    /// Damping ratio.
    pub damping: f64,
    /// Residue `a_i` ((um/V) (rad/s)^2).
    pub residue: f64,
    /// Velocity residue `b_i` ((um/V) rad/s).
    pub residue_velocity: f64,
    /// Static contribution `a_i / w_i^2` (um/V).
    pub static_gain: f64,
    /// The peak it was started from (Hz).
    pub peak_f_hz: f64,
    /// Peak magnitude (dB of the response's unit).
    pub peak_db: f64,
    /// Prominence of the peak (dB).
    pub prominence_db: f64,
    /// Coherence at the peak (1 when the response has none).
    pub peak_coherence: f64,
}

/// The modal analysis of a response.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModalReport {
    /// The modes, by increasing frequency.
    pub modes: Vec<Mode>,
    /// Feed-through `d` of the fit (um/V).
    pub feedthrough: f64,
    /// Bins used (coherence at least the bound).
    pub bins_used: usize,
    /// Relative RMS error of the fit over the bins used, `||W (H - H_fit)|| / sqrt(n)`.
    pub fit_error: f64,
    /// Low-frequency value of the response (its first coherent bin): the sign and size
    /// of the loop's DC gain.
    pub low_frequency: Complex64,
}

impl ModalReport {
    /// The fitted model at `f_hz`.
    pub fn eval(&self, f_hz: f64) -> Complex64 {
        let w = TAU * f_hz;
        let jw = Complex64::new(0.0, w);
        self.modes
            .iter()
            .fold(Complex64::new(self.feedthrough, 0.0), |acc, m| {
                let wi = TAU * m.f_hz;
                acc + (m.residue + m.residue_velocity * jw) / den(wi, m.damping, w)
            })
    }
}

fn den(wi: f64, z: f64, w: f64) -> Complex64 {
    Complex64::new(wi * wi - w * w, 2.0 * z * wi * w)
}

/// A peak found in the magnitude.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Peak {
    index: usize,
    f_hz: f64,
    mag: f64,
    prominence_db: f64,
    damping: f64,
}

/// Peaks of `|H|` over the coherent bins, most prominent first.
fn peaks(f: &[f64], mag: &[f64], opts: &ModalOptions) -> Vec<Peak> {
    let n = f.len();
    let mut out = Vec::new();
    for i in 1..n.saturating_sub(1) {
        if !(mag[i] > mag[i - 1] && mag[i] >= mag[i + 1]) {
            continue;
        }
        // The lowest magnitude on each side before a higher value (or the end).
        let side = |range: &mut dyn Iterator<Item = usize>| {
            let mut lo = mag[i];
            for j in range {
                if mag[j] > mag[i] {
                    break;
                }
                lo = lo.min(mag[j]);
            }
            lo
        };
        let left = side(&mut (0..i).rev());
        let right = side(&mut (i + 1..n));
        let prom = 20.0 * (mag[i] / left.max(right)).log10();
        if prom < opts.min_prominence_db {
            continue;
        }
        // Half-power points by linear interpolation.
        let half = mag[i] / std::f64::consts::SQRT_2;
        let cross = |range: &mut dyn Iterator<Item = usize>, prev: isize| -> Option<f64> {
            for j in range {
                let k = (j as isize + prev) as usize;
                if mag[j] < half {
                    let t = (mag[k] - half) / (mag[k] - mag[j]);
                    return Some(f[k] + t * (f[j] - f[k]));
                }
            }
            None
        };
        let f1 = cross(&mut (0..i).rev(), 1);
        let f2 = cross(&mut (i + 1..n), -1);
        let damping = match (f1, f2) {
            (Some(a), Some(b)) => (b - a) / (2.0 * f[i]),
            (Some(a), None) => (f[i] - a) / f[i],
            (None, Some(b)) => (b - f[i]) / f[i],
            (None, None) => 0.05,
        }
        .clamp(1e-4, 0.5);
        out.push(Peak {
            index: i,
            f_hz: f[i],
            mag: mag[i],
            prominence_db: prom,
            damping,
        });
    }
    out.sort_by(|a, b| b.prominence_db.total_cmp(&a.prominence_db));
    out.truncate(opts.max_modes);
    out
}

/// The weighted linear fit of `(a, b, d)` for modes `(w_i, zeta_i)`: coefficients and
/// the residual norm.
fn linear_fit(w: &[f64], h: &[Complex64], modes: &[(f64, f64)]) -> Option<(Vec<f64>, f64)> {
    let p = 2 * modes.len() + 1;
    let n = w.len();
    let mut cols: Vec<Vec<f64>> = vec![vec![0.0; 2 * n]; p + 1];
    for (k, (&wk, &hk)) in w.iter().zip(h).enumerate() {
        let wt = 1.0 / hk.norm().max(1e-300);
        let jw = Complex64::new(0.0, wk);
        for (i, &(wi, z)) in modes.iter().enumerate() {
            let phi = 1.0 / den(wi, z, wk);
            let psi = jw * phi;
            cols[2 * i][k] = wt * phi.re;
            cols[2 * i][n + k] = wt * phi.im;
            cols[2 * i + 1][k] = wt * psi.re;
            cols[2 * i + 1][n + k] = wt * psi.im;
        }
        cols[p - 1][k] = wt;
        cols[p][k] = wt * hk.re;
        cols[p][n + k] = wt * hk.im;
    }
    let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
    let sol = qr_columns(&refs).solve_last().ok()?;
    Some((sol.theta, sol.rss.max(0.0).sqrt()))
}

/// Golden-section minimum of `g` over `[a, b]`.
fn golden(mut g: impl FnMut(f64) -> f64, mut a: f64, mut b: f64, iters: usize) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut gc, mut gd) = (g(c), g(d));
    for _ in 0..iters {
        if gc < gd {
            b = d;
            d = c;
            gd = gc;
            c = b - r * (b - a);
            gc = g(c);
        } else {
            a = c;
            c = d;
            gc = gd;
            d = a + r * (b - a);
            gd = g(d);
        }
    }
    if gc < gd { c } else { d }
}

/// Find and fit the modes of `frf` (a response of `H P`, or of any plant).
pub fn modes(frf: &Frf, opts: &ModalOptions) -> Result<ModalReport> {
    opts.validate()?;
    let keep: Vec<usize> = (0..frf.f_hz.len())
        .filter(|&i| {
            frf.f_hz[i] > 0.0
                && frf.h[i].is_finite()
                && frf.h[i].norm() > 0.0
                && frf
                    .coherence
                    .as_ref()
                    .is_none_or(|c| c[i] >= opts.min_coherence)
        })
        .collect();
    if keep.len() < 8 {
        return Err(SysidError::TooShort {
            what: format!(
                "a modal fit (bins with coherence >= {})",
                opts.min_coherence
            ),
            needed: 8,
            got: keep.len(),
        });
    }
    let f: Vec<f64> = keep.iter().map(|&i| frf.f_hz[i]).collect();
    let h: Vec<Complex64> = keep.iter().map(|&i| frf.h[i]).collect();
    let coh: Vec<f64> = keep
        .iter()
        .map(|&i| frf.coherence.as_ref().map_or(1.0, |c| c[i]))
        .collect();
    let mag: Vec<f64> = h.iter().map(|x| x.norm()).collect();
    let mut found = peaks(&f, &mag, opts);
    found.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
    let w: Vec<f64> = f.iter().map(|x| TAU * x).collect();
    let mut m: Vec<(f64, f64)> = found.iter().map(|p| (TAU * p.f_hz, p.damping)).collect();
    let cost = |m: &[(f64, f64)]| linear_fit(&w, &h, m).map_or(f64::INFINITY, |r| r.1);
    for _ in 0..opts.refine_passes {
        for i in 0..m.len() {
            let (wi, zi) = m[i];
            let lo = ((1.0 - 4.0 * zi).max(0.8)) * wi;
            let hi = ((1.0 + 4.0 * zi).min(1.25)) * wi;
            let mut t = m.clone();
            m[i].0 = golden(
                |x| {
                    t[i].0 = x;
                    cost(&t)
                },
                lo,
                hi,
                30,
            );
            let mut t = m.clone();
            let lz = golden(
                |x| {
                    t[i].1 = x.exp();
                    cost(&t)
                },
                (zi / 4.0).max(1e-5).ln(),
                (zi * 4.0).min(0.9).ln(),
                30,
            );
            m[i].1 = lz.exp();
        }
    }
    let (theta, rss) = linear_fit(&w, &h, &m).ok_or_else(|| SysidError::NotExciting {
        what: "the modal fit".into(),
        column: "a mode's residue (two peaks at one frequency?)".into(),
    })?;
    let modes = m
        .iter()
        .zip(&found)
        .enumerate()
        .map(|(i, (&(wi, z), p))| Mode {
            f_hz: wi / TAU,
            damping: z,
            residue: theta[2 * i],
            residue_velocity: theta[2 * i + 1],
            static_gain: theta[2 * i] / (wi * wi),
            peak_f_hz: p.f_hz,
            peak_db: 20.0 * p.mag.log10(),
            prominence_db: p.prominence_db,
            peak_coherence: coh[p.index],
        })
        .collect();
    Ok(ModalReport {
        modes,
        feedthrough: theta[2 * m.len()],
        bins_used: f.len(),
        fit_error: rss / (f.len() as f64).sqrt(),
        low_frequency: h[0],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two modes and a feed-through, known exactly.
    fn two_modes(f: &[f64]) -> Vec<Complex64> {
        let truth = ModalReport {
            modes: vec![
                Mode {
                    f_hz: 2436.0,
                    damping: 0.0148,
                    residue: 1.2e7,
                    residue_velocity: 0.0,
                    static_gain: 0.0,
                    peak_f_hz: 0.0,
                    peak_db: 0.0,
                    prominence_db: 0.0,
                    peak_coherence: 1.0,
                },
                Mode {
                    f_hz: 8298.0,
                    damping: 0.0105,
                    residue: 2.0e8,
                    residue_velocity: -300.0,
                    static_gain: 0.0,
                    peak_f_hz: 0.0,
                    peak_db: 0.0,
                    prominence_db: 0.0,
                    peak_coherence: 1.0,
                },
            ],
            feedthrough: -0.002,
            bins_used: 0,
            fit_error: 0.0,
            low_frequency: Complex64::new(0.0, 0.0),
        };
        f.iter().map(|&x| truth.eval(x)).collect()
    }

    #[test]
    fn recovers_two_modes_from_their_response() {
        let f: Vec<f64> = (1..=1000).map(|i| 10.0 * i as f64).collect();
        let frf = Frf::new(f.clone(), two_modes(&f), None).unwrap();
        let r = modes(&frf, &ModalOptions::default()).unwrap();
        assert_eq!(r.modes.len(), 2, "{r:?}");
        let (a, b) = (r.modes[0], r.modes[1]);
        assert!((a.f_hz - 2436.0).abs() < 0.5, "{a:?}");
        assert!((a.damping - 0.0148).abs() < 2e-4, "{a:?}");
        assert!((a.residue / 1.2e7 - 1.0).abs() < 1e-2, "{a:?}");
        assert!((b.f_hz - 8298.0).abs() < 1.0, "{b:?}");
        assert!((b.damping - 0.0105).abs() < 2e-4, "{b:?}");
        assert!(r.fit_error < 1e-3, "{}", r.fit_error);
    }

    #[test]
    fn bins_below_the_coherence_bound_are_not_peaks() {
        let f: Vec<f64> = (1..=1000).map(|i| 10.0 * i as f64).collect();
        let h = two_modes(&f);
        // The second mode's bins incoherent: only the first is found.
        let coh: Vec<f64> = f
            .iter()
            .map(|&x| if x > 6000.0 { 0.2 } else { 0.99 })
            .collect();
        let frf = Frf::new(f, h, Some(coh)).unwrap();
        let r = modes(&frf, &ModalOptions::default()).unwrap();
        assert_eq!(r.modes.len(), 1, "{r:?}");
        // The unfitted second mode biases it a little: within 1 %.
        assert!((r.modes[0].f_hz - 2436.0).abs() < 24.0, "{r:?}");
    }

    #[test]
    fn too_few_coherent_bins_is_an_error() {
        let f: Vec<f64> = (1..=20).map(|i| 100.0 * i as f64).collect();
        let h = two_modes(&f);
        let frf = Frf::new(f, h, Some(vec![0.1; 20])).unwrap();
        assert!(matches!(
            modes(&frf, &ModalOptions::default()),
            Err(SysidError::TooShort { .. })
        ));
    }
}
