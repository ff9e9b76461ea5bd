//! Rational functions of the delay operator `q^-1`: the filter itself lives in
//! [`plant::signal`] (one IIR filter for every crate) and is re-exported here; the
//! polynomial helpers of the estimators stay.
//!
//! A polynomial `P(q) = p0 + p1 q^-1 + ... + pn q^-n` is the slice `[p0, p1, .., pn]`.

pub use plant::signal::{filter, filter_into, filter2};

/// Product of two polynomials in `q^-1`.
pub fn conv(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

/// Roots (in z) of a polynomial in `q^-1` whose first coefficient is nonzero: the
/// coefficient slice read in descending powers of `z`.
pub fn roots_q(p: &[f64]) -> plant::Result<Vec<num_complex::Complex64>> {
    plant::poly::roots(p)
}

/// Largest root magnitude of a monic polynomial in `q^-1` (0 for a constant).
pub fn spectral_radius(p: &[f64]) -> f64 {
    if p.len() <= 1 {
        return 0.0;
    }
    match roots_q(p) {
        Ok(r) => r.iter().map(|z| z.norm()).fold(0.0, f64::max),
        Err(_) => f64::INFINITY,
    }
}

/// Reflect the roots of a monic polynomial in `q^-1` that lie outside the unit circle
/// (`z -> 1 / conj(z)`), keeping it monic. Used for noise-model numerators, whose
/// spectrum this leaves unchanged up to a constant.
pub fn reflect_unstable(p: &[f64]) -> Vec<f64> {
    if p.len() <= 1 {
        return p.to_vec();
    }
    let Ok(r) = roots_q(p) else {
        return p.to_vec();
    };
    if r.iter().all(|z| z.norm() < 1.0) {
        return p.to_vec();
    }
    let moved: Vec<_> = r
        .iter()
        .map(|&z| {
            if z.norm() >= 1.0 {
                // Just inside the unit circle when the root is on it.
                let m = z.norm();
                let target = if m > 1.0 { 1.0 / m } else { 0.999 };
                z / m * target
            } else {
                z
            }
        })
        .collect();
    plant::poly::from_roots(&moved)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflection_keeps_stable_and_monic() {
        let p = [1.0, -2.5, 1.0]; // roots 2 and 0.5
        let q = reflect_unstable(&p);
        assert!((q[0] - 1.0).abs() < 1e-12);
        assert!(spectral_radius(&q) < 1.0);
        assert!((q[1] + 1.0).abs() < 1e-9 && (q[2] - 0.25).abs() < 1e-9);
    }
}
