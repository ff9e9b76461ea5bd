//! The largest `|eigenvalue|` of a small real matrix, for the optimiser's stability test
//! at every new best point (a closed loop of order ~10-20, a thousand times a design).
//!
//! The matrix is balanced ([`plant::linalg::balance`], exact powers of two), reduced to
//! upper Hessenberg form by stabilised elementary similarity transformations (Gaussian
//! elimination with partial pivoting), and its eigenvalues found by the Francis
//! double-shift QR iteration on the Hessenberg matrix without accumulating the
//! transformations (Wilkinson & Reinsch, *Handbook for Automatic Computation* vol. II,
//! procedures `elmhes` and `hqr`; Golub & Van Loan, *Matrix Computations*, 4th ed.,
//! Algorithm 7.5.2), with exceptional shifts at iterations 10 and 20. The Schur vectors
//! the general routine ([`plant::linalg::eigenvalues`]) also forms are not needed for a
//! spectral radius: that saves about three quarters of its work. When the iteration does
//! not settle (30 iterations on one eigenvalue), the general routine decides.
//!
//! The final verification of a design keeps the general routine (`evaluate::figures`).

use nalgebra::DMatrix;

use crate::error::Result;

/// Row-major square work matrix.
struct Work {
    n: usize,
    a: Vec<f64>,
}

impl Work {
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i * self.n + j]
    }
    #[inline]
    fn set(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] = v;
    }
    #[inline]
    fn sub(&mut self, i: usize, j: usize, v: f64) {
        self.a[i * self.n + j] -= v;
    }
}

/// Reduce `w` to upper Hessenberg form (stabilised elementary similarities), the part
/// below the subdiagonal set to zero.
fn hessenberg(w: &mut Work) {
    let n = w.n;
    for m in 1..n.saturating_sub(1) {
        let mut x = 0.0f64;
        let mut piv = m;
        for j in m..n {
            if w.at(j, m - 1).abs() > x.abs() {
                x = w.at(j, m - 1);
                piv = j;
            }
        }
        if piv != m {
            for j in (m - 1)..n {
                w.a.swap(piv * n + j, m * n + j);
            }
            for j in 0..n {
                w.a.swap(j * n + piv, j * n + m);
            }
        }
        if x != 0.0 {
            for i in (m + 1)..n {
                let mut y = w.at(i, m - 1);
                if y != 0.0 {
                    y /= x;
                    w.set(i, m - 1, 0.0);
                    for j in m..n {
                        let v = y * w.at(m, j);
                        w.sub(i, j, v);
                    }
                    for j in 0..n {
                        let v = y * w.at(j, i);
                        w.a[j * n + m] += v;
                    }
                }
            }
        }
    }
}

/// The eigenvalues `(re, im)` of the upper Hessenberg `w` (destroyed); `None` when an
/// eigenvalue takes more than 30 iterations.
fn hqr(w: &mut Work, out: &mut Vec<(f64, f64)>) -> Option<()> {
    let n = w.n;
    out.clear();
    let mut anorm = 0.0;
    for i in 0..n {
        for j in i.saturating_sub(1)..n {
            anorm += w.at(i, j).abs();
        }
    }
    // `nn` and `l` are 1-based here, as in the published procedure; `a(i, j)` maps them.
    let a = |w: &Work, i: usize, j: usize| w.at(i - 1, j - 1);
    let mut nn = n;
    let mut t = 0.0;
    while nn >= 1 {
        let mut its = 0;
        loop {
            let mut l = 1;
            for ll in (2..=nn).rev() {
                let mut s = a(w, ll - 1, ll - 1).abs() + a(w, ll, ll).abs();
                if s == 0.0 {
                    s = anorm;
                }
                if a(w, ll, ll - 1).abs() + s == s {
                    w.set(ll - 1, ll - 2, 0.0);
                    l = ll;
                    break;
                }
            }
            let mut x = a(w, nn, nn);
            if l == nn {
                out.push((x + t, 0.0));
                nn -= 1;
                break;
            }
            let mut y = a(w, nn - 1, nn - 1);
            let mut ww = a(w, nn, nn - 1) * a(w, nn - 1, nn);
            if l == nn - 1 {
                let p = 0.5 * (y - x);
                let q = p * p + ww;
                let z = q.abs().sqrt();
                x += t;
                if q >= 0.0 {
                    let z = p + z.copysign(p);
                    let r2 = if z != 0.0 { x - ww / z } else { x + z };
                    out.push((x + z, 0.0));
                    out.push((r2, 0.0));
                } else {
                    out.push((x + p, z));
                    out.push((x + p, -z));
                }
                nn -= 2;
                break;
            }
            if its == 30 {
                return None;
            }
            if its == 10 || its == 20 {
                t += x;
                for i in 1..=nn {
                    w.sub(i - 1, i - 1, x);
                }
                let s = a(w, nn, nn - 1).abs() + a(w, nn - 1, nn - 2).abs();
                x = 0.75 * s;
                y = x;
                ww = -0.4375 * s * s;
            }
            its += 1;
            let (mut p, mut q, mut r);
            let mut m = nn - 2;
            loop {
                let z = a(w, m, m);
                let rr = x - z;
                let ss = y - z;
                p = (rr * ss - ww) / a(w, m + 1, m) + a(w, m, m + 1);
                q = a(w, m + 1, m + 1) - z - rr - ss;
                r = a(w, m + 2, m + 1);
                let s = p.abs() + q.abs() + r.abs();
                p /= s;
                q /= s;
                r /= s;
                if m == l {
                    break;
                }
                let u = a(w, m, m - 1).abs() * (q.abs() + r.abs());
                let v = p.abs() * (a(w, m - 1, m - 1).abs() + z.abs() + a(w, m + 1, m + 1).abs());
                if u + v == v {
                    break;
                }
                m -= 1;
            }
            for i in (m + 2)..=nn {
                w.set(i - 1, i - 3, 0.0);
                if i != m + 2 {
                    w.set(i - 1, i - 4, 0.0);
                }
            }
            for k in m..nn {
                if k != m {
                    p = a(w, k, k - 1);
                    q = a(w, k + 1, k - 1);
                    r = if k != nn - 1 { a(w, k + 2, k - 1) } else { 0.0 };
                    x = p.abs() + q.abs() + r.abs();
                    if x != 0.0 {
                        p /= x;
                        q /= x;
                        r /= x;
                    }
                }
                let s = (p * p + q * q + r * r).sqrt().copysign(p);
                if s != 0.0 {
                    if k == m {
                        if l != m {
                            let v = -a(w, k, k - 1);
                            w.set(k - 1, k - 2, v);
                        }
                    } else {
                        w.set(k - 1, k - 2, -s * x);
                    }
                    p += s;
                    x = p / s;
                    y = q / s;
                    let z = r / s;
                    q /= p;
                    r /= p;
                    for j in k..=nn {
                        let mut pp = a(w, k, j) + q * a(w, k + 1, j);
                        if k != nn - 1 {
                            pp += r * a(w, k + 2, j);
                            w.sub(k + 1, j - 1, pp * z);
                        }
                        w.sub(k, j - 1, pp * y);
                        w.sub(k - 1, j - 1, pp * x);
                    }
                    let mmin = nn.min(k + 3);
                    for i in l..=mmin {
                        let mut pp = x * a(w, i, k) + y * a(w, i, k + 1);
                        if k != nn - 1 {
                            pp += z * a(w, i, k + 2);
                            w.sub(i - 1, k + 1, pp * r);
                        }
                        w.sub(i - 1, k, pp * q);
                        w.sub(i - 1, k - 1, pp);
                    }
                }
            }
            // A Francis step leaves l < nn - 1: iterate again.
        }
    }
    Some(())
}

/// The eigenvalues of `a` as `(re, im)` pairs by the Hessenberg QR iteration; `None`
/// when it does not settle.
pub fn eigenvalues_hqr(a: &DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    let n = a.nrows();
    let (b, _) = plant::linalg::balance(a);
    let mut w = Work {
        n,
        a: vec![0.0; n * n],
    };
    for i in 0..n {
        for j in 0..n {
            w.set(i, j, b[(i, j)]);
        }
    }
    hessenberg(&mut w);
    let mut out = Vec::with_capacity(n);
    hqr(&mut w, &mut out)?;
    Some(out)
}

/// The characteristic polynomial `det(z I - H)` of the upper Hessenberg `w`, ascending
/// powers, monic (the recurrence of Hyman / La Budde on the leading principal
/// submatrices, Wilkinson, *The Algebraic Eigenvalue Problem*, 7.11).
fn hessenberg_charpoly(w: &Work) -> Vec<f64> {
    let n = w.n;
    // p[k]: the polynomial of the leading k x k submatrix, ascending, degree k.
    let mut p: Vec<Vec<f64>> = Vec::with_capacity(n + 1);
    p.push(vec![1.0]);
    for k in 0..n {
        // p_{k+1} = (z - h_kk) p_k - sum_{i<k} h_ik (prod_{j=i+1..k} h_{j,j-1}) p_i
        let mut next = vec![0.0; k + 2];
        for (j, c) in p[k].iter().enumerate() {
            next[j + 1] += c;
            next[j] -= w.at(k, k) * c;
        }
        let mut prod = 1.0;
        for i in (0..k).rev() {
            prod *= w.at(i + 1, i);
            let f = w.at(i, k) * prod;
            if f != 0.0 {
                for (j, c) in p[i].iter().enumerate() {
                    next[j] -= f * c;
                }
            }
        }
        p.push(next);
    }
    p.pop().unwrap_or_default()
}

/// Whether every root of the real polynomial `c` (ascending, leading coefficient
/// nonzero) lies inside `|z| < rho`: the Schur-Cohn (Jury) recursion on `c(rho w)`.
fn schur_cohn_inside(c: &[f64], rho: f64) -> bool {
    let m = c.len() - 1;
    let mut a: Vec<f64> = Vec::with_capacity(m + 1);
    let mut r = 1.0;
    for &v in c {
        a.push(v * r);
        r *= rho;
    }
    let mut b = a.clone();
    let mut deg = m;
    while deg > 0 {
        let lead = a[deg];
        if !(lead != 0.0 && lead.is_finite()) {
            return false;
        }
        let k = a[0] / lead;
        if k.abs() >= 1.0 {
            return false;
        }
        // (a(w) - k a*(w)) / w, a* the reversal: degree deg - 1, leading lead (1 - k^2).
        let scale = 1.0 / (lead * (1.0 - k * k));
        for j in 1..=deg {
            b[j - 1] = (a[j] - k * a[deg - j]) * scale;
        }
        std::mem::swap(&mut a, &mut b);
        deg -= 1;
    }
    true
}

/// Whether every eigenvalue of `a` (finite entries) has `|z| < rho`, decided cheaply when
/// the characteristic polynomial gives the same answer at `rho (1 - 1e-6)` and `rho (1 +
/// 1e-6)` (no root near the circle), else by the QR iteration.
pub fn inside(a: &DMatrix<f64>, rho: f64) -> Result<bool> {
    let n = a.nrows();
    if n == 0 {
        return Ok(true);
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(plant::PlantError::NonFinite("matrix".into()).into());
    }
    let (b, _) = plant::linalg::balance(a);
    let mut w = Work {
        n,
        a: vec![0.0; n * n],
    };
    for i in 0..n {
        for j in 0..n {
            w.set(i, j, b[(i, j)]);
        }
    }
    hessenberg(&mut w);
    let p = hessenberg_charpoly(&w);
    let lo = schur_cohn_inside(&p, rho * (1.0 - 1e-6));
    let hi = schur_cohn_inside(&p, rho * (1.0 + 1e-6));
    if lo == hi {
        return Ok(lo);
    }
    Ok(spectral_radius(a)? < rho)
}

/// The largest `|eigenvalue|` of `a` (finite entries): the Hessenberg QR iteration, or
/// [`plant::linalg::eigenvalues`] when that does not settle.
pub fn spectral_radius(a: &DMatrix<f64>) -> Result<f64> {
    if a.nrows() == 0 {
        return Ok(0.0);
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(plant::PlantError::NonFinite("matrix".into()).into());
    }
    if let Some(ev) = eigenvalues_hqr(a) {
        return Ok(ev.iter().map(|&(r, i)| r.hypot(i)).fold(0.0, f64::max));
    }
    Ok(plant::linalg::eigenvalues(a)?
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max))
}
