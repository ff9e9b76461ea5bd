//! Noise models as spectra (the `[noise]` table's spectrum form): the sensor noise as a
//! white level with a 1/f corner, the disturbance on the stage as bands (the thesis's
//! 0.1-0.5 Hz floor, section 2.7), the amplifier's voltage noise as a white level; their
//! conversion into the sources the sampled loop draws ([`SensorNoise`], [`Disturbance`],
//! the amplifier's [`crate::sampled::amplifier`]) and the budget takes; and their fit
//! to a measured power spectral density.
//!
//! The sensor noise's one-sided PSD is `w^2 |L(f)|^2` (um^2/Hz), `L` a ladder of `n`
//! real pole-zero pairs, two per decade of `f_c / f_l` (`lowest_hz` to `corner_hz`):
//! poles at `2 f_l r^(2k)`, zeros at `2 f_l r^(2k+1)`, `r = (1 + f_c / f_l)^(1 / 2n)`.
//! Its power is within 1.5 dB of `1 + f_c / f` from `lowest_hz` up (the factor 2 is
//! the shift that centres the ladder's ripple on it), 1 far above the corner and
//! `1 + f_c / f_l` below `lowest_hz` (default a decade below the corner, at most two
//! decades: at the loop rate the poles crowd `z = 1` and a polynomial filter C/D can no
//! longer hold them, which [`NoiseSpectrum::sensor_noise`] checks). The ladder is the
//! model: the fit, the budget and the loop all use it, discretised at the loop period by
//! matched pole-zero mapping (`z = e^{s T}`), with the innovation `w sqrt(fs / 2)`.

use std::f64::consts::{SQRT_2, TAU};

use num_complex::Complex64;

use super::{Path, Source, Spectrum};
use crate::error::{ControlError, Result};
use crate::sampled::{Disturbance, SensorNoise};

/// The most decades the 1/f part may span.
pub const MAX_DECADES: f64 = 2.0;

/// A band of disturbance on the stage: `rms_um` spread evenly over `lo_hz..hi_hz`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    /// Lower edge (Hz).
    pub lo_hz: f64,
    /// Upper edge (Hz).
    pub hi_hz: f64,
    /// RMS over the band (um).
    pub rms_um: f64,
}

/// The noise models of a rig as spectra.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseSpectrum {
    /// Sensor noise: the white level (um/sqrt(Hz), one-sided).
    pub white_um_per_rthz: f64,
    /// The 1/f corner (Hz), where the 1/f part equals the white level; none: white.
    pub corner_hz: Option<f64>,
    /// Where the 1/f part turns flat (Hz); default a decade below the corner.
    pub lowest_hz: Option<f64>,
    /// Disturbance bands on the stage.
    pub bands: Vec<Band>,
    /// Amplifier noise (V/sqrt(Hz), one-sided, continuous-time white at the plant's
    /// input, in the volts of the amplifier's output), when given.
    pub amplifier_v_per_rthz: Option<f64>,
}

fn bad(name: &'static str, reason: String) -> ControlError {
    ControlError::InvalidParameter { name, reason }
}

impl NoiseSpectrum {
    /// Check the levels, the corner, the decades and the bands.
    pub fn validate(&self) -> Result<()> {
        let w = self.white_um_per_rthz;
        if !(w.is_finite() && w >= 0.0) {
            return Err(bad(
                "white_um_per_rthz",
                format!("expected >= 0, found {w}"),
            ));
        }
        if let Some(fc) = self.corner_hz {
            if !(fc.is_finite() && fc > 0.0) {
                return Err(bad("corner_hz", format!("expected > 0 Hz, found {fc}")));
            }
        }
        if let Some(fl) = self.lowest_hz {
            let Some(fc) = self.corner_hz else {
                return Err(bad("lowest_hz", "given without corner_hz".into()));
            };
            if !(fl > 0.0 && fl < fc && (fc / fl).log10() <= MAX_DECADES + 1e-9) {
                return Err(bad(
                    "lowest_hz",
                    format!(
                        "expected below the corner ({fc} Hz) by at most {MAX_DECADES} decades, found {fl}"
                    ),
                ));
            }
        }
        for b in &self.bands {
            if !(b.lo_hz > 0.0 && b.hi_hz > b.lo_hz && b.hi_hz.is_finite()) {
                return Err(bad(
                    "band",
                    format!(
                        "expected 0 < lo_hz < hi_hz, found {} .. {}",
                        b.lo_hz, b.hi_hz
                    ),
                ));
            }
            if !(b.rms_um.is_finite() && b.rms_um >= 0.0) {
                return Err(bad("band", format!("rms_um {}", b.rms_um)));
            }
        }
        if let Some(a) = self.amplifier_v_per_rthz {
            crate::sampled::amplifier::check_level(a)?;
        }
        Ok(())
    }

    /// Where the 1/f part turns flat (Hz): `lowest_hz`, or a decade below the corner.
    pub fn lowest(&self) -> Option<f64> {
        self.corner_hz.map(|fc| self.lowest_hz.unwrap_or(fc / 10.0))
    }

    /// The ladder's pole and zero frequencies (Hz); empty without a corner.
    pub fn ladder_hz(&self) -> (Vec<f64>, Vec<f64>) {
        let Some(fc) = self.corner_hz else {
            return (vec![], vec![]);
        };
        let fl = self.lowest_hz.unwrap_or(fc / 10.0);
        let n = (2.0 * (fc / fl).log10()).ceil().max(1.0) as usize;
        let r = (1.0 + fc / fl).powf(0.5 / n as f64);
        let poles = (0..n).map(|k| 2.0 * fl * r.powi(2 * k as i32)).collect();
        let zeros = (0..n)
            .map(|k| 2.0 * fl * r.powi(2 * k as i32 + 1))
            .collect();
        (poles, zeros)
    }

    /// `|L(f)|^2`, the ladder's power gain.
    pub fn ladder_gain2(&self, f_hz: f64) -> f64 {
        let (p, z) = self.ladder_hz();
        p.iter()
            .zip(&z)
            .map(|(p, z)| (f_hz * f_hz + z * z) / (f_hz * f_hz + p * p))
            .product()
    }

    /// The sensor noise's one-sided PSD (um^2/Hz).
    pub fn sensor_psd(&self, f_hz: f64) -> f64 {
        self.white_um_per_rthz.powi(2) * self.ladder_gain2(f_hz)
    }

    /// The bands' one-sided PSD (um^2/Hz).
    pub fn band_psd(&self, f_hz: f64) -> f64 {
        self.bands
            .iter()
            .filter(|b| (b.lo_hz..=b.hi_hz).contains(&f_hz))
            .map(|b| b.rms_um.powi(2) / (b.hi_hz - b.lo_hz))
            .sum()
    }

    /// What a sensor on a stage at rest records (um^2/Hz): sensor noise and bands.
    pub fn psd(&self, f_hz: f64) -> f64 {
        self.sensor_psd(f_hz) + self.band_psd(f_hz)
    }

    /// The variance of the sensor noise over `f1..f2` (um^2), integrated on a fine
    /// logarithmic grid (trapezoids in `ln f`, 2000 a decade).
    pub fn sensor_variance(&self, f1_hz: f64, f2_hz: f64) -> f64 {
        if f2_hz <= f1_hz {
            return 0.0;
        }
        let lo = f1_hz.max(f2_hz * 1e-12);
        let n = ((f2_hz / lo).log10() * 2000.0).ceil().max(1.0) as usize;
        let step = (f2_hz / lo).ln() / n as f64;
        let g = |i: usize| {
            let f = lo * (step * i as f64).exp();
            f * self.sensor_psd(f)
        };
        let mut s = 0.5 * (g(0) + g(n));
        for i in 1..n {
            s += g(i);
        }
        // Below `lo` (only when f1 is 0) the ladder is flat.
        s * step + (lo - f1_hz) * self.sensor_psd(lo)
    }

    /// The variance of the model over `f1..f2` (um^2): sensor noise and the bands'
    /// share of the interval.
    pub fn variance(&self, f1_hz: f64, f2_hz: f64) -> f64 {
        let bands: f64 = self
            .bands
            .iter()
            .map(|b| {
                let overlap = (b.hi_hz.min(f2_hz) - b.lo_hz.max(f1_hz)).max(0.0);
                b.rms_um.powi(2) * overlap / (b.hi_hz - b.lo_hz)
            })
            .sum();
        self.sensor_variance(f1_hz, f2_hz) + bands
    }

    /// The sensor noise as the loop draws it at period `ts_s`: the ladder by matched
    /// pole-zero mapping as monic `C(q^-1) / D(q^-1)`, the innovation `w sqrt(fs / 2)`
    /// times the ladder's gain at `z = -1` (so that the white level holds at Nyquist).
    /// Refused when the polynomial form cannot hold the ladder's poles at this rate
    /// (their distances from `z = 1` off by more than 1 %).
    pub fn sensor_noise(&self, ts_s: f64) -> Result<SensorNoise> {
        self.validate()?;
        let (p, z) = self.ladder_hz();
        let zp: Vec<f64> = p.iter().map(|f| (-TAU * f * ts_s).exp()).collect();
        let zz: Vec<f64> = z.iter().map(|f| (-TAU * f * ts_s).exp()).collect();
        let expand = |roots: &[f64]| {
            let mut c = vec![1.0];
            for r in roots {
                let mut next = c.clone();
                next.push(0.0);
                for (i, ci) in c.iter().enumerate() {
                    next[i + 1] -= r * ci;
                }
                c = next;
            }
            c
        };
        let (c, d) = (expand(&zz), expand(&zp));
        if !zp.is_empty() {
            let found = plant::Tf::from_q_inverse(&c, &d, ts_s)
                .and_then(|t| t.to_zpk())
                .map_err(|e| ControlError::BadModel(e.to_string()))?;
            for want in &zp {
                let close = found
                    .poles
                    .iter()
                    .map(|q| ((Complex64::new(1.0, 0.0) - q).norm() / (1.0 - want) - 1.0).abs())
                    .fold(f64::INFINITY, f64::min);
                if !(close < 0.01) {
                    return Err(bad(
                        "lowest_hz",
                        format!(
                            "the 1/f part from {:.4} Hz is too slow for a polynomial noise filter at {:.0} Hz (its poles crowd z = 1): raise lowest_hz or corner_hz",
                            self.lowest().unwrap_or(p[0]),
                            1.0 / ts_s
                        ),
                    ));
                }
            }
        }
        // The gain of the matched ladder at z = -1 (q^-1 = -1).
        let at = |v: &[f64]| v.iter().rev().fold(0.0, |acc, x| -acc + x);
        let hf = (at(&c) / at(&d)).abs();
        Ok(SensorNoise {
            sd_um: self.white_um_per_rthz * (0.5 / ts_s).sqrt() / hf,
            c,
            d,
        })
    }

    /// The one band as the loop draws it: a sinusoid of frequency uniform in the band
    /// and peak `rms sqrt 2` (no spread), whose expected power is the band's. `None`
    /// without bands; refused with more than one (the loop draws one).
    pub fn disturbance(&self) -> Result<Option<Disturbance>> {
        match self.bands.as_slice() {
            [] => Ok(None),
            [b] => Ok(Some(Disturbance {
                freq_hz: (b.lo_hz, b.hi_hz),
                amplitude_mean_um: b.rms_um * SQRT_2,
                amplitude_sd_um: 0.0,
            })),
            _ => Err(bad(
                "band",
                format!(
                    "{} bands: the sampled loop draws one disturbance band",
                    self.bands.len()
                ),
            )),
        }
    }

    /// The amplifier's noise as a budget source at `ts_s` on the loop's continuous
    /// `plant` (V -> um) seen through `sensor_gain`: continuous-time white at the
    /// plant's input, through the plant, sampled; it adds to the sampled position, so
    /// it enters on the stage path (`S`) as the monic `C/D` of its spectral factor
    /// ([`crate::sampled::amplifier`], the model the loop draws). `None` without a
    /// level.
    pub fn amplifier_source(
        &self,
        plant: &plant::Ss,
        sensor_gain: f64,
        ts_s: f64,
    ) -> Result<Option<Source>> {
        self.amplifier_v_per_rthz
            .map(|a| amplifier_source(plant, sensor_gain, a, ts_s))
            .transpose()
    }
}

/// The amplifier's noise of level `v_per_rthz` (V/sqrt(Hz), one-sided) as a budget
/// source at `ts_s`, as [`NoiseSpectrum::amplifier_source`]: what a plant file in either
/// `[noise]` form gives.
pub fn amplifier_source(
    plant: &plant::Ss,
    sensor_gain: f64,
    v_per_rthz: f64,
    ts_s: f64,
) -> Result<Source> {
    let n =
        crate::sampled::amplifier::sampled_position_noise(plant, sensor_gain, v_per_rthz, ts_s)?;
    Ok(Source {
        name: format!(
            "amplifier noise ({:.3} uV/rtHz through the plant)",
            v_per_rthz * 1e6
        ),
        path: Path::Stage,
        spectrum: Spectrum::Shaped {
            sd: n.sd_um,
            c: n.c,
            d: n.d,
        },
    })
}

#[cfg(test)]
#[path = "spectrum_tests.rs"]
mod tests;
