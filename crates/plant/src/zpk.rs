//! Zero-pole-gain form: `G = k prod(x - z_i) / prod(x - p_i)`, x = s or z.
//!
//! The form that stays accurate at the thesis's magnitudes: evaluating a product of
//! factors loses no digits, where a polynomial with coefficients from 1 to 1e29 does.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};
use crate::poly;
use crate::timebase::Timebase;

/// A SISO system as zeros, poles and gain. Complex roots come in conjugate pairs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Zpk {
    /// Finite zeros.
    pub zeros: Vec<Complex64>,
    /// Poles.
    pub poles: Vec<Complex64>,
    /// Gain `k` (the ratio of the leading coefficients).
    pub gain: f64,
    /// Continuous or discrete.
    pub timebase: Timebase,
}

/// A pole or zero with its natural frequency and damping (as MATLAB's `damp`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// Location in the s-plane (for discrete systems, `ln(z) / Ts`).
    pub s: Complex64,
    /// Location in the z-plane for discrete systems.
    pub z: Option<Complex64>,
    /// Natural frequency |s| in Hz.
    pub f_hz: f64,
    /// Damping ratio -Re(s)/|s| (1 for a real root in the left half plane).
    pub damping: f64,
}

impl Mode {
    /// Describe a root of a system with timebase `tb`.
    pub fn of(root: Complex64, tb: Timebase) -> Mode {
        let (s, z) = match tb {
            Timebase::Continuous => (root, None),
            Timebase::Discrete { ts_s } => (root.ln() / ts_s, Some(root)),
        };
        let wn = s.norm();
        let damping = if wn > 0.0 { -s.re / wn } else { -1.0 };
        Mode {
            s,
            z,
            f_hz: wn / (2.0 * std::f64::consts::PI),
            damping,
        }
    }
}

pub(crate) fn check_roots(r: &[Complex64], what: &'static str) -> Result<()> {
    if r.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(PlantError::NonFinite(what.to_string()));
    }
    let mut sorted_pos: Vec<Complex64> = r.iter().copied().filter(|z| z.im > 0.0).collect();
    let mut sorted_neg: Vec<Complex64> = r
        .iter()
        .copied()
        .filter(|z| z.im < 0.0)
        .map(|z| z.conj())
        .collect();
    if sorted_pos.len() != sorted_neg.len() {
        return Err(PlantError::NotConjugate(what));
    }
    poly::sort_roots(&mut sorted_pos);
    poly::sort_roots(&mut sorted_neg);
    for (a, b) in sorted_pos.iter().zip(&sorted_neg) {
        if (a - b).norm() > 1e-8 * a.norm().max(1e-300) {
            return Err(PlantError::NotConjugate(what));
        }
    }
    Ok(())
}

impl Zpk {
    /// Build a zero-pole-gain model; complex roots must come in conjugate pairs.
    pub fn new(
        zeros: Vec<Complex64>,
        poles: Vec<Complex64>,
        gain: f64,
        timebase: Timebase,
    ) -> Result<Zpk> {
        check_roots(&zeros, "zeros")?;
        check_roots(&poles, "poles")?;
        if !gain.is_finite() {
            return Err(PlantError::NonFinite("gain".into()));
        }
        if let Timebase::Discrete { ts_s } = timebase {
            Timebase::discrete(ts_s)?;
        }
        Ok(Zpk {
            zeros: poly::conjugate_clean(zeros),
            poles: poly::conjugate_clean(poles),
            gain,
            timebase,
        })
    }

    /// A pure gain.
    pub fn gain(k: f64, timebase: Timebase) -> Zpk {
        Zpk {
            zeros: vec![],
            poles: vec![],
            gain: k,
            timebase,
        }
    }

    /// Number of poles minus number of zeros.
    pub fn relative_degree(&self) -> isize {
        self.poles.len() as isize - self.zeros.len() as isize
    }

    /// True when there are no more zeros than poles.
    pub fn is_proper(&self) -> bool {
        self.zeros.len() <= self.poles.len()
    }

    /// Frequency response at `x` (s or z).
    pub fn eval(&self, x: Complex64) -> Complex64 {
        let mut h = Complex64::new(self.gain, 0.0);
        for z in &self.zeros {
            h *= x - z;
        }
        for p in &self.poles {
            h /= x - p;
        }
        h
    }

    /// Frequency response on a grid of angular frequencies (rad/s).
    pub fn freqresp(&self, omega_rad_s: &[f64]) -> Vec<Complex64> {
        omega_rad_s
            .iter()
            .map(|&w| self.eval(point(self.timebase, w)))
            .collect()
    }

    /// DC gain (at s = 0 or z = 1); `None` when a pole sits there.
    pub fn dcgain(&self) -> Option<f64> {
        let x = match self.timebase {
            Timebase::Continuous => Complex64::new(0.0, 0.0),
            Timebase::Discrete { .. } => Complex64::new(1.0, 0.0),
        };
        let h = self.eval(x);
        if h.re.is_finite() { Some(h.re) } else { None }
    }

    /// Poles with frequency and damping.
    pub fn pole_modes(&self) -> Vec<Mode> {
        self.poles
            .iter()
            .map(|&p| Mode::of(p, self.timebase))
            .collect()
    }

    /// Zeros with frequency and damping.
    pub fn zero_modes(&self) -> Vec<Mode> {
        self.zeros
            .iter()
            .map(|&z| Mode::of(z, self.timebase))
            .collect()
    }

    /// Whether all poles are strictly stable (left half plane, or inside the unit circle).
    pub fn is_stable(&self) -> bool {
        is_stable(&self.poles, self.timebase)
    }

    /// Series connection (product), exact in this form.
    pub fn series(&self, other: &Zpk) -> Result<Zpk> {
        self.timebase.check_same(&other.timebase)?;
        let mut zeros = self.zeros.clone();
        zeros.extend_from_slice(&other.zeros);
        let mut poles = self.poles.clone();
        poles.extend_from_slice(&other.poles);
        Ok(Zpk {
            zeros: poly::conjugate_clean(zeros),
            poles: poly::conjugate_clean(poles),
            gain: self.gain * other.gain,
            timebase: self.timebase,
        })
    }

    /// The (2,2) Padé approximant of the delay `e^{-s T}`:
    /// `(1 - sT/2 + (sT)^2/12) / (1 + sT/2 + (sT)^2/12)`, poles `(-3 +- j sqrt 3) / T`,
    /// zeros their mirror images; exact in magnitude, phase within 1 degree of `-w T`
    /// up to `w T = 1.7` (2 degrees at `w T = 2`). `T = 0` is the identity.
    pub fn pade_delay(delay_s: f64) -> Result<Zpk> {
        if !(delay_s.is_finite() && delay_s >= 0.0) {
            return Err(PlantError::NonFinite(format!(
                "delay {delay_s} s (expected a finite non-negative delay)"
            )));
        }
        if delay_s == 0.0 {
            return Zpk::new(Vec::new(), Vec::new(), 1.0, Timebase::Continuous);
        }
        let (re, im) = (3.0 / delay_s, 3f64.sqrt() / delay_s);
        Zpk::new(
            vec![Complex64::new(re, im), Complex64::new(re, -im)],
            vec![Complex64::new(-re, im), Complex64::new(-re, -im)],
            1.0,
            Timebase::Continuous,
        )
    }

    /// Multiply by a constant.
    pub fn scaled(&self, k: f64) -> Zpk {
        Zpk {
            gain: self.gain * k,
            ..self.clone()
        }
    }

    /// Numerator and denominator polynomials (descending powers).
    pub fn to_tf(&self) -> crate::Tf {
        let num: Vec<f64> = poly::from_roots(&self.zeros)
            .iter()
            .map(|c| c * self.gain)
            .collect();
        crate::Tf {
            num: poly::trim(&num),
            den: poly::from_roots(&self.poles),
            timebase: self.timebase,
        }
    }
}

/// The point of the s- or z-plane where the response at `omega` rad/s is evaluated.
pub fn point(tb: Timebase, omega_rad_s: f64) -> Complex64 {
    match tb {
        Timebase::Continuous => Complex64::new(0.0, omega_rad_s),
        Timebase::Discrete { ts_s } => Complex64::from_polar(1.0, omega_rad_s * ts_s),
    }
}

/// Strict stability of a set of poles.
pub fn is_stable(poles: &[Complex64], tb: Timebase) -> bool {
    match tb {
        Timebase::Continuous => poles.iter().all(|p| p.re < 0.0),
        Timebase::Discrete { .. } => poles.iter().all(|p| p.norm() < 1.0),
    }
}
