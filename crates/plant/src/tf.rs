//! Transfer functions as numerator and denominator polynomials in descending powers.
//!
//! The form engineers write and read (the thesis prints its models this way), and the
//! worst one to compute in: conversions go through [`Zpk`] with scaled root finding.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};
use crate::poly;
use crate::timebase::Timebase;
use crate::zpk::{Zpk, point};

/// A SISO transfer function `num(x) / den(x)`, x = s or z, descending powers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tf {
    /// Numerator coefficients, highest power first.
    pub num: Vec<f64>,
    /// Denominator coefficients, highest power first.
    pub den: Vec<f64>,
    /// Continuous or discrete.
    pub timebase: Timebase,
}

impl Tf {
    /// Build a transfer function, checking the coefficients.
    pub fn new(num: Vec<f64>, den: Vec<f64>, timebase: Timebase) -> Result<Tf> {
        if num.is_empty() || den.is_empty() {
            return Err(PlantError::Empty(
                "transfer function with an empty numerator or denominator".into(),
            ));
        }
        if num.iter().chain(&den).any(|c| !c.is_finite()) {
            return Err(PlantError::NonFinite(
                "transfer function coefficients".into(),
            ));
        }
        let den = poly::trim(&den);
        if den == [0.0] {
            return Err(PlantError::Empty("denominator is identically zero".into()));
        }
        if let Timebase::Discrete { ts_s } = timebase {
            Timebase::discrete(ts_s)?;
        }
        Ok(Tf {
            num: poly::trim(&num),
            den,
            timebase,
        })
    }

    /// A discrete transfer function from polynomials in `q^-1` (as system identification
    /// writes them: `B(q) = b0 + b1 q^-1 + ...`, `F(q) = 1 + f1 q^-1 + ...`).
    pub fn from_q_inverse(b: &[f64], f: &[f64], ts_s: f64) -> Result<Tf> {
        let n = b.len().max(f.len());
        let mut num = b.to_vec();
        num.resize(n, 0.0);
        let mut den = f.to_vec();
        den.resize(n, 0.0);
        Tf::new(num, den, Timebase::discrete(ts_s)?)
    }

    /// Degree of numerator and denominator.
    pub fn degrees(&self) -> (usize, usize) {
        (poly::degree(&self.num), poly::degree(&self.den))
    }

    /// True when the numerator degree does not exceed the denominator degree.
    pub fn is_proper(&self) -> bool {
        let (m, n) = self.degrees();
        m <= n
    }

    /// Zeros, poles and gain (roots found in a scaled variable).
    pub fn to_zpk(&self) -> Result<Zpk> {
        let num = poly::trim(&self.num);
        let gain = num[0] / self.den[0];
        if num == [0.0] {
            return Ok(Zpk {
                zeros: vec![],
                poles: poly::roots(&self.den)?,
                gain: 0.0,
                timebase: self.timebase,
            });
        }
        Ok(Zpk {
            zeros: poly::roots(&num)?,
            poles: poly::roots(&self.den)?,
            gain,
            timebase: self.timebase,
        })
    }

    /// Response at a point of the s- or z-plane (Horner; prefer [`Zpk::eval`] near roots).
    pub fn eval(&self, x: Complex64) -> Complex64 {
        poly::eval(&self.num, x) / poly::eval(&self.den, x)
    }

    /// Frequency response on a grid (rad/s), computed through the zero-pole-gain form.
    pub fn freqresp(&self, omega_rad_s: &[f64]) -> Result<Vec<Complex64>> {
        Ok(self.to_zpk()?.freqresp(omega_rad_s))
    }

    /// Frequency response by direct polynomial evaluation (for cross-checks).
    pub fn freqresp_horner(&self, omega_rad_s: &[f64]) -> Vec<Complex64> {
        omega_rad_s
            .iter()
            .map(|&w| self.eval(point(self.timebase, w)))
            .collect()
    }

    /// DC gain; `None` with a pole at s = 0 (z = 1).
    pub fn dcgain(&self) -> Option<f64> {
        let x = match self.timebase {
            Timebase::Continuous => Complex64::new(0.0, 0.0),
            Timebase::Discrete { .. } => Complex64::new(1.0, 0.0),
        };
        let d = poly::eval(&self.den, x);
        if d.norm() == 0.0 {
            None
        } else {
            Some((poly::eval(&self.num, x) / d).re)
        }
    }

    /// Numerator and denominator normalised so that the leading denominator coefficient is 1.
    pub fn normalized(&self) -> Tf {
        let a = self.den[0];
        Tf {
            num: self.num.iter().map(|c| c / a).collect(),
            den: self.den.iter().map(|c| c / a).collect(),
            timebase: self.timebase,
        }
    }
}
