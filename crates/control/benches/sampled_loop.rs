//! The thesis closed loop for 2^19 controller periods (10.49 s at 50 kHz) with
//! saturation at -50..500 V: the target is under 10 ms (scipy's dlsim needs 2 s
//! for the linear part alone, docs/golden.md 3).

use control::Pid;
use control::StepInfoOptions;
use control::reference::Reference;
use control::sampled::{Drive, LoopConfig, simulate, simulate_metrics};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn plant() -> plant::Ss {
    plant::thesis::plant_eq_5_3().to_ss().unwrap()
}

fn bench(c: &mut Criterion) {
    let n = 1usize << 19;
    let duration = n as f64 * 20e-6;
    let base = LoopConfig::ideal(plant(), -1.0, 20e-6, Some((-50.0, 500.0)));
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let zn = Drive::Closed(Pid::pi(0.864, 2894.0));
    let mut g = c.benchmark_group("sampled_loop_2^19");
    g.sample_size(20);
    g.bench_function("zn_pi_saturation", |b| {
        b.iter(|| simulate(black_box(&base), &zn, &step, duration).unwrap())
    });
    let opts = StepInfoOptions::default();
    g.bench_function("zn_pi_saturation_metrics_only", |b| {
        b.iter(|| simulate_metrics(black_box(&base), &zn, &step, duration, &opts).unwrap())
    });
    // A general law (issue 13): a notch in series with a PI, through the general loop.
    let notch_pi = Drive::General(Box::new(control::controller::Controller::series(vec![
        control::controller::Part::new(
            "notch 1",
            control::controller::PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        control::controller::Part::new(
            "PI",
            control::controller::PartKind::Pid(Pid::pi(2.0, 3.0e4)),
        ),
    ])));
    g.bench_function("notch_pi_general_metrics_only", |b| {
        b.iter(|| simulate_metrics(black_box(&base), &notch_pi, &step, duration, &opts).unwrap())
    });
    let ise = Drive::Closed(Pid::pi(3030.85, 0.10));
    g.bench_function("ise_pi_saturated_oscillation", |b| {
        b.iter(|| simulate(black_box(&base), &ise, &step, duration).unwrap())
    });
    let mut hw = base.clone();
    hw.dac = Some(control::rig::dac());
    hw.adc = Some(control::rig::adc());
    hw.decoder = Some(control::rig::decoder());
    hw.disturbance = Some(control::rig::disturbance());
    hw.noise = Some(control::rig::sensor_noise());
    g.bench_function("zn_pi_quantised_noisy", |b| {
        b.iter(|| simulate(black_box(&hw), &zn, &step, duration).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
