//! The cost and the linearisation of a prediction-error fit, run over the record piece
//! by piece ([`crate::lsq::stream`]): the memory is a few pieces per fit, not a few
//! copies of the record (at 2^24 samples, each copy is 134 MB), and the results are
//! bit for bit those of the whole-signal filters and [`crate::lsq::qr_columns`].

use crate::filt::conv;
use crate::lsq::Triangular;
use crate::lsq::stream::{Filter, Lagged, PIECE, PieceQr, chains, run_chain};
use crate::model::{Orders, PolyModel};

/// Rows per piece of the cost (small enough for the cache; any size gives the same
/// sum, which is taken in sample order).
const COST_PIECE: usize = 8192;

/// Buffers reused across cost evaluations.
#[derive(Default)]
pub(crate) struct Work {
    w: Vec<f64>,
    ay: Vec<f64>,
    e: Vec<f64>,
}

/// Rows per piece of the cost when its two stages run on two threads (larger, so that
/// handing a piece over costs little beside filtering it).
const COST_PIECE_PIPELINED: usize = 1 << 16;

/// `V = (1/N) sum e^2`, with `e = D/C (A y - B/F u)`.
///
/// With two cores, the output error `A y - B/F u` of each piece is computed on the
/// calling thread while a second thread runs `D/C` on the piece before and adds up its
/// squares (in sample order: the same sum, bit for bit).
pub(crate) fn cost_of(m: &PolyModel, u: &[f64], y: &[f64], ws: &mut Work) -> f64 {
    let n = y.len();
    assert_eq!(u.len(), n, "cost_of: lengths");
    let mut fw = Filter::new(&m.b_q(), &m.f);
    let mut fa = (m.a.len() > 1).then(|| Filter::new(&m.a, &[1.0]));
    let mut fe = Filter::new(&m.d, &m.c);
    if fa.is_none() && chains(&fw, &fe) {
        // Both recursions in one pass (they overlap): one thread is enough.
        let mut s = 0.0f64;
        for (us, ys) in u.chunks(COST_PIECE).zip(y.chunks(COST_PIECE)) {
            let l = us.len();
            for b in [&mut ws.w, &mut ws.ay, &mut ws.e] {
                b.resize(l, 0.0);
            }
            let bufs = (&mut ws.w[..l], &mut ws.ay[..l], &mut ws.e[..l]);
            run_chain(&mut fw, &mut fe, (us, ys), bufs);
            s = ws.e[..l].iter().fold(s, |acc, v| acc + v * v);
        }
        return s / n as f64;
    }
    // The output error of a piece into `w`.
    let mut output_error = |us: &[f64], ys: &[f64], w: &mut Vec<f64>, ay: &mut Vec<f64>| {
        let l = us.len();
        w.resize(l, 0.0);
        fw.run(us, &mut w[..]);
        match fa.as_mut() {
            Some(fa) => {
                ay.resize(l, 0.0);
                fa.run(ys, &mut ay[..l]);
                for (wi, ai) in w.iter_mut().zip(ay.iter()) {
                    *wi = ai - *wi;
                }
            }
            None => {
                for (wi, yi) in w.iter_mut().zip(ys) {
                    *wi = yi - *wi;
                }
            }
        }
    };
    let squares = |fe: &mut Filter, w: &[f64], e: &mut Vec<f64>, s: f64| {
        e.resize(w.len(), 0.0);
        fe.run(w, &mut e[..]);
        e.iter().fold(s, |acc, v| acc + v * v)
    };
    if n <= COST_PIECE_PIPELINED || !two_threads() {
        let mut s = 0.0f64;
        for (us, ys) in u.chunks(COST_PIECE).zip(y.chunks(COST_PIECE)) {
            output_error(us, ys, &mut ws.w, &mut ws.ay);
            s = squares(&mut fe, &ws.w, &mut ws.e, s);
        }
        return s / n as f64;
    }
    let s = std::thread::scope(|scope| {
        let (to_sum, errors) = std::sync::mpsc::sync_channel::<Vec<f64>>(1);
        let (give_back, returned) = std::sync::mpsc::channel::<Vec<f64>>();
        let e = &mut ws.e;
        let summer = scope.spawn(move || {
            let mut s = 0.0f64;
            for w in errors {
                s = squares(&mut fe, &w, e, s);
                let _ = give_back.send(w);
            }
            s
        });
        // Two buffers: one filled while the other is summed.
        let mut fresh = [std::mem::take(&mut ws.w), Vec::new()].into_iter();
        for (us, ys) in u
            .chunks(COST_PIECE_PIPELINED)
            .zip(y.chunks(COST_PIECE_PIPELINED))
        {
            let Some(mut w) = fresh.next().or_else(|| returned.recv().ok()) else {
                break; // the summing thread has stopped (it panicked): join() says why
            };
            output_error(us, ys, &mut w, &mut ws.ay);
            if to_sum.send(w).is_err() {
                break;
            }
        }
        drop(to_sum);
        match summer.join() {
            Ok(s) => s,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    });
    s / n as f64
}

/// The filter `b/a` on a signal into a lagged regressor, negated when `neg`.
fn regressor(f: &mut Option<Filter>, lagged: &mut Lagged, x: &[f64], neg: bool) {
    if let Some(f) = f {
        let out = lagged.piece(x.len());
        f.run(x, out);
        if neg {
            for s in out.iter_mut() {
                *s = -*s;
            }
        }
    }
}

type Reg<'a> = (&'a mut Option<Filter>, &'a mut Lagged, &'a [f64], bool);

/// Two regressors whose filters are the same, run as a pair when both are there.
fn pair((f1, l1, x1, n1): Reg<'_>, (f2, l2, x2, n2): Reg<'_>) {
    match (f1.as_mut(), f2.as_mut()) {
        (Some(a), Some(b)) => {
            let (o1, o2) = (l1.piece(x1.len()), l2.piece(x2.len()));
            Filter::run_pair(a, b, (x1, &mut *o1), (x2, &mut *o2));
            for (o, neg) in [(o1, n1), (o2, n2)] {
                if neg {
                    for s in o.iter_mut() {
                        *s = -*s;
                    }
                }
            }
        }
        _ => {
            regressor(f1, l1, x1, n1);
            regressor(f2, l2, x2, n2);
        }
    }
}

/// The filters of one linearisation, their state carried from piece to piece.
struct Filters {
    fw: Filter,
    fa: Option<Filter>,
    fe: Filter,
    fsb: Option<Filter>,
    fsf: Option<Filter>,
    fsa: Option<Filter>,
    w: Vec<f64>,
}

/// The filters of the noise regressors `sc`, `sd` (`1/C` of `e` and `v`): run beside
/// the QR of the piece (the stage of the pipeline with less to do), not with the others.
struct NoiseFilters {
    fsc: Option<Filter>,
    fsd: Option<Filter>,
    /// The last samples of `sc` and `sd`: the lags of the next piece (which the filter
    /// stage, ahead by a piece, cannot give it).
    tails: [Lagged; 2],
}

impl NoiseFilters {
    fn piece(&mut self, sig: &mut Signals) {
        let [_, _, sc, sd, _] = &mut sig.s;
        let [tc, td] = &mut self.tails;
        sc.carry(tc);
        sd.carry(td);
        pair(
            (&mut self.fsc, &mut *sc, &sig.e[..], true),
            (&mut self.fsd, &mut *sd, &sig.v[..], false),
        );
        tc.carry(sc);
        td.carry(sd);
    }
}

/// The filtered signals of one piece: the regressors `[sa, sb, sc, sd, sf]` with their
/// lags into the previous piece, the prediction errors `e` and the noise `v`.
struct Signals {
    s: [Lagged; 5],
    e: Vec<f64>,
    v: Vec<f64>,
}

impl Signals {
    fn new(maxlag: usize) -> Signals {
        Signals {
            s: std::array::from_fn(|_| Lagged::new(maxlag)),
            e: Vec::new(),
            v: Vec::new(),
        }
    }

    /// The columns of `[J e]` of this piece.
    fn columns(&self, o: &Orders) -> Vec<&[f64]> {
        let [sa, sb, sc, sd, sf] = &self.s;
        let mut cols: Vec<&[f64]> = Vec::with_capacity(o.n_params() + 1);
        cols.extend((1..=o.na).map(|k| sa.lag(k)));
        cols.extend((0..o.nb).map(|j| sb.lag(o.nk + j)));
        cols.extend((1..=o.nc).map(|k| sc.lag(k)));
        cols.extend((1..=o.nd).map(|k| sd.lag(k)));
        cols.extend((1..=o.nf).map(|k| sf.lag(k)));
        cols.push(&self.e);
        cols
    }
}

impl Filters {
    fn new(m: &PolyModel, maxlag: usize) -> (Filters, NoiseFilters) {
        let o = m.orders();
        let cf = conv(&m.c, &m.f);
        let when = |on: bool, b: &[f64], a: &[f64]| on.then(|| Filter::new(b, a));
        // The regressors: sb and sf through D/(C F) (of u and w), sa through D/C (of
        // y), sc and sd through 1/C (of e and v).
        let noise = NoiseFilters {
            fsc: when(o.nc > 0, &[1.0], &m.c),
            fsd: when(o.nd > 0, &[1.0], &m.c),
            tails: std::array::from_fn(|_| Lagged::new(maxlag)),
        };
        let f = Filters {
            fw: Filter::new(&m.b_q(), &m.f),
            fa: when(o.na > 0, &m.a, &[1.0]),
            fe: Filter::new(&m.d, &m.c),
            fsb: when(o.nb > 0, &m.d, &cf),
            fsf: when(o.nf > 0, &m.d, &cf),
            fsa: when(o.na > 0, &m.d, &m.c),
            w: Vec::new(),
        };
        (f, noise)
    }

    /// Filter the next piece of `u` and `y` into `out` (its lags already in place),
    /// all but the noise regressors.
    fn piece(&mut self, us: &[f64], ys: &[f64], out: &mut Signals) {
        let l = us.len();
        let (w, v, e) = (&mut self.w, &mut out.v, &mut out.e);
        w.resize(l, 0.0);
        v.resize(l, 0.0);
        e.resize(l, 0.0);
        let chained = self.fa.is_none()
            && run_chain(
                &mut self.fw,
                &mut self.fe,
                (us, ys),
                (&mut w[..], &mut v[..], &mut e[..]),
            );
        if !chained {
            self.unchained(us, ys, &mut out.v, &mut out.e);
        }
        let w = &self.w;
        let [sa, sb, _, _, sf] = &mut out.s;
        // sb/sf share their filter: one interleaved pass.
        pair(
            (&mut self.fsb, sb, us, true),
            (&mut self.fsf, sf, &w[..], false),
        );
        regressor(&mut self.fsa, sa, ys, false);
    }

    /// `w`, `v` and `e` of a piece, one filter after the other.
    fn unchained(&mut self, us: &[f64], ys: &[f64], v: &mut [f64], e: &mut [f64]) {
        let w = &mut self.w;
        self.fw.run(us, w);
        match self.fa.as_mut() {
            Some(fa) => {
                fa.run(ys, v);
                for (vi, wi) in v.iter_mut().zip(w.iter()) {
                    *vi -= wi;
                }
            }
            None => {
                for ((vi, yi), wi) in v.iter_mut().zip(ys).zip(w.iter()) {
                    *vi = yi - wi;
                }
            }
        }
        self.fe.run(&v[..], e);
    }
}

/// Whether a second core is there to factor the pieces while the next is filtered.
fn two_threads() -> bool {
    std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2)
}

/// Triangular factor of `[J e]` at `m`, with the residuals' sum of squares.
///
/// The filters run piece after piece on the calling thread; with two cores, each
/// filtered piece is factored on a second thread while the next one is filtered (a
/// pipeline of two stages, the pieces factored and stacked in order, so the result is
/// the one of a single thread, bit for bit).
pub(super) fn linearise(m: &PolyModel, u: &[f64], y: &[f64]) -> Triangular {
    linearise_sum(m, u, y, false).0
}

/// [`linearise`] and the cost `V` at `m` from the same pass: the prediction errors'
/// squares added in sample order, as [`cost_of`] adds them (the same number, bit for
/// bit), beside the QR of each piece.
pub(super) fn linearise_cost(m: &PolyModel, u: &[f64], y: &[f64]) -> (Triangular, f64) {
    let (t, s) = linearise_sum(m, u, y, true);
    (t, s / y.len() as f64)
}

/// The sum of `e^2` of a piece added to `s` (in sample order) when `on`.
fn add_squares(on: bool, e: &[f64], s: f64) -> f64 {
    if on {
        e.iter().fold(s, |acc, v| acc + v * v)
    } else {
        s
    }
}

fn linearise_sum(m: &PolyModel, u: &[f64], y: &[f64], sum: bool) -> (Triangular, f64) {
    let n = y.len();
    assert_eq!(u.len(), n, "linearise: lengths");
    let o = m.orders();
    let p = o.n_params();
    let maxlag = [o.na, o.nc, o.nd, o.nf, o.nk + o.nb]
        .into_iter()
        .max()
        .unwrap_or(0)
        .max(1);
    let (mut f, mut noise) = Filters::new(m, maxlag);
    let mut cur = Signals::new(maxlag);
    if n <= PIECE || !two_threads() {
        let mut q = PieceQr::new(p + 1);
        let mut sq = 0.0f64;
        for (us, ys) in u.chunks(PIECE).zip(y.chunks(PIECE)) {
            f.piece(us, ys, &mut cur);
            sq = add_squares(sum, &cur.e, sq);
            noise.piece(&mut cur);
            q.push(&cur.columns(&o));
            for s in &mut cur.s {
                s.advance();
            }
        }
        return (q.finish(), sq);
    }
    std::thread::scope(|scope| {
        let (to_qr, filtered) = std::sync::mpsc::sync_channel::<Signals>(1);
        let (give_back, returned) = std::sync::mpsc::channel::<Signals>();
        let qr = scope.spawn(move || {
            let mut q = PieceQr::new(p + 1);
            let mut sq = 0.0f64;
            for mut sig in filtered {
                sq = add_squares(sum, &sig.e, sq);
                noise.piece(&mut sig);
                q.push(&sig.columns(&o));
                // The filter side may have finished: a buffer it does not take is dropped.
                let _ = give_back.send(sig);
            }
            (q.finish(), sq)
        });
        // Two sets of buffers: one filtered while the other is factored.
        let mut spare = Some(Signals::new(maxlag));
        for (us, ys) in u.chunks(PIECE).zip(y.chunks(PIECE)) {
            f.piece(us, ys, &mut cur);
            let Some(mut next) = spare.take().or_else(|| returned.recv().ok()) else {
                break; // the QR thread has stopped (it panicked): join() says why
            };
            for (to, from) in next.s.iter_mut().zip(&cur.s) {
                to.carry(from);
            }
            if to_qr.send(std::mem::replace(&mut cur, next)).is_err() {
                break;
            }
        }
        drop(to_qr);
        match qr.join() {
            Ok(t) => t,
            Err(panic) => std::panic::resume_unwind(panic),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filt::{filter, filter_into, filter2};
    use crate::lsq::qr_columns;
    use crate::model::Structure;

    // The whole-signal cost and linearisation these replace (as they were in pem.rs),
    // the reference the pieces must equal bit for bit.
    fn whole_cost(m: &PolyModel, u: &[f64], y: &[f64]) -> f64 {
        let mut ws = (Vec::new(), Vec::new());
        let n = y.len();
        ws.0.resize(n, 0.0);
        ws.1.resize(n, 0.0);
        filter_into(&m.b_q(), &m.f, u, &mut ws.0);
        if m.a.len() > 1 {
            let ay = filter(&m.a, &[1.0], y);
            for (wi, ai) in ws.0.iter_mut().zip(&ay) {
                *wi = ai - *wi;
            }
        } else {
            for (wi, yi) in ws.0.iter_mut().zip(y) {
                *wi = yi - *wi;
            }
        }
        filter_into(&m.d, &m.c, &ws.0, &mut ws.1);
        ws.1.iter().map(|v| v * v).sum::<f64>() / n as f64
    }

    fn whole_linearise(m: &PolyModel, u: &[f64], y: &[f64]) -> Triangular {
        let n = y.len();
        let o = m.orders();
        let p = o.n_params();
        let maxlag = [o.na, o.nc, o.nd, o.nf, o.nk + o.nb]
            .into_iter()
            .max()
            .unwrap_or(0)
            .max(1);
        // Each filtered signal is stored after `maxlag` zeros, so that a regressor
        // column with lag k is the slice starting at maxlag - k.
        let padded = |x: &[f64], neg: bool| {
            let mut v = Vec::with_capacity(maxlag + n);
            v.resize(maxlag, 0.0);
            if neg {
                v.extend(x.iter().map(|s| -s));
            } else {
                v.extend_from_slice(x);
            }
            v
        };
        let w = filter(&m.b_q(), &m.f, u);
        let v: Vec<f64> = if o.na > 0 {
            let ay = filter(&m.a, &[1.0], y);
            ay.iter().zip(&w).map(|(a, b)| a - b).collect()
        } else {
            y.iter().zip(&w).map(|(a, b)| a - b).collect()
        };
        let e = filter(&m.d, &m.c, &v);
        let cf = conv(&m.c, &m.f);
        let empty = Vec::new;
        // sb and sf share the filter D/(C F): one interleaved pass.
        let (sb, sf) = match (o.nb > 0, o.nf > 0) {
            (true, true) => {
                let (b1, f1) = filter2(&m.d, &cf, u, &w);
                (padded(&b1, true), padded(&f1, false))
            }
            (true, false) => (padded(&filter(&m.d, &cf, u), true), empty()),
            (false, true) => (empty(), padded(&filter(&m.d, &cf, &w), false)),
            (false, false) => (empty(), empty()),
        };
        let sa = if o.na > 0 {
            padded(&filter(&m.d, &m.c, y), false)
        } else {
            empty()
        };
        let (sc, sd) = match (o.nc > 0, o.nd > 0) {
            (true, true) => {
                let (c1, d1) = filter2(&[1.0], &m.c, &e, &v);
                (padded(&c1, true), padded(&d1, false))
            }
            (true, false) => (padded(&filter(&[1.0], &m.c, &e), true), empty()),
            (false, true) => (empty(), padded(&filter(&[1.0], &m.c, &v), false)),
            (false, false) => (empty(), empty()),
        };
        let col = |lag: usize| maxlag - lag..maxlag - lag + n;
        let mut cols: Vec<&[f64]> = Vec::with_capacity(p + 1);
        for k in 1..=o.na {
            cols.push(&sa[col(k)]);
        }
        for j in 0..o.nb {
            cols.push(&sb[col(o.nk + j)]);
        }
        for k in 1..=o.nc {
            cols.push(&sc[col(k)]);
        }
        for k in 1..=o.nd {
            cols.push(&sd[col(k)]);
        }
        for k in 1..=o.nf {
            cols.push(&sf[col(k)]);
        }
        cols.push(&e);
        qr_columns(&cols)
    }

    #[test]
    fn pieces_equal_the_whole_signal_bit_for_bit() {
        let mut g = plant::signal::Rng::new(11);
        let models = [
            PolyModel::new(
                Structure::Bj,
                &[],
                &[0.02, -0.01, 0.005, 0.001],
                &[-0.3],
                &[-0.5],
                &[-1.6, 1.3, -0.6, 0.2],
                1,
                2e-5,
            ),
            PolyModel::new(Structure::Oe, &[], &[0.1, 0.05], &[], &[], &[-0.9], 3, 2e-5),
            PolyModel::new(
                Structure::Armax,
                &[-0.7, 0.1],
                &[0.3],
                &[0.2],
                &[],
                &[],
                0,
                2e-5,
            ),
        ];
        for n in [1000, PIECE + 17, 2 * PIECE + 4001] {
            let u: Vec<f64> = (0..n).map(|_| g.normal()).collect();
            let y: Vec<f64> = u
                .iter()
                .enumerate()
                .map(|(k, x)| 0.3 * x + (k as f64 * 0.01).sin() + 0.1 * g.normal())
                .collect();
            for m in &models {
                let mut ws = Work::default();
                let c = cost_of(m, &u, &y, &mut ws);
                assert_eq!(c.to_bits(), whole_cost(m, &u, &y).to_bits(), "{n}");
                // The procedure's innovation SD takes it for the residuals' mean square.
                let e = m.residuals(&u, &y);
                let ms = e.iter().map(|v| v * v).sum::<f64>() / e.len() as f64;
                assert_eq!(c.to_bits(), ms.to_bits(), "{n}");
                let (got, want) = (linearise(m, &u, &y), whole_linearise(m, &u, &y));
                let (with_cost, c2) = linearise_cost(m, &u, &y);
                assert_eq!(c2.to_bits(), c.to_bits(), "{n}: the cost beside the factor");
                assert_eq!(with_cost, got, "{n}: the factor beside the cost");
                assert_eq!((got.n, got.rows), (want.n, want.rows), "{n}");
                assert!(
                    got.r
                        .iter()
                        .zip(&want.r)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{:?} at {n} samples",
                    m.structure
                );
            }
        }
    }
}
