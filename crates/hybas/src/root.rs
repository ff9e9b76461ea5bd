//! Bracketing root finder (Brent-Dekker: inverse quadratic interpolation, secant and
//! bisection), as in Brent, *Algorithms for Minimization without Derivatives* (1973),
//! ch. 4, the method behind scipy's `brentq`.

use serde::{Deserialize, Serialize};

/// How a root search ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SolveStatus {
    /// The bracket shrank below the tolerance, or the residual is exactly zero.
    Converged,
    /// The iteration limit was reached; the best iterate is returned.
    MaxIterations,
}

/// The outcome of [`brent`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Root {
    /// Best iterate.
    pub x: f64,
    /// `f(x)`.
    pub fx: f64,
    /// Function evaluations made.
    pub iterations: usize,
    /// Why the search ended.
    pub status: SolveStatus,
}

/// Find `x` in `[lo, hi]` with `f(x) = 0`, given `f(lo)` and `f(hi)` of opposite signs
/// (or one of them zero). Stops when the bracket is below `x_tol + 4 eps |x|`.
pub fn brent(
    f: impl Fn(f64) -> f64,
    lo: f64,
    hi: f64,
    flo: f64,
    fhi: f64,
    x_tol: f64,
    max_iterations: usize,
) -> Root {
    let (mut a, mut b, mut fa, mut fb) = (lo, hi, flo, fhi);
    if fa == 0.0 {
        return Root {
            x: a,
            fx: fa,
            iterations: 0,
            status: SolveStatus::Converged,
        };
    }
    let (mut c, mut fc) = (a, fa);
    let (mut d, mut e) = (b - a, b - a);
    for it in 0..max_iterations {
        if fb.signum() == fc.signum() {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * x_tol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return Root {
                x: b,
                fx: fb,
                iterations: it,
                status: SolveStatus::Converged,
            };
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            let s = fb / fa;
            let (mut p, mut q);
            if a == c {
                p = 2.0 * m * s;
                q = 1.0 - s;
            } else {
                let qq = fa / fc;
                let r = fb / fc;
                p = s * (2.0 * m * qq * (qq - r) - (b - a) * (r - 1.0));
                q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
            }
            if p > 0.0 {
                q = -q;
            } else {
                p = -p;
            }
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = m;
            }
        } else {
            d = m;
            e = m;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b);
    }
    Root {
        x: b,
        fx: fb,
        iterations: max_iterations,
        status: SolveStatus::MaxIterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_sqrt2_and_reports_max_iterations() {
        let f = |x: f64| x * x - 2.0;
        let r = brent(f, 0.0, 2.0, -2.0, 2.0, 1e-15, 100);
        assert_eq!(r.status, SolveStatus::Converged);
        assert!((r.x - 2f64.sqrt()).abs() < 1e-14);
        let r = brent(f, 0.0, 2.0, -2.0, 2.0, 1e-15, 2);
        assert_eq!(r.status, SolveStatus::MaxIterations);
        assert!(r.x.is_finite());
    }
}
