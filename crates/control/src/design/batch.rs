//! The law at every point of a grid at once, the parts' polynomials in a structure of
//! arrays (loops the compiler vectorises), bit for bit [`FastLaw::eval`] at each point:
//! the same operations in the same order (a test checks it).

use num_complex::Complex64;

use super::evaluate::{FastLaw, PartTf};

/// The points `z` with `z^2`, as arrays.
pub struct Points {
    z: Vec<Complex64>,
    zr: Vec<f64>,
    zi: Vec<f64>,
    z2r: Vec<f64>,
    z2i: Vec<f64>,
    /// One chain's numerator and denominator (re, im) per point, three chains.
    acc: [[Vec<f64>; 4]; 3],
}

impl Points {
    /// The points `z`.
    pub fn new(z: &[Complex64]) -> Points {
        let z2: Vec<Complex64> = z.iter().map(|z| z * z).collect();
        let n = z.len();
        let zero = || [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]];
        Points {
            z: z.to_vec(),
            zr: z.iter().map(|z| z.re).collect(),
            zi: z.iter().map(|z| z.im).collect(),
            z2r: z2.iter().map(|z| z.re).collect(),
            z2i: z2.iter().map(|z| z.im).collect(),
            acc: [zero(), zero(), zero()],
        }
    }

    /// `(Cr, Cy)` of `law` at every point, into `out`.
    pub fn eval(&mut self, law: &FastLaw, out: &mut [(Complex64, Complex64)]) {
        let mut acc = std::mem::take(&mut self.acc);
        let [a_t, a_f, a_k] = &mut acc;
        let has_t = self.chain(&law.tracking, a_t);
        let has_f = self.chain(&law.reference, a_f);
        let has_k = law.inner.as_ref().map(|(k, ..)| self.chain(k, a_k));
        let at = |a: &[Vec<f64>; 4], i: usize| {
            Complex64::new(a[0][i], a[1][i]) / Complex64::new(a[2][i], a[3][i])
        };
        let one = Complex64::new(1.0, 0.0);
        for (i, o) in out.iter_mut().enumerate() {
            let t = if has_t { at(a_t, i) } else { one };
            let f = has_f.then(|| at(a_f, i));
            let k = has_k.map(|nonempty| if nonempty { at(a_k, i) } else { one });
            *o = law.combine(t, f, k);
        }
        self.acc = acc;
    }

    /// The product of `v`'s parts at every point into `a` (numerator re, im, denominator
    /// re, im); `false` for an empty chain (its value is 1).
    fn chain(&self, v: &[PartTf], a: &mut [Vec<f64>; 4]) -> bool {
        let Some(first) = v.first() else {
            return false;
        };
        let [nr, ni, dr, di] = a;
        match first {
            PartTf::Poly(n, d) => {
                for i in 0..self.z.len() {
                    nr[i] = n[0] * self.z2r[i] + n[1] * self.zr[i] + n[2];
                    ni[i] = n[0] * self.z2i[i] + n[1] * self.zi[i];
                    dr[i] = d[0] * self.z2r[i] + d[1] * self.zr[i] + d[2];
                    di[i] = d[0] * self.z2i[i] + d[1] * self.zi[i];
                }
            }
            PartTf::Ss(s) => {
                for (i, z) in self.z.iter().enumerate() {
                    let h = s.eval(*z);
                    (nr[i], ni[i], dr[i], di[i]) = (h.re, h.im, 1.0, 0.0);
                }
            }
        }
        for p in &v[1..] {
            match p {
                PartTf::Poly(n, d) => {
                    for i in 0..self.z.len() {
                        let (qr, qi) = (
                            n[0] * self.z2r[i] + n[1] * self.zr[i] + n[2],
                            n[0] * self.z2i[i] + n[1] * self.zi[i],
                        );
                        // As num_complex's `*=`: re = a c - b d, im = b c + a d.
                        let a0 = nr[i];
                        nr[i] = a0 * qr - ni[i] * qi;
                        ni[i] = ni[i] * qr + a0 * qi;
                        let (qr, qi) = (
                            d[0] * self.z2r[i] + d[1] * self.zr[i] + d[2],
                            d[0] * self.z2i[i] + d[1] * self.zi[i],
                        );
                        let a0 = dr[i];
                        dr[i] = a0 * qr - di[i] * qi;
                        di[i] = di[i] * qr + a0 * qi;
                    }
                }
                PartTf::Ss(s) => {
                    for (i, z) in self.z.iter().enumerate() {
                        let h = s.eval(*z);
                        let a0 = nr[i];
                        nr[i] = a0 * h.re - ni[i] * h.im;
                        ni[i] = ni[i] * h.re + a0 * h.im;
                    }
                }
            }
        }
        true
    }
}
