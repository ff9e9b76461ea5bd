//! Thesis round trip at full length: chirp -> BJ plant with noise -> BJ fit.
//! `cargo run --release -p sysid --example roundtrip`
use plant::Timebase;
use std::time::Instant;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{PemOptions, bj, oe};
use sysid::signals::{Sweep, chirp, white_noise};

/// A record of copies of `u` and `y` sampled every `ts_s` seconds.
fn rec(u: &[f64], y: &[f64], ts_s: f64) -> IoData {
    IoData::new(u.to_vec(), y.to_vec(), Timebase::Discrete { ts_s }).expect("a valid record")
}
/// Fit % (thesis Eq 3.13) of a simulation.
fn fit(y: &[f64], yhat: &[f64]) -> f64 {
    sysid::validate::fit_percent(y, yhat).expect("a non-constant record of equal length")
}

fn main() {
    let truth = PolyModel::thesis_eq_3_12();
    let n = 1 << 19;
    let sd: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().unwrap())
        .unwrap_or(0.02);
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, sd, 11));
    let yv = truth.simulate_with_noise(&u, &white_noise(n, sd, 12));
    println!(
        "true fit est {:.3} val {:.3}",
        fit(&y, &truth.simulate(&u)),
        fit(&yv, &truth.simulate(&u))
    );
    let t = Instant::now();
    let r = bj(&rec(&u, &y, 20e-6), 4, 1, 1, 4, 1, &PemOptions::default()).unwrap();
    println!(
        "BJ {:?} in {:?}: status {:?} iters {} costs {:?}",
        r.params,
        t.elapsed(),
        r.status,
        r.iterations,
        r.cost_history
    );
    println!("BJ val fit {:.3}", fit(&yv, &r.model.simulate(&u)));
    let t = Instant::now();
    let r = oe(&rec(&u, &y, 20e-6), 4, 4, 1, &PemOptions::default()).unwrap();
    println!(
        "OE in {:?}: status {:?} iters {} val fit {:.3}",
        t.elapsed(),
        r.status,
        r.iterations,
        fit(&yv, &r.model.simulate(&u))
    );
}
