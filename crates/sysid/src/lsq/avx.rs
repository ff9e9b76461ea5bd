//! AVX2 + FMA kernels of the block update, over one column `b_j` and `N` trailing
//! columns of `m` rows. Callers guarantee the CPU features and that every pointer is
//! valid for `m` reads (and writes, for the updates and `scale`). Also the block update
//! of [`QrAccumulator`] built from them.

use std::arch::x86_64::*;

use super::{BLOCK_ROWS, G, QrAccumulator};

#[target_feature(enable = "avx2,fma")]
unsafe fn hsum(v: __m256d) -> f64 {
    let lo = _mm256_castpd256_pd128(v);
    let hi = _mm256_extractf128_pd(v, 1);
    let s = _mm_add_pd(lo, hi);
    let h = _mm_unpackhi_pd(s, s);
    _mm_cvtsd_f64(_mm_add_sd(s, h))
}

/// `|b_j|^2`.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn sigma(bj: *const f64, m: usize) -> f64 {
    let m8 = m / 8 * 8;
    let (mut s0, mut s1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    let mut i = 0;
    while i < m8 {
        // SAFETY: i + 8 <= m.
        unsafe {
            let x0 = _mm256_loadu_pd(bj.add(i));
            let x1 = _mm256_loadu_pd(bj.add(i + 4));
            s0 = _mm256_fmadd_pd(x0, x0, s0);
            s1 = _mm256_fmadd_pd(x1, x1, s1);
        }
        i += 8;
    }
    let mut s = unsafe { hsum(_mm256_add_pd(s0, s1)) };
    for i in m8..m {
        // SAFETY: i < m.
        let x = unsafe { *bj.add(i) };
        s += x * x;
    }
    s
}

/// `out[q] = b_j . cols[q]` for `q < N`.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn dots<const N: usize>(
    bj: *const f64,
    cols: &[*mut f64; G],
    m: usize,
    out: &mut [f64; G],
) {
    let m8 = m / 8 * 8;
    let mut a0 = [_mm256_setzero_pd(); N];
    let mut a1 = [_mm256_setzero_pd(); N];
    let mut i = 0;
    while i < m8 {
        // SAFETY: i + 8 <= m.
        unsafe {
            let x0 = _mm256_loadu_pd(bj.add(i));
            let x1 = _mm256_loadu_pd(bj.add(i + 4));
            for q in 0..N {
                a0[q] = _mm256_fmadd_pd(x0, _mm256_loadu_pd(cols[q].add(i)), a0[q]);
                a1[q] = _mm256_fmadd_pd(x1, _mm256_loadu_pd(cols[q].add(i + 4)), a1[q]);
            }
        }
        i += 8;
    }
    for q in 0..N {
        let mut t = unsafe { hsum(_mm256_add_pd(a0[q], a1[q])) };
        for i in m8..m {
            // SAFETY: i < m.
            t += unsafe { *bj.add(i) * *cols[q].add(i) };
        }
        out[q] = t;
    }
}

/// `b_j *= s`.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn scale(bj: *mut f64, m: usize, s: f64) {
    let m4 = m / 4 * 4;
    let v = _mm256_set1_pd(s);
    let mut i = 0;
    while i < m4 {
        // SAFETY: i + 4 <= m.
        unsafe { _mm256_storeu_pd(bj.add(i), _mm256_mul_pd(_mm256_loadu_pd(bj.add(i)), v)) };
        i += 4;
    }
    for i in m4..m {
        // SAFETY: i < m.
        unsafe { *bj.add(i) *= s };
    }
}

/// `cols[q] += coef[q] b_j` for `q < N` (the update pass before the passes were fused:
/// the reference of the tests).
#[cfg(test)]
#[target_feature(enable = "avx2,fma")]
pub unsafe fn update<const N: usize>(
    bj: *const f64,
    cols: &[*mut f64; G],
    m: usize,
    coef: &[f64; G],
) {
    let m8 = m / 8 * 8;
    let mut c = [_mm256_setzero_pd(); N];
    for q in 0..N {
        c[q] = _mm256_set1_pd(coef[q]);
    }
    let mut i = 0;
    while i < m8 {
        // SAFETY: i + 8 <= m.
        unsafe {
            let x0 = _mm256_loadu_pd(bj.add(i));
            let x1 = _mm256_loadu_pd(bj.add(i + 4));
            for q in 0..N {
                let p = cols[q];
                _mm256_storeu_pd(
                    p.add(i),
                    _mm256_fmadd_pd(c[q], x0, _mm256_loadu_pd(p.add(i))),
                );
                _mm256_storeu_pd(
                    p.add(i + 4),
                    _mm256_fmadd_pd(c[q], x1, _mm256_loadu_pd(p.add(i + 4))),
                );
            }
        }
        i += 8;
    }
    for i in m8..m {
        // SAFETY: i < m.
        let x = unsafe { *bj.add(i) };
        for q in 0..N {
            unsafe { *cols[q].add(i) += coef[q] * x };
        }
    }
}

/// The update of `cols[q] += coef[q] b_j` (`q < N`, as [`update`] makes it) fused with
/// the next column's sums: `next . cols[q]` from the updated values, each summed as
/// [`dots`] sums it (the same lanes, the same order: an update pass, then a dots pass,
/// bit for bit), in one pass over the rows instead of two. With `NEXT`, `next` itself
/// is updated first (`next += cn b_j`, the first trailing column) and `|next|^2` summed
/// as [`sigma`] sums it and returned; without, `next` is read as it is (updated by the
/// pass with `NEXT`) and 0 is returned.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn update_dots<const N: usize, const NEXT: bool>(
    bj: *const f64,
    (next, cn): (*mut f64, f64),
    cols: &[*mut f64; G],
    m: usize,
    coef: &[f64; G],
    out: &mut [f64; G],
) -> f64 {
    let m8 = m / 8 * 8;
    let mut c = [_mm256_setzero_pd(); N];
    for q in 0..N {
        c[q] = _mm256_set1_pd(coef[q]);
    }
    let vn = _mm256_set1_pd(cn);
    let (mut s0, mut s1) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    let mut a0 = [_mm256_setzero_pd(); N];
    let mut a1 = [_mm256_setzero_pd(); N];
    let mut i = 0;
    while i < m8 {
        // SAFETY: i + 8 <= m.
        unsafe {
            let x0 = _mm256_loadu_pd(bj.add(i));
            let x1 = _mm256_loadu_pd(bj.add(i + 4));
            let (mut y0, mut y1) = (
                _mm256_loadu_pd(next.add(i)),
                _mm256_loadu_pd(next.add(i + 4)),
            );
            if NEXT {
                y0 = _mm256_fmadd_pd(vn, x0, y0);
                y1 = _mm256_fmadd_pd(vn, x1, y1);
                _mm256_storeu_pd(next.add(i), y0);
                _mm256_storeu_pd(next.add(i + 4), y1);
                s0 = _mm256_fmadd_pd(y0, y0, s0);
                s1 = _mm256_fmadd_pd(y1, y1, s1);
            }
            for q in 0..N {
                let p = cols[q];
                let z0 = _mm256_fmadd_pd(c[q], x0, _mm256_loadu_pd(p.add(i)));
                let z1 = _mm256_fmadd_pd(c[q], x1, _mm256_loadu_pd(p.add(i + 4)));
                _mm256_storeu_pd(p.add(i), z0);
                _mm256_storeu_pd(p.add(i + 4), z1);
                a0[q] = _mm256_fmadd_pd(y0, z0, a0[q]);
                a1[q] = _mm256_fmadd_pd(y1, z1, a1[q]);
            }
        }
        i += 8;
    }
    // The rows past the last eight: updated as `update` does, then summed as `sigma`
    // and `dots` do, after their vector parts.
    for i in m8..m {
        // SAFETY: i < m.
        unsafe {
            let x = *bj.add(i);
            if NEXT {
                *next.add(i) += cn * x;
            }
            for q in 0..N {
                *cols[q].add(i) += coef[q] * x;
            }
        }
    }
    let mut sigma = 0.0;
    if NEXT {
        sigma = unsafe { hsum(_mm256_add_pd(s0, s1)) };
        for i in m8..m {
            // SAFETY: i < m.
            let x = unsafe { *next.add(i) };
            sigma += x * x;
        }
    }
    for q in 0..N {
        let mut t = unsafe { hsum(_mm256_add_pd(a0[q], a1[q])) };
        for i in m8..m {
            // SAFETY: i < m.
            t += unsafe { *next.add(i) * *cols[q].add(i) };
        }
        out[q] = t;
    }
    sigma
}

impl QrAccumulator {
    /// The block update with AVX2 + FMA intrinsics. Per column `j`, one fused pass
    /// applies its reflector to the trailing columns and, with the values it has just
    /// written, sums `|b_{j+1}|^2` and the dots `b_{j+1} . b_k` that column `j + 1`
    /// needs (the first column's, or a column after a skipped one, get a pass of
    /// their own); a second, short pass scales `b_j`. Same algebra as
    /// [`Self::flush_generic`]; only the summation order of the dots differs. The sums
    /// are those of a pass for the update, then a pass for the sums ([`dots`],
    /// [`sigma`]), bit for bit (tested against that order).
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn flush_avx2(&mut self) {
        let m = self.fill;
        if m == 0 {
            return;
        }
        let p = self.ncols;
        let base = self.block.as_mut_ptr();
        // SAFETY (here and in the kernels): column c occupies
        // block[c * BLOCK_ROWS .. c * BLOCK_ROWS + m], m <= BLOCK_ROWS, c < p, inside
        // `block` (length p * BLOCK_ROWS); the kernels read and write rows < m.
        let col = |k: usize| unsafe { base.add(k * BLOCK_ROWS) };
        let mut d = [0.0f64; G];
        let mut trail = vec![0.0f64; p];
        let mut coef_all = vec![0.0f64; p];
        // The sigma of column j when the previous column's pass summed it (its dots in
        // `trail`).
        let mut summed: Option<f64> = None;
        for j in 0..p {
            let ntrail = p - j - 1;
            let bj = col(j);
            let sigma = match summed.take() {
                Some(s) => s,
                None => {
                    let mut g0 = 0;
                    while g0 < ntrail {
                        let g = (ntrail - g0).min(G);
                        let mut cols = [bj; G];
                        for (q, c) in cols.iter_mut().enumerate().take(g) {
                            *c = col(j + 1 + g0 + q);
                        }
                        unsafe {
                            match g {
                                4 => dots::<4>(bj, &cols, m, &mut d),
                                3 => dots::<3>(bj, &cols, m, &mut d),
                                2 => dots::<2>(bj, &cols, m, &mut d),
                                _ => dots::<1>(bj, &cols, m, &mut d),
                            }
                        }
                        trail[g0..g0 + g].copy_from_slice(&d[..g]);
                        g0 += g;
                    }
                    unsafe { sigma(bj, m) }
                }
            };
            if sigma == 0.0 {
                continue;
            }
            let alpha = self.r[j * p + j];
            let norm = (alpha * alpha + sigma).sqrt();
            let beta = if alpha >= 0.0 { -norm } else { norm };
            let inv = 1.0 / (alpha - beta);
            let tau = (beta - alpha) / beta;
            self.r[j * p + j] = beta;
            // With v = b_j / (alpha - beta): s_k = r_kj + v . b_k, and the update is
            // r_kj -= tau s_k, b_k -= tau s_k v. v overwrites b_j first.
            unsafe { scale(bj, m, inv) };
            for q in 0..ntrail {
                let k = j + 1 + q;
                let ts = tau * (self.r[k * p + j] + inv * trail[q]);
                self.r[k * p + j] -= ts;
                coef_all[q] = -ts;
            }
            if ntrail == 0 {
                continue;
            }
            // Column j + 1 first, with up to three more; then four at a time. The
            // dots of column j + 1 are with columns j + 2 .. p.
            let next = col(j + 1);
            let rest = ntrail - 1;
            let mut g0 = 0;
            while g0 == 0 || g0 < rest {
                let g = (rest - g0).min(if g0 == 0 { G - 1 } else { G });
                let mut cols = [bj; G];
                let mut coef = [0.0f64; G];
                for q in 0..g {
                    cols[q] = col(j + 2 + g0 + q);
                    coef[q] = coef_all[1 + g0 + q];
                }
                unsafe {
                    let nx = (next, coef_all[0]);
                    if g0 == 0 {
                        summed = Some(match g {
                            3 => update_dots::<3, true>(bj, nx, &cols, m, &coef, &mut d),
                            2 => update_dots::<2, true>(bj, nx, &cols, m, &coef, &mut d),
                            1 => update_dots::<1, true>(bj, nx, &cols, m, &coef, &mut d),
                            _ => update_dots::<0, true>(bj, nx, &cols, m, &coef, &mut d),
                        });
                    } else {
                        match g {
                            4 => update_dots::<4, false>(bj, nx, &cols, m, &coef, &mut d),
                            3 => update_dots::<3, false>(bj, nx, &cols, m, &coef, &mut d),
                            2 => update_dots::<2, false>(bj, nx, &cols, m, &coef, &mut d),
                            _ => update_dots::<1, false>(bj, nx, &cols, m, &coef, &mut d),
                        };
                    }
                }
                trail[g0..g0 + g].copy_from_slice(&d[..g]);
                g0 += g;
                if g == 0 {
                    break;
                }
            }
        }
        self.rows += m;
        self.fill = 0;
    }
}
