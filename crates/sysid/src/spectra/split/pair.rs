//! The pairing of bins `k`, `n - k` of a transformed segment in runs, as segments.rs's
//! `pair_bins` does it per bin (the same operations, so the same bits).

use num_complex::Complex64;

/// One run of bins to pair: bin `i` at `z[from + i]`, its partner at `z[partner - i]`,
/// its sums at `pp[2 (at + i)]`, `pp[2 (at + i) + 1]`, `pc[at + i]`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Run {
    pub(super) from: usize,
    pub(super) partner: usize,
    pub(super) at: usize,
}

/// Pair the `len` bins of each run into `4 |U|^2`, `4 |Y|^2` (`pp`) and `4 conj(U) Y`
/// (`pc`), stored when `first`, else added (the formulas of segments.rs's
/// `pair_bins`); the lines of `next` prefetched on the way.
pub(super) fn pair_runs(
    z: &[Complex64],
    runs: &[Run],
    len: usize,
    (pp, pc): (&mut [f64], &mut [Complex64]),
    first: bool,
    next: (&[f64], &[f64]),
) {
    assert!(len % 2 == 0 && next.0.len() == next.1.len());
    for r in runs {
        assert!(r.from + len <= z.len() && r.partner < z.len() && r.partner + 1 >= len);
        assert!(2 * (r.at + len) <= pp.len() && r.at + len <= pc.len());
    }
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA; the bounds were checked above.
            unsafe {
                if first {
                    pair_runs_avx2::<true>(z, runs, len, pp, pc, next);
                } else {
                    pair_runs_avx2::<false>(z, runs, len, pp, pc, next);
                }
            }
            return;
        }
    }
    for r in runs {
        for i in 0..len {
            let (a, b) = (z[r.from + i], z[r.partner - i]);
            crate::spectra::segments::pair_one(a, b, r.at + i, first, pp, pc);
        }
    }
}

/// [`pair_runs`] two bins at a time (segments.rs's `pair_bins_avx2`, the same
/// operations), one line of each signal of `next` prefetched every few pairs.
///
/// # Safety
/// AVX2 and FMA must be available; the bounds [`pair_runs`] checks must hold.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn pair_runs_avx2<const FIRST: bool>(
    z: &[Complex64],
    runs: &[Run],
    len: usize,
    pp: &mut [f64],
    pc: &mut [Complex64],
    next: (&[f64], &[f64]),
) {
    use std::arch::x86_64::*;
    let (nu, ny) = next;
    let lines = nu.len().div_ceil(8);
    let every = (runs.len() * len / 2)
        .checked_div(lines)
        .map_or(usize::MAX, |e| e.max(1));
    let (mut line, mut countdown) = (0, 1);
    let b = z.as_ptr() as *const f64;
    let (ppp, pcp) = (pp.as_mut_ptr(), pc.as_mut_ptr() as *mut f64);
    for r in runs {
        let mut i = 0;
        while i < len {
            // SAFETY: `from + i + 1 < from + len <= z.len()`, `partner - i - 1 >= 0`
            // (`partner + 1 >= len`); `at + i + 1 < at + len` entries of the sums.
            unsafe {
                crate::spectra::segments::pair2_avx2::<FIRST>(
                    b.add(2 * (r.from + i)),
                    b.add(2 * (r.partner - i - 1)),
                    ppp.add(2 * (r.at + i)),
                    pcp.add(2 * (r.at + i)),
                );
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
    }
}
