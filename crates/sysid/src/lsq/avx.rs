//! AVX2 + FMA kernels of the block update, over one column `b_j` and `N` trailing
//! columns of `m` rows. Callers guarantee the CPU features and that every pointer is
//! valid for `m` reads (and writes, for `update` and `scale`).

use std::arch::x86_64::*;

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
    cols: &[*mut f64; super::G],
    m: usize,
    out: &mut [f64; super::G],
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
    cols: &[*mut f64; super::G],
    m: usize,
    coef: &[f64; super::G],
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

/// The update of [`update`] fused with the next column's sums: `next += cn b_j` and
/// `cols[q] += coef[q] b_j` for `q < N`, and, with the updated values, `|next|^2` and
/// `next . cols[q]`, each summed as [`sigma`] and [`dots`] sum them (the same lanes,
/// the same order: the result of an update pass, then of those passes, bit for bit),
/// in one pass over the rows instead of two.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn update_next<const N: usize>(
    bj: *const f64,
    (next, cn): (*mut f64, f64),
    cols: &[*mut f64; super::G],
    m: usize,
    coef: &[f64; super::G],
    out: &mut [f64; super::G],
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
            let y0 = _mm256_fmadd_pd(vn, x0, _mm256_loadu_pd(next.add(i)));
            let y1 = _mm256_fmadd_pd(vn, x1, _mm256_loadu_pd(next.add(i + 4)));
            _mm256_storeu_pd(next.add(i), y0);
            _mm256_storeu_pd(next.add(i + 4), y1);
            s0 = _mm256_fmadd_pd(y0, y0, s0);
            s1 = _mm256_fmadd_pd(y1, y1, s1);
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
            *next.add(i) += cn * x;
            for q in 0..N {
                *cols[q].add(i) += coef[q] * x;
            }
        }
    }
    let mut sigma = unsafe { hsum(_mm256_add_pd(s0, s1)) };
    for i in m8..m {
        // SAFETY: i < m.
        let x = unsafe { *next.add(i) };
        sigma += x * x;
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

/// [`update`] of `cols` fused with their dots with `next` (updated already, by
/// [`update_next`]), summed as [`dots`] sums them.
#[target_feature(enable = "avx2,fma")]
pub unsafe fn update_dots<const N: usize>(
    bj: *const f64,
    next: *const f64,
    cols: &[*mut f64; super::G],
    m: usize,
    coef: &[f64; super::G],
    out: &mut [f64; super::G],
) {
    let m8 = m / 8 * 8;
    let mut c = [_mm256_setzero_pd(); N];
    for q in 0..N {
        c[q] = _mm256_set1_pd(coef[q]);
    }
    let mut a0 = [_mm256_setzero_pd(); N];
    let mut a1 = [_mm256_setzero_pd(); N];
    let mut i = 0;
    while i < m8 {
        // SAFETY: i + 8 <= m.
        unsafe {
            let x0 = _mm256_loadu_pd(bj.add(i));
            let x1 = _mm256_loadu_pd(bj.add(i + 4));
            let y0 = _mm256_loadu_pd(next.add(i));
            let y1 = _mm256_loadu_pd(next.add(i + 4));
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
    for i in m8..m {
        // SAFETY: i < m.
        unsafe {
            let x = *bj.add(i);
            for q in 0..N {
                *cols[q].add(i) += coef[q] * x;
            }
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
}
