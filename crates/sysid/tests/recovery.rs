//! Noise-free data from known models is recovered to 1e-6 relative (issue 3 acceptance).

use plant::Timebase;
use sysid::IoData;
use sysid::model::{PolyModel, Structure};
use sysid::pem::{FitStatus, PemOptions, armax, bj, oe};
use sysid::signals::white_noise;

/// A record of copies of `u` and `y` sampled every `ts_s` seconds.
fn rec(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid record")
}
fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let d: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt();
    d / b.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Thesis Eq 3.12 (docs/golden.md 1).
fn thesis_bj() -> PolyModel {
    PolyModel::thesis_eq_3_12()
}

#[test]
fn noise_free_oe_is_recovered() {
    let truth = thesis_bj();
    let u = white_noise(20_000, 1.0, 1);
    let y = truth.simulate(&u);
    let r = oe(&rec(&u, &y, 20e-6), 4, 4, 1, &PemOptions::default()).unwrap();
    let want = [&truth.b[..], &truth.f[1..]].concat();
    let e = rel_err(&r.params, &want);
    println!(
        "OE noise-free: rel err {e:.3e}, status {:?}, iterations {}",
        r.status, r.iterations
    );
    assert!(e < 1e-6, "OE relative error {e}");
}

#[test]
fn noise_free_bj_is_recovered() {
    // Without noise only B and F are identifiable (any C, D give zero cost): they must
    // be recovered to 1e-6 with the full thesis structure nb4 nc1 nd1 nf4 nk1.
    let truth = thesis_bj();
    let u = white_noise(20_000, 1.0, 2);
    let y = truth.simulate(&u);
    let r = bj(&rec(&u, &y, 20e-6), 4, 1, 1, 4, 1, &PemOptions::default()).unwrap();
    let got = [&r.model.b[..], &r.model.f[1..]].concat();
    let want = [&truth.b[..], &truth.f[1..]].concat();
    let err = rel_err(&got, &want);
    println!(
        "BJ noise-free: B,F rel err {err:.3e}, status {:?}, iterations {}",
        r.status, r.iterations
    );
    assert!(err < 1e-6, "BJ relative error {err}");
}

#[test]
fn noise_free_armax_is_recovered() {
    let truth = PolyModel::new(
        Structure::Armax,
        &[-1.5, 0.7],
        &[1.0, 0.5],
        &[],
        &[],
        &[],
        1,
        1.0,
    );
    let u = white_noise(5000, 1.0, 4);
    let y = truth.simulate(&u);
    let r = armax(&rec(&u, &y, 1.0), 2, 2, 1, 1, &PemOptions::default()).unwrap();
    let got = [&r.model.a[1..], &r.model.b[..]].concat();
    let err = rel_err(&got, &truth.params());
    println!(
        "ARMAX noise-free: A,B rel err {err:.3e}, status {:?}",
        r.status
    );
    assert!(err < 1e-6, "ARMAX relative error {err}");
}

#[test]
fn a_fit_stopped_at_max_iter_keeps_its_best_iterate_and_says_so() {
    // From a deliberately poor start (the true B, F with F's modes moved 5 % in
    // frequency), one iteration cannot reach the minimum: the status says so, the
    // model is the best iterate seen, and its loss is the smallest in the history.
    let truth = thesis_bj();
    let n = 1 << 14;
    let u = sysid::signals::white_noise(n, 1.0, 31);
    let y = truth.simulate_with_noise(&u, &sysid::signals::white_noise(n, 0.05, 32));
    let poles = plant::poly::roots(&truth.f).unwrap();
    let moved: Vec<num_complex::Complex64> = poles
        .iter()
        .map(|p| num_complex::Complex64::from_polar(p.norm(), p.arg() * 1.05))
        .collect();
    let f = plant::poly::from_roots(&moved);
    let start = PolyModel::new(
        sysid::model::Structure::Oe,
        &[],
        &truth.b,
        &[],
        &[],
        &f[1..],
        truth.nk,
        truth.ts_s,
    );
    let opts = PemOptions {
        max_iter: 1,
        ..Default::default()
    };
    let r = sysid::pem::pem(&rec(&u, &y, truth.ts_s), &start, &opts).unwrap();
    assert_eq!(r.status, FitStatus::MaxIterations, "{:?}", r.cost_history);
    assert!(r.iterations <= 1);
    let best = r.cost_history.iter().copied().fold(f64::INFINITY, f64::min);
    assert_eq!(r.loss, best, "{:?}", r.cost_history);
    assert!(r.loss < r.cost_history[0]);
    // The same start with the default budget converges to a lower cost.
    let full = sysid::pem::pem(&rec(&u, &y, truth.ts_s), &start, &PemOptions::default()).unwrap();
    assert!(full.status.converged(), "{:?}", full.status);
    assert!(full.loss < r.loss);
}
