//! Checksums of the sampled loop's traces and metrics over a matrix of configurations
//! (converters, noise, disturbance, feedforward, limits, oversampling, controllers,
//! plants), for showing that a change to the loop's internals leaves every number bit
//! for bit as it was: run it before and after and `diff` the outputs.
use control::sampled::{Drive, LoopConfig, Trace, simulate, simulate_metrics};
use control::{AntiWindup, Pid, Reference, StepInfoOptions};

/// FNV-1a over the bit patterns.
fn hash(xs: &[f64]) -> u64 {
    xs.iter().fold(0xcbf2_9ce4_8422_2325, |h, x| {
        (h ^ x.to_bits()).wrapping_mul(0x0100_0000_01b3)
    })
}

fn trace_hash(t: &Trace) -> u64 {
    hash(&[
        f64::from_bits(hash(&t.t_s)),
        f64::from_bits(hash(&t.reference_um)),
        f64::from_bits(hash(&t.position_um)),
        f64::from_bits(hash(&t.measured_um)),
        f64::from_bits(hash(&t.voltage_v)),
        f64::from_bits(hash(&t.command_v)),
        f64::from_bits(hash(&t.error_um)),
    ])
}

fn main() {
    let thesis = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    // A plant with a repeated pole (the dense fallback) and a first-order one.
    let dense = plant::Tf::new(
        vec![4.0e6],
        vec![1.0, 4.0e3, 4.0e6],
        plant::Timebase::Continuous,
    )
    .unwrap()
    .to_ss()
    .unwrap();
    let first = plant::Tf::new(vec![2.0e3], vec![1.0, 1.0e3], plant::Timebase::Continuous)
        .unwrap()
        .to_ss()
        .unwrap();
    let plants = [("thesis", thesis), ("dense", dense), ("first", first)];
    let pids = [
        ("zn", Pid::pi(0.864, 2894.0)),
        ("ise", Pid::pi(3030.85, 0.10)),
        ("pid", {
            let mut p = Pid::pi(0.5, 2000.0);
            p.kd = 1e-5;
            p.tf_s = 1e-4;
            p.anti_windup = AntiWindup::Clamping;
            p
        }),
        ("back", {
            let mut p = Pid::pi(0.864, 2894.0);
            p.anti_windup = AntiWindup::BackCalculation { tt_s: 1e-3 };
            p
        }),
    ];
    let refs = [
        Reference::Step {
            amplitude_um: 1.0,
            t0_s: 0.0,
        },
        Reference::Step {
            amplitude_um: 2.0,
            t0_s: 1e-3,
        },
        Reference::ScanTriangle {
            amplitude_um: 1.0,
            period_s: 0.01,
            rounding: 0.1,
        },
    ];
    let opts = StepInfoOptions::default();
    for (pname, p) in &plants {
        for hw in 0..4 {
            for os in [1usize, 3] {
                let mut cfg = LoopConfig::ideal(p.clone(), -1.0, 20e-6, Some((-50.0, 500.0)));
                cfg.oversample = os;
                if hw & 1 == 1 {
                    cfg.dac = Some(control::rig::dac());
                    cfg.adc = Some(control::rig::adc());
                    cfg.decoder = Some(control::rig::decoder());
                }
                if hw & 2 == 2 {
                    cfg.disturbance = Some(control::rig::disturbance());
                    cfg.noise = Some(control::rig::sensor_noise());
                    cfg.seed = 7;
                }
                for ff in [false, true] {
                    cfg.feedforward_v =
                        ff.then(|| (0..3000).map(|k| 30.0 * (k as f64 * 0.01).sin()).collect());
                    for (cname, c) in &pids {
                        for (ri, r) in refs.iter().enumerate() {
                            let drive = Drive::Closed(*c);
                            let (tr, m) = simulate(&cfg, &drive, r, 0.05).unwrap();
                            let mo = simulate_metrics(&cfg, &drive, r, 0.05, &opts).unwrap();
                            println!(
                                "{pname} hw{hw} os{os} ff{} {cname} r{ri}: trace {:016x} metrics {:?} | {:?}",
                                ff as u8,
                                trace_hash(&tr),
                                m,
                                mo
                            );
                        }
                    }
                    for (di, drive) in [
                        Drive::OpenFeedforward,
                        Drive::OpenVoltage((0..2000).map(|k| (k % 300) as f64 * 0.7).collect()),
                    ]
                    .iter()
                    .enumerate()
                    {
                        let (tr, m) = simulate(&cfg, drive, &refs[2], 0.05).unwrap();
                        println!(
                            "{pname} hw{hw} os{os} ff{} open{di}: trace {:016x} metrics {m:?}",
                            ff as u8,
                            trace_hash(&tr)
                        );
                    }
                }
            }
        }
    }
}
