//! The per-segment work of the Welch estimate: detrend and window each segment, one
//! complex FFT for both signals, and the paired bins summed over a group of segments.

use num_complex::Complex64;

use super::split::{Order, Split8, Trend};
use super::{Detrend, LANES, lane_sums, lane_sums2, lanes_total, trend};

/// Segments summed together before the groups' sums are added.
pub(super) const SEGMENTS_PER_GROUP: usize = 8;

/// Unscaled sums over one group of segments (reused from call to call).
#[derive(Debug, Clone, Default)]
pub(super) struct Acc {
    /// Every segment's trend was finite (else a sample may be non-finite).
    pub(super) finite: bool,
    /// Bin 0: `sum Z0.re^2`, `sum Z0.im^2`, `sum Z0.re Z0.im`.
    pub(super) p0: [f64; 3],
    /// Bins `1..nf`: `4 |U_k|^2` and `4 |Y_k|^2` interleaved (`pp[2k]`, `pp[2k + 1]`).
    pub(super) pp: Vec<f64>,
    /// Bins `1..nf`: `4 conj(U_k) Y_k`.
    pub(super) pc: Vec<Complex64>,
    /// Where bin `k` of `pp`, `pc` is (`pp[2 pos]`, `pp[2 pos + 1]`, `pc[pos]`).
    pub(super) order: Order,
}

impl Acc {
    /// Sized for segments of `n` samples.
    pub(super) fn sized(&mut self, n: usize, order: Order) {
        self.order = order;
        let nf = n / 2 + 1;
        self.pp.resize(2 * nf, 0.0);
        self.pc.resize(nf, Complex64::new(0.0, 0.0));
    }
}

/// The mean-detrend sums of a segment's first `n - step` samples (the ones it shares
/// with the segment before), summed while that one was windowed.
#[derive(Debug, Clone, Copy)]
pub(super) struct Carry {
    seg: usize,
    u: [f64; LANES],
    y: [f64; LANES],
}

/// One thread's buffers for segments: the segment, two rows of the split FFT's
/// output, the FFT scratch, the next segment's mean-detrend sums so far.
#[derive(Default)]
pub(super) struct SegWork {
    pub(super) buf: Vec<Complex64>,
    pub(super) rows: Vec<Complex64>,
    pub(super) scratch: Vec<Complex64>,
    pub(super) carry: Option<Carry>,
}

/// What every segment group needs (shared read-only across threads).
pub(super) struct Segmenter<'a> {
    pub(super) fft: &'a dyn rustfft::Fft<f64>,
    /// The FFT with its last step fused with the window (split.rs), when it applies.
    pub(super) split: Option<&'a Split8>,
    pub(super) window: &'a [f64],
    pub(super) detrend: Detrend,
    pub(super) n: usize,
    pub(super) step: usize,
    pub(super) segments: usize,
    pub(super) u: &'a [f64],
    pub(super) y: &'a [f64],
}

impl Segmenter<'_> {
    /// Segment `s` detrended, windowed and transformed (in `w.buf`); its paired bins
    /// stored in (`first`) or added to `pp`, `pc` (see [`pair_bins`]). Returns `Z_0`
    /// and whether its trend was finite. The windowing and pairing loops are compiled
    /// for AVX2 + FMA when the CPU has them; rustfft picks its own kernels at run time.
    pub(super) fn segment(
        &self,
        s: usize,
        w: &mut SegWork,
        pp: &mut [f64],
        pc: &mut [Complex64],
        first: bool,
    ) -> (Complex64, bool) {
        #[cfg(target_arch = "x86_64")]
        {
            #[target_feature(enable = "avx2,fma")]
            unsafe fn segment_avx2(
                seg: &Segmenter<'_>,
                s: usize,
                w: &mut SegWork,
                pp: &mut [f64],
                pc: &mut [Complex64],
                first: bool,
            ) -> (Complex64, bool) {
                seg.segment_generic(s, w, pp, pc, first)
            }
            if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
                // SAFETY: the CPU supports the features enabled on `segment_avx2`.
                return unsafe { segment_avx2(self, s, w, pp, pc, first) };
            }
        }
        self.segment_generic(s, w, pp, pc, first)
    }

    #[inline(always)]
    fn segment_generic(
        &self,
        s: usize,
        w: &mut SegWork,
        pp: &mut [f64],
        pc: &mut [Complex64],
        first: bool,
    ) -> (Complex64, bool) {
        let SegWork {
            buf,
            rows,
            scratch,
            carry,
        } = w;
        let (n, step) = (self.n, self.step);
        let us = &self.u[s * step..s * step + n];
        let ys = &self.y[s * step..s * step + n];
        // Mean detrend with whole lanes in the shared part: the sums of this segment's
        // first `n - step` samples may have been made while the one before was
        // windowed (the same additions in the same order as `trend`), and this one's
        // window pass makes those of the next.
        let lanes = self.detrend == Detrend::Mean && n % LANES == 0 && step % LANES == 0;
        let mut c = carry.take();
        // With the split FFT (no window pass to sum in), the next segment's carry is
        // summed here; when its samples are the ones this segment adds (50 % overlap),
        // in the same pass as this segment's mean.
        let carry_next = self.split.is_some() && lanes && s + 1 < self.segments;
        let (mut cu, mut cy) = ([0.0; LANES], [0.0; LANES]);
        let mut carried = false;
        if let Some(k) = c.filter(|k| carry_next && k.seg == s && 2 * step == n) {
            let (mut lu, mut ly) = (k.u, k.y);
            lane_sums2(&mut lu, &mut cu, &us[step..]);
            lane_sums2(&mut ly, &mut cy, &ys[step..]);
            c = Some(Carry {
                seg: s,
                u: lu,
                y: ly,
            });
            carried = true;
        }
        let ((mu, su), (my, sy)) = match c {
            Some(c) if carried => {
                let mean = |l: [f64; LANES]| (lanes_total(&l, &[]) / n as f64, 0.0);
                (mean(c.u), mean(c.y))
            }
            Some(c) if lanes && c.seg == s => {
                let mean = |mut l: [f64; LANES], x: &[f64]| {
                    lane_sums(&mut l, &x[n - step..]);
                    (lanes_total(&l, &[]) / n as f64, 0.0)
                };
                (mean(c.u, us), mean(c.y, ys))
            }
            _ => (trend(us, self.detrend), trend(ys, self.detrend)),
        };
        let finite = (mu + su + my + sy).is_finite();
        if let Some(split) = self.split {
            if carry_next {
                // The next segment's carry: its first `n - step` samples, this one's last.
                if !carried {
                    lane_sums(&mut cu, &us[step..]);
                    lane_sums(&mut cy, &ys[step..]);
                }
                *carry = Some(Carry {
                    seg: s + 1,
                    u: cu,
                    y: cy,
                });
            }
            let t = Trend { mu, su, my, sy };
            let next = self.next(s);
            let z0 = split.segment((us, ys), t, buf, rows, scratch, (pp, pc), first, next);
            return (z0, finite);
        }
        if su == 0.0 && sy == 0.0 {
            let split = if lanes && s + 1 < self.segments {
                step
            } else {
                n
            };
            let (b0, b1) = buf.split_at_mut(split);
            for (((b, &uk), &yk), &w) in b0.iter_mut().zip(us).zip(ys).zip(self.window) {
                *b = Complex64::new((uk - mu) * w, (yk - my) * w);
            }
            if split < n {
                let (mut cu, mut cy) = ([0.0; LANES], [0.0; LANES]);
                let chunks = b1
                    .chunks_exact_mut(LANES)
                    .zip(us[split..].chunks_exact(LANES))
                    .zip(ys[split..].chunks_exact(LANES))
                    .zip(self.window[split..].chunks_exact(LANES));
                for (((b, uc), yc), wc) in chunks {
                    for l in 0..LANES {
                        b[l] = Complex64::new((uc[l] - mu) * wc[l], (yc[l] - my) * wc[l]);
                        cu[l] += uc[l];
                        cy[l] += yc[l];
                    }
                }
                *carry = Some(Carry {
                    seg: s + 1,
                    u: cu,
                    y: cy,
                });
            }
        } else {
            let c = (n as f64 - 1.0) / 2.0;
            for (k, (((b, &uk), &yk), &w)) in
                buf.iter_mut().zip(us).zip(ys).zip(self.window).enumerate()
            {
                let t = k as f64 - c;
                *b = Complex64::new((uk - mu - su * t) * w, (yk - my - sy * t) * w);
            }
        }
        self.fft.process_with_scratch(buf, scratch);
        pair_bins(buf, pp, pc, first, self.next(s));
        (buf[0], finite)
    }

    /// The layout of the group sums [`Segmenter::segment`] makes.
    pub(super) fn order(&self) -> Order {
        self.split.map_or(Order::Natural, Split8::order)
    }

    /// The samples the segment after `s` adds (fetched while `s` is paired).
    fn next(&self, s: usize) -> Option<(&[f64], &[f64])> {
        (s + 1 < self.segments).then(|| {
            let from = (s * self.step + self.n).min(self.u.len());
            let to = ((s + 1) * self.step + self.n).min(self.u.len());
            (&self.u[from..to], &self.y[from..to])
        })
    }
}

/// Add, for the bins `k = 1 ..= n/2` of one transformed segment `buf` (`z = Z_k`,
/// `r = Z_{n-k}`), `4 |U_k|^2 = |z + conj r|^2` and `4 |Y_k|^2 = |z - conj r|^2` to
/// `pp[2k]`, `pp[2k+1]` and `4 conj(U_k) Y_k` to `pc[k]`. With `S = z + r = (ur, yr)`
/// and `D = z - r = (-yi, ui)` (2 U = ur + i ui, 2 Y = yr + i yi):
/// `4|U|^2 = S0^2 + D1^2`, `4|Y|^2 = S1^2 + D0^2`, `4 conj(U) Y = (S0 S1 - D0 D1) -
/// i (S0 D0 + S1 D1)`. Two bins at a time with AVX2 (the `n - k` side loaded as a pair
/// and its halves swapped), else one at a time.
fn pair_bins(
    buf: &[Complex64],
    pp: &mut [f64],
    pc: &mut [Complex64],
    first: bool,
    next: Option<(&[f64], &[f64])>,
) {
    let n = buf.len();
    let nf = n / 2 + 1;
    assert!(pp.len() >= 2 * nf && pc.len() >= nf);
    let mut k = 1;
    #[cfg(target_arch = "x86_64")]
    {
        if std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma") {
            // SAFETY: the CPU has AVX2 and FMA; the lengths were checked above.
            k = unsafe {
                if first {
                    pair_bins_avx2::<true>(buf, pp, pc, next)
                } else {
                    pair_bins_avx2::<false>(buf, pp, pc, next)
                }
            };
        }
    }
    for k in k..nf {
        pair_one(buf[k], buf[n - k], k, first, pp, pc);
    }
}

/// One bin `k` of [`pair_bins`] from the packed bins `z` (at `k`) and `r` (at `n - k`):
/// `4|U|^2`, `4|Y|^2` into `pp[2k..2k + 2]` and `4 conj(U) Y` into `pc[k]`, stored when
/// `first`, else added (the scalar form of every pairing, here and in `split`).
#[inline(always)]
pub(super) fn pair_one(
    z: Complex64,
    r: Complex64,
    k: usize,
    first: bool,
    pp: &mut [f64],
    pc: &mut [Complex64],
) {
    let (s0, s1, d0, d1) = (z.re + r.re, z.im + r.im, z.re - r.re, z.im - r.im);
    let p = (s0 * s0 + d1 * d1, s1 * s1 + d0 * d0);
    let c = Complex64::new(s0 * s1 - d0 * d1, -(s0 * d0 + s1 * d1));
    if first {
        (pp[2 * k], pp[2 * k + 1], pc[k]) = (p.0, p.1, c);
    } else {
        pp[2 * k] += p.0;
        pp[2 * k + 1] += p.1;
        pc[k] += c;
    }
}

/// [`pair_bins`] two bins at a time (storing when `FIRST`, else adding), with a
/// prefetch of the next segment's new samples `next` spread over the loop; returns the
/// first bin it did not do.
///
/// # Safety
/// AVX2 and FMA must be available; `pp.len() >= 2 nf`, `pc.len() >= nf` with
/// `nf = buf.len() / 2 + 1`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn pair_bins_avx2<const FIRST: bool>(
    buf: &[Complex64],
    pp: &mut [f64],
    pc: &mut [Complex64],
    next: Option<(&[f64], &[f64])>,
) -> usize {
    use std::arch::x86_64::*;
    let n = buf.len();
    let nf = n / 2 + 1;
    // One 64-byte line of each signal per `every` pairs of bins.
    let (nu, ny) = next.unwrap_or((&[], &[]));
    let lines = nu.len().div_ceil(8);
    let every = (nf / 2).checked_div(lines).map_or(usize::MAX, |e| e.max(1));
    let (mut line, mut countdown) = (0, 1);
    let b = buf.as_ptr() as *const f64;
    let (ppp, pcp) = (pp.as_mut_ptr(), pc.as_mut_ptr() as *mut f64);
    let mut k = 1;
    while k + 1 < nf {
        // SAFETY: bins k, k+1 < nf <= n and n-k-1 >= n/2 - 1 >= 0 index `buf`; the
        // accumulators hold 2 nf and nf entries.
        unsafe {
            pair2_avx2::<FIRST>(
                b.add(2 * k),
                b.add(2 * (n - k - 1)),
                ppp.add(2 * k),
                pcp.add(2 * k),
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
        k += 2;
    }
    k
}

/// Two bins of the pairing with AVX2 (the same operations as [`pair_one`], two lanes
/// at a time): `z` at bins `k, k + 1`, `r` at their partners `n - k - 1, n - k` (loaded
/// as a pair and its halves swapped); `4|U|^2, 4|Y|^2` of both into `pp` (4 values),
/// `4 conj(U) Y` of both into `pc` (4 values: re, im, re, im), stored when `FIRST`,
/// else added. Shared by [`pair_bins_avx2`] and the split path's run pairing.
///
/// # Safety
/// AVX2 and FMA must be available; `z`, `r` must point at 4 readable f64 and `pp`, `pc`
/// at 4 writable (and, unless `FIRST`, readable) f64 each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline]
pub(super) unsafe fn pair2_avx2<const FIRST: bool>(
    z: *const f64,
    r: *const f64,
    pp: *mut f64,
    pc: *mut f64,
) {
    use std::arch::x86_64::*;
    let sign = _mm256_set_pd(-1.0, 1.0, -1.0, 1.0);
    // SAFETY: the caller's pointers hold 4 f64 each.
    unsafe {
        let zz = _mm256_loadu_pd(z);
        let rr = _mm256_loadu_pd(r);
        let w = _mm256_permute2f128_pd(rr, rr, 0x01);
        let s = _mm256_add_pd(zz, w);
        let d = _mm256_sub_pd(zz, w);
        let ssw = _mm256_permute_pd(s, 0b0101);
        let dsw = _mm256_permute_pd(d, 0b0101);
        // [S0^2 + D1^2, S1^2 + D0^2] per bin.
        let p = _mm256_fmadd_pd(s, s, _mm256_mul_pd(dsw, dsw));
        if FIRST {
            _mm256_storeu_pd(pp, p);
        } else {
            _mm256_storeu_pd(pp, _mm256_add_pd(_mm256_loadu_pd(pp), p));
        }
        // [S0 S1 - D0 D1, S0 D0 + S1 D1] per bin, the second negated.
        let re = _mm256_fmsub_pd(s, ssw, _mm256_mul_pd(d, dsw));
        let sd = _mm256_mul_pd(s, d);
        let im = _mm256_add_pd(sd, _mm256_permute_pd(sd, 0b0101));
        let c = _mm256_mul_pd(_mm256_blend_pd(re, im, 0b1010), sign);
        if FIRST {
            _mm256_storeu_pd(pc, c);
        } else {
            _mm256_storeu_pd(pc, _mm256_add_pd(_mm256_loadu_pd(pc), c));
        }
    }
}
