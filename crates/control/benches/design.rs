//! The damping designers of issue 13 on the thesis rig (Eq 3.15 x Eq 5.2, H = -1,
//! 50 kHz): each design from the model, verified on the dense grids (the responses are
//! built once, outside the timing).

use control::design::judge::Rig;
use control::design::{DesignOptions, Method, design, plan};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let rig = Rig {
        actuator: plant::thesis::actuator_eq_3_15().to_zpk().unwrap(),
        amplifier: Some(plant::thesis::amplifier_eq_5_2().to_zpk().unwrap()),
        sensor_gain: -1.0,
        ts_s: 20e-6,
        u_limits_v: (-50.0, 500.0),
        converters: [None; 3],
    };
    let opts = DesignOptions::default();
    let (coarse, dense) = plan::model_responses(&rig, &opts).unwrap();
    let modes = plan::model_modes(&rig.actuator);
    let dc = rig.plant(1.0).unwrap().dcgain().unwrap() * rig.sensor_gain;
    let sc = plan::scales(dc, &modes, 1).unwrap();
    let mut g = c.benchmark_group("design");
    g.sample_size(10);
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        g.bench_function(m.name(), |b| {
            b.iter(|| design(m, &sc, &coarse, &dense, &opts).unwrap())
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
