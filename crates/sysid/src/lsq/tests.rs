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

#[cfg(target_arch = "x86_64")]
/// The block update as it was before its passes were fused: per column, a pass for the
/// dots and sigma, a pass for the update (the order the fused passes must reproduce).
#[target_feature(enable = "avx2,fma")]
unsafe fn flush_avx2_two_pass(acc: &mut QrAccumulator) {
    let m = acc.fill;
    if m == 0 {
        return;
    }
    let p = acc.ncols;
    let base = acc.block.as_mut_ptr();
    let mut d = [0.0f64; G];
    let mut dots = vec![0.0f64; p];
    for j in 0..p {
        let ntrail = p - j - 1;
        // SAFETY (here and in the kernels): column c occupies
        // block[c * BLOCK_ROWS .. c * BLOCK_ROWS + m], m <= BLOCK_ROWS, c < p, inside
        // `block` (length p * BLOCK_ROWS); the kernels read and write rows < m.
        let bj = unsafe { base.add(j * BLOCK_ROWS) };
        let col = |k: usize| unsafe { base.add(k * BLOCK_ROWS) };
        let sigma = unsafe { avx::sigma(bj, m) };
        let mut g0 = 0;
        while g0 < ntrail {
            let g = (ntrail - g0).min(G);
            let mut cols = [bj; G];
            for (q, c) in cols.iter_mut().enumerate().take(g) {
                *c = col(j + 1 + g0 + q);
            }
            unsafe {
                match g {
                    4 => avx::dots::<4>(bj, &cols, m, &mut d),
                    3 => avx::dots::<3>(bj, &cols, m, &mut d),
                    2 => avx::dots::<2>(bj, &cols, m, &mut d),
                    _ => avx::dots::<1>(bj, &cols, m, &mut d),
                }
            }
            dots[g0..g0 + g].copy_from_slice(&d[..g]);
            g0 += g;
        }
        if sigma == 0.0 {
            continue;
        }
        let alpha = acc.r[j * p + j];
        let norm = (alpha * alpha + sigma).sqrt();
        let beta = if alpha >= 0.0 { -norm } else { norm };
        let inv = 1.0 / (alpha - beta);
        let tau = (beta - alpha) / beta;
        acc.r[j * p + j] = beta;
        // With v = b_j / (alpha - beta): s_k = r_kj + v . b_k, and the update is
        // r_kj -= tau s_k, b_k -= tau s_k v. v overwrites b_j in the first pass.
        unsafe { avx::scale(bj, m, inv) };
        let mut g0 = 0;
        while g0 < ntrail {
            let g = (ntrail - g0).min(G);
            let mut cols = [bj; G];
            let mut coef = [0.0f64; G];
            for q in 0..g {
                let k = j + 1 + g0 + q;
                cols[q] = col(k);
                let s = acc.r[k * p + j] + inv * dots[g0 + q];
                let ts = tau * s;
                acc.r[k * p + j] -= ts;
                coef[q] = -ts;
            }
            unsafe {
                match g {
                    4 => avx::update::<4>(bj, &cols, m, &coef),
                    3 => avx::update::<3>(bj, &cols, m, &coef),
                    2 => avx::update::<2>(bj, &cols, m, &coef),
                    _ => avx::update::<1>(bj, &cols, m, &coef),
                }
            }
            g0 += g;
        }
    }
    acc.rows += m;
    acc.fill = 0;
}

#[cfg(target_arch = "x86_64")]
#[test]
fn the_fused_block_update_gives_the_two_pass_one_bit_for_bit() {
    if !(std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")) {
        eprintln!("no AVX2/FMA on this CPU: only the generic path exists");
        return;
    }
    let mut seed = 7;
    // Column counts around the groups (3 with the next column, then 4), rows with and
    // without a tail, and columns that vanish (a skipped reflector).
    for &(p, rows) in &[
        (1usize, 9usize),
        (2, 16),
        (3, 40),
        (4, 203),
        (5, 256),
        (6, 131),
        (8, 250),
        (9, 256),
        (13, 77),
        (15, 256),
        (19, 255),
    ] {
        for zero_col in [None, Some(0), Some(p / 2)] {
            let mut a = QrAccumulator::new(p);
            let mut b = QrAccumulator::new(p);
            for _round in 0..3 {
                for _ in 0..rows.min(BLOCK_ROWS) {
                    let mut row: Vec<f64> = (0..p).map(|_| lcg(&mut seed) * 1e3).collect();
                    if let Some(z) = zero_col {
                        row[z] = 0.0;
                    }
                    a.push_row(&row);
                    b.push_row(&row);
                }
                // SAFETY: the CPU has AVX2 and FMA (checked above).
                unsafe {
                    flush_avx2_two_pass(&mut a);
                    b.flush_avx2();
                }
            }
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(
                bits(&a.r),
                bits(&b.r),
                "p {p}, rows {rows}, zero column {zero_col:?}"
            );
            assert_eq!(a.rows, b.rows);
        }
    }
}
