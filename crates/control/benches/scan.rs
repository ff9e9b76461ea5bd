//! One ILC iteration on a period of 2^16 samples (1.31 s at 50 kHz, a 0.76 Hz triangle):
//! the thesis rig's loop run over the period with the feedforward (16-bit converters,
//! the 8 nm decoder, noise and disturbance on, limits -50..500 V), then the update
//! `u <- Q (u + L e)` ([`Learner`]: two real DFTs of the period). The target is under 5 ms.

mod ilc_problem;

use control::scan::{Learner, TrialBuffers};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let n = 1usize << 16;
    let (plan, d) = ilc_problem::problem(n);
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
