//! Parallel (real modal) realisation by partial fractions: the cheapest form to
//! simulate.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::Ss;
use crate::error::{PlantError, Result};
use crate::zpk::Zpk;

impl Ss {
    /// Block-diagonal (parallel, real modal) realisation by partial fractions: one 1x1
    /// block per real pole, one `[[sigma, omega], [-omega, sigma]]` block per complex pair.
    /// The cheapest form to simulate (about 3n multiplications per step instead of n^2).
    ///
    /// Needs a proper model with distinct poles (relative separation above 1e-6);
    /// otherwise an error, and [`Ss::from_zpk`] is the form to use.
    pub fn parallel_form(z: &Zpk) -> Result<Ss> {
        if !z.is_proper() {
            return Err(PlantError::Improper {
                operation: "a parallel realisation",
                zeros: z.zeros.len(),
                poles: z.poles.len(),
            });
        }
        let n = z.poles.len();
        for i in 0..n {
            for j in 0..i {
                let (a, b) = (z.poles[i], z.poles[j]);
                if (a - b).norm() <= 1e-6 * a.norm().max(b.norm()).max(f64::MIN_POSITIVE) {
                    return Err(PlantError::Numerical(
                        "repeated poles: no parallel form".into(),
                    ));
                }
            }
        }
        let d = if z.zeros.len() == n { z.gain } else { 0.0 };
        let mut a = DMatrix::<f64>::zeros(n, n);
        let mut b = DVector::<f64>::zeros(n);
        let mut c = DVector::<f64>::zeros(n);
        let mut k = 0;
        for (i, p) in z.poles.iter().enumerate() {
            if p.im < 0.0 {
                continue;
            }
            // Residue of G - d at p: k prod(p - z) / prod_{j != i}(p - p_j), minus nothing
            // for d (a constant has no residue).
            let mut r = Complex64::new(z.gain, 0.0);
            for zz in &z.zeros {
                r *= p - zz;
            }
            for (j, q) in z.poles.iter().enumerate() {
                if j != i {
                    r /= p - q;
                }
            }
            if p.im == 0.0 {
                a[(k, k)] = p.re;
                b[k] = 1.0;
                c[k] = r.re;
                k += 1;
            } else {
                // r/(s - p) + conj: (2 Re r) s - 2 Re(r conj p) over (s - sigma)^2 + omega^2.
                let (sigma, omega) = (p.re, p.im);
                let r1 = 2.0 * r.re;
                let r0 = -2.0 * (r * p.conj()).re;
                a[(k, k)] = sigma;
                a[(k, k + 1)] = omega;
                a[(k + 1, k)] = -omega;
                a[(k + 1, k + 1)] = sigma;
                b[k + 1] = 1.0;
                c[k] = (r0 + r1 * sigma) / omega;
                c[k + 1] = r1;
                k += 2;
            }
        }
        if k != n {
            return Err(PlantError::NotConjugate("poles"));
        }
        Ok(Ss {
            a,
            b,
            c,
            d,
            timebase: z.timebase,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timebase::Timebase;

    #[test]
    fn parallel_form_of_the_thesis_loop_matches() {
        let amp = crate::Tf::new(
            vec![1.374e9],
            vec![1.0, 51900.0, 1.374e9],
            Timebase::Continuous,
        )
        .unwrap();
        let g = crate::Tf::new(
            vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
            vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
            Timebase::Continuous,
        )
        .unwrap();
        let l = amp.to_zpk().unwrap().series(&g.to_zpk().unwrap()).unwrap();
        let p = Ss::parallel_form(&l).unwrap();
        for w in [1.0, 1e3, 1.53e4, 2.42e4, 5.2e4, 3e5] {
            let s = Complex64::new(0.0, w);
            let (x, y) = (p.eval(s), l.eval(s));
            assert!((x - y).norm() < 1e-10 * y.norm(), "{w}: {x} vs {y}");
        }
        let bi = Zpk::new(
            vec![Complex64::new(-3.0, 0.0)],
            vec![Complex64::new(-1.0, 0.0)],
            2.0,
            Timebase::Continuous,
        )
        .unwrap();
        let pb = Ss::parallel_form(&bi).unwrap();
        let s = Complex64::new(0.0, 0.7);
        assert!((pb.eval(s) - bi.eval(s)).norm() < 1e-14);
        let rep = Zpk::new(
            vec![],
            vec![Complex64::new(-1.0, 0.0); 2],
            1.0,
            Timebase::Continuous,
        )
        .unwrap();
        assert!(Ss::parallel_form(&rep).is_err());
    }
}
