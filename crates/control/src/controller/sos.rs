//! Second-order sections: `H(z) = gain prod_i (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 +
//! a2 z^-2)`, each numerator scaled so that its leading nonzero coefficient is 1.
//!
//! From a realisation: poles (eigenvalues) and zeros (transmission zeros), pairs of a pole
//! and a zero closer than `1e-7 (1 + |p|)` cancelled (states a path does not see), then
//! paired as scipy's `zpk2sos` does: the poles nearest the unit circle first, each with
//! the zeros nearest to it; the sections in the order of increasing pole radius (the
//! sharpest last).

use num_complex::Complex64;
use plant::{Ss, Timebase, Zpk};
use serde::{Deserialize, Serialize};

use crate::discrete::ZPoly;
use crate::error::{ControlError, Result};
use crate::sampled::margins::zpoly_ss;

/// One section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// Numerator `b0, b1, b2` (coefficients of `z^0, z^-1, z^-2`).
    pub b: [f64; 3],
    /// Denominator `1, a1, a2`.
    pub a: [f64; 3],
}

/// A cascade of sections with a gain, at a period.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sos {
    /// Period (s).
    pub ts_s: f64,
    /// Overall gain.
    pub gain: f64,
    /// The sections, applied in order.
    pub sections: Vec<Section>,
}

/// Pole-zero pairs closer than this (scaled by `1 + |p|`) cancel.
const CANCEL: f64 = 1e-7;

fn cancel(zeros: &mut Vec<Complex64>, poles: &mut Vec<Complex64>) {
    let mut i = 0;
    while i < poles.len() {
        let p = poles[i];
        let best = zeros
            .iter()
            .enumerate()
            .map(|(j, z)| (j, (z - p).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1));
        match best {
            Some((j, d)) if d <= CANCEL * (1.0 + p.norm()) => {
                zeros.remove(j);
                poles.remove(i);
            }
            _ => i += 1,
        }
    }
}

/// Monic polynomial in `z^-1` of up to two roots, delayed by `shift` samples:
/// `q^shift (1 - r1 q)(1 - r2 q)`.
fn poly2(roots: &[Complex64], shift: usize) -> [f64; 3] {
    let p = match roots {
        [] => [1.0, 0.0, 0.0],
        [r] => [1.0, -r.re, 0.0],
        [r1, r2] => [1.0, -(r1 + r2).re, (r1 * r2).re],
        _ => unreachable!("sections hold at most two roots"),
    };
    let mut out = [0.0; 3];
    out[shift..].copy_from_slice(&p[..3 - shift]);
    out
}

/// A section being filled: its poles and the zeros given to it.
struct Group {
    poles: Vec<Complex64>,
    zeros: Vec<Complex64>,
}

impl Group {
    fn free(&self) -> usize {
        self.poles.len() - self.zeros.len()
    }
    fn dist(&self, z: Complex64) -> f64 {
        self.poles
            .iter()
            .map(|p| (p - z).norm())
            .fold(f64::INFINITY, f64::min)
    }
}

/// The poles nearest the unit circle first, each with its conjugate or the nearest
/// other real pole.
fn pole_groups(mut pool: Vec<Complex64>) -> Vec<Group> {
    let mut out = Vec::new();
    let off = |p: &Complex64| (1.0 - p.norm()).abs();
    while !pool.is_empty() {
        let i = (0..pool.len())
            .min_by(|&a, &b| off(&pool[a]).total_cmp(&off(&pool[b])))
            .expect("nonempty");
        let p = pool.remove(i);
        let partner = if p.im != 0.0 {
            (0..pool.len()).min_by(|&a, &b| {
                (pool[a] - p.conj())
                    .norm()
                    .total_cmp(&(pool[b] - p.conj()).norm())
            })
        } else {
            (0..pool.len())
                .filter(|&j| pool[j].im == 0.0)
                .min_by(|&a, &b| (pool[a] - p).norm().total_cmp(&(pool[b] - p).norm()))
        };
        let mut poles = vec![p];
        if let Some(j) = partner {
            poles.push(pool.remove(j));
        }
        out.push(Group {
            poles,
            zeros: vec![],
        });
    }
    out
}

/// Give each zero to a section: conjugate pairs (nearest the unit circle first) to the
/// two-pole section with the nearest pole and both slots free, then real zeros to the
/// nearest section with a free slot.
fn assign_zeros(groups: &mut [Group], zeros: &[Complex64]) -> Result<()> {
    let off = |p: &Complex64| (1.0 - p.norm()).abs();
    let mut pairs: Vec<Complex64> = zeros.iter().copied().filter(|z| z.im > 0.0).collect();
    pairs.sort_by(|a, b| off(a).total_cmp(&off(b)));
    let reals: Vec<Complex64> = zeros.iter().copied().filter(|z| z.im == 0.0).collect();
    for z in pairs {
        let g = groups
            .iter_mut()
            .filter(|g| g.free() == 2)
            .min_by(|a, b| a.dist(z).total_cmp(&b.dist(z)))
            .ok_or_else(|| ControlError::BadModel("a complex zero pair found no section".into()))?;
        g.zeros.extend([z, z.conj()]);
    }
    for z in reals {
        let g = groups
            .iter_mut()
            .filter(|g| g.free() >= 1)
            .min_by(|a, b| a.dist(z).total_cmp(&b.dist(z)))
            .ok_or_else(|| ControlError::BadModel("a real zero found no section".into()))?;
        g.zeros.push(z);
    }
    Ok(())
}

impl Sos {
    /// The sections of the discrete SISO realisation `g`.
    pub fn from_ss(g: &Ss) -> Result<Sos> {
        let ts_s = g.timebase.ts_s().ok_or_else(|| {
            ControlError::BadModel("second-order sections need a discrete system".into())
        })?;
        let mut z = g.to_zpk()?;
        if g.d != 0.0 && g.order() > 0 {
            // The zeros as the eigenvalues of A - b c / d, as they come: a double zero
            // (a second-order filter's at z = -1) splits symmetrically there, so that its
            // section's coefficients keep their digits; Newton-polishing each half apart
            // (as Ss::to_zpk does for accuracy of single zeros) breaks that.
            let m = &g.a - (&g.b * g.c.transpose()) / g.d;
            z.zeros = plant::poly::conjugate_clean(plant::linalg::eigenvalues(&m)?);
        }
        Sos::from_zpk(&z, ts_s)
    }

    /// The sections of `z` (discrete, proper), pole-zero pairs that cancel removed:
    /// `k prod(z - zi) / prod(z - pi)`, each section `q^(np - nz) prod(1 - zi q) /
    /// prod(1 - pi q)` with `q = z^-1` (so the gain is `k`).
    pub fn from_zpk(z: &Zpk, ts_s: f64) -> Result<Sos> {
        let (mut zeros, mut poles) = (z.zeros.clone(), z.poles.clone());
        cancel(&mut zeros, &mut poles);
        if zeros.len() > poles.len() {
            return Err(ControlError::BadModel(format!(
                "an improper law ({} zeros, {} poles) has no causal sections",
                zeros.len(),
                poles.len()
            )));
        }
        let mut groups = pole_groups(poles);
        assign_zeros(&mut groups, &zeros)?;
        // Sharpest last.
        groups.reverse();
        let sections = groups
            .iter()
            .map(|g| Section {
                b: poly2(&g.zeros, g.free()),
                a: poly2(&g.poles, 0),
            })
            .collect();
        Ok(Sos {
            ts_s,
            gain: z.gain,
            sections,
        })
    }

    /// Check the coefficients (finite; `a0 = 1`).
    pub fn validate(&self) -> Result<()> {
        if !(self.ts_s > 0.0 && self.ts_s.is_finite()) {
            return Err(ControlError::InvalidParameter {
                name: "ts_s",
                reason: format!("{} s must be positive", self.ts_s),
            });
        }
        if !self.gain.is_finite() {
            return Err(ControlError::InvalidParameter {
                name: "gain",
                reason: format!("{} is not finite", self.gain),
            });
        }
        for (i, s) in self.sections.iter().enumerate() {
            if s.a[0] != 1.0 || s.a.iter().chain(&s.b).any(|x| !x.is_finite()) {
                return Err(ControlError::InvalidParameter {
                    name: "sections",
                    reason: format!(
                        "section {}: coefficients must be finite with a0 = 1, got b = {:?}, a = {:?}",
                        i + 1,
                        s.b,
                        s.a
                    ),
                });
            }
        }
        Ok(())
    }

    /// `H(z)` at a point of the z-plane.
    pub fn eval(&self, z: Complex64) -> Complex64 {
        let q = 1.0 / z;
        self.sections
            .iter()
            .fold(Complex64::new(self.gain, 0.0), |acc, s| {
                acc * (s.b[0] + q * (s.b[1] + q * s.b[2])) / (s.a[0] + q * (s.a[1] + q * s.a[2]))
            })
    }

    /// The poles of every section (`|z| >= 1`: unstable by construction).
    pub fn poles(&self) -> Vec<Complex64> {
        let mut out = Vec::new();
        for s in &self.sections {
            let (a1, a2) = (s.a[1], s.a[2]);
            if a2 == 0.0 {
                if a1 != 0.0 {
                    out.push(Complex64::new(-a1, 0.0));
                }
                continue;
            }
            let disc = Complex64::new(a1 * a1 - 4.0 * a2, 0.0).sqrt();
            out.push((-a1 + disc) / 2.0);
            out.push((-a1 - disc) / 2.0);
        }
        out
    }

    /// Sections with a pole on or outside the unit circle (1-based), e.g. an
    /// integrator's `z = 1`.
    pub fn unstable_sections(&self) -> Vec<(usize, f64)> {
        let mut out = Vec::new();
        for (i, s) in self.sections.iter().enumerate() {
            let one = Sos {
                sections: vec![*s],
                ..self.clone()
            };
            let m = one.poles().iter().map(|p| p.norm()).fold(0.0, f64::max);
            if m >= 1.0 - 1e-12 {
                out.push((i + 1, m));
            }
        }
        out
    }

    /// Run the cascade on `x` from rest (direct form II transposed, as scipy's
    /// `sosfilt`; the gain on the input).
    pub fn filter(&self, x: &[f64]) -> Vec<f64> {
        let mut z = vec![[0.0f64; 2]; self.sections.len()];
        x.iter()
            .map(|&v| {
                let mut w = self.gain * v;
                for (s, zi) in self.sections.iter().zip(z.iter_mut()) {
                    let y = s.b[0] * w + zi[0];
                    zi[0] = s.b[1] * w - s.a[1] * y + zi[1];
                    zi[1] = s.b[2] * w - s.a[2] * y;
                    w = y;
                }
                w
            })
            .collect()
    }

    /// A realisation of the cascade.
    pub fn to_ss(&self) -> Result<Ss> {
        let tb = Timebase::discrete(self.ts_s)?;
        let mut g = Ss::gain(self.gain, tb);
        for s in &self.sections {
            // Trailing zeros are no states (a one-pole section: a2 = 0).
            let trim = |v: &[f64]| {
                let n = v.iter().rposition(|x| *x != 0.0).map_or(1, |i| i + 1);
                v[..n].to_vec()
            };
            let zp = ZPoly {
                num: trim(&s.b),
                den: trim(&s.a),
            };
            g = plant::interconnect::series(&g, &zpoly_ss(&zp, self.ts_s)?)?;
        }
        Ok(g)
    }
}
