//! Real polynomials in descending powers, `p[0] x^n + ... + p[n]`, and their roots.
//!
//! Roots come from the eigenvalues of a balanced companion matrix of the polynomial in
//! a scaled variable `x = w y`, where `w` is the geometric mean of the root magnitudes,
//! then one Newton step on the original polynomial. Scaling matters here: the thesis's
//! denominators run from 1 to 6.4e17 (and to 1e29 in the closed loop), for which the
//! unscaled companion matrix loses most of its digits.

use num_complex::Complex64;

use crate::error::{PlantError, Result};
use crate::linalg;

/// Remove leading (highest-power) exact zeros; an all-zero polynomial becomes `[0.0]`.
pub fn trim(p: &[f64]) -> Vec<f64> {
    match p.iter().position(|&c| c != 0.0) {
        Some(i) => p[i..].to_vec(),
        None => vec![0.0],
    }
}

/// Degree of a trimmed polynomial (0 for constants, including zero).
pub fn degree(p: &[f64]) -> usize {
    trim(p).len() - 1
}

/// Evaluate at a complex point by Horner's rule.
pub fn eval(p: &[f64], x: Complex64) -> Complex64 {
    p.iter()
        .fold(Complex64::new(0.0, 0.0), |acc, &c| acc * x + c)
}

/// Product of two polynomials.
pub fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return vec![0.0];
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Sum of two polynomials (aligned at the constant term).
pub fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
    let n = a.len().max(b.len());
    let mut out = vec![0.0; n];
    for (i, &x) in a.iter().rev().enumerate() {
        out[n - 1 - i] += x;
    }
    for (i, &x) in b.iter().rev().enumerate() {
        out[n - 1 - i] += x;
    }
    trim(&out)
}

/// Monic polynomial with the given roots (conjugate pairs give real coefficients;
/// imaginary residue is dropped).
pub fn from_roots(roots: &[Complex64]) -> Vec<f64> {
    let mut c = vec![Complex64::new(1.0, 0.0)];
    for &r in roots {
        let mut next = vec![Complex64::new(0.0, 0.0); c.len() + 1];
        for (i, &ci) in c.iter().enumerate() {
            next[i] += ci;
            next[i + 1] -= ci * r;
        }
        c = next;
    }
    c.iter().map(|z| z.re).collect()
}

/// All roots of `p` (leading zeros ignored). A constant has no roots.
pub fn roots(p: &[f64]) -> Result<Vec<Complex64>> {
    if p.iter().any(|c| !c.is_finite()) {
        return Err(PlantError::NonFinite("polynomial coefficients".into()));
    }
    let p = trim(p);
    if p.len() <= 1 {
        return Ok(Vec::new());
    }
    // Roots at the origin: trailing zeros.
    let nz = p.iter().rev().take_while(|&&c| c == 0.0).count();
    let core = &p[..p.len() - nz];
    let mut out = vec![Complex64::new(0.0, 0.0); nz];
    let n = core.len() - 1;
    if n == 0 {
        return Ok(out);
    }
    let monic: Vec<f64> = core.iter().map(|c| c / core[0]).collect();
    // Scale x = w y so that the constant term of the monic polynomial in y is +-1.
    let w = monic[n].abs().powf(1.0 / n as f64);
    let scaled: Vec<f64> = monic
        .iter()
        .enumerate()
        .map(|(k, c)| c / w.powi(k as i32))
        .collect();
    let mut comp = nalgebra::DMatrix::<f64>::zeros(n, n);
    for k in 0..n {
        comp[(0, k)] = -scaled[k + 1];
    }
    for k in 1..n {
        comp[(k, k - 1)] = 1.0;
    }
    let eig = linalg::eigenvalues(&comp)?;
    for y in eig {
        let mut x = y * w;
        // One Newton step on the monic polynomial, kept only if it reduces the residual.
        let f = eval(&monic, x);
        let df = eval(&derivative(&monic), x);
        if df.norm() > 0.0 {
            let x1 = x - f / df;
            if eval(&monic, x1).norm() < f.norm() {
                x = x1;
            }
        }
        out.push(x);
    }
    Ok(conjugate_clean(out))
}

/// Derivative of a polynomial.
pub fn derivative(p: &[f64]) -> Vec<f64> {
    let n = p.len();
    if n <= 1 {
        return vec![0.0];
    }
    p[..n - 1]
        .iter()
        .enumerate()
        .map(|(i, c)| c * (n - 1 - i) as f64)
        .collect()
}

/// Make the root set exactly conjugate-symmetric: roots whose imaginary part is
/// negligible become real, and each complex root is paired with its nearest conjugate.
pub fn conjugate_clean(mut r: Vec<Complex64>) -> Vec<Complex64> {
    for z in r.iter_mut() {
        if z.im.abs() <= 1e-12 * z.norm().max(f64::MIN_POSITIVE) {
            z.im = 0.0;
        }
    }
    let mut out = Vec::with_capacity(r.len());
    let mut used = vec![false; r.len()];
    for i in 0..r.len() {
        if used[i] {
            continue;
        }
        used[i] = true;
        if r[i].im == 0.0 {
            out.push(r[i]);
            continue;
        }
        let target = r[i].conj();
        let partner = (0..r.len())
            .filter(|&j| !used[j] && r[j].im != 0.0 && r[j].im.signum() != r[i].im.signum())
            .min_by(|&a, &b| {
                (r[a] - target)
                    .norm()
                    .partial_cmp(&(r[b] - target).norm())
                    .unwrap_or(std::cmp::Ordering::Equal)
            });
        match partner {
            Some(j) => {
                used[j] = true;
                let avg = Complex64::new(
                    (r[i].re + r[j].re) / 2.0,
                    (r[i].im.abs() + r[j].im.abs()) / 2.0,
                );
                out.push(avg);
                out.push(avg.conj());
            }
            None => out.push(r[i]),
        }
    }
    sort_roots(&mut out);
    out
}

/// Sort roots by magnitude, then by imaginary part (positive first).
pub fn sort_roots(r: &mut [Complex64]) {
    r.sort_by(|a, b| {
        a.norm()
            .partial_cmp(&b.norm())
            .unwrap_or(std::cmp::Ordering::Equal)
            .then(b.im.partial_cmp(&a.im).unwrap_or(std::cmp::Ordering::Equal))
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(re: f64, im: f64) -> Complex64 {
        Complex64::new(re, im)
    }

    #[test]
    fn roots_of_a_quadratic() {
        let r = roots(&[1.0, 3.0, 2.0]).unwrap();
        assert_eq!(r.len(), 2);
        assert!((r[0] - c(-1.0, 0.0)).norm() < 1e-14);
        assert!((r[1] - c(-2.0, 0.0)).norm() < 1e-14);
    }

    #[test]
    fn roots_at_origin_and_leading_zeros() {
        let r = roots(&[0.0, 0.0, 1.0, -1.0, 0.0]).unwrap();
        assert_eq!(r.len(), 2);
        assert!(r.iter().any(|z| z.norm() == 0.0));
        assert!(r.iter().any(|z| (z - c(1.0, 0.0)).norm() < 1e-14));
    }

    #[test]
    fn thesis_denominator_eq_3_15_roots() {
        // Thesis Eq 3.15 denominator; Table 4.2 gives -226 +- 15300i and -550 +- 52100i.
        let den = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17];
        let r = roots(&den).unwrap();
        let p1 = r.iter().find(|z| z.im > 0.0 && z.im < 3e4).unwrap();
        let p2 = r.iter().find(|z| z.im > 3e4).unwrap();
        // docs/golden.md, reproduced independently: -226.1 +- 15307i; -549.9 +- 52133i.
        assert!((p1 - c(-226.1, 15307.0)).norm() < 1.0, "{p1}");
        assert!((p2 - c(-549.9, 52133.0)).norm() < 1.0, "{p2}");
        // Residual relative to the size of the terms.
        for z in &r {
            let v = eval(&den, *z).norm();
            let scale: f64 = den
                .iter()
                .enumerate()
                .map(|(k, a)| a.abs() * z.norm().powi((4 - k) as i32))
                .sum();
            assert!(v / scale < 1e-12, "residual {v} / {scale}");
        }
    }

    #[test]
    fn from_roots_inverts_roots() {
        let p = [2.0, -3.0, 0.5, 7.0];
        let r = roots(&p).unwrap();
        let q = from_roots(&r);
        for (a, b) in q.iter().zip(p.iter().map(|x| x / 2.0)) {
            assert!((a - b).abs() < 1e-12, "{a} vs {b}");
        }
    }

    #[test]
    fn add_and_mul() {
        assert_eq!(mul(&[1.0, 1.0], &[1.0, -1.0]), vec![1.0, 0.0, -1.0]);
        assert_eq!(add(&[1.0, 0.0, -1.0], &[1.0]), vec![1.0, 0.0, 0.0]);
        assert_eq!(add(&[1.0, 2.0], &[-1.0, 0.0]), vec![2.0]);
    }

    #[test]
    fn nan_is_rejected() {
        assert!(roots(&[1.0, f64::NAN]).is_err());
    }
}
