//! Exact integral squared error of a step through the Lyapunov equation.
//!
//! For the closed loop `x' = A x + B r`, `e = C x + D r` ([`crate::loops::ClosedLoopSs`]),
//! a unit step from rest, and a stable `A`: `x -> x_ss = -A^-1 B` and
//! `e -> e_ss = D - C A^-1 B`. With integral action `e_ss = 0`, and `z = x - x_ss`
//! obeys `z' = A z`, `z(0) = A^-1 B`, `e = C z`, so
//!
//! `ISE = int_0^inf e^2 dt = z0^T P z0`, with `A^T P + P A + C^T C = 0`.
//!
//! The equation is solved in balanced, time-scaled coordinates (`A / w`, `w` the largest
//! eigenvalue magnitude) by the Kronecker form, `(I (x) A^T + A^T (x) I) vec P = -vec Q`:
//! the loops here have fewer than 16 states.

use nalgebra::{DMatrix, DVector};

use crate::error::{ControlError, Result};
use crate::loops::ClosedLoopSs;

/// Solve `A^T P + P A + Q = 0` for symmetric `P` (A stable).
pub fn lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let n = a.nrows();
    let nn = n * n;
    let mut m = DMatrix::<f64>::zeros(nn, nn);
    for j in 0..n {
        for i in 0..n {
            let row = i + n * j;
            for k in 0..n {
                // (A^T P)[i, j] = sum_k A[k, i] P[k, j]
                m[(row, k + n * j)] += a[(k, i)];
                // (P A)[i, j] = sum_k P[i, k] A[k, j]
                m[(row, i + n * k)] += a[(k, j)];
            }
        }
    }
    let rhs = DVector::<f64>::from_iterator(nn, (0..nn).map(|idx| -q[(idx % n, idx / n)]));
    let x = m.lu().solve(&rhs).ok_or_else(|| {
        ControlError::BadModel("the Lyapunov equation is singular: A is not stable".into())
    })?;
    let p = DMatrix::<f64>::from_fn(n, n, |i, j| x[i + n * j]);
    Ok((&p + p.transpose()) * 0.5)
}

/// Exact ISE (in the output unit squared times seconds) of a step of `amplitude` through
/// the closed loop; `None` when the loop is unstable or keeps a steady-state error.
pub fn step_ise(cl: &ClosedLoopSs, amplitude: f64) -> Result<Option<f64>> {
    let n = cl.a.nrows();
    if n == 0 {
        return Ok(if cl.d_e == 0.0 { Some(0.0) } else { None });
    }
    if !cl.is_stable()? {
        return Ok(None);
    }
    let (ab, d) = plant::linalg::balance(&cl.a);
    let b = DVector::from_iterator(n, cl.b.iter().zip(&d).map(|(x, s)| x / s));
    let c = DVector::from_iterator(n, cl.c_e.iter().zip(&d).map(|(x, s)| x * s));
    let w = plant::linalg::eigenvalues(&ab)?
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let a_s = &ab / w;
    // z0 = A^-1 B = (A_s w)^-1 B.
    let z0 = a_s
        .clone()
        .lu()
        .solve(&b)
        .ok_or_else(|| ControlError::BadModel("singular closed-loop state matrix".into()))?
        / w;
    let e_ss = cl.d_e - c.dot(&z0);
    if e_ss.abs() > 1e-9 * (1.0 + cl.d_e.abs()) {
        return Ok(None);
    }
    let q = &c * c.transpose();
    let p = lyapunov(&a_s, &q)?;
    // In scaled time tau = w t the integral is (1 / w) z0^T P_s z0.
    let ise = z0.dot(&(&p * &z0)) / w * amplitude * amplitude;
    Ok(Some(ise.max(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loops::closed_loop_ss;
    use crate::pid::Pid;
    use plant::{Tf, Timebase};

    #[test]
    fn first_order_loop_exact() {
        // P = 1 / (s + 1), C = Ki / s: e'' + e' + Ki e = 0, e(0) = 1, e'(0) = -1 ...
        // ISE = int e^2 for the loop s^2 + s + Ki: E(s) = (s + 1) / (s^2 + s + Ki),
        // ISE = (b1^2 a0 + b0^2 a2) / (2 a0 a1 a2) with b1 = 1, b0 = 1, a2 = 1, a1 = 1,
        // a0 = Ki (Astrom's table): (Ki + 1) / (2 Ki).
        let p = Tf::new(vec![1.0], vec![1.0, 1.0], Timebase::Continuous)
            .unwrap()
            .to_ss()
            .unwrap();
        for ki in [0.5, 2.0, 10.0] {
            let cl = closed_loop_ss(&p, 1.0, &Pid::pi(0.0, ki)).unwrap();
            let j = step_ise(&cl, 1.0).unwrap().unwrap();
            assert!((j - (ki + 1.0) / (2.0 * ki)).abs() < 1e-12, "{ki}: {j}");
        }
    }

    #[test]
    fn unstable_or_offset_gives_none() {
        let p = Tf::new(vec![1.0], vec![1.0, 1.0], Timebase::Continuous)
            .unwrap()
            .to_ss()
            .unwrap();
        let cl = closed_loop_ss(&p, 1.0, &Pid::pi(1.0, 0.0)).unwrap();
        assert_eq!(step_ise(&cl, 1.0).unwrap(), None);
        let cl = closed_loop_ss(&p, -1.0, &Pid::pi(0.0, 5.0)).unwrap();
        assert_eq!(step_ise(&cl, 1.0).unwrap(), None);
    }
}
