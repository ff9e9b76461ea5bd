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

/// Issue 14: the synthetic actuator of data/plant/thesis_hysteresis.toml (20 plays,
/// loop width 15.0 % of the -50..500 V range, creep lags of 50 ms and 500 ms) in front
/// of the thesis dynamics (Eq 3.12), 2 s at 50 kHz of `excite --signal triangle --freq
/// 5Hz --samples 100000` (five levels), output noise 25 nm; identified with 12 plays and
/// two creep lags.
fn hysteresis(c: &mut Criterion) {
    use plant::hysteresis::{Creep, Hysteresis, PrandtlIshlinskii};
    use sysid::hysteresis::{HysteresisOptions, identify};
    use sysid::signals::{Wave, stepped};
    let r = PrandtlIshlinskii::uniform_thresholds(550.0, 20);
    // The weights of data/plant/thesis_hysteresis.toml.
    let a = vec![
        0.49385, 0.10209, 0.086419, 0.073152, 0.061922, 0.052416, 0.044369, 0.037557, 0.031792,
        0.026911, 0.02278, 0.019283, 0.016322, 0.013817, 0.011695, 0.0099, 0.0083802, 0.0070937,
        0.0060047, 0.0050828,
    ];
    let truth = Hysteresis {
        creep: Some(Creep::new(vec![0.05, 0.5], vec![0.02, 0.03], 20e-6).unwrap()),
        ..Hysteresis::classical(PrandtlIshlinskii::new(r, a).unwrap())
    };
    let n = 100_000;
    let v = stepped(n, 20e-6, 5.0, (-50.0, 500.0), 5, Wave::Triangle).unwrap();
    let g = PolyModel::thesis_eq_3_12();
    let y: Vec<f64> = g
        .simulate(&truth.apply(&v))
        .iter()
        .zip(white_noise(n, 0.025, 7))
        .map(|(a, e)| a + e)
        .collect();
    let data = IoData::new(v, y, Timebase::discrete(20e-6).unwrap()).unwrap();
    let opts = HysteresisOptions {
        creep_taus_s: vec![0.05, 0.5],
        range_v: Some((-50.0, 500.0)),
        ..Default::default()
    };
    let mut grp = c.benchmark_group("hysteresis, 2 s at 50 kHz");
    grp.sample_size(10);
    grp.bench_function(
        "identify 12 plays + 2 creep lags through the BJ dynamics (clarabel)",
        |b| b.iter(|| identify(black_box(&data), Some(&g), &opts).unwrap()),
    );
    grp.finish();
}

criterion_group!(sysid_benches, benches, hysteresis);
criterion_main!(sysid_benches);
