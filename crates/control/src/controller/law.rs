//! The discrete law: one realisation with inputs `(r, y)` that the loop steps, and the
//! sections of `Cr` and `Cy`.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use plant::{Ss, Timebase};
use serde::{Deserialize, Serialize};

use super::sos::Sos;
use crate::error::Result;

/// `x_{k+1} = A x_k + b_r r_k + b_y y_k`, `u_k = c x_k + d_r r_k + d_y y_k` at `ts_s`:
/// so `Cr(z) = c (zI - A)^-1 b_r + d_r` and `Cy(z) = -(c (zI - A)^-1 b_y + d_y)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateSpace2 {
    /// Controller period (s).
    pub ts_s: f64,
    /// State matrix.
    pub a: DMatrix<f64>,
    /// Input vector of the reference.
    pub b_r: DVector<f64>,
    /// Input vector of the measurement.
    pub b_y: DVector<f64>,
    /// Output vector.
    pub c: DVector<f64>,
    /// Feedthrough of the reference.
    pub d_r: f64,
    /// Feedthrough of the measurement (`-Cy(inf)`).
    pub d_y: f64,
}

/// The state of the law and a scratch vector.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LawState {
    /// The state `x_k`.
    pub x: Vec<f64>,
    next: Vec<f64>,
}

/// A general controller at the loop period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DiscreteController {
    /// Controller period (s).
    pub ts_s: f64,
    /// The realisation the loop steps (each part's states once).
    pub ss: StateSpace2,
    /// `Cr(z)` as second-order sections.
    pub cr: Sos,
    /// `Cy(z)` as second-order sections.
    pub cy: Sos,
}

impl StateSpace2 {
    /// Order of the realisation.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// `Cr` as a SISO realisation (the same states).
    pub fn cr_ss(&self) -> Result<Ss> {
        Ok(Ss::new(
            self.a.clone(),
            self.b_r.clone(),
            self.c.clone(),
            self.d_r,
            Timebase::discrete(self.ts_s)?,
        )?)
    }

    /// `Cy` as a SISO realisation (the same states).
    pub fn cy_ss(&self) -> Result<Ss> {
        Ok(Ss::new(
            self.a.clone(),
            -&self.b_y,
            self.c.clone(),
            -self.d_y,
            Timebase::discrete(self.ts_s)?,
        )?)
    }

    /// `(Cr(z), Cy(z))` at a point of the z-plane.
    pub fn eval(&self, z: Complex64) -> (Complex64, Complex64) {
        let n = self.order();
        if n == 0 {
            return (
                Complex64::new(self.d_r, 0.0),
                Complex64::new(-self.d_y, 0.0),
            );
        }
        let m = DMatrix::<Complex64>::from_fn(n, n, |i, j| {
            let diag = if i == j { z } else { Complex64::new(0.0, 0.0) };
            diag - Complex64::new(self.a[(i, j)], 0.0)
        });
        let rhs = DMatrix::<Complex64>::from_fn(n, 2, |i, j| {
            Complex64::new(if j == 0 { self.b_r[i] } else { self.b_y[i] }, 0.0)
        });
        let Some(x) = m.lu().solve(&rhs) else {
            let inf = Complex64::new(f64::INFINITY, 0.0);
            return (inf, inf);
        };
        let dot =
            |j: usize| -> Complex64 { (0..n).map(|i| x[(i, j)] * self.c[i]).sum::<Complex64>() };
        (dot(0) + self.d_r, -(dot(1) + self.d_y))
    }

    /// The state at rest.
    pub fn rest(&self) -> LawState {
        LawState {
            x: vec![0.0; self.order()],
            next: vec![0.0; self.order()],
        }
    }

    /// One sample: the command `u_k` from `r_k` and `y_k`; the state advances.
    #[inline]
    pub fn step(&self, st: &mut LawState, r: f64, y: f64) -> f64 {
        let n = self.order();
        let mut u = self.d_r * r + self.d_y * y;
        for i in 0..n {
            u += self.c[i] * st.x[i];
        }
        for i in 0..n {
            let mut v = self.b_r[i] * r + self.b_y[i] * y;
            for j in 0..n {
                v += self.a[(i, j)] * st.x[j];
            }
            st.next[i] = v;
        }
        std::mem::swap(&mut st.x, &mut st.next);
        u
    }
}

impl DiscreteController {
    /// The law of the realisation `ss`, with its sections.
    pub fn new(ss: StateSpace2) -> Result<DiscreteController> {
        let cr = Sos::from_ss(&ss.cr_ss()?)?;
        let cy = Sos::from_ss(&ss.cy_ss()?)?;
        Ok(DiscreteController {
            ts_s: ss.ts_s,
            ss,
            cr,
            cy,
        })
    }

    /// `u = Cr r - Cy y` from rest on whole signals, by the sections (a check of the
    /// realisation, and what another tool would run).
    pub fn filter_sections(&self, r: &[f64], y: &[f64]) -> Vec<f64> {
        let a = self.cr.filter(r);
        let b = self.cy.filter(y);
        a.iter().zip(&b).map(|(p, q)| p - q).collect()
    }
}
