//! Unit tests of the block QR: exact recovery at many sizes, R^T R = A^T A, the AVX2
//! kernel against the generic update, column selection and TSQR pieces.

use super::*;

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / (1u64 << 53) as f64 - 0.5
}

#[test]
fn recovers_exact_solution_at_many_sizes() {
    let mut seed = 7;
    for &(m, n) in &[
        (3usize, 2usize),
        (40, 5),
        (1000, 9),
        (BLOCK_ROWS * 3 + 17, 12),
    ] {
        let theta: Vec<f64> = (0..n).map(|_| lcg(&mut seed) * 10.0).collect();
        let mut acc = QrAccumulator::new(n + 1);
        let mut row = vec![0.0; n + 1];
        for _ in 0..m {
            for v in row[..n].iter_mut() {
                *v = lcg(&mut seed);
            }
            row[n] = row[..n].iter().zip(&theta).map(|(a, b)| a * b).sum();
            acc.push_row(&row);
        }
        let sol = acc.finish().solve_last().unwrap();
        for (a, b) in sol.theta.iter().zip(&theta) {
            assert!(
                (a - b).abs() < 1e-10 * b.abs().max(1.0),
                "{m}x{n}: {a} vs {b}"
            );
        }
        assert!(sol.rss < 1e-18);
    }
}

#[test]
#[cfg(target_arch = "x86_64")]
fn avx2_block_update_matches_the_generic_one() {
    if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
        eprintln!("no AVX2/FMA on this CPU: only the generic path exists");
        return;
    }
    let mut seed = 5;
    // Column counts around the group size (4) and rows with and without a tail.
    for &(p, rows) in &[(1usize, 9usize), (5, 203), (9, 250), (13, 131), (19, 256)] {
        let mut a = QrAccumulator::new(p);
        let mut b = QrAccumulator::new(p);
        for _round in 0..3 {
            for _ in 0..rows.min(BLOCK_ROWS - 1) {
                let row: Vec<f64> = (0..p).map(|_| lcg(&mut seed) * 1e3).collect();
                a.push_row(&row);
                b.push_row(&row);
            }
            a.flush_generic();
            // SAFETY: the CPU has AVX2 and FMA (checked above).
            unsafe { b.flush_avx2() };
        }
        let scale = a.r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        for (x, y) in a.r.iter().zip(&b.r) {
            assert!(
                (x - y).abs() <= 1e-12 * scale,
                "p {p}, rows {rows}: {x} vs {y}"
            );
        }
        assert_eq!(a.rows, b.rows);
    }
}

/// `a` and `b` are the same triangular factor: R is unique up to the signs of its
/// rows; `tol(b_ij)` bounds each entry's difference.
fn assert_same_factor(a: &Triangular, b: &Triangular, tol: impl Fn(f64) -> f64) {
    assert_eq!(a.n, b.n);
    for i in 0..a.n {
        let sign = (a.at(i, i) * b.at(i, i)).signum();
        for j in i..a.n {
            let (x, y) = (a.at(i, j), sign * b.at(i, j));
            assert!((x - y).abs() < tol(y), "({i},{j}): {x} vs {y}");
        }
    }
}

#[test]
fn selected_columns_factor_like_the_sub_matrix() {
    let mut seed = 13;
    let (m, n) = (900, 7);
    let a: Vec<f64> = (0..m * n).map(|_| lcg(&mut seed)).collect();
    let mut full = QrAccumulator::new(n);
    for i in 0..m {
        full.push_row(&a[i * n..(i + 1) * n]);
    }
    let full = full.finish();
    let cols = [4usize, 1, 6];
    let mut sub = QrAccumulator::new(cols.len());
    for i in 0..m {
        let row: Vec<f64> = cols.iter().map(|&c| a[i * n + c]).collect();
        sub.push_row(&row);
    }
    let sub = sub.finish();
    let sel = full.select_columns(&cols);
    assert_eq!(sel.rows, m);
    assert_same_factor(&sel, &sub, |y| 1e-11 * y.abs().max(1.0));
}

#[test]
fn piecewise_qr_equals_one_accumulator() {
    // Three pieces and a partial one: the TSQR factor must match the sequential
    // one up to row signs, and the row count must be the whole matrix's.
    let mut seed = 17;
    let (m, n) = (3 * PIECE_ROWS + 1234, 6);
    let data: Vec<Vec<f64>> = (0..n)
        .map(|_| (0..m).map(|_| lcg(&mut seed)).collect())
        .collect();
    let cols: Vec<&[f64]> = data.iter().map(|c| c.as_slice()).collect();
    let tsqr = qr_columns(&cols);
    let mut acc = QrAccumulator::new(n);
    acc.push_columns(&cols);
    let seq = acc.finish();
    assert_eq!(tsqr.rows, m);
    let scale = seq.at(0, 0).abs();
    assert_same_factor(&tsqr, &seq, |_| 1e-9 * scale);
}

#[test]
fn dependent_column_is_named() {
    let mut acc = QrAccumulator::new(3);
    for i in 0..50 {
        let x = i as f64;
        acc.push_row(&[x, 2.0 * x, 1.0]);
    }
    assert_eq!(acc.finish().solve_last().unwrap_err(), 1);
}

#[test]
fn the_vectorised_dot_is_the_portable_one_bit_for_bit() {
    let mut g = plant::signal::Rng::new(17);
    for n in [0, 1, 15, 16, 17, 100, 2048, 2053] {
        let a: Vec<f64> = (0..n).map(|_| g.normal() * 1e3).collect();
        let b: Vec<f64> = (0..n).map(|_| g.normal() * 1e-3).collect();
        assert_eq!(dot_fast(&a, &b).to_bits(), dot(&a, &b).to_bits(), "{n}");
    }
}

#[test]
fn four_dots_at_once_are_each_the_portable_one_bit_for_bit() {
    let mut g = plant::signal::Rng::new(19);
    for n in [0, 1, 15, 16, 17, 100, 2048, 2053] {
        let a: Vec<f64> = (0..n).map(|_| g.normal() * 1e3).collect();
        // Columns longer than `a`: only its length is taken.
        let b: Vec<Vec<f64>> = (0..4)
            .map(|k| (0..n + 3).map(|_| g.normal() * 10f64.powi(-k)).collect())
            .collect();
        let got = dot4_fast(&a, [&b[0], &b[1], &b[2], &b[3]]);
        for k in 0..4 {
            let want = dot(&a, &b[k][..n]);
            assert_eq!(got[k].to_bits(), want.to_bits(), "n {n}, column {k}");
        }
    }
}
