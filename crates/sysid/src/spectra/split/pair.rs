//! The pairing of bins `k`, `n - k` of a transformed segment in runs, as segments.rs's
//! `pair_bins` does it per bin (the same operations, so the same bits).

use num_complex::Complex64;

/// Pair `len` bins: bin `i` at `z[from + i]` with its partner at `z[partner - i]`,
/// into `pp[2 i]`, `pp[2 i + 1]`, `pc[i]` (the formulas of segments.rs's `pair_bins`);
/// the lines of `next` prefetched on the way.
#[allow(clippy::too_many_arguments)]
pub(super) fn pair_run(
    z: &[Complex64],
    from: usize,
    partner: usize,
    len: usize,
    pp: &mut [f64],
    pc: &mut [Complex64],
    first: bool,
    next: (&[f64], &[f64]),
) {
    assert!(from + len <= z.len() && partner < z.len() && partner + 1 >= len);
    assert!(pp.len() == 2 * len && pc.len() == len);
    let mut i = 0;
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA; the bounds were checked above.
            i = unsafe {
                if first {
                    pair_run_avx2::<true>(z, from, partner, len, pp, pc, next)
                } else {
                    pair_run_avx2::<false>(z, from, partner, len, pp, pc, next)
                }
            };
        }
    }
    for i in i..len {
        let (z, r) = (z[from + i], z[partner - i]);
        let (s0, s1, d0, d1) = (z.re + r.re, z.im + r.im, z.re - r.re, z.im - r.im);
        let p = (s0 * s0 + d1 * d1, s1 * s1 + d0 * d0);
        let c = Complex64::new(s0 * s1 - d0 * d1, -(s0 * d0 + s1 * d1));
        if first {
            (pp[2 * i], pp[2 * i + 1], pc[i]) = (p.0, p.1, c);
        } else {
            pp[2 * i] += p.0;
            pp[2 * i + 1] += p.1;
            pc[i] += c;
        }
    }
}

/// [`pair_run`] two bins at a time (segments.rs's `pair_bins_avx2`, the same
/// operations); returns the first bin it did not do.
///
/// # Safety
/// AVX2 and FMA must be available; the bounds [`pair_run`] checks must hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn pair_run_avx2<const FIRST: bool>(
    z: &[Complex64],
    from: usize,
    partner: usize,
    len: usize,
    pp: &mut [f64],
    pc: &mut [Complex64],
    next: (&[f64], &[f64]),
) -> usize {
    use std::arch::x86_64::*;
    let (nu, ny) = next;
    let lines = nu.len().div_ceil(8);
    let every = (len / 2)
        .checked_div(lines)
        .map_or(usize::MAX, |e| e.max(1));
    let (mut line, mut countdown) = (0, 1);
    let b = z.as_ptr() as *const f64;
    let (ppp, pcp) = (pp.as_mut_ptr(), pc.as_mut_ptr() as *mut f64);
    let sign = _mm256_set_pd(-1.0, 1.0, -1.0, 1.0);
    let mut i = 0;
    while i + 1 < len {
        // SAFETY: `from + i + 1 < from + len <= z.len()`, `partner - i - 1 >= 0`
        // (`partner + 1 >= len`); the sums hold `2 len` and `len` entries.
        unsafe {
            let zz = _mm256_loadu_pd(b.add(2 * (from + i)));
            let rr = _mm256_loadu_pd(b.add(2 * (partner - i - 1)));
            let r = _mm256_permute2f128_pd(rr, rr, 0x01);
            let s = _mm256_add_pd(zz, r);
            let d = _mm256_sub_pd(zz, r);
            let ssw = _mm256_permute_pd(s, 0b0101);
            let dsw = _mm256_permute_pd(d, 0b0101);
            let p = _mm256_fmadd_pd(s, s, _mm256_mul_pd(dsw, dsw));
            let acc = ppp.add(2 * i);
            if FIRST {
                _mm256_storeu_pd(acc, p);
            } else {
                _mm256_storeu_pd(acc, _mm256_add_pd(_mm256_loadu_pd(acc), p));
            }
            let re = _mm256_fmsub_pd(s, ssw, _mm256_mul_pd(d, dsw));
            let sd = _mm256_mul_pd(s, d);
            let im = _mm256_add_pd(sd, _mm256_permute_pd(sd, 0b0101));
            let c = _mm256_mul_pd(_mm256_blend_pd(re, im, 0b1010), sign);
            let acc = pcp.add(2 * i);
            if FIRST {
                _mm256_storeu_pd(acc, c);
            } else {
                _mm256_storeu_pd(acc, _mm256_add_pd(_mm256_loadu_pd(acc), c));
            }
        }
        countdown -= 1;
        if countdown == 0 {
            countdown = every;
            if line < lines {
                // SAFETY: `8 line < nu.len() = ny.len()`: inside both slices.
                unsafe {
                    _mm_prefetch::<_MM_HINT_T1>(nu.as_ptr().add(8 * line) as *const i8);
                    _mm_prefetch::<_MM_HINT_T1>(ny.as_ptr().add(8 * line) as *const i8);
                }
                line += 1;
            }
        }
        i += 2;
    }
    i
}
