//! The DFT of one period (rustfft), planned once per period length; for a real signal of
//! even length `n`, the half spectrum by one complex DFT of `n / 2` ([`RealDft`]).

use std::sync::Arc;

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

/// Forward and inverse DFTs of one length, with their scratch space.
pub struct Spectrum {
    n: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    scratch: Vec<Complex64>,
    buf: Vec<Complex64>,
    real: Option<RealDft>,
}

impl Spectrum {
    /// DFTs of `n` points.
    pub fn new(n: usize) -> Spectrum {
        let mut p = FftPlanner::new();
        let fwd = p.plan_fft_forward(n);
        let inv = p.plan_fft_inverse(n);
        let len = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());
        Spectrum {
            n,
            fwd,
            inv,
            scratch: vec![Complex64::new(0.0, 0.0); len],
            buf: Vec::new(),
            real: None,
        }
    }

    /// Samples per period.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether the period is empty.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The real-signal transforms of this length (planned on first use); `None` for an
    /// odd length.
    pub fn real(&mut self) -> Option<&mut RealDft> {
        if self.n % 2 != 0 || self.n < 2 {
            return None;
        }
        let n = self.n;
        Some(self.real.get_or_insert_with(|| RealDft::new(n)))
    }

    /// The DFT of a real signal (all `n` bins).
    pub fn forward(&mut self, x: &[f64]) -> Vec<Complex64> {
        let mut b: Vec<Complex64> = x.iter().map(|&v| Complex64::new(v, 0.0)).collect();
        self.fwd.process_with_scratch(&mut b, &mut self.scratch);
        b
    }

    /// The DFTs of two real signals at once (`a + j b` in one transform).
    pub fn forward_pair(&mut self, a: &[f64], b: &[f64]) -> (Vec<Complex64>, Vec<Complex64>) {
        let n = self.n;
        let mut z: Vec<Complex64> = a
            .iter()
            .zip(b)
            .map(|(&x, &y)| Complex64::new(x, y))
            .collect();
        self.fwd.process_with_scratch(&mut z, &mut self.scratch);
        let mut fa = Vec::with_capacity(n);
        let mut fb = Vec::with_capacity(n);
        for k in 0..n {
            let zk = z[k];
            let zc = z[(n - k) % n].conj();
            fa.push(0.5 * (zk + zc));
            fb.push(Complex64::new(0.0, -0.5) * (zk - zc));
        }
        (fa, fb)
    }

    /// `y = IDFT(g(k, A_k, B_k))` for the DFTs `A`, `B` of two real signals, in place in
    /// `a`: one forward transform of `a + j b`, one inverse, no allocation after the first
    /// call. `g` must keep the spectrum Hermitian (a real-coefficient filter does).
    ///
    /// Bins `k` and `n - k` are split and mapped together in place (no second buffer, no
    /// division for the index), with the same arithmetic per bin as
    /// `A_k = (Z_k + conj Z_{n-k}) / 2`, `B_k = -j (Z_k - conj Z_{n-k}) / 2`.
    pub fn map_pair(
        &mut self,
        a: &mut [f64],
        b: &[f64],
        g: impl Fn(usize, Complex64, Complex64) -> Complex64,
    ) {
        let n = self.n;
        self.buf.clear();
        self.buf
            .extend(a.iter().zip(b).map(|(&x, &y)| Complex64::new(x, y)));
        self.fwd
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let split =
            |zk: Complex64, zc: Complex64| (0.5 * (zk + zc), Complex64::new(0.0, -0.5) * (zk - zc));
        let z = &mut self.buf;
        let (a0, b0) = split(z[0], z[0].conj());
        z[0] = g(0, a0, b0);
        for k in 1..n.div_ceil(2) {
            let j = n - k;
            let (zk, zj) = (z[k], z[j]);
            let (ak, bk) = split(zk, zj.conj());
            let (aj, bj) = split(zj, zk.conj());
            z[k] = g(k, ak, bk);
            z[j] = g(j, aj, bj);
        }
        if n % 2 == 0 {
            let m = n / 2;
            let (am, bm) = split(z[m], z[m].conj());
            z[m] = g(m, am, bm);
        }
        self.inv
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let s = 1.0 / n as f64;
        for (x, v) in a.iter_mut().zip(&self.buf) {
            *x = v.re * s;
        }
    }

    /// The real signal of a Hermitian spectrum (the imaginary rounding dropped).
    pub fn inverse(&mut self, x: &mut [Complex64]) -> Vec<f64> {
        self.inv.process_with_scratch(x, &mut self.scratch);
        let s = 1.0 / self.n as f64;
        x.iter().map(|v| v.re * s).collect()
    }
}

/// The DFT of a real signal of even length `n` as its `n / 2 + 1` non-negative bins,
/// and its inverse, each by one complex DFT of `m = n / 2` points: the even and odd
/// samples packed as `z_j = x_{2j} + j x_{2j+1}`, `Z = DFT_m(z)`, and
///
/// ```text
/// X_k = (Z_k + conj Z_{m-k}) / 2 - j W^k (Z_k - conj Z_{m-k}) / 2,   W = e^{-2 pi j / n}
/// ```
///
/// for `k = 0 ..= m` (`Z_m = Z_0`); the inverse undoes the same steps (Sorensen, Jones,
/// Heideman and Burrus 1987, "Real-valued fast Fourier transform algorithms", IEEE
/// Trans. ASSP 35(6)). Half the work of a complex DFT of `n`, and half the bins to map.
pub struct RealDft {
    m: usize,
    fwd: Arc<dyn Fft<f64>>,
    inv: Arc<dyn Fft<f64>>,
    /// `W^k`, `k = 0 ..= m / 2`.
    tw: Vec<Complex64>,
    scratch: Vec<Complex64>,
    buf: Vec<Complex64>,
}

impl RealDft {
    fn new(n: usize) -> RealDft {
        let m = n / 2;
        let mut p = FftPlanner::new();
        let fwd = p.plan_fft_forward(m);
        let inv = p.plan_fft_inverse(m);
        let len = fwd
            .get_inplace_scratch_len()
            .max(inv.get_inplace_scratch_len());
        let step = -2.0 * std::f64::consts::PI / n as f64;
        RealDft {
            m,
            fwd,
            inv,
            tw: (0..=m / 2)
                .map(|k| Complex64::from_polar(1.0, step * k as f64))
                .collect(),
            scratch: vec![Complex64::new(0.0, 0.0); len],
            buf: vec![Complex64::new(0.0, 0.0); m],
        }
    }

    /// Bins `0 ..= n / 2` of the DFT of `x` (`n` samples) into `out` (`n / 2 + 1`).
    pub fn forward(&mut self, x: &[f64], out: &mut [Complex64]) {
        let m = self.m;
        assert!(
            x.len() == 2 * m && out.len() == m + 1,
            "a real DFT of {} points",
            2 * m
        );
        for (z, p) in self.buf.iter_mut().zip(x.chunks_exact(2)) {
            *z = Complex64::new(p[0], p[1]);
        }
        self.fwd
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let z = &self.buf;
        let z0 = z[0];
        out[0] = Complex64::new(z0.re + z0.im, 0.0);
        out[m] = Complex64::new(z0.re - z0.im, 0.0);
        // Bins k and j = m - k together: with e = Z_k + conj Z_j, o = Z_k - conj Z_j and
        // W^j = -conj W^k, X_k = (e - j W^k o) / 2 and X_j = (conj e - j conj(W^k o)) / 2.
        for k in 1..=m / 2 {
            let j = m - k;
            let (zk, zj) = (z[k], z[j]);
            let (e, o) = (zk + zj.conj(), zk - zj.conj());
            let wo = self.tw[k] * o;
            out[k] = 0.5 * Complex64::new(e.re + wo.im, e.im - wo.re);
            out[j] = 0.5 * Complex64::new(e.re - wo.im, -e.im - wo.re);
        }
    }

    /// The real signal (`n` samples, into `out`) of the half spectrum `x` (`n / 2 + 1`
    /// bins; the imaginary parts of bins 0 and `n / 2`, which no real signal has, are
    /// dropped, as the real part of a full inverse drops them).
    pub fn inverse(&mut self, x: &[Complex64], out: &mut [f64]) {
        let m = self.m;
        assert!(
            x.len() == m + 1 && out.len() == 2 * m,
            "a real DFT of {} points",
            2 * m
        );
        let (x0, xm) = (x[0].re, x[m].re);
        self.buf[0] = Complex64::new(x0 + xm, x0 - xm);
        // Twice the DFTs of the even and odd samples, E = X_k + conj X_j and
        // O = conj(W^k) (X_k - conj X_j), packed as Z_k = E + j O; Z_j = conj E + j conj O.
        for k in 1..=m / 2 {
            let j = m - k;
            let (xk, xj) = (x[k], x[j]);
            let (e, d) = (xk + xj.conj(), xk - xj.conj());
            let o = self.tw[k].conj() * d;
            self.buf[k] = Complex64::new(e.re - o.im, e.im + o.re);
            self.buf[j] = Complex64::new(e.re + o.im, o.re - e.im);
        }
        self.inv
            .process_with_scratch(&mut self.buf, &mut self.scratch);
        let s = 0.5 / m as f64;
        for (p, z) in out.chunks_exact_mut(2).zip(&self.buf) {
            p[0] = z.re * s;
            p[1] = z.im * s;
        }
    }
}

/// The frequency of DFT bin `k` of `n` at period `ts_s`, negative above `n / 2`.
pub fn bin_hz(k: usize, n: usize, ts_s: f64) -> f64 {
    let k = k as f64;
    let n_f = n as f64;
    if k <= n_f / 2.0 {
        k / (n_f * ts_s)
    } else {
        (k - n_f) / (n_f * ts_s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_transform_splits_two_real_signals() {
        let n = 12;
        let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.7).sin()).collect();
        let b: Vec<f64> = (0..n)
            .map(|i| (i as f64 * 0.3).cos() + 0.1 * i as f64)
            .collect();
        let mut sp = Spectrum::new(n);
        let (fa, fb) = sp.forward_pair(&a, &b);
        let (ga, gb) = (sp.forward(&a), sp.forward(&b));
        for k in 0..n {
            assert!((fa[k] - ga[k]).norm() < 1e-12 && (fb[k] - gb[k]).norm() < 1e-12);
        }
        let mut c = a.clone();
        sp.map_pair(&mut c, &b, |_, x, y| x + 2.0 * y);
        for i in 0..n {
            assert!((c[i] - a[i] - 2.0 * b[i]).abs() < 1e-12);
        }
        let back = sp.inverse(&mut ga.clone());
        for i in 0..n {
            assert!((back[i] - a[i]).abs() < 1e-12);
        }
        assert_eq!(bin_hz(3, 12, 0.5), 0.5);
        assert_eq!(bin_hz(9, 12, 0.5), -0.5);
    }

    #[test]
    fn map_pair_is_the_split_map_and_inverse_bit_for_bit() {
        // The two-buffer form it replaced: split by `forward_pair`, map, `inverse`.
        for n in [2usize, 3, 12, 13, 1024, 4099] {
            let a: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() + 0.01).collect();
            let b: Vec<f64> = (0..n).map(|i| (i as f64 * 1.1).cos() * 1e-3).collect();
            let l: Vec<Complex64> = (0..n)
                .map(|k| Complex64::from_polar(0.5 + k as f64 * 1e-3, bin_hz(k, n, 1.0)))
                .collect();
            let g = |k: usize, x: Complex64, y: Complex64| 0.9 * (x + l[k] * y);
            let mut sp = Spectrum::new(n);
            let (fa, fb) = sp.forward_pair(&a, &b);
            let mut z: Vec<Complex64> = (0..n).map(|k| g(k, fa[k], fb[k])).collect();
            let want = sp.inverse(&mut z);
            let mut got = a.clone();
            sp.map_pair(&mut got, &b, g);
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "n {n}");
        }
    }

    #[test]
    fn real_dft_is_the_complex_dft_of_a_real_signal() {
        for n in [2usize, 4, 6, 12, 1000, 4096] {
            let x: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 0.37).sin() + 0.1 * (i as f64 * 2.9).cos() + 0.01)
                .collect();
            let mut sp = Spectrum::new(n);
            let full = sp.forward(&x);
            let scale = full.iter().fold(0.0f64, |a, v| a.max(v.norm()));
            let mut half = vec![Complex64::new(0.0, 0.0); n / 2 + 1];
            sp.real().unwrap().forward(&x, &mut half);
            for k in 0..=n / 2 {
                assert!((half[k] - full[k]).norm() <= 1e-14 * scale, "n {n} bin {k}");
            }
            assert!(half[0].im == 0.0 && half[n / 2].im == 0.0);
            // The inverse returns the signal, and drops what no real signal has.
            half[0].im = 3.0;
            half[n / 2].im = -2.0;
            let mut back = vec![0.0; n];
            sp.real().unwrap().inverse(&half, &mut back);
            for i in 0..n {
                assert!((back[i] - x[i]).abs() <= 1e-14 * scale, "n {n} sample {i}");
            }
        }
        assert!(Spectrum::new(13).real().is_none());
    }
}
