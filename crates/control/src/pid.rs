//! The PID family: `C(s) = Kp + Ki / s + Kd s / (Tf s + 1)`, with the derivative acting on
//! the error or on the measurement (thesis Fig 4.16, "PI-D"), and anti-windup.

use plant::{Timebase, Zpk};
use serde::{Deserialize, Serialize};

use crate::error::{ControlError, Result};

/// Which signal the derivative term differentiates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DerivativeOn {
    /// The error `r - y_m` (classic PID; gives set-point kick on steps).
    #[default]
    Error,
    /// The measurement `y_m` only (thesis PI-D, Fig 4.16): no set-point kick.
    Measurement,
}

/// How the integrator is kept from winding up while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AntiWindup {
    /// No protection.
    None,
    /// Conditional integration: stop integrating while saturated in the direction
    /// the error would push further.
    #[default]
    Clamping,
    /// Back-calculation: feed `(u_sat - u) / tt_s` back into the integrator.
    BackCalculation {
        /// Tracking time constant in seconds.
        tt_s: f64,
    },
}

/// A PID controller in parallel form, gains in SI units (volts per micrometre here).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pid {
    /// Proportional gain `Kp` (V/um).
    pub kp: f64,
    /// Integral gain `Ki` (V/(um s)).
    pub ki: f64,
    /// Derivative gain `Kd` (V s/um).
    #[serde(default)]
    pub kd: f64,
    /// Derivative filter time constant `Tf` in seconds (0: unfiltered, improper).
    #[serde(default)]
    pub tf_s: f64,
    /// Signal the derivative acts on.
    #[serde(default)]
    pub derivative_on: DerivativeOn,
    /// Anti-windup scheme.
    #[serde(default)]
    pub anti_windup: AntiWindup,
}

/// The standard (ideal) form `K (1 + 1 / (Ti s) + Td s)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StandardForm {
    /// Gain `K`.
    pub k: f64,
    /// Integral time `Ti` in seconds (`None`: no integral action).
    pub ti_s: Option<f64>,
    /// Derivative time `Td` in seconds.
    pub td_s: f64,
}

impl Pid {
    /// A PI controller `Kp + Ki / s`.
    pub fn pi(kp: f64, ki: f64) -> Pid {
        Pid {
            kp,
            ki,
            kd: 0.0,
            tf_s: 0.0,
            derivative_on: DerivativeOn::Error,
            anti_windup: AntiWindup::Clamping,
        }
    }

    /// From the standard form `K (1 + 1/(Ti s) + Td s)`.
    pub fn from_standard(s: StandardForm) -> Pid {
        Pid {
            kp: s.k,
            ki: s.ti_s.map_or(0.0, |ti| s.k / ti),
            kd: s.k * s.td_s,
            ..Pid::pi(0.0, 0.0)
        }
    }

    /// The standard form (`K = Kp`, `Ti = Kp / Ki`, `Td = Kd / Kp`); `None` when `Kp = 0`.
    pub fn standard(&self) -> Option<StandardForm> {
        if self.kp == 0.0 {
            return None;
        }
        Some(StandardForm {
            k: self.kp,
            ti_s: (self.ki != 0.0).then(|| self.kp / self.ki),
            td_s: self.kd / self.kp,
        })
    }

    /// Check that the gains are finite and the time constants non-negative.
    pub fn validate(&self) -> Result<()> {
        let named: [(&'static str, f64); 4] = [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("tf_s", self.tf_s),
        ];
        for (name, v) in named {
            if !v.is_finite() {
                return Err(ControlError::InvalidParameter {
                    name,
                    reason: format!("{v} is not finite"),
                });
            }
        }
        if self.tf_s < 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "tf_s",
                reason: format!(
                    "derivative filter time constant {} s is negative",
                    self.tf_s
                ),
            });
        }
        if let AntiWindup::BackCalculation { tt_s } = self.anti_windup {
            if !(tt_s > 0.0 && tt_s.is_finite()) {
                return Err(ControlError::InvalidParameter {
                    name: "anti_windup.tt_s",
                    reason: format!("tracking time constant {tt_s} s must be positive"),
                });
            }
        }
        Ok(())
    }

    /// The part of the controller acting on the error, as a continuous zero-pole-gain
    /// model (`Kp + Ki/s`, plus the derivative when it acts on the error). Improper when
    /// `Kd != 0` with no filter.
    pub fn error_path(&self) -> Zpk {
        let d_on_error = self.derivative_on == DerivativeOn::Error;
        self.assemble(self.kp, self.ki, if d_on_error { self.kd } else { 0.0 })
    }

    /// The derivative acting on the measurement (zero unless `DerivativeOn::Measurement`).
    pub fn measurement_path(&self) -> Zpk {
        if self.derivative_on == DerivativeOn::Measurement {
            self.assemble(0.0, 0.0, self.kd)
        } else {
            Zpk::gain(0.0, Timebase::Continuous)
        }
    }

    /// The whole controller as seen from the error when the derivative is on the error,
    /// or the loop-equivalent `Kp + Ki/s + Kd s/(Tf s + 1)` in every case.
    pub fn to_zpk(&self) -> Zpk {
        self.assemble(self.kp, self.ki, self.kd)
    }

    fn assemble(&self, kp: f64, ki: f64, kd: f64) -> Zpk {
        let tf = self.tf_s;
        let filtered = tf > 0.0 && kd != 0.0;
        let (num, den) = match (filtered, ki != 0.0) {
            // Kp s (Tf s + 1) + Ki (Tf s + 1) + Kd s^2 over s (Tf s + 1).
            (true, true) => (vec![kp * tf + kd, kp + ki * tf, ki], vec![tf, 1.0, 0.0]),
            // Kp (Tf s + 1) + Kd s over (Tf s + 1).
            (true, false) => (vec![kp * tf + kd, kp], vec![tf, 1.0]),
            (false, true) => (vec![kd, kp, ki], vec![1.0, 0.0]),
            (false, false) => (vec![kd, kp], vec![1.0]),
        };
        let tfm = plant::Tf {
            num: plant::poly::trim(&num),
            den,
            timebase: Timebase::Continuous,
        };
        // Roots of polynomials of degree <= 2 with finite coefficients always exist.
        tfm.to_zpk()
            .unwrap_or_else(|_| Zpk::gain(kp, Timebase::Continuous))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use num_complex::Complex64;

    #[test]
    fn thesis_zn_pi_forms() {
        // Thesis Eq 5.6 as printed: 0.864 + 2894/s; its standard form gives Ti = 2.985e-4 s,
        // not the printed 3.46e-4 s (which would give Ki = 2497; docs/golden.md).
        let c = Pid::pi(0.864, 2894.0);
        let s = c.standard().unwrap();
        assert!((s.ti_s.unwrap() - 0.864 / 2894.0).abs() < 1e-15);
        let printed = Pid::from_standard(StandardForm {
            k: 0.864,
            ti_s: Some(3.46e-4),
            td_s: 0.0,
        });
        assert!((printed.ki - 2497.1).abs() < 0.1);
    }

    #[test]
    fn zpk_matches_the_formula() {
        let c = Pid {
            kp: 2.0,
            ki: 30.0,
            kd: 0.5,
            tf_s: 0.01,
            ..Pid::pi(0.0, 0.0)
        };
        let z = c.to_zpk();
        for w in [0.1, 3.0, 100.0] {
            let s = Complex64::new(0.0, w);
            let want = 2.0 + 30.0 / s + 0.5 * s / (0.01 * s + 1.0);
            assert!((z.eval(s) - want).norm() < 1e-12 * want.norm());
        }
        let pd = Pid {
            kp: 2.0,
            ki: 0.0,
            kd: 0.5,
            tf_s: 0.0,
            ..Pid::pi(0.0, 0.0)
        };
        let s = Complex64::new(0.0, 7.0);
        assert!((pd.to_zpk().eval(s) - (2.0 + 0.5 * s)).norm() < 1e-12);
        assert!(!pd.to_zpk().is_proper());
        let p = Pid::pi(3.0, 0.0);
        assert!((p.to_zpk().eval(s) - 3.0).norm() < 1e-12);
    }

    #[test]
    fn measurement_path_holds_the_derivative() {
        // Thesis Eqs 4.9, 4.10: C1 = 3030.85 + 0.10/s on the error, C2 = 0.0165 s on y.
        let c = Pid {
            kp: 3030.85,
            ki: 0.10,
            kd: 0.0165,
            tf_s: 0.0,
            derivative_on: DerivativeOn::Measurement,
            anti_windup: AntiWindup::Clamping,
        };
        let s = Complex64::new(0.0, 2.0e4);
        assert!((c.error_path().eval(s) - (3030.85 + 0.10 / s)).norm() < 1e-9);
        assert!((c.measurement_path().eval(s) - 0.0165 * s).norm() < 1e-9);
    }

    #[test]
    fn validate_rejects_bad_values() {
        let mut c = Pid::pi(1.0, 1.0);
        c.tf_s = -1.0;
        assert!(c.validate().is_err());
        c.tf_s = 0.0;
        c.kp = f64::NAN;
        assert!(c.validate().is_err());
        c.kp = 1.0;
        c.anti_windup = AntiWindup::BackCalculation { tt_s: 0.0 };
        assert!(c.validate().is_err());
    }
}
