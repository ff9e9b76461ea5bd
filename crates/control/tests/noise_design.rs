//! Issue 16, item 2 for the damping designs: the noise objective of notch-PI, IRC-PI
//! and PPF-PI ([`control::design::noise`]). Acceptance: at equal bandwidth, the
//! noise-aware design's predicted noise is no worse than the bandwidth (Ms-bounded)
//! design's, and at a lower bandwidth it is lower; on the thesis rig (Eq 3.15 x Eq 5.2,
//! H = -1, 50 kHz) and on a second rig (a two-mode actuator of other frequencies and
//! sign, no amplifier) with the thesis's noise sources.

use control::budget::{Source, rig_sources};
use control::design::judge::Rig;
use control::design::noise::{NoiseGoal, design_for_noise, noise_point, tradeoff};
use control::design::{DesignOptions, DesignStatus, Method, design, plan};
use control::sampled::{Disturbance, SensorNoise};
use control::tuning::noise::NoiseObjective;
use plant::{Tf, Timebase, thesis};

fn thesis_rig() -> Rig {
    Rig {
        actuator: thesis::actuator_eq_3_15().to_zpk().unwrap(),
        amplifier: Some(thesis::amplifier_eq_5_2().to_zpk().unwrap()),
        sensor_gain: thesis::SENSOR_GAIN,
        ts_s: 20e-6,
        u_limits_v: (-50.0, 500.0),
        converters: [None; 3],
    }
}

/// A second rig: one mode at 1.2 kHz (damping 0.01), static gain 0.1 um/V, positive
/// sensor gain, a first-order amplifier of 8 kHz bandwidth.
fn other_rig() -> Rig {
    let tau = std::f64::consts::TAU;
    let mode = |f: f64, z: f64| {
        let w = tau * f;
        Tf::new(
            vec![w * w],
            vec![1.0, 2.0 * z * w, w * w],
            Timebase::Continuous,
        )
        .unwrap()
        .to_zpk()
        .unwrap()
    };
    let amp = Tf::new(
        vec![tau * 8000.0],
        vec![1.0, tau * 8000.0],
        Timebase::Continuous,
    )
    .unwrap()
    .to_zpk()
    .unwrap();
    Rig {
        actuator: mode(1200.0, 0.01).scaled(0.1),
        amplifier: Some(amp),
        sensor_gain: 1.0,
        ts_s: 20e-6,
        u_limits_v: (-50.0, 500.0),
        converters: [None; 3],
    }
}

fn sources() -> Vec<Source> {
    rig_sources(
        [None; 3],
        Some(&SensorNoise {
            sd_um: 0.002,
            c: vec![1.0, thesis::BJ_C[0]],
            d: vec![1.0, thesis::BJ_D[0]],
        }),
        Some(&Disturbance {
            freq_hz: (0.1, 0.5),
            amplitude_mean_um: 0.0348,
            amplitude_sd_um: 0.0185,
        }),
    )
}

/// Checks every structure whose bandwidth design meets its bounds on `rig`; returns
/// how many did.
fn check_rig(name: &str, rig: &Rig) -> usize {
    let mut checked = 0;
    let opts = DesignOptions::default();
    let modes = plan::model_modes(&rig.actuator);
    let dc = rig.plant(1.0).unwrap().dcgain().unwrap() * rig.sensor_gain;
    let sc = plan::scales(dc, &modes, 1).unwrap();
    let (coarse, dense) = plan::model_responses(rig, &opts).unwrap();
    let src = sources();
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        let r = design(m, &sc, &coarse, &dense, &opts).unwrap();
        if r.status != DesignStatus::Met {
            // Nothing to compare against: the bandwidth design itself fails.
            eprintln!("{name} {}: the bandwidth design fails its bounds", m.name());
            continue;
        }
        checked += 1;
        let np = noise_point(&r, &coarse, &dense, &src).unwrap();
        let (rms0, bw0) = (np.rms_um, np.bandwidth_hz);
        // Equal bandwidth: the bandwidth design's own.
        let goal = NoiseGoal {
            objective: NoiseObjective::MinNoise {
                min_bandwidth_hz: bw0,
            },
            sources: &src,
            max_tracking_peak: None,
        };
        let d = design_for_noise(m, &sc, &coarse, &dense, &opts, &goal, &r.point).unwrap();
        eprintln!(
            "{name} {}: bandwidth design {bw0:.1} Hz {:.4} nm; noise design {:.1} Hz {:.4} nm ({} evaluations)",
            m.name(),
            rms0 * 1e3,
            d.bandwidth_hz,
            d.rms_um * 1e3,
            d.design.evaluations
        );
        assert_eq!(d.design.status, DesignStatus::Met, "{name} {m:?}");
        assert!(d.design.figures.iter().all(|f| f.meets_bounds));
        assert!(d.bandwidth_hz >= 0.995 * bw0, "{name} {m:?}");
        assert!(d.rms_um <= rms0, "{name} {m:?}: {} > {rms0}", d.rms_um);
        // The trade-off: at a fifth of the bandwidth, less noise than at the top.
        let curve = tradeoff(&r, &sc, &coarse, &dense, &opts, &src, (0.2, 3)).unwrap();
        for p in &curve {
            eprintln!(
                "  {:.1} Hz: {:.4} nm ({:?})",
                p.bandwidth_hz,
                p.rms_um * 1e3,
                p.design.status
            );
            assert_eq!(p.design.status, DesignStatus::Met, "{name} {m:?}");
        }
        assert!(curve[2].bandwidth_hz >= 0.995 * 0.2 * bw0);
        assert!(curve[2].rms_um < 0.9 * rms0, "{name} {m:?}");
        // A bound on the noise with the bandwidth maximised: the noise at the
        // curve's middle point, met with at least that point's bandwidth.
        let cap = curve[1].rms_um;
        let goal = NoiseGoal {
            objective: NoiseObjective::MaxBandwidth { max_rms_um: cap },
            sources: &src,
            max_tracking_peak: None,
        };
        let b = design_for_noise(
            m,
            &sc,
            &coarse,
            &dense,
            &opts,
            &goal,
            &curve[1].design.point,
        )
        .unwrap();
        assert_eq!(b.design.status, DesignStatus::Met, "{name} {m:?}");
        assert!(b.rms_um <= cap && b.bandwidth_hz >= curve[1].bandwidth_hz);
    }
    checked
}

#[test]
fn noise_designs_are_no_worse_than_the_bandwidth_designs_on_the_thesis_rig() {
    assert_eq!(check_rig("thesis", &thesis_rig()), 3);
}

#[test]
fn noise_designs_are_no_worse_than_the_bandwidth_designs_on_another_rig() {
    // PPF-PI's bandwidth design does not meet its bounds on this rig (the designer's
    // limit, not the noise objective's): notch-PI and IRC-PI are compared.
    assert!(check_rig("other", &other_rig()) >= 2);
}

#[test]
fn a_noise_goal_without_sources_is_refused() {
    let rig = thesis_rig();
    let opts = DesignOptions::default();
    let modes = plan::model_modes(&rig.actuator);
    let sc = plan::scales(0.048744, &modes, 1).unwrap();
    let (coarse, dense) = plan::model_responses(&rig, &opts).unwrap();
    let x0 = control::design::structures::start(Method::NotchPi, &sc);
    let goal = NoiseGoal {
        objective: NoiseObjective::MinNoise {
            min_bandwidth_hz: 100.0,
        },
        sources: &[],
        max_tracking_peak: None,
    };
    let e = design_for_noise(Method::NotchPi, &sc, &coarse, &dense, &opts, &goal, &x0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("no noise source"), "{e}");
}
