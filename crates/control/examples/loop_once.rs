//! One run of the thesis loop (2^19 steps by default), metrics only: for profiling and
//! instruction counts (`valgrind --tool=callgrind`).
use control::reference::Reference;
use control::sampled::{Drive, LoopConfig, simulate_metrics};
use control::{Pid, StepInfoOptions};

fn main() {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let cfg = LoopConfig::ideal(p, -1.0, 20e-6, Some((-50.0, 500.0)));
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1 << 19);
    let t = std::time::Instant::now();
    let m = simulate_metrics(
        &cfg,
        &Drive::Closed(Pid::pi(0.864, 2894.0)),
        &Reference::Step {
            amplitude_um: 1.0,
            t0_s: 0.0,
        },
        n as f64 * 20e-6,
        &StepInfoOptions::default(),
    )
    .unwrap();
    eprintln!(
        "{n} steps in {:?}; settling {:?}",
        t.elapsed(),
        m.step.map(|s| s.settling_time_s)
    );
}
