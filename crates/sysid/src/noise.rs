//! Noise analysis of sine-driven records (thesis 2.7).
//!
//! Each record is a response to a sine at a reference frequency (210 Hz in the
//! thesis). Its single-sided amplitude spectrum `A_k = 2 |X_k| / sum(w)` (window
//! corrected, so that a sine of amplitude `a` on a bin shows `a`) gives the reference
//! peak (the largest bin within `ref_band_hz` of the reference) and the largest noise
//! component (the largest bin outside that band, above DC). Over many records:
//!
//! - SNAR, mean case: reference mean / noise mean;
//! - SNAR, worst case: reference mean / (noise mean + 2 sd);
//! - the smallest displacement with worst-case SNAR >= 10 is `10 (noise mean + 2 sd)`.
//!
//! With the thesis's Tables 2.2 and 2.3 (ten runs at each of five amplitudes), the
//! pooled noise is 34.80 nm mean and 18.53 nm sd (thesis: 34.8, 18.5), and the
//! smallest displacement 718.6 nm (thesis: 0.718 um); see the tests.

use std::f64::consts::PI;

use num_complex::Complex64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SysidError, check_finite};
use crate::spectra::Window;

/// A spectral component.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Component {
    /// Frequency of the bin (Hz).
    pub f_hz: f64,
    /// Amplitude (units of the record, peak).
    pub amplitude: f64,
}

/// Reference and largest noise component of one record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SineRecord {
    /// The reference peak.
    pub reference: Component,
    /// The largest component outside the reference band (and above DC).
    pub noise: Component,
    /// Frequency resolution (Hz).
    pub df_hz: f64,
}

/// Single-sided amplitude spectrum `(f_hz, amplitude)` of `x` sampled at `fs_hz`,
/// mean removed.
pub fn amplitude_spectrum(x: &[f64], fs_hz: f64, window: Window) -> Result<(Vec<f64>, Vec<f64>)> {
    check_finite("record", x)?;
    let n = x.len();
    if n < 4 {
        return Err(SysidError::TooShort {
            what: "an amplitude spectrum".into(),
            needed: 4,
            got: n,
        });
    }
    let w = window.coefficients(n);
    let mean = x.iter().sum::<f64>() / n as f64;
    let mut buf: Vec<Complex64> = x
        .iter()
        .zip(&w)
        .map(|(v, wk)| Complex64::new((v - mean) * wk, 0.0))
        .collect();
    FftPlanner::new().plan_fft_forward(n).process(&mut buf);
    let sw: f64 = w.iter().sum();
    let nf = n / 2 + 1;
    let f = (0..nf).map(|k| k as f64 * fs_hz / n as f64).collect();
    let a = (0..nf)
        .map(|k| {
            let one = if k == 0 || (n % 2 == 0 && k == n / 2) {
                1.0
            } else {
                2.0
            };
            one * buf[k].norm() / sw
        })
        .collect();
    Ok((f, a))
}

/// Reference and noise components of a sine-driven record.
pub fn analyze_sine_record(
    x: &[f64],
    fs_hz: f64,
    f_ref_hz: f64,
    ref_band_hz: f64,
    window: Window,
) -> Result<SineRecord> {
    let (f, a) = amplitude_spectrum(x, fs_hz, window)?;
    let df = f[1] - f[0];
    if !(f_ref_hz > 0.0 && f_ref_hz < fs_hz / 2.0) {
        return Err(SysidError::BadOption {
            name: "reference frequency",
            reason: format!("must lie in (0, {}) Hz, got {f_ref_hz} Hz", fs_hz / 2.0),
        });
    }
    // The band is at least two bins either side so window leakage is not "noise".
    let band = ref_band_hz.max(2.0 * df);
    let mut reference = Component {
        f_hz: 0.0,
        amplitude: -1.0,
    };
    let mut noise = Component {
        f_hz: 0.0,
        amplitude: -1.0,
    };
    for k in 1..f.len() {
        let c = Component {
            f_hz: f[k],
            amplitude: a[k],
        };
        if (f[k] - f_ref_hz).abs() <= band {
            if a[k] > reference.amplitude {
                reference = c;
            }
        } else if a[k] > noise.amplitude {
            noise = c;
        }
    }
    Ok(SineRecord {
        reference,
        noise,
        df_hz: df,
    })
}

/// Sample statistics of a group of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stats {
    /// Count.
    pub n: usize,
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (n - 1).
    pub sd: f64,
}

impl Stats {
    /// Statistics of `x`.
    pub fn of(x: &[f64]) -> Stats {
        let n = x.len();
        let mean = x.iter().sum::<f64>() / n.max(1) as f64;
        let var = if n > 1 {
            x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        } else {
            0.0
        };
        Stats {
            n,
            mean,
            sd: var.sqrt(),
        }
    }

    /// Statistics of the union of groups given only by their own statistics.
    pub fn pooled(groups: &[Stats]) -> Stats {
        let n: usize = groups.iter().map(|g| g.n).sum();
        let mean = groups.iter().map(|g| g.mean * g.n as f64).sum::<f64>() / n.max(1) as f64;
        let ss: f64 = groups
            .iter()
            .map(|g| {
                (g.n.saturating_sub(1)) as f64 * g.sd * g.sd + g.n as f64 * (g.mean - mean).powi(2)
            })
            .sum();
        Stats {
            n,
            mean,
            sd: if n > 1 {
                (ss / (n - 1) as f64).sqrt()
            } else {
                0.0
            },
        }
    }
}

/// Signal-to-noise amplitude ratios of thesis 2.7.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Snar {
    /// Pooled noise statistics.
    pub noise: Stats,
    /// Worst-case noise level `mean + 2 sd`.
    pub worst_noise: f64,
}

impl Snar {
    /// From pooled noise statistics.
    pub fn new(noise: Stats) -> Snar {
        Snar {
            noise,
            worst_noise: noise.mean + 2.0 * noise.sd,
        }
    }

    /// Mean-case SNAR of a reference amplitude.
    pub fn mean_case(&self, reference: f64) -> f64 {
        reference / self.noise.mean
    }

    /// Worst-case SNAR of a reference amplitude.
    pub fn worst_case(&self, reference: f64) -> f64 {
        reference / self.worst_noise
    }

    /// Smallest displacement whose worst-case SNAR reaches `target` (thesis: 10).
    pub fn min_displacement(&self, target: f64) -> f64 {
        target * self.worst_noise
    }
}

/// Tone amplitude of a sine with an integer number of periods, for tests.
#[doc(hidden)]
pub fn _tone(n: usize, fs: f64, f: f64, a: f64) -> Vec<f64> {
    (0..n)
        .map(|k| a * (2.0 * PI * f * k as f64 / fs).sin())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_tables_give_0718_um() {
        // Thesis Table 2.3: noise component mean and sd (nm), ten runs per amplitude.
        let t23 = [
            (34.29, 17.724),
            (26.70, 17.008),
            (44.48, 17.455),
            (39.78, 20.504),
            (28.76, 17.190),
        ];
        let groups: Vec<Stats> = t23
            .iter()
            .map(|&(m, s)| Stats {
                n: 10,
                mean: m,
                sd: s,
            })
            .collect();
        let pooled = Stats::pooled(&groups);
        assert!((pooled.mean - 34.80).abs() < 0.01, "{pooled:?}"); // thesis: 34.8 nm
        assert!((pooled.sd - 18.5).abs() < 0.05, "{pooled:?}"); // thesis: 18.5 nm
        let snar = Snar::new(pooled);
        let d = snar.min_displacement(10.0);
        assert!((d - 718.0).abs() < 1.0, "{d}"); // thesis: 718 nm (0.718 um)
        // Thesis: a 1 um step "yields a signal-to-noise ratio of 14" (worst case).
        assert!((snar.worst_case(1000.0) - 13.9).abs() < 0.1);
    }

    #[test]
    fn reference_and_noise_are_found() {
        let fs = 1000.0;
        let n = 10_000;
        let mut x = _tone(n, fs, 210.0, 300.0);
        for (k, v) in x.iter_mut().enumerate() {
            *v += 40.0 * (2.0 * PI * 0.2 * k as f64 / fs).sin();
        }
        let r = analyze_sine_record(&x, fs, 210.0, 1.0, Window::Rectangular).unwrap();
        assert!(
            (r.reference.f_hz - 210.0).abs() < 1e-9 && (r.reference.amplitude - 300.0).abs() < 1e-6
        );
        assert!((r.noise.f_hz - 0.2).abs() < 1e-9 && (r.noise.amplitude - 40.0).abs() < 1e-6);
    }
}
