//! Dense linear algebra the model vocabulary needs: balancing, eigenvalues, the matrix
//! exponential (nalgebra's Pade scaling and squaring) and the matrix logarithm (inverse
//! scaling and squaring with Denman-Beavers square roots and the Gregory series).

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::{PlantError, Result};

/// Eigenvalues of a real square matrix (balanced first), via the real Schur form.
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    let n = a.nrows();
    if n == 0 {
        return Ok(Vec::new());
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(PlantError::NonFinite("matrix".into()));
    }
    let (b, _) = balance(a);
    let schur = nalgebra::linalg::Schur::try_new(b, f64::EPSILON, 10_000)
        .ok_or_else(|| PlantError::Numerical("Schur iteration did not converge".into()))?;
    let ev = schur.complex_eigenvalues();
    Ok(ev.iter().map(|z| Complex64::new(z.re, z.im)).collect())
}

/// Diagonal similarity balancing (Parlett and Reinsch, radix 2): returns `(D^-1 A D, d)`
/// with `d` the diagonal of `D`. Exact in floating point (powers of two).
pub fn balance(a: &DMatrix<f64>) -> (DMatrix<f64>, Vec<f64>) {
    let n = a.nrows();
    let mut m = a.clone();
    let mut d = vec![1.0; n];
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / 2.0;
            while c < g {
                f *= 2.0;
                c *= 4.0;
            }
            g = r * 2.0;
            while c > g {
                f /= 2.0;
                c /= 4.0;
            }
            if (c + r) / f < 0.95 * s {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (m, d)
}

/// Matrix exponential.
pub fn expm(a: &DMatrix<f64>) -> DMatrix<f64> {
    a.clone().exp()
}

fn norm1(a: &DMatrix<f64>) -> f64 {
    (0..a.ncols())
        .map(|j| a.column(j).iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Principal square root by the Denman-Beavers iteration.
fn sqrtm(a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let mut y = a.clone();
    let mut z = DMatrix::<f64>::identity(n, n);
    for _ in 0..100 {
        let yi = y
            .clone()
            .try_inverse()
            .ok_or_else(|| PlantError::Numerical("singular matrix in square root".into()))?;
        let zi = z
            .clone()
            .try_inverse()
            .ok_or_else(|| PlantError::Numerical("singular matrix in square root".into()))?;
        let y1 = (&y + zi) * 0.5;
        let z1 = (&z + yi) * 0.5;
        let delta = norm1(&(&y1 - &y));
        y = y1;
        z = z1;
        if delta <= 1e-15 * norm1(&y).max(1.0) {
            return Ok(y);
        }
    }
    Err(PlantError::Numerical(
        "matrix square root did not converge".into(),
    ))
}

/// Principal matrix logarithm of a real matrix with no eigenvalue on the closed negative
/// real axis.
pub fn logm(a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    for ev in eigenvalues(a)? {
        if ev.norm() == 0.0 || (ev.im.abs() <= 1e-14 * ev.norm() && ev.re < 0.0) {
            return Err(PlantError::NoContinuousEquivalent(format!(
                "eigenvalue {ev} on the closed negative real axis has no real logarithm"
            )));
        }
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let mut m = a.clone();
    let mut k = 0;
    while norm1(&(&m - &eye)) > 0.25 {
        m = sqrtm(&m)?;
        k += 1;
        if k > 60 {
            return Err(PlantError::Numerical(
                "matrix logarithm: too many square roots".into(),
            ));
        }
    }
    // Gregory series: log M = 2 sum_{j>=0} X^{2j+1} / (2j+1), X = (M - I)(M + I)^{-1}.
    let mp = (&m + &eye)
        .try_inverse()
        .ok_or_else(|| PlantError::Numerical("matrix logarithm: singular M + I".into()))?;
    let x = (&m - &eye) * mp;
    let x2 = &x * &x;
    let mut term = x.clone();
    let mut sum = x.clone();
    for j in 1..60 {
        term = &term * &x2;
        let add = &term / (2 * j + 1) as f64;
        let small = norm1(&add) <= 1e-18 * norm1(&sum).max(f64::MIN_POSITIVE);
        sum += add;
        if small {
            break;
        }
    }
    Ok(sum * (2.0 * f64::powi(2.0, k)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_rotation_generator() {
        let t = 0.7;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, t, -t, 0.0]);
        let e = expm(&a);
        assert!((e[(0, 0)] - t.cos()).abs() < 1e-14);
        assert!((e[(0, 1)] - t.sin()).abs() < 1e-14);
    }

    #[test]
    fn logm_inverts_expm() {
        let a = DMatrix::from_row_slice(3, 3, &[-0.5, 1.3, 0.0, -1.3, -0.5, 0.2, 0.0, 0.1, -2.0]);
        let l = logm(&expm(&a)).unwrap();
        assert!((l - a).norm() < 1e-12);
    }

    #[test]
    fn logm_of_jordan_block() {
        // [[1, 1], [0, 1]] = expm([[0, 1], [0, 0]]).
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, 1.0]);
        let l = logm(&m).unwrap();
        let want = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        assert!((l - want).norm() < 1e-12);
    }

    #[test]
    fn logm_refuses_negative_eigenvalue() {
        let m = DMatrix::from_row_slice(2, 2, &[-0.5, 0.0, 0.0, 0.9]);
        assert!(matches!(
            logm(&m),
            Err(PlantError::NoContinuousEquivalent(_))
        ));
    }

    #[test]
    fn balance_is_a_similarity() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 1e6, 0.0, 1e-6, 2.0, 1e5, 0.0, 1e-5, 3.0]);
        let (b, d) = balance(&a);
        let dm = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(d.clone()));
        let di = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(
            d.iter().map(|x| 1.0 / x).collect(),
        ));
        assert!((di * &a * dm - &b).norm() < 1e-9 * a.norm());
        assert!(b.norm() < a.norm());
    }
}
