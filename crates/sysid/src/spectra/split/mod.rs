//! The segment's FFT with its last radix-8 step (two, for `n >= 8192`) done here, the
//! first fused with the detrend and the window, and the output left where the row FFTs
//! leave it (no transposes); the pairing of bins `k`, `n - k` reads it there.
//!
//! rustfft's AVX plan for `n = 2^p`, `p >= 10`, is a `MixedRadix8xn` step over the plan
//! of `m = n / 8` (avx_planner.rs: a 128/256/512 butterfly base, then radix 8s): column
//! butterflies of 8 with twiddles, the `m`-point FFTs of the 8 rows, a transpose; for
//! `p >= 13` the plan of `m` is such a step again. This module does the column steps
//! with the same operations in the same order (so the same bits;
//! `split_fft_is_rustfft_bit_for_bit` checks it), the first reading the detrended,
//! windowed samples straight from the record, calls rustfft's plan of `m` (or `m / 8`)
//! on the rows, and skips the transposes. At the default 8192 that saves the packed
//! segment written and read back, and the two transposes (four passes over 128 kB per
//! segment); the rows `r`, `8 - r` are transformed together and paired at once.
//!
//! The sums of the paired bins are kept in the same order ([`Order::Runs`]); every
//! bin's sum is the same additions as before.

use std::sync::Arc;

use num_complex::Complex64;
use rustfft::Fft;

mod pair;
use pair::{Run, pair_runs};

/// Where bin `k` (`0 ..= n/2`) of a group's sums is stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) enum Order {
    /// At `k`.
    #[default]
    Natural,
    /// The runs of a [`Split8`]: bin `k = 2^shift l + q` at `l` in run `q`; run 0
    /// holds `l = 0 ..= half` (bins 0 and `n/2` included), the others `l < half`.
    Runs { shift: u32, half: usize },
}

impl Order {
    /// The index of bin `k`.
    #[inline(always)]
    pub(super) fn pos(self, k: usize) -> usize {
        match self {
            Order::Natural => k,
            Order::Runs { shift, half } => {
                let (l, q) = (k >> shift, k & ((1 << shift) - 1));
                if q == 0 { l } else { at(half, q) + l }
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

/// The FFT of `n = 8 m` points as its last radix-8 step plus rustfft's plan of `m`;
/// for `n >= 8192` (where rustfft's plan of `m` is itself a radix-8 step over the plan
/// of `m / 8`) that step too is done here, in place per row, and its transpose skipped.
pub(super) struct Split8 {
    /// rustfft's plan of `m` (one level) or of `m / 8` (two).
    inner: Arc<dyn Fft<f64>>,
    m: usize,
    /// Per pair of columns, the twiddles of rows 1..8 as rustfft's
    /// `make_mixedradix_twiddle_chunk` (`[re, im, re', im']`).
    twiddles: Vec<[f64; 4]>,
    /// The same for the second level (length `m`); empty with one level.
    twiddles2: Vec<[f64; 4]>,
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
            let applies = n.is_power_of_two() && n >= 1024 && window.len() == n;
            if !(applies
                && std::is_x86_feature_detected!("avx")
                && std::is_x86_feature_detected!("fma"))
            {
                return None;
            }
            let m = n / 8;
            let two = n >= 8192;
            let twiddles = |len: usize| {
                let tw = |i: usize| {
                    // rustfft's twiddles::compute_twiddle, forward.
                    let angle = -2f64 * std::f64::consts::PI / len as f64 * i as f64;
                    (angle.cos(), angle.sin())
                };
                let mut t = Vec::with_capacity(len / 16 * 7);
                for x in 0..len / 16 {
                    for y in 1..8 {
                        let (a, b) = (tw(y * 2 * x), tw(y * (2 * x + 1)));
                        t.push([a.0, a.1, b.0, b.1]);
                    }
                }
                t
            };
            let mut tiled = Vec::with_capacity(n);
            for x in 0..m / 8 {
                for i in 0..8 {
                    tiled.extend_from_slice(&window[8 * x + m * i..8 * x + m * i + 8]);
                }
            }
            Some(Split8 {
                inner: planner.plan_fft_forward(if two { m / 8 } else { m }),
                m,
                twiddles: twiddles(n),
                twiddles2: if two { twiddles(m) } else { Vec::new() },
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
        if self.two_level() {
            Order::Runs {
                shift: 6,
                half: self.m / 16,
            }
        } else {
            Order::Runs {
                shift: 3,
                half: self.m / 2,
            }
        }
    }

    fn two_level(&self) -> bool {
        !self.twiddles2.is_empty()
    }

    /// Scratch [`Split8::segment`] needs.
    pub(super) fn scratch_len(&self) -> usize {
        if self.two_level() {
            self.inner.get_inplace_scratch_len()
        } else {
            self.inner.get_outofplace_scratch_len()
        }
    }

    /// The column step's output buffer [`Split8::segment`] needs.
    pub(super) fn buf_len(&self) -> usize {
        8 * row_stride(self.m)
    }

    /// The segment `us`, `ys` (`n` samples each) detrended, windowed and transformed
    /// into `out` (`n` long, natural order; `buf` is work space, [`Split8::buf_len`]).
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
        let mut row = vec![Complex64::new(0.0, 0.0); m];
        for r in 0..8 {
            let b = &mut buf[r * ms..r * ms + m];
            if self.two_level() {
                self.rows(b, scratch);
                // Sub-row r2, entry l2: entry 8 l2 + r2 of the row's FFT, bin 8 (8 l2 + r2) + r.
                let mm = m / 8;
                for (i, z) in b.iter().enumerate() {
                    out[8 * (8 * (i % mm) + i / mm) + r] = *z;
                }
            } else {
                self.inner
                    .process_outofplace_with_scratch(b, &mut row, scratch);
                for (l, z) in row.iter().enumerate() {
                    out[8 * l + r] = *z;
                }
            }
        }
    }

    /// The second level on one row (`m` entries, in place): rustfft's radix-8 column
    /// step over sub-rows of `m / 8`, then its plan of `m / 8` on each sub-row; the
    /// transpose that would follow is skipped (sub-row `r2`, entry `l2` holds entry
    /// `8 l2 + r2` of the row's FFT).
    fn rows(&self, row: &mut [Complex64], scratch: &mut [Complex64]) {
        assert!(self.two_level() && row.len() == self.m);
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `new` made a split only with AVX and FMA present; the length is
        // checked above.
        unsafe {
            self.columns2_avx(row);
        }
        self.inner.process_with_scratch(row, scratch);
    }

    /// rustfft's `MixedRadix8xnAvx::perform_column_butterflies` on one row, in place.
    ///
    /// # Safety
    /// AVX and FMA must be available; `row` `m` long.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx,fma")]
    unsafe fn columns2_avx(&self, row: &mut [Complex64]) {
        use std::arch::x86_64::*;
        let mm = self.m / 8;
        let p = row.as_mut_ptr() as *mut f64;
        for (x, tw) in self.twiddles2.chunks_exact(7).enumerate() {
            let j = 2 * x;
            // SAFETY: `j + mm i + 1 < m`, the length of `row`.
            unsafe {
                let rows = std::array::from_fn(|i| _mm256_loadu_pd(p.add(2 * (j + mm * i))));
                let o = butterfly8(rows);
                _mm256_storeu_pd(p.add(2 * j), o[0]);
                for i in 1..8 {
                    let t = _mm256_loadu_pd(tw[i - 1].as_ptr());
                    let (tr, ti) = (_mm256_movedup_pd(t), _mm256_permute_pd(t, 0x0F));
                    _mm256_storeu_pd(p.add(2 * (j + mm * i)), mul_complex(tr, ti, o[i]));
                }
            }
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
    /// the sums `pp`, `pc` in [`Split8::order`] (stored when `first`, else added), as
    /// segments.rs's `pair_bins` does per bin. The rows are transformed two at a time,
    /// `r` and `8 - r` (whose bins pair up), and paired while they are in the L1 cache
    /// (one level: into `rows`, `2 m` long; two: in place in `buf`); the next segment's
    /// new samples `next` are prefetched on the way. Returns `Z_0`.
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
        assert!(pp.len() >= 2 * (4 * m + 1) && pc.len() > 4 * m);
        self.columns(us, ys, t, buf);
        let (nu, ny) = next.unwrap_or((&[], &[]));
        let two = self.two_level();
        // Runs of `half` bins: one per row (one level) or per sub-row (two).
        let (runs, half) = if two { (64, m / 16) } else { (8, m / 2) };
        let per_run = nu.len().div_ceil(runs);
        let mut done = 0;
        let mut z0 = Complex64::new(0.0, 0.0);
        // Run `q`'s place in the sums: run 0 starts at bin 1 (`l = 1 ..= half`), the
        // others at `l = 0`.
        let run = |from: usize, partner: usize, q: usize| Run {
            from,
            partner,
            at: if q == 0 { 1 } else { at(half, q) },
        };
        for (a, b) in [(0, 0), (4, 4), (1, 7), (2, 6), (3, 5)] {
            let row = |r: usize| r * ms..r * ms + m;
            let mut list = [Run::default(); 16];
            let mut len = 0;
            let z: &[Complex64] = if two {
                // Sub-row r2 of row a: bins 64 l2 + 8 r2 + a, partner 64 (mm - 1 - l2)
                // + 8 (7 - r2) + b: sub-row 7 - r2 of row b, entry mm - 1 - l2 (row 0:
                // sub-row 8 - r2; its sub-row 0 pairs with itself, from entry 1).
                let mm = m / 8;
                self.rows(&mut buf[row(a)], scratch);
                if b != a {
                    self.rows(&mut buf[row(b)], scratch);
                }
                let pairs: &[(usize, usize)] = if a == b { &[(a, a)] } else { &[(a, b), (b, a)] };
                for &(r, p) in pairs {
                    for r2 in 0..8 {
                        let q = 8 * r2 + r;
                        list[len] = if q == 0 {
                            run(1, mm - 1, 0)
                        } else if r == 0 {
                            run(r2 * mm, (8 - r2) * mm + mm - 1, q)
                        } else {
                            run(r * ms + r2 * mm, p * ms + (7 - r2) * mm + mm - 1, q)
                        };
                        len += 1;
                    }
                }
                z0 = buf[0];
                buf
            } else {
                // Row 0: bins 8 l, l = 1 ..= m/2, partner entry m - l of row 0; row
                // r > 0: bins 8 l + r, l < m/2, partner entry m - 1 - l of row 8 - r
                // (in `rows`: row a at 0, row b at m).
                let (ra, rb) = rows.split_at_mut(m);
                self.inner
                    .process_outofplace_with_scratch(&mut buf[row(a)], ra, scratch);
                if b != a {
                    self.inner
                        .process_outofplace_with_scratch(&mut buf[row(b)], rb, scratch);
                }
                if a == 0 {
                    z0 = rows[0];
                    list[0] = run(1, m - 1, 0);
                    len = 1;
                } else if a == b {
                    list[0] = run(0, m - 1, a);
                    len = 1;
                } else {
                    list[0] = run(0, 2 * m - 1, a);
                    list[1] = run(m, m - 1, b);
                    len = 2;
                }
                rows
            };
            let lo = (done * per_run).min(nu.len());
            let hi = ((done + len) * per_run).min(nu.len());
            done += len;
            let sums = (&mut pp[..], &mut pc[..]);
            pair_runs(
                z,
                &list[..len],
                half,
                sums,
                first,
                (&nu[lo..hi], &ny[lo..hi]),
            );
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

/// Where run `q > 0` starts in [`Order::Runs`] with runs of `half`.
fn at(half: usize, q: usize) -> usize {
    half + 1 + (q - 1) * half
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

#[cfg(test)]
mod tests;
