//! The fit of a [`NoiseSpectrum`] to a measured one-sided PSD (a Welch estimate of a
//! record at rest, or of a sine-driven record with the reference left out).
//!
//! Outside the disturbance bands and the left-out ranges, the sensor model `w^2 |L|^2`
//! is fitted: for each corner on a logarithmic grid (and for none) the level is the
//! ratio of the PSD's sum to the ladder's (unbiased, where a mean of logarithms is not),
//! and the corner kept is the one of the least squared log residual. Each band's RMS is
//! then the power above the sensor model inside it and its guard ([`BAND_GUARD`]). The fit quality is the RMS of the
//! log residual in dB over the fitted bins (a Welch estimate of `K` segments scatters
//! by about `4.3 / sqrt K` dB around the true PSD) and the RMS of the model against the
//! PSD's own over the bins used.

use super::spectrum::{Band, NoiseSpectrum};
use crate::error::{ControlError, Result};

/// What a fit leaves out and looks for.
#[derive(Debug, Clone, PartialEq)]
pub struct FitOptions {
    /// Disturbance bands whose RMS is estimated (Hz); thesis 2.7: 0.1 .. 0.5.
    pub bands_hz: Vec<(f64, f64)>,
    /// Ranges left out of the fit and of the RMS (Hz), e.g. a reference sine's band.
    pub exclude_hz: Vec<(f64, f64)>,
    /// Fit a 1/f corner (else white alone).
    pub corner: bool,
}

/// A fitted spectrum and how well it fits.
#[derive(Debug, Clone, PartialEq)]
pub struct SpectrumFit {
    /// The model.
    pub spectrum: NoiseSpectrum,
    /// RMS of `10 log10(PSD / model)` over the fitted bins (dB).
    pub residual_db: f64,
    /// Bins fitted.
    pub bins: usize,
    /// RMS of the PSD over every bin but the left-out ones (um): `sqrt(sum S df)`.
    pub psd_rms_um: f64,
    /// RMS of the model over the same bins (um).
    pub model_rms_um: f64,
}

/// How far beyond a band's edges its power leaks in a Welch estimate (a factor: an
/// octave each side). The bins there are left out of the sensor fit and counted to the
/// band: a band tens of dB above the sensor noise leaks through the window's sidelobes
/// (Hann's fall 18 dB an octave of bins) well past its edges.
pub const BAND_GUARD: f64 = 2.0;

fn guarded(bands: &[(f64, f64)]) -> Vec<(f64, f64)> {
    bands
        .iter()
        .map(|(lo, hi)| (lo / BAND_GUARD, hi * BAND_GUARD))
        .collect()
}

fn inside(f: f64, ranges: &[(f64, f64)]) -> bool {
    ranges.iter().any(|(lo, hi)| f >= *lo && f <= *hi)
}

/// Fit the model to `psd` (one-sided, um^2/Hz) on the uniform grid `f_hz` (bin 0 at 0
/// Hz is skipped) of resolution `df_hz`.
pub fn fit_psd(f_hz: &[f64], psd: &[f64], df_hz: f64, opts: &FitOptions) -> Result<SpectrumFit> {
    let bad = |reason: String| ControlError::InvalidParameter {
        name: "psd",
        reason,
    };
    if f_hz.len() != psd.len() || f_hz.len() < 8 {
        return Err(bad(format!(
            "{} frequencies and {} PSD values: at least 8 of each needed",
            f_hz.len(),
            psd.len()
        )));
    }
    if !(df_hz > 0.0 && df_hz.is_finite()) {
        return Err(bad(format!("resolution {df_hz} Hz")));
    }
    let guard = guarded(&opts.bands_hz);
    let fitted: Vec<usize> = (0..f_hz.len())
        .filter(|&i| {
            f_hz[i] > 0.0
                && psd[i] > 0.0
                && psd[i].is_finite()
                && !inside(f_hz[i], &guard)
                && !inside(f_hz[i], &opts.exclude_hz)
        })
        .collect();
    if fitted.len() < 4 {
        return Err(bad(format!(
            "{} bins left to fit outside the bands and left-out ranges",
            fitted.len()
        )));
    }
    let f_max = f_hz[f_hz.len() - 1];
    let model_at = |corner: Option<f64>| NoiseSpectrum {
        white_um_per_rthz: 1.0,
        corner_hz: corner,
        lowest_hz: None,
        bands: vec![],
        amplifier_v_per_rthz: None,
    };
    // (cost, corner, w^2)
    let score = |corner: Option<f64>| {
        let m = model_at(corner);
        let gains: Vec<f64> = fitted.iter().map(|&i| m.ladder_gain2(f_hz[i])).collect();
        let w2 = fitted.iter().map(|&i| psd[i]).sum::<f64>() / gains.iter().sum::<f64>();
        let cost: f64 = fitted
            .iter()
            .zip(&gains)
            .map(|(&i, g)| (psd[i] / (w2 * g)).ln().powi(2))
            .sum();
        (cost, corner, w2)
    };
    let mut best = score(None);
    if opts.corner {
        let (lo, hi) = (df_hz, f_max / 10.0);
        let n = 120;
        for k in 0..=n {
            let fc = lo * (hi / lo).powf(k as f64 / n as f64);
            let s = score(Some(fc));
            if s.0 < best.0 {
                best = s;
            }
        }
    }
    let (cost, corner, w2) = best;
    let mut spectrum = model_at(corner);
    spectrum.white_um_per_rthz = w2.sqrt();
    for (&(lo, hi), &(glo, ghi)) in opts.bands_hz.iter().zip(&guard) {
        let excess: f64 = (0..f_hz.len())
            .filter(|&i| f_hz[i] >= glo && f_hz[i] <= ghi && !inside(f_hz[i], &opts.exclude_hz))
            .map(|i| psd[i] - spectrum.sensor_psd(f_hz[i]))
            .sum::<f64>()
            * df_hz;
        spectrum.bands.push(Band {
            lo_hz: lo,
            hi_hz: hi,
            rms_um: excess.max(0.0).sqrt(),
        });
    }
    let used: Vec<usize> = (1..f_hz.len())
        .filter(|&i| !inside(f_hz[i], &opts.exclude_hz))
        .collect();
    let psd_var: f64 = used.iter().map(|&i| psd[i]).sum::<f64>() * df_hz;
    let model_var: f64 = used.iter().map(|&i| spectrum.psd(f_hz[i])).sum::<f64>() * df_hz;
    // The bands' power sits on the bins inside them: count it once, as the model's.
    let band_bins: f64 = spectrum
        .bands
        .iter()
        .map(|b| {
            let in_bins: f64 = used
                .iter()
                .filter(|&&i| f_hz[i] >= b.lo_hz && f_hz[i] <= b.hi_hz)
                .map(|&i| spectrum.band_psd(f_hz[i]))
                .sum::<f64>()
                * df_hz;
            b.rms_um.powi(2) - in_bins
        })
        .sum();
    let db = 10.0 / std::f64::consts::LN_10;
    Ok(SpectrumFit {
        residual_db: db * (cost / fitted.len() as f64).sqrt(),
        bins: fitted.len(),
        psd_rms_um: psd_var.sqrt(),
        model_rms_um: (model_var + band_bins).max(0.0).sqrt(),
        spectrum,
    })
}
