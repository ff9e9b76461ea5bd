//! Issue 16, acceptance 1 with the thesis rig's own converters: where the white model
//! flags the DAC (the loop hunts between two levels), the quasi-static limit-cycle
//! prediction (`control::budget::limit_cycle`) against 10 seeded 6 s runs of the one
//! sampled loop, each run against its prediction conditional on its drawn floor sine
//! (as `budget_vs_simulate`). Measured figures: docs/noise.md, "The DAC's limit cycle".

mod noise_runs;

use control::Pid;
use control::Reference;
use control::budget::limit_cycle::{self, HuntingOptions};
use control::budget::{BudgetLoop, Path, budget, predict, rig_sources};
use control::loops::Cut;
use control::sampled::margins::SampledLoop;
use control::sampled::{Drive, LoopConfig, Quantizer, simulate};
use control::tuning::ms::{MsOptions, ms_design};
use noise_runs::hunting::*;
use noise_runs::*;
use plant::{Ss, Tf, Timebase, Zpk};

fn check(name: &str, law: &Law) {
    let conv = thesis_converters();
    let h = table(law, conv, &HuntingOptions::default());
    let d = disturbance();
    assert!(
        h.quasi_static(&d).is_ok(),
        "{name}: {:?}",
        h.quasi_static(&d)
    );
    let c = compare_hunting(law, conv, &h, RUN_S);
    let ratio = c.measured_nm / c.predicted_nm;
    eprintln!(
        "{name}: hunting {:.3} nm, 10 runs {:.3} nm, ratio {ratio:.4}, s.e. {:.2} %",
        c.predicted_nm,
        c.measured_nm,
        100.0 * c.standard_error
    );
    assert!((ratio - 1.0).abs() < 0.05, "{name}: ratio {ratio}");
    assert!(
        c.standard_error < 0.015,
        "{name}: s.e. {}",
        c.standard_error
    );
}

#[test]
fn thesis_zn_pi_with_its_converters_within_5_percent() {
    check("ZN-PI", &Law::Pid(zn_pi()));
}

#[test]
fn thesis_ms_pi_with_its_converters_within_5_percent() {
    check("Ms PI", &Law::Pid(ms_pi()));
}

#[test]
fn thesis_notch_pi_with_its_converters_within_5_percent() {
    check("notch-PI", &Law::General(notch_pi()));
}

/// The budget's breakdown names the hunting, the flag is cleared where the method holds,
/// and kept where the level moves too fast for it (a 19-bit DAC under the ZN-PI: 4x
/// the level speed; measured 26 % off there).
#[test]
fn budget_names_the_limit_cycle_and_keeps_the_flag_where_it_does_not_hold() {
    let law = Law::Pid(zn_pi());
    let lp = budget_loop(&law);
    let run = |conv: [Option<Quantizer>; 3]| {
        let sources = rig_sources(conv, Some(&noise()), Some(&disturbance()));
        let white = budget(&lp, &sources).unwrap();
        assert!(white.doubtful.iter().any(|(n, _)| n.starts_with("DAC")));
        let cfg = config(1, conv);
        let opts = HuntingOptions::default();
        let (b, lc) =
            limit_cycle::budget(&lp, &sources, white.clone(), &cfg, &drive(&law), &opts).unwrap();
        (white, b, lc.unwrap())
    };
    let (white, b, lc) = run(thesis_converters());
    assert!(b.doubtful.is_empty());
    assert!(lc.not_valid.is_none());
    let dac = b
        .sources
        .iter()
        .find(|s| s.name.starts_with("DAC limit cycle"))
        .unwrap();
    assert_eq!(dac.path, Path::Actuator);
    // The sources add in variance; the hunting dominates the white model's 12 nm.
    let sum: f64 = b.sources.iter().map(|s| s.rms_um.powi(2)).sum();
    assert!((sum.sqrt() / b.total_rms_um - 1.0).abs() < 1e-9);
    assert!(b.total_rms_um > 4.0 * white.total_rms_um);
    // The cumulative curve ends on the total (the white shares' curves to their grid's
    // accuracy, 0.5 %).
    assert!((b.cumulative_um.last().unwrap() / b.total_rms_um - 1.0).abs() < 5e-3);
    let q19 = Quantizer::bits(19, -10_000.0, 10_000.0).unwrap();
    let (_, b19, lc19) = run([Some(q19), None, None]);
    assert!(lc19.not_valid.is_some());
    assert!(b19.doubtful.iter().any(|(n, _)| n.starts_with("DAC")));
    // A DAC fine enough for the white model: nothing changes.
    let q24 = Quantizer::bits(24, -10_000.0, 10_000.0).unwrap();
    let sources = rig_sources(
        [Some(q24), None, None],
        Some(&noise()),
        Some(&disturbance()),
    );
    let white = budget(&lp, &sources).unwrap();
    let cfg = config(1, [Some(q24), None, None]);
    let opts = HuntingOptions::default();
    let (b, lc) =
        limit_cycle::budget(&lp, &sources, white.clone(), &cfg, &drive(&law), &opts).unwrap();
    assert!(lc.is_none());
    assert_eq!(b, white);
}

/// A second rig: one mode at 1.2 kHz (damping 0.01), 0.1 um/V, a first-order amplifier
/// of 8 kHz, sensor gain +1, a 9-bit DAC over +-200 V (78 nm static at the stage),
/// the thesis's noise and floor disturbance, under its own Ms PI.
fn other_zpk() -> Zpk {
    let tau = std::f64::consts::TAU;
    let w = tau * 1200.0;
    let mode = Tf::new(
        vec![0.1 * w * w],
        vec![1.0, 0.02 * w, w * w],
        Timebase::Continuous,
    )
    .unwrap();
    let amp = Tf::new(
        vec![tau * 8000.0],
        vec![1.0, tau * 8000.0],
        Timebase::Continuous,
    )
    .unwrap();
    mode.to_zpk()
        .unwrap()
        .series(&amp.to_zpk().unwrap())
        .unwrap()
}

fn other_plant() -> Ss {
    other_zpk().to_ss().unwrap()
}

/// The DAC's width (`LC_BITS` measures another; the test's is 9).
fn other_bits() -> u32 {
    std::env::var("LC_BITS")
        .ok()
        .and_then(|b| b.parse().ok())
        .unwrap_or(9)
}

fn other_config(seed: u64) -> LoopConfig {
    LoopConfig {
        dac: Some(Quantizer::bits(other_bits(), -200.0, 200.0).unwrap()),
        disturbance: Some(disturbance()),
        noise: Some(noise()),
        seed,
        ..LoopConfig::ideal(other_plant(), 1.0, TS, Some((-100.0, 100.0)))
    }
}

#[test]
fn second_rig_within_5_percent() {
    let p = other_plant();
    let hp = other_zpk();
    let pid: Pid = ms_design(&hp, &MsOptions::default()).unwrap().pid;
    let lp =
        BudgetLoop::of_sampled(&SampledLoop::new(&p, 1.0, &pid, Cut::Error, TS).unwrap()).unwrap();
    let drive = Drive::Closed(pid);
    let conv = [other_config(1).dac, None, None];
    let sources = rig_sources(conv, Some(&noise()), Some(&disturbance()));
    let white = predict(&lp, &sources).unwrap();
    assert!(white.doubtful.iter().any(|(n, _)| n.starts_with("DAC")));
    let h =
        limit_cycle::hunting(&other_config(1), &drive, &lp, &HuntingOptions::default()).unwrap();
    let bits = other_bits();
    let (mut sp, mut sm) = (0.0, 0.0);
    for seed in 1..=10 {
        let cfg = other_config(seed);
        let (sine, w, amp, ph) = drawn_sine(&cfg, seed);
        let f = w / std::f64::consts::TAU;
        let residual = predict(&lp, &[sine]).unwrap().total_rms_um.powi(2);
        let r = Reference::Step {
            amplitude_um: 0.0,
            t0_s: 0.0,
        };
        let (tr, m) = simulate(&cfg, &drive, &r, RUN_S).unwrap();
        m.status.check().unwrap();
        let half = 0.5 / f;
        let window = ((RUN_S - SETTLE_S) / half).floor() * half;
        let (k0, n) = ((SETTLE_S / TS) as usize, (window / TS).round() as usize);
        let meas = tr.position_um[k0..k0 + n]
            .iter()
            .map(|x| x * x)
            .sum::<f64>()
            / n as f64;
        let pred = (k0..k0 + n)
            .step_by(20)
            .map(|k| h.at(amp * (w * k as f64 * TS + ph).sin() / h.step_um))
            .sum::<f64>()
            / (k0..k0 + n).step_by(20).count() as f64
            + residual;
        sp += pred;
        sm += meas;
    }
    let ratio = (sm / sp).sqrt();
    eprintln!(
        "second rig ({bits} bit): white {:.3} nm, hunting {:.3} nm, 10 runs {:.3} nm, ratio {ratio:.4}, {:.3} crossings per build-up ({:.1} ms)",
        white.total_rms_um * 1e3,
        (sp / 10.0).sqrt() * 1e3,
        (sm / 10.0).sqrt() * 1e3,
        h.crossings_per_build_up(&disturbance()),
        h.build_up_s * 1e3
    );
    assert!(
        h.quasi_static(&disturbance()).is_ok(),
        "{:?}",
        h.quasi_static(&disturbance())
    );
    assert!((ratio - 1.0).abs() < 0.05, "ratio {ratio}");
}
