//! The block-QR least squares of ARX against faer's Householder QR, on the 2^19-sample
//! record of the `sysid` bench (ARX [4 4 1]: 8 regressors and the right-hand side, one
//! 524 285 x 9 matrix). Issue 9, item 9; the figures are in docs/faer.md.
//!
//! `cargo run --release -p sysid --example faer_qr --features faer-compare [-- REPEATS]`
//!
//! Each variant runs REPEATS times (default 15), the variants interleaved so that a
//! change in the machine's load touches all of them; min and median wall times.

use std::hint::black_box;
use std::time::Instant;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::qr::no_pivoting::factor::{
    qr_in_place, qr_in_place_scratch, recommended_block_size,
};
use faer::{Mat, MatRef, Par};
use sysid::lsq::{BLOCK_ROWS, PIECE_ROWS, Triangular, qr_columns};
use sysid::model::PolyModel;
use sysid::signals::{Sweep, chirp, white_noise};

/// faer's QR of `a` in place; the upper triangle of the first `ncols` rows is R.
fn faer_qr(a: &mut Mat<f64>, par: Par) {
    let (m, n) = (a.nrows(), a.ncols());
    let bs = recommended_block_size::<f64>(m, n);
    let mut h = Mat::<f64>::zeros(bs, m.min(n));
    let mut buf = MemBuffer::new(qr_in_place_scratch::<f64>(
        m,
        n,
        bs,
        par,
        Default::default(),
    ));
    qr_in_place(
        a.as_mut(),
        h.as_mut(),
        par,
        MemStack::new(&mut buf),
        Default::default(),
    );
}

fn triangular(r: MatRef<'_, f64>, rows: usize) -> Triangular {
    let n = r.ncols();
    let mut t = vec![0.0; n * n];
    for i in 0..n {
        for j in i..n {
            t[i * n + j] = r[(i, j)];
        }
    }
    Triangular { n, r: t, rows }
}

/// The whole matrix copied into a faer `Mat` and factored at once.
fn whole(cols: &[&[f64]], par: Par) -> Triangular {
    let m = cols[0].len();
    let mut a = Mat::<f64>::from_fn(m, cols.len(), |i, j| cols[j][i]);
    faer_qr(&mut a, par);
    triangular(a.as_ref().subrows(0, cols.len()), m)
}

/// The TSQR of `qr_columns` (pieces of PIECE_ROWS on the machine's threads, then the
/// stacked factors), each piece factored by `piece`.
fn tsqr(cols: &[&[f64]], piece: &(dyn Fn(&[&[f64]]) -> Mat<f64> + Sync)) -> Triangular {
    let p = cols.len();
    let m = cols[0].len();
    let pieces = m.div_ceil(PIECE_ROWS);
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(pieces);
    let factor = |k: usize| {
        let (a, b) = (k * PIECE_ROWS, ((k + 1) * PIECE_ROWS).min(m));
        let sub: Vec<&[f64]> = cols.iter().map(|c| &c[a..b]).collect();
        piece(&sub)
    };
    let mut parts: Vec<Option<Mat<f64>>> = vec![None; pieces];
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads)
            .map(|t| {
                let factor = &factor;
                s.spawn(move || {
                    (t..pieces)
                        .step_by(threads)
                        .map(|k| (k, factor(k)))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in hs {
            for (k, r) in h.join().unwrap() {
                parts[k] = Some(r);
            }
        }
    });
    let mut stacked = Mat::<f64>::zeros(pieces * p, p);
    for (k, r) in parts.into_iter().flatten().enumerate() {
        for i in 0..p {
            for j in i..p {
                stacked[(k * p + i, j)] = r[(i, j)];
            }
        }
    }
    faer_qr(&mut stacked, Par::Seq);
    triangular(stacked.as_ref().subrows(0, p), m)
}

/// A piece factored by faer at once.
fn piece_whole(sub: &[&[f64]]) -> Mat<f64> {
    let mut a = Mat::<f64>::from_fn(sub[0].len(), sub.len(), |i, j| sub[j][i]);
    faer_qr(&mut a, Par::Seq);
    a.as_ref().subrows(0, sub.len()).to_owned()
}

/// A piece factored as the accumulator does, block by block, with faer's QR of the
/// stacked `[R; B_k]` in place of the AVX2 block update (buffers allocated once).
fn piece_blocks(sub: &[&[f64]]) -> Mat<f64> {
    let p = sub.len();
    let m = sub[0].len();
    let rows = p + BLOCK_ROWS;
    let bs = recommended_block_size::<f64>(rows, p);
    let mut h = Mat::<f64>::zeros(bs, p);
    let mut buf = MemBuffer::new(qr_in_place_scratch::<f64>(
        rows,
        p,
        bs,
        Par::Seq,
        Default::default(),
    ));
    let mut st = Mat::<f64>::zeros(rows, p);
    let mut start = 0;
    while start < m {
        let take = BLOCK_ROWS.min(m - start);
        for j in 0..p {
            for i in 0..take {
                st[(p + i, j)] = sub[j][start + i];
            }
        }
        qr_in_place(
            st.as_mut().subrows_mut(0, p + take),
            h.as_mut(),
            Par::Seq,
            MemStack::new(&mut buf),
            Default::default(),
        );
        // Keep R: the reflectors below its diagonal are not part of it.
        for j in 0..p {
            for i in j + 1..p {
                st[(i, j)] = 0.0;
            }
        }
        start += take;
    }
    st.as_ref().subrows(0, p).to_owned()
}

fn same_factor(a: &Triangular, b: &Triangular) -> f64 {
    let scale = a.r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut worst = 0.0f64;
    for i in 0..a.n {
        let s = (a.at(i, i) * b.at(i, i)).signum();
        for j in i..a.n {
            worst = worst.max((a.at(i, j) - s * b.at(i, j)).abs() / scale);
        }
    }
    worst
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .map_or(15, |s| s.parse().expect("REPEATS"));
    let n = 1 << 19;
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = PolyModel::thesis_eq_3_12().simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    let (na, nb, nk) = (4usize, 4usize, 1usize);
    let t0 = na.max(nk + nb - 1);
    let mut cols: Vec<&[f64]> = (1..=na).map(|i| &y[t0 - i..n - i]).collect();
    cols.extend((0..nb).map(|j| &u[t0 - nk - j..n - nk - j]));
    cols.push(&y[t0..n]);
    let cols = &cols[..];

    type Variant<'a> = (&'a str, Box<dyn Fn() -> Option<Triangular> + 'a>);
    let variants: Vec<Variant> = vec![
        (
            "arx() [4 4 1], whole call (the bench)",
            Box::new(|| {
                black_box(sysid::arx::arx(&u, &y, 20e-6, na, nb, nk).unwrap());
                None
            }),
        ),
        (
            "lsq::qr_columns (TSQR, AVX2 block update)",
            Box::new(|| Some(qr_columns(cols))),
        ),
        (
            "faer QR of the whole matrix, Par::Seq",
            Box::new(|| Some(whole(cols, Par::Seq))),
        ),
        (
            "faer QR of the whole matrix, Par::rayon(all)",
            Box::new(|| Some(whole(cols, Par::rayon(0)))),
        ),
        (
            "  (the copy into a faer Mat alone)",
            Box::new(|| {
                let m = cols[0].len();
                black_box(Mat::<f64>::from_fn(m, cols.len(), |i, j| cols[j][i]));
                None
            }),
        ),
        (
            "TSQR, faer QR per 2^16-row piece",
            Box::new(|| Some(tsqr(cols, &piece_whole))),
        ),
        (
            "TSQR, faer QR of [R; B] per 256-row block",
            Box::new(|| Some(tsqr(cols, &piece_blocks))),
        ),
    ];
    let reference = qr_columns(cols);
    for (name, f) in &variants {
        if let Some(t) = f() {
            println!(
                "{name}: max |R - R_avx| / max |R| = {:.1e}",
                same_factor(&reference, &t)
            );
        }
    }
    let mut times = vec![Vec::with_capacity(reps); variants.len()];
    for _ in 0..reps {
        for (k, (_, f)) in variants.iter().enumerate() {
            let t = Instant::now();
            black_box(f());
            times[k].push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "\n{reps} runs each, interleaved; load average {}",
        load.trim()
    );
    println!(
        "{:<48} {:>9} {:>9} {:>9}",
        "variant", "min ms", "median", "max"
    );
    for ((name, _), t) in variants.iter().zip(&mut times) {
        t.sort_by(f64::total_cmp);
        println!(
            "{:<48} {:>9.2} {:>9.2} {:>9.2}",
            name,
            t[0],
            t[t.len() / 2],
            t[t.len() - 1]
        );
    }
}
