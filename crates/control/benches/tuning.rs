//! Each tuning method on the thesis's 6th-order loop (Eq 5.3).

use control::Pid;
use control::sampled::LoopConfig;
use control::tuning::{ise, ms, zn};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let p = plant::thesis::plant_eq_5_3();
    let hp = p.scaled(-1.0);
    let pss = p.to_ss().unwrap();
    let start = Some(Pid::pi(0.864, 2894.0));
    let cfg = LoopConfig::ideal(pss.clone(), -1.0, 20e-6, Some((-50.0, 500.0)));
    let mut g = c.benchmark_group("tuning");
    g.sample_size(10);
    g.bench_function("zn", |b| b.iter(|| zn::zn(&hp, 0.0).unwrap()));
    g.bench_function("ise_pi_unconstrained", |b| {
        b.iter(|| {
            ise::ise(
                &pss,
                -1.0,
                &ise::IseOptions {
                    start,
                    ..Default::default()
                },
            )
            .unwrap()
        })
    });
    g.bench_function("ise_pi_constrained", |b| {
        b.iter(|| {
            ise::ise(
                &pss,
                -1.0,
                &ise::IseOptions {
                    start,
                    sign_constraint: true,
                    voltage: Some(ise::VoltageCheck {
                        cfg: cfg.clone(),
                        step_um: 1.0,
                        duration_s: 0.05,
                    }),
                    ..Default::default()
                },
            )
            .unwrap()
        })
    });
    g.bench_function("ms_pi", |b| {
        b.iter(|| ms::ms_design(&hp, &ms::MsOptions::default()).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
