//! Filters and the tall-skinny QR run piece by piece, so that a long record costs
//! memory in proportion to one piece, not to the record.
//!
//! [`Filter`] is `plant::signal::filter_into` with its state kept between pieces: the
//! same recursion (direct form II transposed) and the same arithmetic, so the output of
//! the pieces is, bit for bit, that of the whole signal at once. [`PieceQr`] takes the
//! rows of a matrix in the pieces of [`PIECE_ROWS`] that [`qr_columns`] cuts them into
//! and combines the factors as it does, so its result is [`qr_columns`]'s, bit for bit.
//!
//! [`qr_columns`]: super::qr_columns

use super::{PIECE_ROWS, QrAccumulator, Triangular};

/// `y = (b / a) x` over consecutive pieces of `x`, from rest.
#[derive(Debug, Clone)]
pub(crate) struct Filter {
    b: Vec<f64>,
    a: Vec<f64>,
    z: Vec<f64>,
    /// The input delay run before the filter (a numerator with `k >= 2` leading zeros
    /// is `q^-(k-1)` followed by the filter with one, as in `filter_into`): its last
    /// `shift` inputs, oldest first.
    delay: Vec<f64>,
    shift: usize,
    /// Samples of the delay's initial zeros still to come out (they are zeros, not
    /// run through the recursion, as in `filter_into`).
    idle: usize,
    scratch: Vec<f64>,
}

impl Filter {
    /// The filter `b / a` at rest (`a[0]` nonzero).
    pub(crate) fn new(b: &[f64], a: &[f64]) -> Filter {
        let lead = b.iter().take_while(|v| **v == 0.0).count();
        let shift = if lead >= 2 && lead < b.len() {
            lead - 1
        } else {
            0
        };
        let (b, a) = plant::signal::normalized(&b[shift..], a);
        Filter {
            z: vec![0.0; b.len() - 1],
            b,
            a,
            delay: vec![0.0; shift],
            shift,
            idle: shift,
            scratch: Vec::new(),
        }
    }

    /// Filter the next piece `x` into `y` (same length).
    pub(crate) fn run(&mut self, x: &[f64], y: &mut [f64]) {
        assert_eq!(x.len(), y.len(), "Filter::run: output length");
        if self.shift == 0 {
            self.recur(x, y);
            return;
        }
        // The delayed input: the held samples, then x; the last `shift` are held.
        let mut d = std::mem::take(&mut self.scratch);
        d.clear();
        d.extend_from_slice(&self.delay);
        d.extend_from_slice(x);
        let l = x.len();
        let idle = self.idle.min(l);
        y[..idle].fill(0.0);
        self.idle -= idle;
        self.recur(&d[idle..l], &mut y[idle..]);
        self.delay.copy_from_slice(&d[l..]);
        self.scratch = d;
    }

    /// Two filters with the same coefficients on two signals, their recursions
    /// interleaved (as `plant::signal::filter2`: the loop is not bound by the latency
    /// of one); each output is that of its own [`Filter::run`].
    pub(crate) fn run_pair(
        f1: &mut Filter,
        f2: &mut Filter,
        (x1, y1): (&[f64], &mut [f64]),
        (x2, y2): (&[f64], &mut [f64]),
    ) {
        let same = f1.shift == 0 && f2.shift == 0 && f1.b == f2.b && f1.a == f2.a;
        if !same || x1.len() != x2.len() {
            f1.run(x1, y1);
            f2.run(x2, y2);
            return;
        }
        assert!(
            y1.len() == x1.len() && y2.len() == x2.len(),
            "run_pair: lengths"
        );
        match f1.z.len() {
            1 => pair_m::<1>(f1, f2, x1, x2, y1, y2),
            2 => pair_m::<2>(f1, f2, x1, x2, y1, y2),
            3 => pair_m::<3>(f1, f2, x1, x2, y1, y2),
            4 => pair_m::<4>(f1, f2, x1, x2, y1, y2),
            5 => pair_m::<5>(f1, f2, x1, x2, y1, y2),
            6 => pair_m::<6>(f1, f2, x1, x2, y1, y2),
            7 => pair_m::<7>(f1, f2, x1, x2, y1, y2),
            8 => pair_m::<8>(f1, f2, x1, x2, y1, y2),
            _ => {
                f1.run(x1, y1);
                f2.run(x2, y2);
            }
        }
    }

    fn recur(&mut self, x: &[f64], y: &mut [f64]) {
        match self.z.len() {
            0 => {
                let b0 = self.b[0];
                for (yo, &xi) in y.iter_mut().zip(x) {
                    *yo = b0 * xi;
                }
            }
            1 => self.run_m::<1>(x, y),
            2 => self.run_m::<2>(x, y),
            3 => self.run_m::<3>(x, y),
            4 => self.run_m::<4>(x, y),
            5 => self.run_m::<5>(x, y),
            6 => self.run_m::<6>(x, y),
            7 => self.run_m::<7>(x, y),
            8 => self.run_m::<8>(x, y),
            _ => self.run_dyn(x, y),
        }
    }

    fn run_m<const M: usize>(&mut self, x: &[f64], y: &mut [f64]) {
        let mut z = [0.0f64; M];
        let mut bb = [0.0f64; M];
        let mut aa = [0.0f64; M];
        z.copy_from_slice(&self.z);
        bb.copy_from_slice(&self.b[1..=M]);
        aa.copy_from_slice(&self.a[1..=M]);
        let b0 = self.b[0];
        for (yo, &xi) in y.iter_mut().zip(x) {
            let yi = b0 * xi + z[0];
            for k in 0..M - 1 {
                z[k] = bb[k] * xi - aa[k] * yi + z[k + 1];
            }
            z[M - 1] = bb[M - 1] * xi - aa[M - 1] * yi;
            *yo = yi;
        }
        self.z.copy_from_slice(&z);
    }

    fn run_dyn(&mut self, x: &[f64], y: &mut [f64]) {
        let (b, a, z) = (&self.b, &self.a, &mut self.z);
        let m = z.len();
        for (yo, &xi) in y.iter_mut().zip(x) {
            let yi = b[0] * xi + z[0];
            for k in 0..m - 1 {
                z[k] = b[k + 1] * xi - a[k + 1] * yi + z[k + 1];
            }
            z[m - 1] = b[m] * xi - a[m] * yi;
            *yo = yi;
        }
    }
}

fn pair_m<const M: usize>(
    f1: &mut Filter,
    f2: &mut Filter,
    x1: &[f64],
    x2: &[f64],
    y1: &mut [f64],
    y2: &mut [f64],
) {
    let mut z1 = [0.0f64; M];
    let mut z2 = [0.0f64; M];
    let mut bb = [0.0f64; M];
    let mut aa = [0.0f64; M];
    z1.copy_from_slice(&f1.z);
    z2.copy_from_slice(&f2.z);
    bb.copy_from_slice(&f1.b[1..=M]);
    aa.copy_from_slice(&f1.a[1..=M]);
    let b0 = f1.b[0];
    for (((o1, o2), &u1), &u2) in y1.iter_mut().zip(y2.iter_mut()).zip(x1).zip(x2) {
        let v1 = b0 * u1 + z1[0];
        let v2 = b0 * u2 + z2[0];
        for k in 0..M - 1 {
            z1[k] = bb[k] * u1 - aa[k] * v1 + z1[k + 1];
            z2[k] = bb[k] * u2 - aa[k] * v2 + z2[k + 1];
        }
        z1[M - 1] = bb[M - 1] * u1 - aa[M - 1] * v1;
        z2[M - 1] = bb[M - 1] * u2 - aa[M - 1] * v2;
        *o1 = v1;
        *o2 = v2;
    }
    f1.z.copy_from_slice(&z1);
    f2.z.copy_from_slice(&z2);
}

/// `w = (f1) x`, `v = y - w`, `e = (f2) v` over one piece in one pass: the two
/// recursions overlap in the pipeline of the CPU (neither waits for the other's chain
/// of dependent operations), and each output is, bit for bit, that of [`Filter::run`]
/// with the difference taken between them. `false` (nothing done) when the orders are
/// not among the compiled ones or `f1` delays its input ([`chains`] says which); the
/// caller then runs them one after the other.
pub(crate) fn chains(f1: &Filter, f2: &Filter) -> bool {
    f1.shift == 0 && f2.shift == 0 && (1..=8).contains(&f1.z.len()) && f2.z.len() <= 3
}

/// [`run_chain`]: see there; whether [`chains`] holds for the pair.
pub(crate) fn run_chain(
    f1: &mut Filter,
    f2: &mut Filter,
    (x, y): (&[f64], &[f64]),
    (w, v, e): (&mut [f64], &mut [f64], &mut [f64]),
) -> bool {
    let n = x.len();
    assert!(
        y.len() == n && w.len() == n && v.len() == n && e.len() == n,
        "run_chain: lengths"
    );
    if f1.shift != 0 || f2.shift != 0 {
        return false;
    }
    match f2.z.len() {
        0 => chain_m1::<0>(f1, f2, x, y, w, v, e),
        1 => chain_m1::<1>(f1, f2, x, y, w, v, e),
        2 => chain_m1::<2>(f1, f2, x, y, w, v, e),
        3 => chain_m1::<3>(f1, f2, x, y, w, v, e),
        _ => false,
    }
}

fn chain_m1<const M2: usize>(
    f1: &mut Filter,
    f2: &mut Filter,
    x: &[f64],
    y: &[f64],
    w: &mut [f64],
    v: &mut [f64],
    e: &mut [f64],
) -> bool {
    match f1.z.len() {
        1 => chain_m::<1, M2>(f1, f2, x, y, w, v, e),
        2 => chain_m::<2, M2>(f1, f2, x, y, w, v, e),
        3 => chain_m::<3, M2>(f1, f2, x, y, w, v, e),
        4 => chain_m::<4, M2>(f1, f2, x, y, w, v, e),
        5 => chain_m::<5, M2>(f1, f2, x, y, w, v, e),
        6 => chain_m::<6, M2>(f1, f2, x, y, w, v, e),
        7 => chain_m::<7, M2>(f1, f2, x, y, w, v, e),
        8 => chain_m::<8, M2>(f1, f2, x, y, w, v, e),
        _ => return false,
    }
    true
}

/// The coefficients and state of a filter of order `M` in fixed-size arrays.
struct Fixed<const M: usize> {
    b0: f64,
    bb: [f64; M],
    aa: [f64; M],
    z: [f64; M],
}

impl<const M: usize> Fixed<M> {
    fn of(f: &Filter) -> Fixed<M> {
        let mut s = Fixed {
            b0: f.b[0],
            bb: [0.0; M],
            aa: [0.0; M],
            z: [0.0; M],
        };
        s.z.copy_from_slice(&f.z);
        s.bb.copy_from_slice(&f.b[1..=M]);
        s.aa.copy_from_slice(&f.a[1..=M]);
        s
    }

    /// One sample, the arithmetic of `Filter::run_m` (and of `recur` at order 0).
    #[inline(always)]
    fn step(&mut self, xi: f64) -> f64 {
        if M == 0 {
            return self.b0 * xi;
        }
        let yi = self.b0 * xi + self.z[0];
        for k in 0..M - 1 {
            self.z[k] = self.bb[k] * xi - self.aa[k] * yi + self.z[k + 1];
        }
        self.z[M - 1] = self.bb[M - 1] * xi - self.aa[M - 1] * yi;
        yi
    }
}

fn chain_m<const M1: usize, const M2: usize>(
    f1: &mut Filter,
    f2: &mut Filter,
    x: &[f64],
    y: &[f64],
    w: &mut [f64],
    v: &mut [f64],
    e: &mut [f64],
) {
    let (mut s1, mut s2) = (Fixed::<M1>::of(f1), Fixed::<M2>::of(f2));
    for ((((&xi, &yi), wo), vo), eo) in x
        .iter()
        .zip(y)
        .zip(w.iter_mut())
        .zip(v.iter_mut())
        .zip(e.iter_mut())
    {
        let wi = s1.step(xi);
        let vi = yi - wi;
        *wo = wi;
        *vo = vi;
        *eo = s2.step(vi);
    }
    f1.z.copy_from_slice(&s1.z);
    f2.z.copy_from_slice(&s2.z);
}

/// A signal kept with the `lags` samples before the current piece, so that its value
/// `k <= lags` samples back is a slice (zeros before the first sample).
#[derive(Debug, Clone)]
pub(crate) struct Lagged {
    lags: usize,
    buf: Vec<f64>,
}

impl Lagged {
    pub(crate) fn new(lags: usize) -> Lagged {
        Lagged {
            lags,
            buf: vec![0.0; lags],
        }
    }

    /// The next piece, `len` samples, to be written (after [`Lagged::advance`]). The
    /// buffer keeps its length from piece to piece (pieces are all of one length but
    /// the last), so that it is not cleared before each is written over.
    pub(crate) fn piece(&mut self, len: usize) -> &mut [f64] {
        let want = self.lags + len;
        if self.buf.len() > want {
            self.buf.truncate(want);
        } else {
            self.buf.resize(want, 0.0);
        }
        &mut self.buf[self.lags..]
    }

    /// The current piece `k` samples back.
    pub(crate) fn lag(&self, k: usize) -> &[f64] {
        let len = self.buf.len() - self.lags;
        &self.buf[self.lags - k..self.lags - k + len]
    }

    /// Take the last `lags` samples of `prev` (the piece before) as this one's lags.
    pub(crate) fn carry(&mut self, prev: &Lagged) {
        debug_assert_eq!(self.lags, prev.lags);
        if self.buf.len() < self.lags {
            self.buf.resize(self.lags, 0.0);
        }
        self.buf[..self.lags].copy_from_slice(&prev.buf[prev.buf.len() - prev.lags..]);
    }

    /// Keep the last `lags` samples for the next piece.
    pub(crate) fn advance(&mut self) {
        let l = self.buf.len();
        self.buf.copy_within(l - self.lags.., 0);
    }
}

/// The triangular factor of a tall matrix whose rows come in pieces of
/// [`PIECE_ROWS`] (the last one shorter), as [`super::qr_columns`] computes it.
pub(crate) struct PieceQr {
    p: usize,
    first: Option<Triangular>,
    all: Option<QrAccumulator>,
    rows: usize,
}

impl PieceQr {
    pub(crate) fn new(p: usize) -> PieceQr {
        PieceQr {
            p,
            first: None,
            all: None,
            rows: 0,
        }
    }

    /// Factor the next piece, given by its columns.
    pub(crate) fn push(&mut self, cols: &[&[f64]]) {
        debug_assert!(cols.iter().all(|c| c.len() == cols[0].len()));
        let mut acc = QrAccumulator::new(self.p);
        acc.push_columns(cols);
        self.rows += cols.first().map_or(0, |c| c.len());
        let r = acc.finish();
        // One piece is returned as it is; from the second on, the factors are stacked
        // and factored again, in order.
        match (self.first.take(), &mut self.all) {
            (None, None) => self.first = Some(r),
            (Some(f), None) => {
                let mut all = QrAccumulator::new(self.p);
                stack(&mut all, &f);
                stack(&mut all, &r);
                self.all = Some(all);
            }
            (_, Some(all)) => stack(all, &r),
        }
    }

    pub(crate) fn finish(self) -> Triangular {
        match (self.first, self.all) {
            (_, Some(all)) => {
                let mut t = all.finish();
                t.rows = self.rows;
                t
            }
            (Some(f), None) => f,
            (None, None) => QrAccumulator::new(self.p).finish(),
        }
    }
}

fn stack(acc: &mut QrAccumulator, r: &Triangular) {
    let p = r.n;
    for i in 0..p {
        acc.push_row(&r.r[i * p..(i + 1) * p]);
    }
}

/// The rows per piece, for callers that cut their signals.
pub(crate) const PIECE: usize = PIECE_ROWS;

#[cfg(test)]
mod tests {
    use super::*;

    fn signal(n: usize, seed: u64) -> Vec<f64> {
        let mut g = plant::signal::Rng::new(seed);
        (0..n).map(|_| g.normal()).collect()
    }

    #[test]
    fn pieces_filter_as_the_whole_signal_bit_for_bit() {
        let x = signal(10_007, 3);
        let cases: [(&[f64], &[f64]); 6] = [
            (&[0.5], &[2.0]),
            (&[0.0, 0.3, -0.1], &[1.0, -1.2, 0.5]),
            (&[0.0, 0.0, 0.0, 0.2, 0.1], &[1.0, -0.9]),
            (&[1.0, 0.4], &[1.0, -1.5, 0.7, -0.1, 0.02]),
            (
                &[1.0; 11],
                &[1.0, -0.5, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01],
            ),
            (&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], &[1.0]),
        ];
        for (b, a) in cases {
            let whole = plant::signal::filter(b, a, &x);
            for piece in [1, 7, 4096, 20_000] {
                let mut f = Filter::new(b, a);
                let mut got = vec![0.0; x.len()];
                for (xs, ys) in x.chunks(piece).zip(got.chunks_mut(piece)) {
                    f.run(xs, ys);
                }
                assert!(
                    got.iter()
                        .zip(&whole)
                        .all(|(g, w)| g.to_bits() == w.to_bits()),
                    "b {b:?} a {a:?} pieces of {piece}"
                );
            }
        }
    }

    #[test]
    fn a_pair_filters_as_two_single_filters_bit_for_bit() {
        let (x1, x2) = (signal(9001, 5), signal(9001, 6));
        let (b, a): (&[f64], &[f64]) = (&[1.0, -0.4, 0.1], &[1.0, -1.5, 0.7, -0.1]);
        let (w1, w2) = (
            plant::signal::filter(b, a, &x1),
            plant::signal::filter(b, a, &x2),
        );
        let (mut f1, mut f2) = (Filter::new(b, a), Filter::new(b, a));
        let (mut y1, mut y2) = (vec![0.0; x1.len()], vec![0.0; x2.len()]);
        for (((a1, a2), o1), o2) in x1
            .chunks(1000)
            .zip(x2.chunks(1000))
            .zip(y1.chunks_mut(1000))
            .zip(y2.chunks_mut(1000))
        {
            Filter::run_pair(&mut f1, &mut f2, (a1, o1), (a2, o2));
        }
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!((bits(&y1), bits(&y2)), (bits(&w1), bits(&w2)));
    }

    #[test]
    fn a_chain_filters_as_two_single_filters_bit_for_bit() {
        let (x, y) = (signal(5000, 8), signal(5000, 9));
        let mut g = plant::signal::Rng::new(4);
        let mut coef = |m: usize| -> Vec<f64> {
            let mut c = vec![1.0];
            c.extend((0..m).map(|_| 0.3 * g.normal() / (m as f64)));
            c
        };
        let mut compiled = 0;
        for m1 in 0..=9 {
            for m2 in 0..=4 {
                // b with a leading zero (the input delay of one sample of B/F).
                let mut b1 = coef(m1);
                b1[0] = 0.0;
                let (a1, b2, a2) = (coef(m1), coef(m2), coef(m2));
                let (w0, mut v0) = (plant::signal::filter(&b1, &a1, &x), y.clone());
                for (vi, wi) in v0.iter_mut().zip(&w0) {
                    *vi -= wi;
                }
                let e0 = plant::signal::filter(&b2, &a2, &v0);
                let (mut f1, mut f2) = (Filter::new(&b1, &a1), Filter::new(&b2, &a2));
                let ok = chains(&f1, &f2);
                compiled += usize::from(ok);
                let (mut w, mut v, mut e) = (vec![0.0; 5000], vec![0.0; 5000], vec![0.0; 5000]);
                for k in (0..5000).step_by(1250) {
                    let r = k..k + 1250;
                    let bufs = (&mut w[r.clone()], &mut v[r.clone()], &mut e[r.clone()]);
                    assert_eq!(
                        run_chain(&mut f1, &mut f2, (&x[r.clone()], &y[r]), bufs),
                        ok
                    );
                }
                if ok {
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&w), bits(&w0), "w, orders {m1} {m2}");
                    assert_eq!(bits(&v), bits(&v0), "v, orders {m1} {m2}");
                    assert_eq!(bits(&e), bits(&e0), "e, orders {m1} {m2}");
                }
            }
        }
        // Orders 1..=8 of the first filter, 0..=3 of the second.
        assert_eq!(compiled, 32);
    }

    #[test]
    fn pieces_factor_as_qr_columns_bit_for_bit() {
        for m in [1000, PIECE, PIECE + 1, 2 * PIECE + 333] {
            let cols: Vec<Vec<f64>> = (0..4).map(|s| signal(m, s)).collect();
            let refs: Vec<&[f64]> = cols.iter().map(|c| c.as_slice()).collect();
            let want = super::super::qr_columns(&refs);
            let mut q = PieceQr::new(4);
            let mut a = 0;
            while a < m {
                let b = (a + PIECE).min(m);
                let sub: Vec<&[f64]> = refs.iter().map(|c| &c[a..b]).collect();
                q.push(&sub);
                a = b;
            }
            let got = q.finish();
            assert_eq!(got.rows, want.rows, "{m} rows");
            assert!(
                got.r
                    .iter()
                    .zip(&want.r)
                    .all(|(g, w)| g.to_bits() == w.to_bits()),
                "{m} rows"
            );
        }
    }

    #[test]
    fn lags_reach_into_the_previous_piece() {
        let x: Vec<f64> = (1..=10).map(f64::from).collect();
        let mut l = Lagged::new(2);
        let mut seen = Vec::new();
        for xs in x.chunks(3) {
            l.piece(xs.len()).copy_from_slice(xs);
            seen.extend_from_slice(l.lag(2));
            l.advance();
        }
        assert_eq!(seen, [0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    }
}
