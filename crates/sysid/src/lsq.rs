//! Least squares by Householder QR accumulated over row blocks.
//!
//! For a tall regression `Phi theta ~ y` with `N` rows and `p` columns (N = 2^19, p ~ 10
//! here), the matrix `[Phi y]` is never formed. Rows arrive in blocks `B_k`; the
//! accumulator keeps the `(p+1) x (p+1)` triangular factor `R` of all rows seen so far
//! and updates it with the QR factorisation of `[R; B_k]`, exploiting that `R` is
//! already triangular (each Householder vector is nonzero in one row of `R` and in the
//! block). The cost is `2 N (p+1)^2` flops, the memory `O(block * p)`, and the result
//! is that of a QR of the whole matrix: the conditioning is that of `Phi`, not of
//! `Phi^T Phi` as with normal equations.
//!
//! From `R = [[R11, r12], [0, r22]]`: `theta = R11^-1 r12`, residual norm `|r22|`,
//! and `(Phi^T Phi)^-1 = R11^-1 R11^-T` for parameter covariances.

/// Rows per block: small enough that a block of ~10 columns stays in L1/L2 cache.
pub const BLOCK_ROWS: usize = 256;

/// Accumulates the triangular factor of a tall matrix pushed in row blocks.
#[derive(Debug, Clone)]
pub struct QrAccumulator {
    ncols: usize,
    /// Column-major upper triangle, `r[j * ncols + i]` for row i, column j.
    r: Vec<f64>,
    rows: usize,
    /// Column-major block being filled: `block[j * BLOCK_ROWS + i]`.
    block: Vec<f64>,
    fill: usize,
}

impl QrAccumulator {
    /// An accumulator for matrices with `ncols` columns.
    pub fn new(ncols: usize) -> QrAccumulator {
        QrAccumulator {
            ncols,
            r: vec![0.0; ncols * ncols],
            rows: 0,
            block: vec![0.0; ncols * BLOCK_ROWS],
            fill: 0,
        }
    }

    /// Number of columns.
    pub fn ncols(&self) -> usize {
        self.ncols
    }

    /// Rows pushed so far.
    pub fn rows(&self) -> usize {
        self.rows + self.fill
    }

    /// Push one row (length `ncols`).
    #[inline]
    pub fn push_row(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.ncols);
        for (j, &v) in row.iter().enumerate() {
            self.block[j * BLOCK_ROWS + self.fill] = v;
        }
        self.fill += 1;
        if self.fill == BLOCK_ROWS {
            self.flush();
        }
    }

    /// Push rows given column by column: `cols[j]` holds column j of `m` new rows.
    /// The fast path for regressors built from shifted signals.
    pub fn push_columns(&mut self, cols: &[&[f64]]) {
        debug_assert_eq!(cols.len(), self.ncols);
        let m = cols[0].len();
        let mut start = 0;
        while start < m {
            let take = (BLOCK_ROWS - self.fill).min(m - start);
            for (j, c) in cols.iter().enumerate() {
                let dst =
                    &mut self.block[j * BLOCK_ROWS + self.fill..j * BLOCK_ROWS + self.fill + take];
                dst.copy_from_slice(&c[start..start + take]);
            }
            self.fill += take;
            start += take;
            if self.fill == BLOCK_ROWS {
                self.flush();
            }
        }
    }

    /// Fold the pending block into `R` (with AVX2 + FMA when the CPU has them).
    fn flush(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features enabled on `flush_avx2`.
                unsafe { self.flush_avx2() };
                return;
            }
        }
        self.flush_generic();
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn flush_avx2(&mut self) {
        self.flush_generic();
    }

    #[inline(always)]
    fn flush_generic(&mut self) {
        let m = self.fill;
        if m == 0 {
            return;
        }
        let p = self.ncols;
        for j in 0..p {
            let (head, tail) = self.block.split_at_mut((j + 1) * BLOCK_ROWS);
            let bj = &mut head[j * BLOCK_ROWS..j * BLOCK_ROWS + m];
            let sigma: f64 = bj.iter().map(|v| v * v).sum();
            if sigma == 0.0 {
                continue;
            }
            let alpha = self.r[j * p + j];
            let norm = (alpha * alpha + sigma).sqrt();
            let beta = if alpha >= 0.0 { -norm } else { norm };
            let denom = alpha - beta;
            let inv = 1.0 / denom;
            for v in bj.iter_mut() {
                *v *= inv;
            }
            let tau = (beta - alpha) / beta;
            self.r[j * p + j] = beta;
            for k in j + 1..p {
                let off = (k - j - 1) * BLOCK_ROWS;
                let bk = &mut tail[off..off + m];
                let s = self.r[k * p + j] + dot(bj, bk);
                let ts = tau * s;
                self.r[k * p + j] -= ts;
                axpy(-ts, bj, bk);
            }
        }
        self.rows += m;
        self.fill = 0;
    }

    /// Finish: the upper-triangular factor (row-major `ncols x ncols`) and row count.
    pub fn finish(mut self) -> Triangular {
        self.flush();
        let p = self.ncols;
        let mut r = vec![0.0; p * p];
        for i in 0..p {
            for j in i..p {
                r[i * p + j] = self.r[j * p + i];
            }
        }
        Triangular {
            n: p,
            r,
            rows: self.rows,
        }
    }
}

/// Dot product with sixteen independent accumulators: four vector registers' worth,
/// so that the loop is bound by loads rather than by the latency of one chain.
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut s = [0.0f64; 16];
    let ca = a.chunks_exact(16);
    let cb = b.chunks_exact(16);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for l in 0..16 {
            s[l] += x[l] * y[l];
        }
    }
    let mut t = 0.0;
    for l in 0..4 {
        t += (s[l] + s[l + 4]) + (s[l + 8] + s[l + 12]);
    }
    for (x, y) in ra.iter().zip(rb) {
        t += x * y;
    }
    t
}

/// [`dot`] compiled for AVX2 + FMA when the CPU has them.
pub(crate) fn dot_fast(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2,fma")]
        unsafe fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
            dot(a, b)
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features enabled on `dot_avx2`.
            return unsafe { dot_avx2(a, b) };
        }
    }
    dot(a, b)
}

#[inline(always)]
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * xi;
    }
}

/// An upper-triangular factor `R` (row-major) of a tall matrix with `rows` rows.
#[derive(Debug, Clone, PartialEq)]
pub struct Triangular {
    /// Size.
    pub n: usize,
    /// Row-major entries; the strict lower triangle is zero.
    pub r: Vec<f64>,
    /// Rows of the factored matrix.
    pub rows: usize,
}

/// Solution of a least-squares problem whose last column was the right-hand side.
#[derive(Debug, Clone, PartialEq)]
pub struct LsSolution {
    /// Parameters.
    pub theta: Vec<f64>,
    /// Residual sum of squares.
    pub rss: f64,
    /// Diagonal of `(Phi^T Phi)^-1` (multiply by the noise variance for covariances).
    pub inv_diag: Vec<f64>,
    /// Estimated reciprocal condition number of `Phi` (min/max |R_ii|).
    pub rcond: f64,
}

impl Triangular {
    /// Entry (i, j).
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.r[i * self.n + j]
    }

    /// Treat the last column as the right-hand side and solve. `None` names the first
    /// regressor column that is numerically dependent on the previous ones.
    pub fn solve_last(&self) -> Result<LsSolution, usize> {
        let p = self.n - 1;
        let dmax = (0..p).map(|i| self.at(i, i).abs()).fold(0.0, f64::max);
        let tol = dmax * 1e-12 * (self.rows.max(1) as f64).sqrt();
        let mut dmin = f64::INFINITY;
        for i in 0..p {
            let d = self.at(i, i).abs();
            if !(d > tol) {
                return Err(i);
            }
            dmin = dmin.min(d);
        }
        let rhs: Vec<f64> = (0..p).map(|i| self.at(i, p)).collect();
        let theta = self.back_substitute(p, &rhs);
        let rss = self.at(p, p).powi(2);
        // inv_diag: row norms of R11^-1.
        let rinv = self.inverse_upper(p);
        let inv_diag = (0..p)
            .map(|i| (i..p).map(|j| rinv[i * p + j].powi(2)).sum())
            .collect();
        Ok(LsSolution {
            theta,
            rss,
            inv_diag,
            rcond: if dmax > 0.0 { dmin / dmax } else { 0.0 },
        })
    }

    /// Solve `R[..p, ..p] x = rhs`.
    pub fn back_substitute(&self, p: usize, rhs: &[f64]) -> Vec<f64> {
        let mut x = rhs.to_vec();
        for i in (0..p).rev() {
            let mut s = x[i];
            for j in i + 1..p {
                s -= self.at(i, j) * x[j];
            }
            x[i] = s / self.at(i, i);
        }
        x
    }

    /// Inverse of the leading `p x p` block (row-major, upper triangular).
    pub fn inverse_upper(&self, p: usize) -> Vec<f64> {
        let mut inv = vec![0.0; p * p];
        for c in 0..p {
            let mut e = vec![0.0; p];
            e[c] = 1.0;
            let x = self.back_substitute(p, &e);
            for i in 0..p {
                inv[i * p + c] = x[i];
            }
        }
        inv
    }
}

/// Dense QR least squares of a small problem (`a` row-major `m x n`), with optional
/// Tikhonov rows `sqrt(lambda) * diag(scale)`. Used for damped Gauss-Newton steps and
/// small fits; `None` when rank deficient.
pub fn solve_dense(a: &[f64], b: &[f64], m: usize, n: usize) -> Option<Vec<f64>> {
    let mut acc = QrAccumulator::new(n + 1);
    let mut row = vec![0.0; n + 1];
    for i in 0..m {
        row[..n].copy_from_slice(&a[i * n..(i + 1) * n]);
        row[n] = b[i];
        acc.push_row(&row);
    }
    acc.finish().solve_last().ok().map(|s| s.theta)
}

/// Least squares of `target(t)` on lagged signals: each group `(x, first_lag, count)`
/// contributes the regressors `x(t - first_lag) .. x(t - first_lag - count + 1)`.
/// Rows start where every lag is available. `Err(column)` names a dependent regressor.
pub fn lagged_regression(
    target: &[f64],
    groups: &[(&[f64], usize, usize)],
) -> Result<LsSolution, usize> {
    let n = target.len();
    let t0 = groups
        .iter()
        .filter(|g| g.2 > 0)
        .map(|g| g.1 + g.2 - 1)
        .max()
        .unwrap_or(0);
    let p: usize = groups.iter().map(|g| g.2).sum();
    if n <= t0 + p {
        return Err(0);
    }
    let mut cols: Vec<&[f64]> = Vec::with_capacity(p + 1);
    for &(x, first, count) in groups {
        for j in 0..count {
            let lag = first + j;
            cols.push(&x[t0 - lag..n - lag]);
        }
    }
    cols.push(&target[t0..n]);
    let mut acc = QrAccumulator::new(p + 1);
    acc.push_columns(&cols);
    acc.finish().solve_last()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn recovers_exact_solution_at_many_sizes() {
        let mut seed = 7;
        for &(m, n) in &[
            (3usize, 2usize),
            (40, 5),
            (1000, 9),
            (BLOCK_ROWS * 3 + 17, 12),
        ] {
            let theta: Vec<f64> = (0..n).map(|_| lcg(&mut seed) * 10.0).collect();
            let mut acc = QrAccumulator::new(n + 1);
            let mut row = vec![0.0; n + 1];
            for _ in 0..m {
                for v in row[..n].iter_mut() {
                    *v = lcg(&mut seed);
                }
                row[n] = row[..n].iter().zip(&theta).map(|(a, b)| a * b).sum();
                acc.push_row(&row);
            }
            let sol = acc.finish().solve_last().unwrap();
            for (a, b) in sol.theta.iter().zip(&theta) {
                assert!(
                    (a - b).abs() < 1e-10 * b.abs().max(1.0),
                    "{m}x{n}: {a} vs {b}"
                );
            }
            assert!(sol.rss < 1e-18);
        }
    }

    #[test]
    fn r_transpose_r_is_gram_matrix() {
        // Invariant: R^T R = A^T A (Q orthogonal), checked on a random tall matrix.
        let mut seed = 11;
        let (m, n) = (700, 6);
        let a: Vec<f64> = (0..m * n).map(|_| lcg(&mut seed)).collect();
        let mut acc = QrAccumulator::new(n);
        for i in 0..m {
            acc.push_row(&a[i * n..(i + 1) * n]);
        }
        let t = acc.finish();
        for i in 0..n {
            for j in 0..n {
                let g: f64 = (0..m).map(|k| a[k * n + i] * a[k * n + j]).sum();
                let rr: f64 = (0..n).map(|k| t.at(k, i) * t.at(k, j)).sum();
                assert!((g - rr).abs() < 1e-9 * g.abs().max(1.0));
            }
        }
    }

    #[test]
    fn dependent_column_is_named() {
        let mut acc = QrAccumulator::new(3);
        for i in 0..50 {
            let x = i as f64;
            acc.push_row(&[x, 2.0 * x, 1.0]);
        }
        assert_eq!(acc.finish().solve_last().unwrap_err(), 1);
    }
}
