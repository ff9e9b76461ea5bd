use super::*;
use crate::signals::white_noise;

/// A 4th-order OE model: the thesis's `B/F` (Eq 3.12) at its sample time.
fn thesis_bf() -> PolyModel {
    let t = PolyModel::thesis_eq_3_12();
    PolyModel::new(Structure::Oe, &[], &t.b, &[], &[], &t.f[1..], t.nk, t.ts_s)
}

/// `p` times the monic factor with the roots `r`, `conj r`.
fn times_pair(p: &[f64], r: Complex64) -> Vec<f64> {
    let q = [1.0, -2.0 * r.re, r.norm_sqr()];
    let mut out = vec![0.0; p.len() + 2];
    for (i, a) in p.iter().enumerate() {
        for (j, b) in q.iter().enumerate() {
            out[i + j] += a * b;
        }
    }
    out
}

/// The model `m` with a pole pair at `pole` and a zero pair at `zero` added.
fn with_pair(m: &PolyModel, pole: Complex64, zero: Complex64) -> PolyModel {
    let b = times_pair(&m.b, zero);
    let f = times_pair(&m.f, pole);
    PolyModel::new(Structure::Oe, &[], &b, &[], &[], &f[1..], m.nk, m.ts_s)
}

/// `m`'s output on `u` plus white noise of `sd` (seed `seed`).
fn noisy(m: &PolyModel, u: &[f64], sd: f64, seed: u64) -> Vec<f64> {
    let e = white_noise(u.len(), sd, seed);
    m.simulate(u).iter().zip(&e).map(|(a, b)| a + b).collect()
}

#[test]
fn a_pair_that_nearly_cancels_is_found_and_its_removal_measured() {
    let m = thesis_bf();
    let u = white_noise(1 << 14, 1.0, 7);
    // Output noise as on the shipped records (a fit near 80 %).
    let y = noisy(&m, &u, 0.02, 17);
    // The shipped records' OE [6 6 1] fit's extra pair: a pole at 7075 Hz, a zero 4e-4
    // away.
    let pole = Complex64::new(0.558772, 0.674862);
    let zero = Complex64::new(0.558625, 0.675246);
    let big = with_pair(&m, pole, zero);
    let c = cancelling_pair(&big, &u, &y, 0.01).expect("the pair cancels");
    assert!((c.pole - pole).norm() < 1e-9, "{c:?}");
    assert!((c.zero - zero).norm() < 1e-9, "{c:?}");
    assert!((c.distance - (pole - zero).norm()).abs() < 1e-12, "{c:?}");
    assert!((c.frequency_hz - 7075.3).abs() < 0.1, "{c:?}");
    // The drop is what it says (to 1e-9 points, the two filters' rounding): the fits
    // of thesis Eq 3.13 computed by the validation code (the reduced model is the
    // 4th-order truth).
    let fit =
        |m: &PolyModel, y: &[f64]| crate::validate::fit_percent(y, &m.simulate(&u)).expect("a fit");
    let direct = fit(&big, &y) - fit(&m, &y);
    assert!(
        (c.fit_drop_points - direct).abs() <= 1e-9,
        "{} vs {direct}",
        c.fit_drop_points
    );
    assert!(c.fit_drop_points.abs() < 0.01, "{c:?}");
    // A delay beyond the first sample shifts both outputs alike.
    let mut late = big.clone();
    late.nk = 3;
    let mut truth3 = m.clone();
    truth3.nk = 3;
    let y3 = noisy(&truth3, &u, 0.02, 17);
    assert_ne!(y3, y);
    let c3 = cancelling_pair(&late, &u, &y3, 0.01).expect("the pair cancels at nk 3");
    let direct3 = fit(&late, &y3) - fit(&truth3, &y3);
    assert!(
        (c3.fit_drop_points - direct3).abs() <= 1e-9,
        "{c3:?} vs {direct3}"
    );
}

#[test]
fn a_pair_whose_removal_raises_the_fit_does_not_cancel() {
    // The same pair on noise-free data: without it the fit rises by 0.17 points (to
    // 100 %). A pair that harms the fit is a poor model's, not a redundant one.
    let m = thesis_bf();
    let u = white_noise(1 << 14, 1.0, 7);
    let y = m.simulate(&u);
    let big = with_pair(
        &m,
        Complex64::new(0.558772, 0.674862),
        Complex64::new(0.558625, 0.675246),
    );
    assert_eq!(cancelling_pair(&big, &u, &y, 0.01), None);
    assert!(cancelling_pair(&big, &u, &y, 1.0).is_some_and(|c| c.fit_drop_points < -0.1));
}

#[test]
fn a_pair_the_output_needs_is_not_removed() {
    let m = thesis_bf();
    let u = white_noise(1 << 14, 1.0, 8);
    // A lightly damped mode at 5 kHz with a zero 0.005 away: close in the z-plane, but
    // near the unit circle the pair shapes the response (a real, weakly coupled mode).
    let pole = Complex64::from_polar(0.998, 2.0 * std::f64::consts::PI * 5000.0 * m.ts_s);
    let zero = pole + Complex64::new(0.0, 0.005);
    let big = with_pair(&m, pole, zero);
    let y = big.simulate(&u);
    assert_eq!(cancelling_pair(&big, &u, &y, 0.01), None);
    // Without any pair closer than the tolerance there is nothing to test.
    assert_eq!(cancelling_pair(&m, &u, &m.simulate(&u), 0.01), None);
}

#[test]
fn real_roots_deflate_by_one_and_arx_is_not_tested() {
    let p = [2.0, -3.0, 1.0]; // 2 (z - 1)(z - 0.5)
    let q = deflate(&p, Complex64::new(0.5, 0.0)).unwrap();
    assert_eq!(q, vec![2.0, -2.0]);
    let q = deflate(
        &times_pair(&[1.0, 0.3], Complex64::new(0.2, 0.4)),
        Complex64::new(0.2, 0.4),
    )
    .unwrap();
    assert!(
        (q[0] - 1.0).abs() < 1e-15 && (q[1] - 0.3).abs() < 1e-15,
        "{q:?}"
    );
    assert_eq!(deflate(&[1.0], Complex64::new(0.5, 0.0)), None);
    // ARX models (their A is shared with the noise) are not tested.
    let m = thesis_bf();
    let arx = PolyModel::new(Structure::Arx, &m.f[1..], &m.b, &[], &[], &[], 1, m.ts_s);
    let u = white_noise(256, 1.0, 9);
    assert_eq!(cancelling_pair(&arx, &u, &arx.simulate(&u), 1e9), None);
}

#[test]
fn long_filters_take_the_general_loop_with_the_same_sums() {
    // Orders above 15 run in run_dyn; the fixed-size loop gives the same sums.
    let m = thesis_bf();
    let u = white_noise(2000, 1.0, 10);
    let y = m.simulate(&u);
    let full = coefficients(&m.b, &m.f);
    let reduced = coefficients(&m.b[..2], &[1.0, -0.5, 0.1]);
    let (a, b) = run::<8>(&full, &reduced, &u, &y);
    let (c, d) = run_dyn(&full, &reduced, &u, &y);
    assert!((a - c).abs() <= 1e-12 * a.max(1e-300), "{a} vs {c}");
    assert!((b - d).abs() <= 1e-12 * b, "{b} vs {d}");
    // The full model's error on its own output is rounding only.
    assert!(a <= 1e-20 * y.iter().map(|v| v * v).sum::<f64>(), "{a}");
}
