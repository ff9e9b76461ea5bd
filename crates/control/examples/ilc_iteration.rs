//! ILC iterations of the `scan` bench (a 2^16-sample period of the thesis rig with
//! converters, noise and disturbance, then the update), a given number of times, for
//! `perf stat -e instructions` and callgrind: `ilc_iteration [iterations]`. It prints a
//! checksum of every trace column and of the learnt feedforward, so that a change to the
//! loop can be shown to leave the numbers bit for bit as they were.
#[path = "../benches/ilc_problem/mod.rs"]
mod ilc_problem;

use control::sampled::Trace;
use control::scan::{Learner, TrialBuffers};

/// FNV-1a over the bit patterns.
fn hash(xs: &[f64]) -> u64 {
    xs.iter().fold(0xcbf2_9ce4_8422_2325, |h, x| {
        (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3)
    })
}

fn trace_hash(t: &Trace) -> [u64; 7] {
    [
        hash(&t.t_s),
        hash(&t.reference_um),
        hash(&t.position_um),
        hash(&t.measured_um),
        hash(&t.voltage_v),
        hash(&t.command_v),
        hash(&t.error_um),
    ]
}

/// CPU time (user + system, s) of the calling thread, from Linux's
/// `/proc/thread-self/stat` (clock ticks of 10 ms); `None` elsewhere.
fn thread_cpu_s() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn main() {
    let iterations: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(20);
    let n = 1usize << 16;
    let (plan, d) = ilc_problem::problem(n);
    let mut learner = Learner::new(&d);
    let mut buf = TrialBuffers::default();
    let mut u = vec![0.0; n];
    let t0 = std::time::Instant::now();
    let c0 = thread_cpu_s();
    let mut last = None;
    for k in 0..iterations {
        let t = plan
            .iterate(&u, k as u64, k + 1 == iterations, &mut buf, &mut learner)
            .unwrap();
        u.copy_from_slice(learner.output());
        last = Some(t);
    }
    let el = t0.elapsed();
    let c1 = thread_cpu_s();
    if let Some(t) = last {
        let tr = t.trace.as_ref().map(trace_hash);
        println!(
            "rms {:e} error {:016x} u {:016x} trace {:016x?}",
            t.metrics.all.rms_error_um,
            hash(&t.measured_error_um),
            hash(learner.output()),
            tr
        );
    }
    eprintln!(
        "{iterations} iterations in {el:?} wall ({:?} each)",
        el / iterations.max(1) as u32
    );
    if let (Some(a), Some(b)) = (c0, c1) {
        eprintln!(
            "main thread CPU {:.3} s ({:.2} ms per iteration, 10 ms ticks)",
            b - a,
            (b - a) * 1e3 / iterations.max(1) as f64
        );
    }
}
