//! Excitation signals (thesis 3.1: a linear chirp 100 Hz - 10 kHz, 6 V peak, 2^19
//! samples at 50 kHz) and seeded noise (from [`plant::signal`]'s generator).
//!
//! All signals are sampled at `t_k = k ts_s`, `k = 0 .. n-1`.

use std::f64::consts::PI;

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SysidError};

/// The one seeded generator of the workspace (SplitMix64, Box-Muller normals), shared
/// with `control`'s sampled loop: see [`plant::signal`].
pub use plant::signal::{Rng, white_noise};

/// How a chirp's instantaneous frequency moves from `f0` to `f1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sweep {
    /// `f(t) = f0 + (f1 - f0) t / T`.
    Linear,
    /// `f(t) = f0 (f1 / f0)^(t / T)`.
    Logarithmic,
}

/// The most samples a signal may have (2^24 = 16 777 216: 335 s at 50 kHz, 32 times
/// the thesis's 2^19-sample record), checked before anything is allocated.
pub const MAX_SAMPLES: usize = 1 << 24;

fn check(n: usize, ts_s: f64) -> Result<()> {
    check_count(n)?;
    if !(ts_s.is_finite() && ts_s > 0.0) {
        return Err(SysidError::BadOption {
            name: "sample period",
            reason: format!("must be positive and finite, got {ts_s} s"),
        });
    }
    Ok(())
}

fn check_count(n: usize) -> Result<()> {
    if n == 0 {
        return Err(SysidError::BadOption {
            name: "samples",
            reason: "need at least one sample".into(),
        });
    }
    if n > MAX_SAMPLES {
        return Err(SysidError::BadOption {
            name: "samples",
            reason: format!("{n} is more than the limit of {MAX_SAMPLES} (2^24)"),
        });
    }
    Ok(())
}

/// `f_hz` must lie in `(0, Nyquist]` (`strict`: below Nyquist, where a sine is not zero
/// at every sample): a tone above it would alias onto another frequency.
fn check_frequency(name: &'static str, f_hz: f64, ts_s: f64, strict: bool) -> Result<()> {
    let nyq = 0.5 / ts_s;
    let shown = (nyq * 1e6).round() / 1e6;
    // Within rounding of the period (1 / 50 kHz is not exact in binary).
    let ok = f_hz > 0.0
        && f_hz.is_finite()
        && if strict {
            f_hz < nyq * (1.0 - 1e-12)
        } else {
            f_hz <= nyq * (1.0 + 1e-12)
        };
    if !ok {
        return Err(SysidError::BadOption {
            name,
            reason: format!(
                "{f_hz} Hz must be above 0 and {} the Nyquist frequency {shown} Hz (half the \
                 sample rate): a tone above it aliases",
                if strict { "below" } else { "at most" }
            ),
        });
    }
    Ok(())
}

/// A chirp `amplitude sin(2 pi int f)` from `f0_hz` to `f1_hz` over the record, as
/// `scipy.signal.chirp(t, f0, T, f1, method, phi=-90)` (it starts at zero).
pub fn chirp(
    n: usize,
    ts_s: f64,
    f0_hz: f64,
    f1_hz: f64,
    amplitude: f64,
    sweep: Sweep,
) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    check_frequency("chirp start frequency", f0_hz, ts_s, false)?;
    check_frequency("chirp end frequency", f1_hz, ts_s, false)?;
    let t_end = (n - 1).max(1) as f64 * ts_s;
    Ok((0..n)
        .map(|k| {
            let t = k as f64 * ts_s;
            let phase = match sweep {
                Sweep::Linear => 2.0 * PI * (f0_hz * t + 0.5 * (f1_hz - f0_hz) / t_end * t * t),
                Sweep::Logarithmic if (f1_hz - f0_hz).abs() < 1e-12 => 2.0 * PI * f0_hz * t,
                Sweep::Logarithmic => {
                    let beta = t_end / (f1_hz / f0_hz).ln();
                    2.0 * PI * beta * f0_hz * ((f1_hz / f0_hz).powf(t / t_end) - 1.0)
                }
            };
            amplitude * phase.sin()
        })
        .collect())
}

/// A maximum-length pseudo-random binary sequence of `+-amplitude` from an LFSR of
/// `register_bits` (2..=31) bits, each value held for `hold` samples. Period
/// `(2^bits - 1) hold` samples; seeded by the initial register (nonzero).
pub fn prbs(
    n: usize,
    register_bits: u32,
    hold: usize,
    amplitude: f64,
    seed: u32,
) -> Result<Vec<f64>> {
    // Galois LFSR feedback masks of maximal-length polynomials (bit k-1 for x^k; the
    // table of Wikipedia's "Linear-feedback shift register", after Xilinx XAPP052).
    const MASKS: [u32; 30] = [
        0x3, 0x6, 0xC, 0x14, 0x30, 0x60, 0xB8, 0x110, 0x240, 0x500, 0xE08, 0x1C80, 0x3802, 0x6000,
        0xB400, 0x12000, 0x20400, 0x72000, 0x90000, 0x140000, 0x300000, 0x420000, 0xE10000,
        0x1200000, 0x2000023, 0x4000013, 0x9000000, 0x14000000, 0x20000029, 0x48000000,
    ];
    check_count(n)?;
    if !(2..=31).contains(&register_bits) || hold == 0 {
        return Err(SysidError::BadOption {
            name: "prbs",
            reason: format!(
                "need 2 <= register bits <= 31, hold >= 1 and n >= 1; got bits {register_bits}, hold {hold}, n {n}"
            ),
        });
    }
    let mask = MASKS[(register_bits - 2) as usize];
    let full = (1u32 << register_bits) - 1;
    let mut reg = (seed & full).max(1);
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        let lsb = reg & 1;
        let v = if lsb == 1 { amplitude } else { -amplitude };
        for _ in 0..hold.min(n - out.len()) {
            out.push(v);
        }
        reg >>= 1;
        if lsb == 1 {
            reg ^= mask;
        }
    }
    Ok(out)
}

/// A multisine of `n_tones` equal-amplitude tones on the DFT grid of the record between
/// `f0_hz` and `f1_hz`, with Schroeder phases `phi_k = -pi k (k - 1) / K` (low crest
/// factor), scaled so that the peak is `amplitude`.
pub fn multisine(
    n: usize,
    ts_s: f64,
    f0_hz: f64,
    f1_hz: f64,
    n_tones: usize,
    amplitude: f64,
) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    check_frequency("multisine start frequency", f0_hz, ts_s, false)?;
    check_frequency("multisine end frequency", f1_hz, ts_s, false)?;
    let df = 1.0 / (n as f64 * ts_s);
    let k0 = (f0_hz / df).ceil().max(1.0) as usize;
    let k1 = ((f1_hz / df).floor() as usize).min((n - 1) / 2);
    if k1 < k0 {
        return Err(SysidError::BadOption {
            name: "multisine",
            reason: format!(
                "no DFT line of a {n}-sample record lies in {f0_hz}..{f1_hz} Hz (resolution {df} Hz)"
            ),
        });
    }
    let span = k1 - k0;
    // The stated limit on tones: the DFT lines of the band, checked before the work.
    if n_tones == 0 || n_tones > span + 1 {
        return Err(SysidError::BadOption {
            name: "multisine tones",
            reason: format!(
                "{n_tones} tones: need 1 up to the {} DFT lines of a {n}-sample record in \
                 {f0_hz}..{f1_hz} Hz (resolution {:.6} Hz)",
                span + 1,
                df
            ),
        });
    }
    // Equally spaced lines (Schroeder's phases assume a harmonic grid).
    let count = n_tones;
    let stride = if count > 1 { span / (count - 1) } else { 1 };
    let kk = count as f64;
    // sum_i cos(2 pi k_i t / n + phi_i) as the real part of one inverse DFT: O(n log n)
    // whatever the number of tones.
    let mut spec = vec![Complex64::new(0.0, 0.0); n];
    for i in 0..count {
        let phi = -PI * (i as f64) * (i as f64 + 1.0) / kk;
        spec[k0 + i * stride] = Complex64::from_polar(1.0, phi);
    }
    rustfft::FftPlanner::new()
        .plan_fft_inverse(n)
        .process(&mut spec);
    let mut x: Vec<f64> = spec.iter().map(|c| c.re).collect();
    drop(spec);
    let peak = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak > 0.0 {
        for v in x.iter_mut() {
            *v *= amplitude / peak;
        }
    }
    Ok(x)
}

/// `amplitude sin(2 pi f t)` (the thesis's 210 Hz noise test).
pub fn sine(n: usize, ts_s: f64, f_hz: f64, amplitude: f64) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    check_frequency("sine frequency", f_hz, ts_s, true)?;
    Ok((0..n)
        .map(|k| amplitude * (2.0 * PI * f_hz * k as f64 * ts_s).sin())
        .collect())
}

/// The wave of [`stepped`]: a triangle or a sine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wave {
    /// Triangle, `0 -> +1 -> -1 -> 0` over a period.
    Triangle,
    /// Sine.
    Sine,
}

/// Hysteresis excitation (docs/hysteresis.md): a triangle or sine of `f_hz` centred on
/// the middle of `[lo_v, hi_v]`, in `levels` equal parts of the record whose amplitudes
/// step down from half the range to `1 / levels` of it (`a_i = (hi - lo) / 2 (levels -
/// i) / levels`), so the record holds the major loop and nested minor loops. Each part
/// starts at the middle, so the signal is continuous when a part is a whole number of
/// periods; the first quarter period is a ramp from 0 V (or the range's nearest end)
/// to the first peak instead, so the record starts at rest without a jump.
pub fn stepped(
    n: usize,
    ts_s: f64,
    f_hz: f64,
    range_v: (f64, f64),
    levels: usize,
    wave: Wave,
) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    check_frequency("wave frequency", f_hz, ts_s, true)?;
    let (lo, hi) = range_v;
    if !(lo.is_finite() && hi.is_finite() && hi > lo) {
        return Err(SysidError::BadOption {
            name: "range",
            reason: format!("{lo} .. {hi} V: expected a finite range with low < high"),
        });
    }
    if !(1..=n).contains(&levels) {
        return Err(SysidError::BadOption {
            name: "levels",
            reason: format!("{levels} amplitude levels in {n} samples (1 to the samples)"),
        });
    }
    let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
    let per = n.div_ceil(levels);
    Ok((0..n)
        .map(|k| {
            let i = k / per;
            let a = half * (levels - i) as f64 / levels as f64;
            let phase = (f_hz * (k - i * per) as f64 * ts_s).fract();
            if i == 0 && (k as f64 * ts_s * f_hz) < 0.25 {
                let v0 = 0.0_f64.clamp(lo, hi);
                return v0 + (hi - v0) * 4.0 * k as f64 * ts_s * f_hz;
            }
            let w = match wave {
                Wave::Sine => (2.0 * PI * phase).sin(),
                Wave::Triangle if phase < 0.25 => 4.0 * phase,
                Wave::Triangle if phase < 0.75 => 2.0 - 4.0 * phase,
                Wave::Triangle => 4.0 * phase - 4.0,
            };
            (mid + a * w).clamp(lo, hi)
        })
        .collect())
}

/// A step of `amplitude` at `t_step_s` (zero before).
pub fn step(n: usize, ts_s: f64, t_step_s: f64, amplitude: f64) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    Ok((0..n)
        .map(|k| {
            if k as f64 * ts_s >= t_step_s - 1e-12 * ts_s {
                amplitude
            } else {
                0.0
            }
        })
        .collect())
}

/// A doublet: `+amplitude` from `t_start_s` for `width_s`, then `-amplitude` for
/// `width_s`, then zero (thesis 3.3: two consecutive steps of opposite direction).
pub fn doublet(
    n: usize,
    ts_s: f64,
    t_start_s: f64,
    width_s: f64,
    amplitude: f64,
) -> Result<Vec<f64>> {
    check(n, ts_s)?;
    Ok((0..n)
        .map(|k| {
            let t = k as f64 * ts_s - t_start_s + 1e-12 * ts_s;
            if t < 0.0 {
                0.0
            } else if t < width_s {
                amplitude
            } else if t < 2.0 * width_s {
                -amplitude
            } else {
                0.0
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thesis_chirp_is_bounded_and_starts_at_zero() {
        let x = chirp(1 << 19, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
        assert_eq!(x.len(), 524_288);
        assert_eq!(x[0], 0.0);
        assert!(x.iter().all(|v| v.abs() <= 6.0));
        assert!(x.iter().any(|v| v.abs() > 5.99));
    }

    #[test]
    fn prbs_is_maximal_length() {
        for bits in [5u32, 7, 8, 10, 12] {
            let period = (1usize << bits) - 1;
            let x = prbs(2 * period, bits, 1, 1.0, 1).unwrap();
            assert_eq!(&x[..period], &x[period..], "bits {bits}: period");
            let ones = x[..period].iter().filter(|&&v| v > 0.0).count();
            assert_eq!(ones, period.div_ceil(2), "bits {bits}: balance");
            for p in 1..period {
                if period % p == 0 {
                    assert_ne!(
                        &x[..period - p],
                        &x[p..period],
                        "bits {bits}: shorter period {p}"
                    );
                }
            }
        }
    }

    #[test]
    fn multisine_by_inverse_dft_is_the_sum_of_its_cosines() {
        // 7 tones on lines 3, 5, .., 15 of a 64-sample record (df = 1 Hz at 64 Hz).
        let (n, tones) = (64usize, 7usize);
        let x = multisine(n, 1.0 / 64.0, 3.0, 15.0, tones, 1.0).unwrap();
        let mut y: Vec<f64> = (0..n)
            .map(|t| {
                (0..tones)
                    .map(|i| {
                        let phi = -PI * (i * (i + 1)) as f64 / tones as f64;
                        (2.0 * PI * (3 + 2 * i) as f64 * t as f64 / n as f64 + phi).cos()
                    })
                    .sum()
            })
            .collect();
        let peak = y.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        y.iter_mut().for_each(|v| *v /= peak);
        for (a, b) in x.iter().zip(&y) {
            assert!((a - b).abs() < 1e-12, "{a} {b}");
        }
    }

    #[test]
    fn sizes_and_frequencies_beyond_their_limits_are_refused() {
        let ts = 20e-6; // 50 kHz: Nyquist 25 kHz
        assert!(sine(100, ts, 24e3, 1.0).is_ok());
        assert!(sine(100, ts, 25e3, 1.0).is_err());
        assert!(sine(100, ts, 30e3, 1.0).is_err());
        assert!(chirp(100, ts, 100.0, 30e3, 1.0, Sweep::Linear).is_err());
        assert!(multisine(1000, ts, 100.0, 30e3, 10, 1.0).is_err());
        // 1000 samples: df = 50 Hz, lines 2..=499 in 100 Hz..24.95 kHz.
        assert!(multisine(1000, ts, 100.0, 25e3, 498, 1.0).is_ok());
        assert!(multisine(1000, ts, 100.0, 25e3, 499, 1.0).is_err());
        assert!(multisine(1000, ts, 100.0, 25e3, usize::MAX, 1.0).is_err());
        for n in [MAX_SAMPLES + 1, usize::MAX] {
            assert!(sine(n, ts, 210.0, 1.0).is_err());
            assert!(prbs(n, 15, 1, 1.0, 1).is_err());
            assert!(step(n, ts, 0.0, 1.0).is_err());
        }
    }

    #[test]
    fn schroeder_multisine_has_low_crest_factor() {
        let x = multisine(4096, 1e-3, 10.0, 200.0, 50, 1.0).unwrap();
        let rms = (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
        assert!(1.0 / rms < 2.0, "crest factor {}", 1.0 / rms);
    }

    #[test]
    fn doublet_and_step() {
        let d = doublet(10, 1.0, 2.0, 3.0, 5.0).unwrap();
        assert_eq!(d, vec![0.0, 0.0, 5.0, 5.0, 5.0, -5.0, -5.0, -5.0, 0.0, 0.0]);
        assert_eq!(step(4, 0.5, 1.0, 2.0).unwrap(), vec![0.0, 0.0, 2.0, 2.0]);
    }

    #[test]
    fn stepped_waves_hold_their_levels_within_the_range() {
        // 5 levels of 2 periods of 5 Hz, 2 s at 50 kHz, over -50..500 V.
        for wave in [Wave::Triangle, Wave::Sine] {
            let x = stepped(100_000, 20e-6, 5.0, (-50.0, 500.0), 5, wave).unwrap();
            assert_eq!(x[0], 0.0);
            for i in 0..5 {
                let part = &x[i * 20_000..(i + 1) * 20_000];
                let top = part.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let bottom = part.iter().cloned().fold(f64::INFINITY, f64::min);
                let a = 275.0 * (5 - i) as f64 / 5.0;
                assert!(
                    (top - (225.0 + a)).abs() < 1e-9 * 500.0,
                    "{wave:?} {i}: {top}"
                );
                assert!(
                    (bottom - (225.0 - a)).abs() < 1e-9 * 500.0,
                    "{wave:?} {i}: {bottom}"
                );
            }
            // Whole periods per level: no jump anywhere (largest step of a 5 Hz wave).
            // the ramp in rises 500 V in a quarter period.
            let jump = x
                .windows(2)
                .map(|w| (w[1] - w[0]).abs())
                .fold(0.0, f64::max);
            assert!(
                jump < 500.0 * 4.0 * 5.0 * 20e-6 * 1.0001,
                "{wave:?}: {jump}"
            );
        }
        assert!(stepped(1000, 20e-6, 5.0, (500.0, -50.0), 5, Wave::Sine).is_err());
        assert!(stepped(1000, 20e-6, 5.0, (-50.0, 500.0), 0, Wave::Sine).is_err());
    }
}
