//! The payload and stiffness perturbation of issue 13: every mode of the actuator
//! shifted in frequency by the same factor.
//!
//! `G_alpha(s) = G(s / alpha)`: every pole and zero scaled by `alpha`, the damping
//! ratios kept, the DC gain kept (`G_alpha(0) = G(0)`). A stiffer mount (`alpha > 1`)
//! or a heavier payload (`alpha < 1`) moves the resonances and anti-resonances
//! together; the static compliance that the DC gain measures is the calibration, kept.
//! The amplifier and the sensor are not the actuator and are not scaled.

use plant::Zpk;

use crate::error::{ControlError, Result};

/// `G(s / alpha)` of a continuous model: roots times `alpha`, gain times
/// `alpha^(poles - zeros)` (so that the DC gain is the same).
pub fn frequency_scaled(g: &Zpk, alpha: f64) -> Result<Zpk> {
    if !(alpha > 0.0 && alpha.is_finite()) {
        return Err(ControlError::InvalidParameter {
            name: "frequency scale",
            reason: format!("{alpha} must be positive"),
        });
    }
    if !g.timebase.is_continuous() {
        return Err(ControlError::BadModel(
            "the frequency shift applies to a continuous actuator model".into(),
        ));
    }
    let excess = g.poles.len() as i32 - g.zeros.len() as i32;
    Ok(Zpk {
        zeros: g.zeros.iter().map(|z| z * alpha).collect(),
        poles: g.poles.iter().map(|p| p * alpha).collect(),
        gain: g.gain * alpha.powi(excess),
        timebase: g.timebase,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;
    use plant::{Tf, Timebase};

    #[test]
    fn shift_keeps_dc_gain_and_damping_and_scales_the_modes() {
        // Thesis Eq 3.15.
        let g = Tf::new(
            vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
            vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
            Timebase::Continuous,
        )
        .unwrap()
        .to_zpk()
        .unwrap();
        for alpha in [0.85, 1.15] {
            let s = frequency_scaled(&g, alpha).unwrap();
            let (a, b) = (g.dcgain().unwrap(), s.dcgain().unwrap());
            assert!((a - b).abs() < 1e-12 * a.abs(), "{a} {b}");
            let (m0, m1) = (g.pole_modes(), s.pole_modes());
            for (x, y) in m0.iter().zip(&m1) {
                assert!((y.f_hz / x.f_hz - alpha).abs() < 1e-12);
                assert!((y.damping - x.damping).abs() < 1e-12);
            }
            // G_alpha(j alpha w) = G(j w).
            let w = 2.0 * std::f64::consts::PI * 3000.0;
            let (p, q) = (
                g.eval(Complex64::new(0.0, w)),
                s.eval(Complex64::new(0.0, alpha * w)),
            );
            assert!((p - q).norm() < 1e-9 * p.norm());
        }
        assert!(frequency_scaled(&g, 0.0).is_err());
    }
}
