//! The thesis's sampled-data loop against an independent implementation
//! (tests/crosscheck/sampled_loop.py: python-control c2d + a numpy loop) and docs/golden.md.

use control::reference::Reference;
use control::sampled::{Drive, LoopConfig, Quantizer, RunStatus, simulate, simulate_metrics};
use control::stepinfo::StepInfoOptions;
use control::{AntiWindup, DerivativeOn, Pid};
use plant::Ss;

fn thesis_plant() -> Ss {
    // A(s) (Eq 5.2) times G(s) (Eq 3.15); H = -1 is the sensor gain.
    plant::thesis::plant_eq_5_3().to_ss().unwrap()
}

fn ideal(plant: Ss) -> LoopConfig {
    LoopConfig::ideal(plant, -1.0, 20e-6, None)
}

#[test]
fn zn_pi_loop_matches_the_independent_loop() {
    let cfg = ideal(thesis_plant());
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let (tr, m) = simulate(&cfg, &Drive::Closed(Pid::pi(0.864, 2894.0)), &step, 0.1).unwrap();
    // tests/crosscheck/sampled_loop.py: y at k = 10, 100, 1000, 4999.
    let want = [
        (10, 0.0834231349303),
        (100, 0.259315499838),
        (1000, 0.929814569134),
        (4999, 1.00003614873),
    ];
    for (k, v) in want {
        // python-control realises the plant from the expanded polynomials (coefficients
        // up to 1e25), which costs it digits: agreement to 1e-6 relative.
        assert!(
            (tr.position_um[k] - v).abs() < 1e-6 * v,
            "k = {k}: {} vs {v}",
            tr.position_um[k]
        );
    }
    let s = m.step.unwrap();
    // docs/golden.md (continuous analysis of Eq 5.8): settling 29.33 ms, rise 15.89 ms (10-90 %),
    // overshoot 0.002 %. The 50 kHz loop: within 2 % on settling.
    let ts = s.settling_time_s.unwrap();
    assert!((ts - 29.33e-3).abs() < 0.02 * 29.33e-3, "settling {ts}");
    let tr90 = s.rise_time_s.unwrap();
    assert!((tr90 - 15.89e-3).abs() < 0.025 * 15.89e-3, "rise {tr90}");
    assert!(s.overshoot_pct < 0.05, "overshoot {}", s.overshoot_pct);
    assert!(m.steady_state_error_um.abs() < 1e-4);
    assert!((m.u_max_v - 20.5153).abs() < 1e-3);
}

#[test]
fn ise_pi_on_the_complete_plant_oscillates_in_saturation() {
    // Thesis 5.1: on hardware the ISE-PI (Eq 4.6) loop oscillates with the voltage
    // pinned at the limits, not the 10 % overshoot of the continuous 4th-order analysis.
    let mut cfg = ideal(thesis_plant());
    cfg.u_limits_v = Some((-50.0, 500.0));
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let pi = Pid {
        anti_windup: AntiWindup::Clamping,
        ..Pid::pi(3030.85, 0.10)
    };
    let (tr, m) = simulate(&cfg, &Drive::Closed(pi), &step, 0.05).unwrap();
    // tests/crosscheck/sampled_loop.py (same clamping rule): y at k = 10, 100, 1000, 2499.
    let want = [
        (10, 17.3839),
        (100, -42.1836),
        (1000, -62.3211),
        (2499, -50.3704),
    ];
    for (k, v) in want {
        assert!(
            (tr.position_um[k] - v).abs() < 1e-3 * v.abs(),
            "k = {k}: {} vs {v}",
            tr.position_um[k]
        );
    }
    assert!(m.saturation_fraction > 0.99, "{}", m.saturation_fraction);
    assert_eq!((m.u_min_v, m.u_max_v), (-50.0, 500.0));
}

#[test]
fn pi_d_with_measurement_derivative_has_no_set_point_kick() {
    let cfg = ideal(thesis_plant());
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 1e-3,
    };
    let on_meas = Pid {
        kp: 0.5,
        ki: 2000.0,
        kd: 1e-5,
        tf_s: 1e-4,
        derivative_on: DerivativeOn::Measurement,
        anti_windup: AntiWindup::None,
    };
    let on_err = Pid {
        derivative_on: DerivativeOn::Error,
        ..on_meas
    };
    let (a, _) = simulate(&cfg, &Drive::Closed(on_meas), &step, 4e-3).unwrap();
    let (b, _) = simulate(&cfg, &Drive::Closed(on_err), &step, 4e-3).unwrap();
    let k = 50; // the step sample
    // Derivative on the error kicks by Kd / (Tf + Ts) at the step; on the measurement it does not.
    let kick = 1e-5 / (1e-4 + 20e-6);
    assert!(
        (b.command_v[k] - a.command_v[k] - kick).abs() < 1e-9,
        "{} {}",
        b.command_v[k],
        a.command_v[k]
    );
}

#[test]
fn quantisers_and_oversampling() {
    let mut cfg = ideal(thesis_plant());
    cfg.dac = Some(Quantizer::bits(16, -10_000.0, 10_000.0).unwrap());
    cfg.adc = Some(Quantizer::bits(16, -20.0, 20.0).unwrap());
    cfg.oversample = 4;
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let (tr, m) = simulate(&cfg, &Drive::Closed(Pid::pi(0.864, 2894.0)), &step, 0.06).unwrap();
    assert_eq!(tr.t_s.len(), 4 * 3000);
    let lsb_v = 20_000.0 / 65536.0;
    assert!(
        tr.voltage_v
            .iter()
            .all(|v| ((v / lsb_v) - (v / lsb_v).round()).abs() < 1e-9)
    );
    let lsb_um = 40.0 / 65536.0;
    assert!(
        tr.measured_um
            .iter()
            .all(|v| ((v / lsb_um) - (v / lsb_um).round()).abs() < 1e-9)
    );
    // One DAC step moves the actuator by 0.305 V x 0.0487 um/V = 14.9 nm: the integrator
    // hunts between two DAC levels, so the error is bounded by that, not by the ADC.
    assert!(
        m.steady_state_error_um.abs() < 0.0149,
        "{}",
        m.steady_state_error_um
    );
    // Oversampling is exact: the controller-rate samples of a fine trace are the plain run.
    let mut fine = ideal(thesis_plant());
    fine.oversample = 5;
    let (f, _) = simulate(&fine, &Drive::Closed(Pid::pi(0.864, 2894.0)), &step, 0.06).unwrap();
    let (plain, _) = simulate(
        &ideal(thesis_plant()),
        &Drive::Closed(Pid::pi(0.864, 2894.0)),
        &step,
        0.06,
    )
    .unwrap();
    for k in [1, 10, 100, 1000, 2999] {
        assert!(
            (f.position_um[5 * k] - plain.position_um[k]).abs() < 1e-9,
            "k = {k}"
        );
    }
}

#[test]
fn open_loop_feedforward_reaches_the_reference_at_dc() {
    let cfg = ideal(thesis_plant());
    let step = Reference::Step {
        amplitude_um: 0.5,
        t0_s: 0.0,
    };
    let (tr, m) = simulate(&cfg, &Drive::OpenFeedforward, &step, 0.2).unwrap();
    assert!(
        m.steady_state_error_um.abs() < 5e-3,
        "{}",
        m.steady_state_error_um
    );
    // The lightly damped modes ring: large overshoot, as thesis Fig 5.14's open loop.
    assert!(m.step.unwrap().overshoot_pct > 20.0);
    assert!(
        tr.voltage_v[10] > 0.0,
        "positive volts for a positive measured step"
    );
}

#[test]
fn bad_configurations_are_refused() {
    let mut cfg = ideal(thesis_plant());
    cfg.u_limits_v = Some((500.0, -50.0));
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let d = Drive::Closed(Pid::pi(0.864, 2894.0));
    assert!(
        simulate(&cfg, &d, &step, 0.01)
            .unwrap_err()
            .to_string()
            .contains("lower < upper")
    );
    let cfg = ideal(thesis_plant());
    assert!(simulate(&cfg, &d, &step, 0.0).is_err());
    assert!(simulate(&cfg, &d, &step, f64::NAN).is_err());
    let mut cfg = ideal(thesis_plant());
    cfg.ts_s = -1.0;
    assert!(simulate(&cfg, &d, &step, 0.01).is_err());
}

#[test]
fn fast_path_equals_the_general_loop() {
    use control::StepInfoOptions;
    use control::sampled::{simulate_metrics, simulate_metrics_general};
    let mut cfg = ideal(thesis_plant());
    cfg.u_limits_v = Some((-50.0, 500.0));
    let opts = StepInfoOptions::default();
    let refs = [
        Reference::Step {
            amplitude_um: 1.0,
            t0_s: 1e-3,
        },
        Reference::Staircase {
            step_um: 0.25,
            steps: 4,
            dwell_s: 0.02,
            back: true,
        },
    ];
    let ctrls = [
        Pid::pi(0.864, 2894.0),
        Pid::pi(3030.85, 0.10),
        Pid {
            kp: 0.5,
            ki: 2000.0,
            kd: 1e-5,
            tf_s: 1e-4,
            derivative_on: DerivativeOn::Measurement,
            anti_windup: AntiWindup::BackCalculation { tt_s: 1e-3 },
        },
        Pid {
            kp: 0.5,
            ki: 2000.0,
            kd: 1e-5,
            tf_s: 0.0,
            derivative_on: DerivativeOn::Error,
            anti_windup: AntiWindup::None,
        },
    ];
    for r in &refs {
        for c in &ctrls {
            let d = Drive::Closed(*c);
            let fast = simulate_metrics(&cfg, &d, r, 0.1, &opts);
            let general = simulate_metrics_general(&cfg, &d, r, 0.1, &opts);
            match (fast, general) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "{c:?} {r:?}"),
                (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string()),
                (a, b) => panic!("paths disagree: {a:?} vs {b:?}"),
            }
        }
    }
}

#[test]
fn ise_pi_needs_a_far_faster_loop_than_50_khz() {
    // docs/golden.md: the continuous ISE-PI loop on the 4th-order actuator (Eq 3.15 alone)
    // overshoots 10.25 %. Sampled at 10 MHz it approaches that; at 50 kHz (the thesis's
    // rate) Kp = 3030 puts the crossover (~148 kHz) far above Nyquist and it diverges.
    let g = plant::thesis::actuator_eq_3_15().to_ss().unwrap();
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let pi = Drive::Closed(Pid {
        anti_windup: AntiWindup::None,
        ..Pid::pi(3030.85, 0.10)
    });
    let fast = LoopConfig::ideal(g.clone(), -1.0, 1e-7, None);
    // Against the loop's DC gain, 1 (integral action), as step_info(sys) measures: over
    // 1 ms the output still sits 0.67 % low (Ki = 0.1), its last sample is no final value.
    let to_dc = StepInfoOptions {
        final_value: Some(1.0),
        ..Default::default()
    };
    let (_, m) = control::sampled::simulate_with(&fast, &pi, &step, 1e-3, &to_dc).unwrap();
    let os = m.step.unwrap().overshoot_pct;
    assert!((os - 10.25).abs() < 0.5, "overshoot {os} %");
    let slow = LoopConfig::ideal(g, -1.0, 20e-6, None);
    let (_, m) = simulate(&slow, &pi, &step, 0.05).unwrap();
    let RunStatus::Diverged(d) = m.status else {
        panic!("{:?}", m.status);
    };
    assert!(!d.position_um.is_finite() && d.sample > 0, "{d:?}");
    assert!((d.t_s - d.sample as f64 * 20e-6).abs() < 1e-12, "{d:?}");
    // The metrics-only run (the fast loop) finds the same place.
    let m2 = simulate_metrics(&slow, &pi, &step, 0.05, &StepInfoOptions::default()).unwrap();
    assert_eq!(m2.status, m.status);
    let e = m.status.check().unwrap_err().to_string();
    assert!(
        e.contains("diverged") && e.contains(&format!("sample {}", d.sample)),
        "{e}"
    );
}

#[test]
fn a_kept_trace_is_bounded_in_memory() {
    let cfg = ideal(thesis_plant());
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let d = Drive::Closed(Pid::pi(0.864, 2894.0));
    let e = simulate(&cfg, &d, &step, 1000.0).unwrap_err().to_string();
    assert!(e.contains("kept trace"), "{e}");
}

#[test]
fn feedforward_is_added_to_the_command_before_the_limits() {
    // Open loop at r = 0: the feedforward alone drives the plant, as a recorded voltage.
    let v: Vec<f64> = (0..400)
        .map(|k| 30.0 * (k as f64 * 0.05).sin() + 60.0)
        .collect();
    let zero = Reference::Step {
        amplitude_um: 0.0,
        t0_s: 0.0,
    };
    let with_ff = LoopConfig {
        feedforward_v: Some(v.clone()),
        u_limits_v: Some((-50.0, 80.0)),
        ..ideal(thesis_plant())
    };
    let (a, ma) = simulate(&with_ff, &Drive::OpenFeedforward, &zero, 400.0 * 20e-6).unwrap();
    let plain = LoopConfig {
        u_limits_v: Some((-50.0, 80.0)),
        ..ideal(thesis_plant())
    };
    let (b, mb) = simulate(&plain, &Drive::OpenVoltage(v.clone()), &zero, 400.0 * 20e-6).unwrap();
    assert_eq!(a.position_um, b.position_um);
    assert_eq!(a.voltage_v, b.voltage_v);
    // 30 sin + 60 passes 80 V: the limit holds on the sum and the samples are counted.
    assert!(a.voltage_v.iter().all(|u| *u <= 80.0));
    assert!(ma.saturation_fraction > 0.0);
    assert_eq!(ma.saturation_fraction, mb.saturation_fraction);
    // Closed loop: a feedforward changes the run (and the fast path is not taken).
    let step = Reference::Step {
        amplitude_um: 1.0,
        t0_s: 0.0,
    };
    let pi = Drive::Closed(Pid::pi(0.864, 2894.0));
    let m0 = simulate_metrics(&plain, &pi, &step, 0.02, &StepInfoOptions::default()).unwrap();
    let m1 = simulate_metrics(&with_ff, &pi, &step, 0.02, &StepInfoOptions::default()).unwrap();
    assert_ne!(m0.iae_um_s, m1.iae_um_s);
}

#[test]
fn hysteresis_sits_between_the_voltage_and_the_linear_plant() {
    use plant::hysteresis::{Hysteresis, PrandtlIshlinskii};
    let pi = PrandtlIshlinskii::new(vec![0.0, 20.0, 60.0], vec![0.7, 0.2, 0.1]).unwrap();
    let h = Hysteresis::classical(pi);
    let v: Vec<f64> = (0..600)
        .map(|k| 200.0 * (1.0 - (k as f64 * 0.02).cos()))
        .collect();
    let zero = Reference::Step {
        amplitude_um: 0.0,
        t0_s: 0.0,
    };
    let cfg = LoopConfig {
        hysteresis: Some(h.clone()),
        ..ideal(thesis_plant())
    };
    let (a, _) = simulate(&cfg, &Drive::OpenVoltage(v.clone()), &zero, 600.0 * 20e-6).unwrap();
    // The same as driving the linear plant with the chain's output, computed apart.
    let w = h.apply(&v);
    let (b, _) = simulate(
        &ideal(thesis_plant()),
        &Drive::OpenVoltage(w),
        &zero,
        600.0 * 20e-6,
    )
    .unwrap();
    for (x, y) in a.position_um.iter().zip(&b.position_um) {
        assert!((x - y).abs() <= 1e-12 * (1.0 + y.abs()), "{x} vs {y}");
    }
    // The trace's voltage is what the amplifier applied, not the chain's output.
    assert_eq!(a.voltage_v, v);
    // And it is not the identity: the plays change the motion.
    let (c, _) = simulate(
        &ideal(thesis_plant()),
        &Drive::OpenVoltage(v),
        &zero,
        600.0 * 20e-6,
    )
    .unwrap();
    assert!(
        c.position_um
            .iter()
            .zip(&a.position_um)
            .any(|(x, y)| (x - y).abs() > 1e-3)
    );
}
