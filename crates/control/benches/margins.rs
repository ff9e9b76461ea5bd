//! All margins and the step metrics of the thesis's ZN-PI loop (docs/golden.md 3:
//! python-control takes 0.106 s for margins + step_info of this loop).

use control::Pid;
use control::loops::{Cut, open_loop};
use control::margins::margins;
use control::reference::Reference;
use control::rootlocus::axis_crossings;
use control::sampled::{Drive, LoopConfig, simulate};
use criterion::{Criterion, criterion_group, criterion_main};

fn bench(c: &mut Criterion) {
    let p = plant::thesis::plant_eq_5_3();
    let pid = Pid::pi(0.864, 2894.0);
    let cfg = LoopConfig::ideal(p.to_ss().unwrap(), -1.0, 20e-6, Some((-50.0, 500.0)));
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    c.bench_function("margins_zn_loop", |b| {
        b.iter(|| {
            let l = open_loop(&p, -1.0, &pid, Cut::Error).unwrap();
            margins(&l.l).unwrap()
        })
    });
    c.bench_function("margins_and_step_zn_loop", |b| {
        b.iter(|| {
            let l = open_loop(&p, -1.0, &pid, Cut::Error).unwrap();
            let m = margins(&l.l).unwrap();
            let (_, r) = simulate(&cfg, &Drive::Closed(pid), &step, 0.06).unwrap();
            (m, r.step)
        })
    });
    c.bench_function("root_locus_crossings", |b| {
        b.iter(|| axis_crossings(&p.scaled(-1.0)).unwrap())
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
