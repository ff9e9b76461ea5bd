//! The segment's FFT with its last radix-8 step done here, fused with the detrend and
//! the window, and its output left in row order (no transpose); the pairing of bins
//! `k`, `n - k` then reads the rows where the inner FFTs leave them.
//!
//! rustfft's AVX plan for `n = 2^p`, `p >= 10`, is a `MixedRadix8xn` step over the plan
//! of `m = n / 8` (avx_planner.rs: a 128/256/512 butterfly base, then radix 8s): column
//! butterflies of 8 with twiddles, the `m`-point FFTs of the 8 rows, a transpose. This
//! module does the column step with the same operations in the same order (so the same
//! bits; `split_fft_is_rustfft_bit_for_bit` checks it), reading the detrended, windowed
//! samples straight from the record, calls rustfft's plan of `m` on the rows, and skips
//! the transpose: row `r`, entry `l` holds `Z_{8 l + r}`. That saves two passes over a
//! 128 kB buffer per segment at the default 8192 (the packed segment written and read
//! back, the transpose read and written).
//!
//! The accumulators of the paired bins are then kept in a row layout too
//! ([`Order::Rows8`]): bins `8 l` (`l = 0 ..= m/2`) first, then each row `r = 1..8`'s
//! bins `8 l + r` (`l < m/2`); every bin's sum is the same additions as before.

use std::sync::Arc;

use num_complex::Complex64;
use rustfft::Fft;

/// Where bin `k` (`0 ..= n/2`) of a group's sums is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) enum Order {
    /// At `k`.
    #[default]
    Natural,
    /// The row layout of a [`Split8`] with rows of `m`.
    Rows8 { m: usize },
}

impl Order {
    /// The index of bin `k`.
    #[inline(always)]
    pub(super) fn pos(self, k: usize) -> usize {
        match self {
            Order::Natural => k,
            Order::Rows8 { m } => {
                let (l, r) = (k / 8, k % 8);
                if r == 0 { l } else { at(m, r) + l }
            }
        }
    }
}

/// How a segment is detrended before the window: `x - mean - slope t` with `t` the
/// sample index about the segment centre (`slope` 0: the constant alone).
#[derive(Debug, Clone, Copy)]
pub(super) struct Trend {
    pub(super) mu: f64,
    pub(super) su: f64,
    pub(super) my: f64,
    pub(super) sy: f64,
}

/// Complex entries between the starts of two rows of the column step's output: a row
/// plus two cache lines, so that the 8 rows' entries at one column fall into different
/// L1 sets (rows of 16 kB would all share one).
fn row_stride(m: usize) -> usize {
    m + 8
}

/// The FFT of `n = 8 m` points as its last radix-8 step plus rustfft's plan of `m`.
pub(super) struct Split8 {
    inner: Arc<dyn Fft<f64>>,
    m: usize,
    /// Per pair of columns, the twiddles of rows 1..8 as rustfft's
    /// `make_mixedradix_twiddle_chunk`, with their real and imaginary parts already
    /// duplicated as its `mul_complex` does first (`[re, re, re', re', im, im, im', im']`).
    twiddles: Vec<[f64; 4]>,
    /// The window in the order the column step reads it: per block of 8 columns, the
    /// 8 rows' 8 coefficients.
    window: Vec<f64>,
}

impl Split8 {
    /// The split for `n` (and its `window`), when rustfft's plan for `n` is known to
    /// end in this step (AVX and FMA present, `n` a power of two of at least 1024);
    /// else `None`.
    pub(super) fn new(
        n: usize,
        window: &[f64],
        planner: &mut rustfft::FftPlanner<f64>,
    ) -> Option<Split8> {
        #[cfg(target_arch = "x86_64")]
        {
            if !(n.is_power_of_two() && n >= 1024 && window.len() == n)
                || !std::is_x86_feature_detected!("avx")
                || !std::is_x86_feature_detected!("fma")
            {
                return None;
            }
            let m = n / 8;
            let tw = |i: usize| {
                // rustfft's twiddles::compute_twiddle, forward.
                let angle = -2f64 * std::f64::consts::PI / n as f64 * i as f64;
                (angle.cos(), angle.sin())
            };
            let mut twiddles = Vec::with_capacity(m / 2 * 7);
            for x in 0..m / 2 {
                for y in 1..8 {
                    let (a, b) = (tw(y * 2 * x), tw(y * (2 * x + 1)));
                    twiddles.push([a.0, a.1, b.0, b.1]);
                }
            }
            let mut tiled = Vec::with_capacity(n);
            for x in 0..m / 8 {
                for i in 0..8 {
                    tiled.extend_from_slice(&window[8 * x + m * i..8 * x + m * i + 8]);
                }
            }
            Some(Split8 {
                inner: planner.plan_fft_forward(m),
                m,
                twiddles,
                window: tiled,
            })
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let _ = (n, window, planner);
            None
        }
    }

    /// The layout of the sums this split's pairing makes.
    pub(super) fn order(&self) -> Order {
        Order::Rows8 { m: self.m }
    }

    /// Scratch [`Split8::segment`] needs.
    pub(super) fn scratch_len(&self) -> usize {
        self.inner.get_outofplace_scratch_len()
    }

    /// The column step's output buffer [`Split8::segment`] needs.
    pub(super) fn buf_len(&self) -> usize {
        8 * row_stride(self.m)
    }

    /// The segment `us`, `ys` (`n` samples each) detrended, windowed and transformed:
    /// `out` holds `Z` in row order (`buf` is work space, [`Split8::buf_len`] long).
    #[cfg(test)]
    fn transform(
        &self,
        (us, ys): (&[f64], &[f64]),
        t: Trend,
        buf: &mut [Complex64],
        out: &mut [Complex64],
        scratch: &mut [Complex64],
    ) {
        let (m, ms) = (self.m, row_stride(self.m));
        self.columns(us, ys, t, buf);
        for r in 0..8 {
            self.inner.process_outofplace_with_scratch(
                &mut buf[r * ms..r * ms + m],
                &mut out[r * m..(r + 1) * m],
                scratch,
            );
        }
    }

    /// rustfft's `MixedRadix8xnAvx::perform_column_butterflies` on the detrended,
    /// windowed samples (computed as segments.rs computes them: `(x - mean) w`, or
    /// `(x - mean - slope t) w` when `LINEAR`), written to `buf` (rows
    /// [`row_stride`] apart). Eight columns at a time: each row's eight samples (a
    /// cache line of `u` and of `y`) are read at once, detrended, windowed and packed
    /// into a small tile, then the four pairs of columns are transformed from there.
    ///
    /// # Safety
    /// AVX and FMA must be available; `us`, `ys` `8 m` long, `buf` [`Split8::buf_len`].
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,fma")]
    unsafe fn columns_avx<const LINEAR: bool>(
        &self,
        us: &[f64],
        ys: &[f64],
        t: Trend,
        buf: &mut [Complex64],
    ) {
        use std::arch::x86_64::*;
        let (m, ms) = (self.m, row_stride(self.m));
        let c = ((8 * m) as f64 - 1.0) / 2.0;
        let (mu, my) = (_mm256_set1_pd(t.mu), _mm256_set1_pd(t.my));
        let (su, sy) = (_mm256_set1_pd(t.su), _mm256_set1_pd(t.sy));
        let (up, yp, wp) = (us.as_ptr(), ys.as_ptr(), self.window.as_ptr());
        let out = buf.as_mut_ptr() as *mut f64;
        // tile[i][h]: row i's columns 4h .. 4h + 4 of the block, interleaved as
        // [a0 b0 a2 b2], [a1 b1 a3 b3] (whole vectors, so that the halves read back
        // below are forwarded from the stores).
        let mut tile = [[[_mm256_setzero_pd(); 2]; 2]; 8];
        for (x, tw) in self.twiddles.chunks_exact(28).enumerate() {
            let j0 = 8 * x;
            for (i, row) in tile.iter_mut().enumerate() {
                let j = j0 + m * i;
                for h in 0..2 {
                    // SAFETY: `j + 4 h + 3 < 8 m`, the length of `us` and `ys`; the
                    // tiled window holds the block's 64 coefficients at `64 x`.
                    unsafe {
                        let w = _mm256_loadu_pd(wp.add(64 * x + 8 * i + 4 * h));
                        let k = j + 4 * h;
                        let mut a = _mm256_sub_pd(_mm256_loadu_pd(up.add(k)), mu);
                        let mut b = _mm256_sub_pd(_mm256_loadu_pd(yp.add(k)), my);
                        if LINEAR {
                            // `k as f64 - c` for k .. k + 4, as segments.rs.
                            let tk = _mm256_set_pd(
                                (k + 3) as f64 - c,
                                (k + 2) as f64 - c,
                                (k + 1) as f64 - c,
                                k as f64 - c,
                            );
                            a = _mm256_sub_pd(a, _mm256_mul_pd(su, tk));
                            b = _mm256_sub_pd(b, _mm256_mul_pd(sy, tk));
                        }
                        let (a, b) = (_mm256_mul_pd(a, w), _mm256_mul_pd(b, w));
                        row[h] = [_mm256_unpacklo_pd(a, b), _mm256_unpackhi_pd(a, b)];
                    }
                }
            }
            for q in 0..4 {
                let j = j0 + 2 * q;
                let tw = &tw[7 * q..7 * q + 7];
                // [a0 b0 a1 b1] (q even), [a2 b2 a3 b3] (q odd) of columns 4 (q / 2) ..
                let rows = std::array::from_fn(|i| {
                    let [l, h] = tile[i][q / 2];
                    if q % 2 == 0 {
                        _mm256_permute2f128_pd(l, h, 0x20)
                    } else {
                        _mm256_permute2f128_pd(l, h, 0x31)
                    }
                });
                // SAFETY: AVX and FMA are available (the caller's contract).
                let o = unsafe { butterfly8(rows) };
                // SAFETY: `ms i + j + 1 < 8 ms` complex entries of `buf`.
                unsafe {
                    _mm256_storeu_pd(out.add(2 * j), o[0]);
                    for i in 1..8 {
                        let t = _mm256_loadu_pd(tw[i - 1].as_ptr());
                        let (tr, ti) = (_mm256_movedup_pd(t), _mm256_permute_pd(t, 0x0F));
                        _mm256_storeu_pd(out.add(2 * (j + ms * i)), mul_complex(tr, ti, o[i]));
                    }
                }
            }
        }
    }

    /// The segment `us`, `ys` detrended, windowed, transformed and its bins paired into
    /// the sums `pp`, `pc` in [`Order::Rows8`] (stored when `first`, else added), as
    /// segments.rs's `pair_bins` does per bin. The rows are transformed two at a time,
    /// `r` and `8 - r` (whose bins pair up), into `rows` (`2 m` long) and paired while
    /// they are in the L1 cache; the next segment's new samples `next` are prefetched on
    /// the way. Returns `Z_0`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn segment(
        &self,
        (us, ys): (&[f64], &[f64]),
        t: Trend,
        buf: &mut [Complex64],
        rows: &mut [Complex64],
        scratch: &mut [Complex64],
        (pp, pc): (&mut [f64], &mut [Complex64]),
        first: bool,
        next: Option<(&[f64], &[f64])>,
    ) -> Complex64 {
        let (m, ms) = (self.m, row_stride(self.m));
        let half = m / 2;
        assert!(rows.len() == 2 * m);
        assert!(pp.len() >= 2 * (4 * m + 1) && pc.len() > 4 * m);
        self.columns(us, ys, t, buf);
        let (nu, ny) = next.unwrap_or((&[], &[]));
        let per_row = nu.len().div_ceil(8);
        let mut z0 = Complex64::new(0.0, 0.0);
        for (a, b) in [(0, 0), (4, 4), (1, 7), (2, 6), (3, 5)] {
            let (ra, rb) = rows.split_at_mut(m);
            let row = |r: usize| r * ms..r * ms + m;
            self.inner
                .process_outofplace_with_scratch(&mut buf[row(a)], ra, scratch);
            if b != a {
                self.inner
                    .process_outofplace_with_scratch(&mut buf[row(b)], rb, scratch);
            }
            // Row 0: bins 8 l, l = 1 ..= m/2, partner 8 (m - l): entry m - l of row 0;
            // row r > 0: bins 8 l + r, l < m/2, partner entry m - 1 - l of row 8 - r
            // (in `rows`: row a at 0, row b at m).
            let runs = if a == 0 {
                z0 = rows[0];
                [Some((0, 1, m - 1, 1)), None]
            } else if a == b {
                [Some((a, 0, m - 1, at(m, a))), None]
            } else {
                [
                    Some((a, 0, 2 * m - 1, at(m, a))),
                    Some((b, m, m - 1, at(m, b))),
                ]
            };
            for (r, from, partner, at) in runs.into_iter().flatten() {
                let lo = (r * per_row).min(nu.len());
                let hi = ((r + 1) * per_row).min(nu.len());
                pair_run(
                    rows,
                    from,
                    partner,
                    half,
                    &mut pp[2 * at..2 * (at + half)],
                    &mut pc[at..at + half],
                    first,
                    (&nu[lo..hi], &ny[lo..hi]),
                );
            }
        }
        z0
    }

    /// The column step (fused with the detrend and window) into `buf`.
    fn columns(&self, us: &[f64], ys: &[f64], t: Trend, buf: &mut [Complex64]) {
        let n = 8 * self.m;
        assert!(us.len() == n && ys.len() == n && buf.len() == self.buf_len());
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `new` returned a split only with AVX and FMA present; the lengths are
        // checked above.
        unsafe {
            if t.su == 0.0 && t.sy == 0.0 {
                self.columns_avx::<false>(us, ys, t, buf);
            } else {
                self.columns_avx::<true>(us, ys, t, buf);
            }
        }
    }
}

/// Where row `r > 0`'s paired bins start in [`Order::Rows8`] with rows of `m`.
fn at(m: usize, r: usize) -> usize {
    m / 2 + 1 + (r - 1) * (m / 2)
}

/// The radix-8 column butterfly, as rustfft's `AvxVector::column_butterfly8` for
/// `__m256d` (forward), operation for operation.
///
/// # Safety
/// AVX must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
unsafe fn butterfly8(rows: [std::arch::x86_64::__m256d; 8]) -> [std::arch::x86_64::__m256d; 8] {
    use std::arch::x86_64::*;
    let rot = _mm256_set_pd(0.0, -0.0, 0.0, -0.0);
    let rotate90 = |v: __m256d| _mm256_permute_pd(_mm256_xor_pd(v, rot), 0x05);
    let bf2 = |a: __m256d, b: __m256d| (_mm256_add_pd(a, b), _mm256_sub_pd(a, b));
    let bf4 = |r: [__m256d; 4]| {
        let (mid0, mid2) = bf2(r[0], r[2]);
        let (mid1, mid3) = bf2(r[1], r[3]);
        let mid3 = rotate90(mid3);
        let (o0, o1) = bf2(mid0, mid1);
        let (o2, o3) = bf2(mid2, mid3);
        [o0, o2, o1, o3]
    };
    let h = _mm256_set1_pd(0.5f64.sqrt());
    let mid0 = bf4([rows[0], rows[2], rows[4], rows[6]]);
    let mut mid1 = bf4([rows[1], rows[3], rows[5], rows[7]]);
    mid1[1] = _mm256_mul_pd(h, _mm256_add_pd(rotate90(mid1[1]), mid1[1]));
    mid1[2] = rotate90(mid1[2]);
    mid1[3] = _mm256_mul_pd(h, _mm256_sub_pd(rotate90(mid1[3]), mid1[3]));
    let (o0, o1) = bf2(mid0[0], mid1[0]);
    let (o2, o3) = bf2(mid0[1], mid1[1]);
    let (o4, o5) = bf2(mid0[2], mid1[2]);
    let (o6, o7) = bf2(mid0[3], mid1[3]);
    [o0, o2, o4, o6, o1, o3, o5, o7]
}

/// rustfft's `AvxVector::mul_complex` of the twiddles `left` (given as its duplicated
/// real and imaginary parts `lr`, `li`) and `right`.
///
/// # Safety
/// AVX and FMA must be available.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,fma")]
#[inline]
unsafe fn mul_complex(
    lr: std::arch::x86_64::__m256d,
    li: std::arch::x86_64::__m256d,
    right: std::arch::x86_64::__m256d,
) -> std::arch::x86_64::__m256d {
    use std::arch::x86_64::*;
    let rs = _mm256_permute_pd(right, 0x05);
    _mm256_fmaddsub_pd(lr, right, _mm256_mul_pd(li, rs))
}

/// Pair `len` bins: bin `i` at `z[from + i]` with its partner at `z[partner - i]`,
/// into `pp[2 i]`, `pp[2 i + 1]`, `pc[i]` (the formulas of segments.rs's `pair_bins`);
/// the lines of `next` prefetched on the way.
#[allow(clippy::too_many_arguments)]
fn pair_run(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::white_noise;
    use crate::spectra::Window;

    /// The split's output in row order is rustfft's FFT of the detrended, windowed
    /// segment bit for bit (the sizes the split takes, the constant and linear trend).
    #[test]
    fn split_fft_is_rustfft_bit_for_bit() {
        for n in [1024usize, 2048, 4096, 8192, 16384] {
            let mut planner = rustfft::FftPlanner::new();
            let w = Window::Hann.coefficients(n);
            let Some(split) = Split8::new(n, &w, &mut planner) else {
                return; // no AVX + FMA here: the split is never used
            };
            let fft = planner.plan_fft_forward(n);
            let u = white_noise(n, 1.0, 3);
            let y: Vec<f64> = white_noise(n, 0.2, 4).iter().map(|e| e + 5.0).collect();
            let c = (n as f64 - 1.0) / 2.0;
            for t in [
                Trend {
                    mu: 0.013,
                    su: 0.0,
                    my: 5.002,
                    sy: 0.0,
                },
                Trend {
                    mu: 0.013,
                    su: 1e-4,
                    my: 5.002,
                    sy: -3e-5,
                },
            ] {
                let mut want: Vec<Complex64> = (0..n)
                    .map(|k| {
                        let tk = k as f64 - c;
                        if t.su == 0.0 && t.sy == 0.0 {
                            Complex64::new((u[k] - t.mu) * w[k], (y[k] - t.my) * w[k])
                        } else {
                            Complex64::new(
                                (u[k] - t.mu - t.su * tk) * w[k],
                                (y[k] - t.my - t.sy * tk) * w[k],
                            )
                        }
                    })
                    .collect();
                fft.process(&mut want);
                let zero = Complex64::new(0.0, 0.0);
                let (mut buf, mut out) = (vec![zero; split.buf_len()], vec![zero; n]);
                let mut scratch = vec![zero; split.scratch_len()];
                split.transform((&u, &y), t, &mut buf, &mut out, &mut scratch);
                let m = n / 8;
                for k in 0..n {
                    let got = out[(k % 8) * m + k / 8];
                    assert!(
                        got.re.to_bits() == want[k].re.to_bits()
                            && got.im.to_bits() == want[k].im.to_bits(),
                        "n {n}, bin {k}: {got} vs {}",
                        want[k]
                    );
                }
            }
        }
    }

    /// [`Order::Rows8`] places the bins `0 ..= n/2` on `0 ..= n/2`, one each.
    #[test]
    fn row_order_is_a_permutation() {
        let m = 128;
        let order = Order::Rows8 { m };
        let mut seen = vec![false; 4 * m + 1];
        for k in 0..=4 * m {
            let p = order.pos(k);
            assert!(!seen[p], "bin {k}");
            seen[p] = true;
        }
        assert_eq!(order.pos(0), 0);
    }
}
