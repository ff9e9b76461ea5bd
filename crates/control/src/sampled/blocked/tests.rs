//! The blocked loop against `general_loop`, bit for bit.

use super::super::{Drive, Kept, LoopConfig, Trace, run};
use crate::pid::{AntiWindup, Pid};
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

fn bits(t: &Trace) -> Vec<Vec<u64>> {
    [
        &t.t_s,
        &t.reference_um,
        &t.position_um,
        &t.measured_um,
        &t.voltage_v,
        &t.command_v,
        &t.error_um,
    ]
    .iter()
    .map(|c| c.iter().map(|v| v.to_bits()).collect())
    .collect()
}

fn configs() -> Vec<(String, LoopConfig)> {
    let thesis = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let first = plant::Tf::new(vec![2.0e3], vec![1.0, 1.0e3], plant::Timebase::Continuous)
        .unwrap()
        .to_ss()
        .unwrap();
    let mut out = Vec::new();
    for (pname, p) in [("thesis", &thesis), ("first order", &first)] {
        for hw in 0..4 {
            for ff in [false, true] {
                for limits in [Some((-50.0, 500.0)), None] {
                    let mut cfg = LoopConfig::ideal(p.clone(), -1.0, 20e-6, limits);
                    if hw & 1 == 1 {
                        cfg.dac = Some(crate::rig::dac());
                        cfg.adc = Some(crate::rig::adc());
                        cfg.decoder = Some(crate::rig::decoder());
                    }
                    if hw & 2 == 2 {
                        cfg.disturbance = Some(crate::rig::disturbance());
                        cfg.noise = Some(crate::rig::sensor_noise());
                        cfg.seed = 5;
                    }
                    // A feedforward shorter than the run (its last value held).
                    cfg.feedforward_v =
                        ff.then(|| (0..700).map(|k| 40.0 * (k as f64 * 0.013).sin()).collect());
                    out.push((format!("{pname} hw {hw} ff {ff} limits {limits:?}"), cfg));
                }
            }
        }
    }
    out
}

fn drives() -> Vec<Drive> {
    let mut pid = Pid::pi(0.5, 2000.0);
    pid.kd = 1e-5;
    pid.tf_s = 1e-4;
    pid.anti_windup = AntiWindup::Clamping;
    let mut back = Pid::pi(0.864, 2894.0);
    back.anti_windup = AntiWindup::BackCalculation { tt_s: 1e-3 };
    let notch_pi = crate::controller::Controller::series(vec![
        crate::controller::Part::new(
            "notch",
            crate::controller::PartKind::Notch {
                f_hz: 2440.0,
                zeta_zero: 0.015,
                zeta_pole: 1.0,
            },
        ),
        crate::controller::Part::new("PI", crate::controller::PartKind::Pid(Pid::pi(2.0, 3.0e4))),
    ]);
    vec![
        Drive::Closed(Pid::pi(0.864, 2894.0)),
        // Saturates and oscillates at the limits; diverges without them.
        Drive::Closed(Pid::pi(3030.85, 0.10)),
        Drive::Closed(pid),
        Drive::Closed(back),
        Drive::General(Box::new(notch_pi)),
        Drive::OpenFeedforward,
        Drive::OpenVoltage((0..900).map(|k| (k % 300) as f64 * 0.7).collect()),
    ]
}

#[test]
fn the_blocked_loop_is_the_general_loop_bit_for_bit() {
    let refs = [
        Reference::Step {
            amplitude_um: 1.0,
            t0_s: 1e-3,
        },
        Reference::ScanTriangle {
            amplitude_um: 1.0,
            period_s: 4e-3,
            rounding: 0.1,
        },
    ];
    let opts = StepInfoOptions::default();
    let mut blocked_runs = 0;
    for (name, cfg) in configs() {
        for drive in drives() {
            for r in &refs {
                // 1003 samples: three whole blocks and a partial one.
                let dur = 1003.0 * cfg.ts_s;
                let fast = super::FastPlant::new(&cfg.plant, cfg.ts_s).unwrap();
                blocked_runs += usize::from(super::applies(&cfg, &fast));
                let (ta, ma) =
                    run(&cfg, &drive, r, dur, &opts, true, true, Kept::default()).unwrap();
                let (tb, mb) =
                    run(&cfg, &drive, r, dur, &opts, true, false, Kept::default()).unwrap();
                let what = format!("{name}, {drive:?}, {r:?}");
                assert_eq!(format!("{ma:?}"), format!("{mb:?}"), "{what}");
                let (ta, tb) = (ta.unwrap(), tb.unwrap());
                assert_eq!(ta.t_s.len(), 1003, "{what}");
                assert!(bits(&ta) == bits(&tb), "{what}");
                // Metrics only: the same figures.
                let (_, mc) =
                    run(&cfg, &drive, r, dur, &opts, false, true, Kept::default()).unwrap();
                assert_eq!(format!("{mc:?}"), format!("{mb:?}"), "{what}");
            }
        }
    }
    assert!(blocked_runs > 100, "{blocked_runs}");
}

#[test]
fn a_long_run_with_its_noise_made_on_a_second_thread_is_the_general_loop() {
    // 5 chunks and a part (the inputs are made on a second thread from 4 chunks on, when
    // the machine has two cores): the same seeded stream, drawn in the same order.
    let (_, mut cfg) = configs()
        .into_iter()
        .find(|(n, _)| n == "thesis hw 3 ff true limits Some((-50.0, 500.0))")
        .unwrap();
    cfg.seed = 99;
    let n = 5 * super::super::inputs::CHUNK + 123;
    let r = Reference::ScanTriangle {
        amplitude_um: 1.0,
        period_s: 0.02,
        rounding: 0.1,
    };
    let opts = StepInfoOptions::default();
    for drive in drives() {
        let dur = n as f64 * cfg.ts_s;
        let (ta, ma) = run(&cfg, &drive, &r, dur, &opts, true, true, Kept::default()).unwrap();
        let (tb, mb) = run(&cfg, &drive, &r, dur, &opts, true, false, Kept::default()).unwrap();
        assert_eq!(format!("{ma:?}"), format!("{mb:?}"), "{drive:?}");
        let (ta, tb) = (ta.unwrap(), tb.unwrap());
        assert_eq!(ta.t_s.len(), n);
        assert!(bits(&ta) == bits(&tb), "{drive:?}");
    }
}
