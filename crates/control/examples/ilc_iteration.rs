//! ILC iterations of the `scan` bench (a 2^16-sample period of the thesis rig with
//! converters, noise and disturbance, then the update), a given number of times, for
//! `perf stat -e instructions` and callgrind: `ilc_iteration [iterations]`. It prints a
//! checksum of every trace column and of the learnt feedforward, so that a change to the
//! loop can be shown to leave the numbers bit for bit as they were.
use control::sampled::{Disturbance, SensorNoise, Trace};
use control::scan::{self, Learner, LearningSource, LoopModel, ScanPlan, TrialBuffers, ilc};
use control::{LoopConfig, Pid, Quantizer, Reference};

const TS: f64 = 20e-6;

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
