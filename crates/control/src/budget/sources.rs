//! The sources a plant file gives, and the moments of the floor disturbance's amplitude.

use super::{Path, Source, Spectrum};
use crate::sampled::{Disturbance, Quantizer, SensorNoise};

/// The sources a rig carries: converters `[DAC (V), decoder (um), ADC (um)]`, the
/// sensor noise and the floor disturbance of the plant file, each on its path.
pub fn rig_sources(
    converters: [Option<Quantizer>; 3],
    noise: Option<&SensorNoise>,
    disturbance: Option<&Disturbance>,
) -> Vec<Source> {
    let mut out = Vec::new();
    if let Some(n) = noise {
        out.push(Source {
            name: format!("sensor noise (C/D, innovation {:.3} nm)", n.sd_um * 1e3),
            path: Path::Sensor,
            spectrum: Spectrum::Shaped {
                sd: n.sd_um,
                c: n.c.clone(),
                d: n.d.clone(),
            },
        });
    }
    let [dac, decoder, adc] = converters;
    if let Some(q) = decoder {
        out.push(Source {
            name: format!("decoder steps ({:.3} nm)", q.lsb * 1e3),
            path: Path::Sensor,
            spectrum: Spectrum::Quantization { lsb: q.lsb },
        });
    }
    if let Some(q) = adc {
        out.push(Source {
            name: format!("ADC steps ({:.3} nm)", q.lsb * 1e3),
            path: Path::Sensor,
            spectrum: Spectrum::Quantization { lsb: q.lsb },
        });
    }
    if let Some(q) = dac {
        out.push(Source {
            name: format!("DAC steps ({:.3} mV)", q.lsb * 1e3),
            path: Path::Actuator,
            spectrum: Spectrum::Quantization { lsb: q.lsb },
        });
    }
    if let Some(d) = disturbance {
        out.push(Source {
            name: format!(
                "floor disturbance ({}-{} Hz, peak {:.1} +- {:.1} nm)",
                d.freq_hz.0,
                d.freq_hz.1,
                d.amplitude_mean_um * 1e3,
                d.amplitude_sd_um * 1e3
            ),
            path: Path::Stage,
            spectrum: Spectrum::RandomSine {
                band_hz: d.freq_hz,
                amplitude_mean: d.amplitude_mean_um,
                amplitude_sd: d.amplitude_sd_um,
            },
        });
    }
    out
}

/// `E[max(0, X)^2]` for `X ~ N(m, s^2)`: `(m^2 + s^2) Phi(m / s) + m s phi(m / s)`.
pub fn clipped_normal_second_moment(m: f64, s: f64) -> f64 {
    if s == 0.0 {
        return m.max(0.0).powi(2);
    }
    let z = m / s;
    let phi = (-0.5 * z * z).exp() / (2.0 * std::f64::consts::PI).sqrt();
    (m * m + s * s) * normal_cdf(z) + m * s * phi
}

/// The standard normal distribution function, from `erfc` (W. J. Cody's rational
/// approximations are not needed at this accuracy: Numerical Recipes' Chebyshev fit,
/// relative error below 1.2e-7 everywhere).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}
