//! One ILC iteration on a period of 2^16 samples (1.31 s at 50 kHz, a 0.76 Hz triangle):
//! the thesis rig's loop run over the period with the feedforward (16-bit converters,
//! the 8 nm decoder, noise and disturbance on, limits -50..500 V), then the update
//! `u <- Q (u + L e)` ([`Learner`]: two real DFTs of the period). The target is under 5 ms.

use control::sampled::{Disturbance, SensorNoise};
use control::scan::{self, Learner, LearningSource, LoopModel, ScanPlan, TrialBuffers, ilc};
use control::{LoopConfig, Pid, Quantizer, Reference};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const TS: f64 = 20e-6;

fn bench(c: &mut Criterion) {
    let n = 1usize << 16;
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let pid = Pid::pi(0.864, 2894.0);
    let mut cfg = LoopConfig::ideal(p.clone(), -1.0, TS, Some((-50.0, 500.0)));
    cfg.dac = Some(Quantizer::bits(16, -10_000.0, 10_000.0).unwrap());
    cfg.adc = Some(Quantizer::bits(16, -20.0, 20.0).unwrap());
    cfg.decoder = Some(Quantizer {
        lsb: 0.008,
        min: -16.0,
        max: 16.0,
    });
    cfg.disturbance = Some(Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    });
    cfg.noise = Some(SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, 0.5793],
        d: vec![1.0, -0.4078],
    });
    let r = Reference::ScanTriangle {
        amplitude_um: 1.0,
        period_s: n as f64 * TS,
        rounding: 0.1,
    };
    let (period_um, lines) = scan::period_of(&r, TS).unwrap();
    let plan = ScanPlan {
        cfg,
        pid,
        period_um,
        lines,
        warmup_periods: 0,
        periods: 1,
        central: 0.8,
    };
    let model = LoopModel::new(&p, -1.0, &pid, TS).unwrap();
    let d = ilc::design(&model, &LearningSource::Model, n, &Default::default()).unwrap();
    let mut learner = Learner::new(&d);
    let mut buf = TrialBuffers::default();
    let mut g = c.benchmark_group("ilc_iteration_2^16");
    g.sample_size(20);
    let mut u = vec![0.0; n];
    g.bench_function("run_one_period_and_update", |b| {
        // As `scan::learn` iterates: the run, the step with the metrics beside it, and
        // the next feedforward copied out.
        b.iter(|| {
            plan.iterate(black_box(&u), 0, false, &mut buf, &mut learner)
                .unwrap();
            u.copy_from_slice(learner.output());
        })
    });
    g.bench_function("update_only", |b| {
        let e = vec![1e-3; n];
        b.iter(|| learner.learn(black_box(&e)).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
