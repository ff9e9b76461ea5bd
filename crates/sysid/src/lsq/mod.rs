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
//!
//! faer's QR was measured against this on the 2^19-sample ARX problem and is 12 to 26
//! times slower there (nine columns leave it nothing to block): docs/faer.md.

/// Rows per block: small enough that a block of ~10 columns stays in L1/L2 cache.
pub const BLOCK_ROWS: usize = 256;

/// Trailing columns per fused pass of the AVX2 block update.
#[cfg(target_arch = "x86_64")]
const G: usize = 4;

#[cfg(target_arch = "x86_64")]
mod avx;
pub(crate) mod stream;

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

/// Rows per piece of [`qr_columns`]. Fixed, so that the result depends on the row
/// count only, never on how many threads the machine has.
pub const PIECE_ROWS: usize = 1 << 16;

/// Triangular factor of the matrix whose columns are `cols` (all the same length).
///
/// Tall-skinny QR: the rows are cut into pieces of [`PIECE_ROWS`], each piece is
/// factored by a [`QrAccumulator`] (in parallel, on up to as many threads as the
/// machine offers), and the stacked factors `[R_1; R_2; ..]` are factored again in
/// piece order. `Q` stays orthogonal throughout, so this is a QR of the whole matrix
/// (Demmel et al. 2012, TSQR), bit-identical on any number of threads.
pub fn qr_columns(cols: &[&[f64]]) -> Triangular {
    let p = cols.len();
    let m = cols.first().map_or(0, |c| c.len());
    debug_assert!(cols.iter().all(|c| c.len() == m));
    let pieces = m.div_ceil(PIECE_ROWS).max(1);
    let factor = |k: usize| {
        let (a, b) = (k * PIECE_ROWS, ((k + 1) * PIECE_ROWS).min(m));
        let sub: Vec<&[f64]> = cols.iter().map(|c| &c[a..b]).collect();
        let mut acc = QrAccumulator::new(p);
        acc.push_columns(&sub);
        acc.finish()
    };
    if pieces == 1 {
        return factor(0);
    }
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(pieces);
    let mut parts: Vec<Option<Triangular>> = vec![None; pieces];
    if threads <= 1 {
        for (k, slot) in parts.iter_mut().enumerate() {
            *slot = Some(factor(k));
        }
    } else {
        std::thread::scope(|scope| {
            let handles: Vec<_> = (0..threads)
                .map(|t| {
                    let factor = &factor;
                    scope.spawn(move || {
                        (t..pieces)
                            .step_by(threads)
                            .map(|k| (k, factor(k)))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            for h in handles {
                for (k, r) in h.join().expect("a QR piece panicked") {
                    parts[k] = Some(r);
                }
            }
        });
    }
    let mut acc = QrAccumulator::new(p);
    for r in parts.into_iter().flatten() {
        for i in 0..p {
            acc.push_row(&r.r[i * p..(i + 1) * p]);
        }
    }
    let mut t = acc.finish();
    t.rows = m;
    t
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

/// [`dot`] compiled for AVX-512 or AVX2 + FMA when the CPU has them (the same
/// operations on the same lanes, so the same result, bit for bit: no contraction into
/// FMA, no reordering).
pub(crate) fn dot_fast(a: &[f64], b: &[f64]) -> f64 {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn dot_avx512(a: &[f64], b: &[f64]) -> f64 {
            dot(a, b)
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn dot_avx2(a: &[f64], b: &[f64]) -> f64 {
            dot(a, b)
        }
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the feature enabled on `dot_avx512`.
            return unsafe { dot_avx512(a, b) };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features enabled on `dot_avx2`.
            return unsafe { dot_avx2(a, b) };
        }
    }
    dot(a, b)
}

/// Four [`dot`]s of `a` with `b0..b3` (each at least as long as `a`), each exactly
/// [`dot`]'s (the same sixteen lanes, the same additions in the same order), `a` read
/// once for the four.
#[inline(always)]
fn dot4(a: &[f64], b: [&[f64]; 4]) -> [f64; 4] {
    let n = a.len();
    let [b0, b1, b2, b3] = b.map(|c| &c[..n]);
    let (mut s0, mut s1, mut s2, mut s3) = ([0.0f64; 16], [0.0f64; 16], [0.0f64; 16], [0.0f64; 16]);
    let ca = a.chunks_exact(16);
    let ra = ca.remainder();
    for ((((x, y0), y1), y2), y3) in ca
        .zip(b0.chunks_exact(16))
        .zip(b1.chunks_exact(16))
        .zip(b2.chunks_exact(16))
        .zip(b3.chunks_exact(16))
    {
        for l in 0..16 {
            s0[l] += x[l] * y0[l];
            s1[l] += x[l] * y1[l];
            s2[l] += x[l] * y2[l];
            s3[l] += x[l] * y3[l];
        }
    }
    let full = n - ra.len();
    let fold = |s: &[f64; 16], b: &[f64]| {
        let mut t = 0.0;
        for l in 0..4 {
            t += (s[l] + s[l + 4]) + (s[l + 8] + s[l + 12]);
        }
        for (x, y) in ra.iter().zip(&b[full..]) {
            t += x * y;
        }
        t
    };
    [fold(&s0, b0), fold(&s1, b1), fold(&s2, b2), fold(&s3, b3)]
}

/// [`dot4`] compiled for AVX-512 or AVX2 + FMA when the CPU has them (as [`dot_fast`]:
/// the same result, bit for bit): a block of `a` read once for four dot products.
pub(crate) fn dot4_fast(a: &[f64], b: [&[f64]; 4]) -> [f64; 4] {
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx512f")]
        unsafe fn dot4_avx512(a: &[f64], b: [&[f64]; 4]) -> [f64; 4] {
            dot4(a, b)
        }
        #[target_feature(enable = "avx2,fma")]
        unsafe fn dot4_avx2(a: &[f64], b: [&[f64]; 4]) -> [f64; 4] {
            dot4(a, b)
        }
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU supports the feature enabled on `dot4_avx512`.
            return unsafe { dot4_avx512(a, b) };
        }
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU supports the features enabled on `dot4_avx2`.
            return unsafe { dot4_avx2(a, b) };
        }
    }
    dot4(a, b)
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

    /// The triangular factor of the columns `cols` (in that order) of the factored
    /// matrix `M`: since `M = Q R`, `M[:, cols] = Q R[:, cols]`, whose QR is that of
    /// the small `n x len(cols)` matrix `R[:, cols]`. One QR of a wide regressor thus
    /// gives every sub-regression on the same rows at `O(n^3)` each instead of
    /// `O(N n^2)`, with the accuracy of a QR of the sub-matrix itself.
    pub fn select_columns(&self, cols: &[usize]) -> Triangular {
        let mut acc = QrAccumulator::new(cols.len());
        let mut row = vec![0.0; cols.len()];
        let last = cols.iter().copied().max().unwrap_or(0);
        for i in 0..=last.min(self.n.saturating_sub(1)) {
            for (v, &c) in row.iter_mut().zip(cols) {
                *v = self.at(i, c);
            }
            acc.push_row(&row);
        }
        let mut t = acc.finish();
        t.rows = self.rows;
        t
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
    qr_columns(&cols).solve_last()
}

#[cfg(test)]
mod tests;
