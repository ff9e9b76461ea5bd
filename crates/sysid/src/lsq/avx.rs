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

/// `cols[q] += coef[q] b_j` for `q < N`.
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
