//! Benchmarks on 2^19 samples, the thesis's record length (docs/golden.md 3 lists the
//! peers: scipy Welch 0.105 s, numpy ARX 0.089 s, scipy least_squares BJ 3.3 s).
//! `cargo bench -p sysid`

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::pem::{PemOptions, bj, oe};
use sysid::signals::{Sweep, chirp, white_noise};
use sysid::spectra::{Welch, WelchOptions};
use sysid::tffit::{TfFitOptions, tffit};

fn record() -> IoData {
    let truth = PolyModel::thesis_eq_3_12();
    let n = 1 << 19;
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).unwrap();
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    IoData::new(u, y, Timebase::discrete(20e-6).unwrap()).unwrap()
}

fn benches(c: &mut Criterion) {
    let data = record();
    let mut g = c.benchmark_group("2^19 samples");
    g.sample_size(10);
    let mut welch = Welch::new(WelchOptions::default());
    g.bench_function("welch H1+H2+coherence, nperseg 8192, Hann, 50 %", |b| {
        b.iter(|| welch.estimate(black_box(&data)).unwrap())
    });
    g.bench_function("ARX [4 4 1] (block QR)", |b| {
        b.iter(|| sysid::arx::arx(black_box(&data), 4, 4, 1).unwrap())
    });
    let opts = PemOptions::default();
    g.bench_function("BJ nb4 nc1 nd1 nf4 nk1 (IV start + LM)", |b| {
        b.iter(|| bj(black_box(&data), 4, 1, 1, 4, 1, &opts).unwrap())
    });
    g.bench_function("OE nb4 nf4 nk1 (IV start + LM)", |b| {
        b.iter(|| oe(black_box(&data), 4, 4, 1, &opts).unwrap())
    });
    let frf = welch.estimate(&data).unwrap().frf;
    let topts = TfFitOptions {
        f_min_hz: 100.0,
        f_max_hz: Some(10e3),
        ..Default::default()
    };
    g.bench_function("tf fit 4 poles 3 zeros (SK + LM, on the Welch FRF)", |b| {
        b.iter(|| tffit(black_box(&frf), &topts).unwrap())
    });
    g.finish();
}

criterion_group!(sysid_benches, benches);
criterion_main!(sysid_benches);
