//! State space `x' = A x + B u, y = C x + D u` (SISO), the form computations are done in.
//!
//! [`Ss::from_zpk`] builds a cascade of first- and second-order sections in modal
//! coordinates (a complex pole pair `sigma +- j omega` becomes the block
//! `[[sigma, omega], [-omega, sigma]]`), then balances the state: no polynomial with
//! huge coefficients is ever formed. [`Ss::to_zpk`] takes the poles from the eigenvalues
//! of `A`, the relative degree from the first Markov parameter above its rounding
//! error, and the zeros by orthogonal deflation (the SISO staircase of Emami-Naeini and
//! Van Dooren) followed by Newton steps on `G(s) = 0`.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{PlantError, Result};
use crate::linalg;
use crate::poly;
use crate::timebase::Timebase;
use crate::zpk::{Zpk, point};

mod parallel;

/// A SISO state-space model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ss {
    /// State matrix, n x n.
    pub a: DMatrix<f64>,
    /// Input matrix, n x 1.
    pub b: DVector<f64>,
    /// Output matrix, 1 x n (stored as a vector).
    pub c: DVector<f64>,
    /// Feedthrough.
    pub d: f64,
    /// Continuous or discrete.
    pub timebase: Timebase,
}

enum Factor {
    Real(f64),
    Pair(Complex64),
}

fn factors(roots: &[Complex64]) -> Vec<Factor> {
    roots
        .iter()
        .filter(|z| z.im >= 0.0)
        .map(|z| {
            if z.im == 0.0 {
                Factor::Real(z.re)
            } else {
                Factor::Pair(*z)
            }
        })
        .collect()
}

struct Section {
    poles: Vec<Complex64>,
    num: Vec<f64>, // monic product of assigned zero factors
}

impl Section {
    fn order(&self) -> usize {
        self.poles.len()
    }
    fn capacity(&self) -> usize {
        self.order() + 1 - self.num.len()
    }
    fn realize(&self) -> Ss {
        let tb = Timebase::Continuous;
        match self.poles.as_slice() {
            [p] => {
                let (d, r0) = if self.num.len() == 2 {
                    (1.0, self.num[1] + p.re) // (s - z) - (s - p) = p - z, num = [1, -z]
                } else {
                    (0.0, self.num[0])
                };
                Ss {
                    a: DMatrix::from_element(1, 1, p.re),
                    b: DVector::from_element(1, 1.0),
                    c: DVector::from_element(1, r0),
                    d,
                    timebase: tb,
                }
            }
            [p1, p2] => {
                let den = poly::from_roots(&[*p1, *p2]);
                let (d, rem) = if self.num.len() == 3 {
                    (
                        1.0,
                        poly::add(&self.num, &den.iter().map(|x| -x).collect::<Vec<_>>()),
                    )
                } else {
                    (0.0, self.num.clone())
                };
                let (r1, r0) = match rem.as_slice() {
                    [r0] => (0.0, *r0),
                    [r1, r0] => (*r1, *r0),
                    _ => (0.0, 0.0),
                };
                if p1.im != 0.0 {
                    let sigma = p1.re;
                    let omega = p1.im.abs();
                    Ss {
                        a: DMatrix::from_row_slice(2, 2, &[sigma, omega, -omega, sigma]),
                        b: DVector::from_vec(vec![0.0, 1.0]),
                        c: DVector::from_vec(vec![(r0 + r1 * sigma) / omega, r1]),
                        d,
                        timebase: tb,
                    }
                } else {
                    let (a1, a2) = (p1.re, p2.re);
                    Ss {
                        a: DMatrix::from_row_slice(2, 2, &[a1, 0.0, 1.0, a2]),
                        b: DVector::from_vec(vec![1.0, 0.0]),
                        c: DVector::from_vec(vec![r1, r0 + r1 * a2]),
                        d,
                        timebase: tb,
                    }
                }
            }
            _ => unreachable!("sections have one or two poles"),
        }
    }
}

impl Ss {
    /// Build from matrices, checking dimensions and finiteness.
    pub fn new(
        a: DMatrix<f64>,
        b: DVector<f64>,
        c: DVector<f64>,
        d: f64,
        timebase: Timebase,
    ) -> Result<Ss> {
        let n = a.nrows();
        if a.ncols() != n || b.len() != n || c.len() != n {
            return Err(PlantError::Dimension(format!(
                "A is {}x{}, B has {} rows, C has {} columns",
                a.nrows(),
                a.ncols(),
                b.len(),
                c.len()
            )));
        }
        if a.iter()
            .chain(b.iter())
            .chain(c.iter())
            .any(|x| !x.is_finite())
            || !d.is_finite()
        {
            return Err(PlantError::NonFinite("state-space matrices".into()));
        }
        Ok(Ss {
            a,
            b,
            c,
            d,
            timebase,
        })
    }

    /// A static gain (no states).
    pub fn gain(k: f64, timebase: Timebase) -> Ss {
        Ss {
            a: DMatrix::zeros(0, 0),
            b: DVector::zeros(0),
            c: DVector::zeros(0),
            d: k,
            timebase,
        }
    }

    /// Number of states.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Realise a proper zero-pole-gain model as a balanced cascade of modal sections.
    pub fn from_zpk(z: &Zpk) -> Result<Ss> {
        if !z.is_proper() {
            return Err(PlantError::Improper {
                operation: "a state-space realisation",
                zeros: z.zeros.len(),
                poles: z.poles.len(),
            });
        }
        if z.poles.is_empty() {
            return Ok(Ss::gain(z.gain, z.timebase));
        }
        let mut sections: Vec<Section> = Vec::new();
        let mut reals: Vec<f64> = Vec::new();
        for f in factors(&z.poles) {
            match f {
                Factor::Pair(p) => sections.push(Section {
                    poles: vec![p, p.conj()],
                    num: vec![1.0],
                }),
                Factor::Real(r) => reals.push(r),
            }
        }
        let zf = factors(&z.zeros);
        let n_zero_pairs = zf.iter().filter(|f| matches!(f, Factor::Pair(_))).count();
        let pair_sections = sections.len();
        // Merge real poles into second-order sections where complex zero pairs need room.
        let mut need = n_zero_pairs.saturating_sub(pair_sections);
        while need > 0 && reals.len() >= 2 {
            let a = reals.pop().unwrap_or_default();
            let b = reals.pop().unwrap_or_default();
            sections.push(Section {
                poles: vec![Complex64::new(a, 0.0), Complex64::new(b, 0.0)],
                num: vec![1.0],
            });
            need -= 1;
        }
        for r in reals {
            sections.push(Section {
                poles: vec![Complex64::new(r, 0.0)],
                num: vec![1.0],
            });
        }
        for f in zf.iter().filter(|f| matches!(f, Factor::Pair(_))) {
            if let Factor::Pair(q) = f {
                let s = sections
                    .iter_mut()
                    .find(|s| s.order() == 2 && s.capacity() == 2)
                    .ok_or_else(|| {
                        PlantError::Numerical("cannot place a complex zero pair".into())
                    })?;
                s.num = poly::mul(&s.num, &poly::from_roots(&[*q, q.conj()]));
            }
        }
        for f in &zf {
            if let Factor::Real(r) = f {
                let s = sections
                    .iter_mut()
                    .filter(|s| s.capacity() >= 1)
                    .min_by_key(|s| s.order())
                    .ok_or_else(|| PlantError::Numerical("cannot place a real zero".into()))?;
                s.num = poly::mul(&s.num, &[1.0, -r]);
            }
        }
        let mut sys: Option<Ss> = None;
        for s in &sections {
            let part = s.realize();
            sys = Some(match sys {
                None => part,
                Some(prev) => crate::interconnect::series(&prev, &part)?,
            });
        }
        let mut sys = sys.unwrap_or_else(|| Ss::gain(1.0, Timebase::Continuous));
        sys.c *= z.gain;
        sys.d *= z.gain;
        sys.timebase = z.timebase;
        Ok(sys.balanced())
    }

    /// The same system in balanced coordinates (diagonal similarity, powers of two).
    pub fn balanced(&self) -> Ss {
        if self.order() == 0 {
            return self.clone();
        }
        let (a, d) = linalg::balance(&self.a);
        let b = DVector::from_iterator(self.order(), self.b.iter().zip(&d).map(|(x, s)| x / s));
        let c = DVector::from_iterator(self.order(), self.c.iter().zip(&d).map(|(x, s)| x * s));
        Ss {
            a,
            b,
            c,
            d: self.d,
            timebase: self.timebase,
        }
    }

    /// Poles: eigenvalues of `A`.
    pub fn poles(&self) -> Result<Vec<Complex64>> {
        Ok(poly::conjugate_clean(linalg::eigenvalues(&self.a)?))
    }

    /// Zeros, poles and gain.
    pub fn to_zpk(&self) -> Result<Zpk> {
        let n = self.order();
        let poles = self.poles()?;
        if n == 0 {
            return Ok(Zpk::gain(self.d, self.timebase));
        }
        // Work in scaled time A_s = A / w, w the geometric mean of the pole magnitudes.
        let nz: Vec<f64> = poles
            .iter()
            .map(|p| p.norm())
            .filter(|m| *m > 0.0)
            .collect();
        let w = if nz.is_empty() {
            1.0
        } else {
            (nz.iter().map(|m| m.ln()).sum::<f64>() / nz.len() as f64).exp()
        };
        let a_s = &self.a / w;
        // Number of finite zeros: n minus the relative degree, the first Markov parameter
        // C A_s^k B that stands above its own rounding error (bounded by propagating
        // |A_s| |v| componentwise alongside v).
        let (m_zeros, gain) = if self.d != 0.0 {
            (n, self.d)
        } else {
            let abs_a = a_s.abs();
            let abs_c = self.c.abs();
            let mut v = self.b.clone();
            let mut bound = self.b.abs();
            let mut found = None;
            for k in 0..n {
                let mk = self.c.dot(&v);
                let noise = 16.0 * (n as f64 + k as f64 + 1.0) * f64::EPSILON * abs_c.dot(&bound);
                if mk != 0.0 && mk.abs() > 100.0 * noise {
                    found = Some((k + 1, mk * w.powi(k as i32)));
                    break;
                }
                v = &a_s * v;
                bound = &abs_a * bound;
            }
            match found {
                None => {
                    return Ok(Zpk {
                        zeros: vec![],
                        poles,
                        gain: 0.0,
                        timebase: self.timebase,
                    });
                }
                Some((r, g)) => (n - r, g),
            }
        };
        if m_zeros == 0 {
            return Ok(Zpk {
                zeros: vec![],
                poles,
                gain,
                timebase: self.timebase,
            });
        }
        let r = n - m_zeros;
        let zeros: Vec<Complex64> = if self.d != 0.0 {
            let m = &a_s - (&self.b * self.c.transpose()) / (self.d * w);
            linalg::eigenvalues(&m)?
        } else {
            staircase_zeros(a_s.clone(), self.b.clone(), self.c.clone(), r)?
        };
        let zeros = zeros.into_iter().map(|z| self.polish_zero(z * w)).collect();
        Ok(Zpk {
            zeros: poly::conjugate_clean(zeros),
            poles,
            gain,
            timebase: self.timebase,
        })
    }

    /// Newton steps on `G(s) = 0`, `G'(s) = -C (sI - A)^-2 B`, kept while |G| decreases:
    /// the deflated eigenvalues lose digits when the poles span many decades.
    fn polish_zero(&self, z0: Complex64) -> Complex64 {
        let n = self.order();
        let solve = |s: Complex64, rhs: &DVector<Complex64>| -> Option<DVector<Complex64>> {
            let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
                let diag = if i == j { s } else { Complex64::new(0.0, 0.0) };
                diag - Complex64::new(self.a[(i, j)], 0.0)
            });
            m.lu().solve(rhs)
        };
        let b = DVector::<Complex64>::from_fn(n, |i, _| Complex64::new(self.b[i], 0.0));
        let cdot = |x: &DVector<Complex64>| {
            x.iter()
                .zip(self.c.iter())
                .map(|(a, c)| a * c)
                .sum::<Complex64>()
        };
        let eval = |s: Complex64| -> Option<(Complex64, Complex64)> {
            let x = solve(s, &b)?;
            let x2 = solve(s, &x)?;
            Some((cdot(&x) + self.d, -cdot(&x2)))
        };
        let mut z = z0;
        let Some((mut g, mut dg)) = eval(z) else {
            return z0;
        };
        for _ in 0..8 {
            if dg.norm() == 0.0 || !g.norm().is_finite() {
                break;
            }
            let mut cand = z - g / dg;
            if z.im == 0.0 {
                cand.im = 0.0;
            }
            match eval(cand) {
                Some((g1, dg1)) if g1.norm() < g.norm() => {
                    z = cand;
                    g = g1;
                    dg = dg1;
                }
                _ => break,
            }
        }
        z
    }

    /// Frequency response `C (xI - A)^-1 B + D` on a grid (rad/s), by complex LU.
    pub fn freqresp(&self, omega_rad_s: &[f64]) -> Vec<Complex64> {
        omega_rad_s
            .iter()
            .map(|&w| self.eval(point(self.timebase, w)))
            .collect()
    }

    /// Response at one point of the s- or z-plane.
    pub fn eval(&self, x: Complex64) -> Complex64 {
        let n = self.order();
        if n == 0 {
            return Complex64::new(self.d, 0.0);
        }
        let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
            let diag = if i == j { x } else { Complex64::new(0.0, 0.0) };
            diag - Complex64::new(self.a[(i, j)], 0.0)
        });
        let b = DVector::<Complex64>::from_fn(n, |i, _| Complex64::new(self.b[i], 0.0));
        match m.lu().solve(&b) {
            Some(xv) => {
                xv.iter()
                    .zip(self.c.iter())
                    .map(|(a, c)| a * c)
                    .sum::<Complex64>()
                    + self.d
            }
            None => Complex64::new(f64::INFINITY, 0.0),
        }
    }

    /// DC gain; `None` when `A` (or `A - I`) is singular.
    pub fn dcgain(&self) -> Option<f64> {
        let n = self.order();
        if n == 0 {
            return Some(self.d);
        }
        let m = match self.timebase {
            Timebase::Continuous => -self.a.clone(),
            Timebase::Discrete { .. } => DMatrix::identity(n, n) - &self.a,
        };
        let lu = m.lu();
        let x = lu.solve(&self.b)?;
        let g = self.c.dot(&x) + self.d;
        if g.is_finite() { Some(g) } else { None }
    }

    /// Simulate a discrete system from state `x0` (zero if `None`) with input `u`.
    pub fn lsim(&self, u: &[f64], x0: Option<&[f64]>) -> Result<Vec<f64>> {
        self.timebase.require_discrete("lsim")?;
        let n = self.order();
        let mut x = match x0 {
            Some(v) if v.len() == n => DVector::from_column_slice(v),
            Some(v) => {
                return Err(PlantError::Dimension(format!(
                    "initial state has {} entries, system has {n} states",
                    v.len()
                )));
            }
            None => DVector::zeros(n),
        };
        let mut y = Vec::with_capacity(u.len());
        for &uk in u {
            y.push(self.c.dot(&x) + self.d * uk);
            x = &self.a * x + &self.b * uk;
        }
        Ok(y)
    }

    /// Step response of amplitude `amplitude` sampled every `ts_s` for `n` samples; a
    /// continuous system is discretised exactly (ZOH is exact for a step).
    pub fn step(&self, amplitude: f64, ts_s: f64, n: usize) -> Result<Vec<f64>> {
        let d = match self.timebase {
            Timebase::Continuous => {
                crate::discretize::c2d(self, ts_s, crate::discretize::Method::Zoh)?
            }
            Timebase::Discrete { .. } => self.clone(),
        };
        d.lsim(&vec![amplitude; n], None)
    }
}

impl Zpk {
    /// State-space realisation (see [`Ss::from_zpk`]).
    pub fn to_ss(&self) -> Result<Ss> {
        Ss::from_zpk(self)
    }
}

impl crate::Tf {
    /// State-space realisation through the zero-pole-gain form.
    pub fn to_ss(&self) -> Result<Ss> {
        Ss::from_zpk(&self.to_zpk()?)
    }
}

impl Ss {
    /// Transfer function through the zero-pole-gain form.
    pub fn to_tf(&self) -> Result<crate::Tf> {
        Ok(self.to_zpk()?.to_tf())
    }
}

/// Invariant zeros of a strictly proper SISO system of relative degree `r` by orthogonal
/// deflation (the SISO case of Emami-Naeini and Van Dooren's staircase): a Householder
/// reflection puts `c` on the last state; while the input does not reach that state
/// directly (relative degree above one), the zeros are those of the subsystem
/// `(A11, b1, a21)`; at relative degree one they are `eig(A11 - b1 a21 / b2)`.
/// Only orthogonal transformations: no powers of `A`, no squared conditioning.
fn staircase_zeros(
    mut a: DMatrix<f64>,
    mut b: DVector<f64>,
    mut c: DVector<f64>,
    r: usize,
) -> Result<Vec<Complex64>> {
    for step in 0..r {
        let n = a.nrows();
        if n <= 1 {
            return Ok(Vec::new());
        }
        // Householder H with H c = gamma e_n.
        let cn = c[n - 1];
        let gamma = -cn.signum() * c.norm();
        let mut v = c.clone();
        v[n - 1] -= gamma;
        let vv = v.dot(&v);
        if vv > 0.0 {
            let h = DMatrix::<f64>::identity(n, n) - (&v * v.transpose()) * (2.0 / vv);
            a = &h * a * &h;
            b = &h * b;
        }
        let m = n - 1;
        let a11 = a.view((0, 0), (m, m)).into_owned();
        let a21 = DVector::from_iterator(m, a.view((m, 0), (1, m)).iter().copied());
        let b1 = DVector::from_iterator(m, b.iter().take(m).copied());
        let b2 = b[m];
        if step + 1 == r {
            if b2 == 0.0 {
                return Err(PlantError::Numerical(
                    "zero computation: relative degree mismatch".into(),
                ));
            }
            let zd = a11 - (&b1 * a21.transpose()) / b2;
            return linalg::eigenvalues(&zd);
        }
        a = a11;
        b = b1;
        c = a21;
    }
    Ok(Vec::new())
}
