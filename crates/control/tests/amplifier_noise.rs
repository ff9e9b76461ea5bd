//! Issue 16, item 1: the amplifier's voltage noise, budget against runs. The model
//! (docs/noise.md): continuous-time white voltage noise of one-sided density `a`
//! (V/sqrt(Hz)) at the plant's input, through the amplifier's dynamics and the actuator.
//! The sampled loop draws it by the exact discretisation of that process (Van Loan, `n`
//! normals a sample); the budget takes its spectral factor at the loop period on the
//! stage path. Two independent computations of one model: here ten seeded runs of the
//! one sampled loop (`simulate --noise`) against the budget, with the amplifier noise
//! dominating the sensor noise and comparable to it, on the thesis rig (Eq 5.3) under
//! ZN-PI, the Ms PI and the notch-PI, and on a second rig (two modes, a first-order
//! amplifier, H = +1) under its own Ms PI. The floor disturbance is taken given each
//! run's draw, as in `budget_vs_simulate.rs` (shared runs in `noise_runs`).

mod noise_runs;

use std::f64::consts::TAU;

use control::budget::spectrum::amplifier_source;
use control::budget::{BudgetLoop, Path, Source, Spectrum, budget, rig_sources};
use control::loops::Cut;
use control::sampled::margins::SampledLoop;
use control::sampled::{LoopConfig, SensorNoise, draw_disturbance};
use control::tuning::ms::{MsOptions, ms_design};
use plant::interconnect::{parallel, series};
use plant::signal::Rng;
use plant::{Ss, Tf, Timebase};

use noise_runs::*;

/// Levels (V/sqrt(Hz) at the amplifier's output; the Trek 609E-6's is not in the thesis)
/// at which the amplifier noise dominates the thesis rig's sensor noise (2 nm BJ
/// innovation) under the PI loops (over 90 % of the variance), and is comparable to it
/// (about half): 100 and 30 uV/sqrt(Hz), about 8 and 2.4 mV RMS over the amplifier's
/// 5.9 kHz. The notch-PI lets 1.3 times more sensor noise through and holds the
/// mode down, so it takes three times the level for the same shares.
const DOMINANT: f64 = 1e-4;
const COMPARABLE: f64 = 3e-5;

struct Outcome {
    predicted_nm: f64,
    measured_nm: f64,
    standard_error: f64,
    /// The amplifier's share of the predicted variance.
    amplifier_share: f64,
}

/// Ten seeded runs of `base` (its seed replaced) against their budgets on `lp`: the
/// stochastic `sources`, the amplifier noise of `base`, and (with a disturbance in
/// `base`) the sine each seed draws; pooled RMS and the relative standard error of the
/// measured RMS, from the spread of the ten run/prediction ratios.
fn ten_runs(base: &LoopConfig, law: &Law, lp: &BudgetLoop, sources: &[Source]) -> Outcome {
    let a = base.amplifier_v_per_rthz.unwrap();
    let amp = amplifier_source(&base.plant, base.sensor_gain, a, base.ts_s).unwrap();
    assert_eq!(amp.path, Path::Stage);
    let (mut pred, mut meas, mut share) = (Vec::new(), Vec::new(), 0.0);
    for seed in 1..=10 {
        let cfg = LoopConfig {
            seed,
            ..base.clone()
        };
        let mut all = sources.to_vec();
        all.push(amp.clone());
        // Without a disturbance the window needs only a whole second: any frequency
        // whose half period divides it.
        let mut f_hz = 0.5;
        if let Some((w, peak, _)) = draw_disturbance(&cfg, &mut Rng::new(seed)) {
            f_hz = w / TAU;
            all.push(Source {
                name: "the drawn sine".into(),
                path: Path::Stage,
                spectrum: Spectrum::RandomSine {
                    band_hz: (f_hz, f_hz),
                    amplitude_mean: peak,
                    amplitude_sd: 0.0,
                },
            });
        }
        let b = budget(lp, &all).unwrap();
        assert!(b.doubtful.is_empty());
        let amp_var = b.sources[sources.len()].rms_um.powi(2);
        share += amp_var / b.total_rms_um.powi(2) / 10.0;
        pred.push(b.total_rms_um.powi(2));
        meas.push(run_mean_square_of(&cfg, law, f_hz, RUN_S));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ratios: Vec<f64> = meas.iter().zip(&pred).map(|(m, p)| m / p).collect();
    let rm = mean(&ratios);
    let sd = (ratios.iter().map(|r| (r - rm).powi(2)).sum::<f64>() / 9.0).sqrt();
    Outcome {
        predicted_nm: mean(&pred).sqrt() * 1e3,
        measured_nm: mean(&meas).sqrt() * 1e3,
        standard_error: 0.5 * sd / rm / 10f64.sqrt(),
        amplifier_share: share,
    }
}

fn check(name: &str, o: &Outcome, share: std::ops::Range<f64>) {
    eprintln!(
        "{name}: predicted {:.4} nm (amplifier {:.0} % of the variance), 10 runs {:.4} nm (standard error {:.2} %), ratio {:.4}",
        o.predicted_nm,
        100.0 * o.amplifier_share,
        o.measured_nm,
        100.0 * o.standard_error,
        o.measured_nm / o.predicted_nm
    );
    assert!(
        share.contains(&o.amplifier_share),
        "{name}: amplifier share {}",
        o.amplifier_share
    );
    assert!(o.standard_error < 0.01, "{name}: s.e. {}", o.standard_error);
    assert!(
        (o.measured_nm / o.predicted_nm - 1.0).abs() < 0.05,
        "{name}: predicted {} nm, measured {} nm",
        o.predicted_nm,
        o.measured_nm
    );
}

/// The thesis rig with its sensor noise and floor disturbance, and amplifier noise `a`.
fn thesis_case(law: &Law, a: f64) -> Outcome {
    let base = LoopConfig {
        amplifier_v_per_rthz: Some(a),
        ..config(1, [None; 3])
    };
    let sources = rig_sources([None; 3], Some(&noise()), None);
    ten_runs(&base, law, &budget_loop(law), &sources)
}

#[test]
fn zn_pi_amplifier_noise_agrees_with_ten_seeded_runs() {
    let law = Law::Pid(zn_pi());
    check(
        "ZN-PI, amplifier dominant",
        &thesis_case(&law, DOMINANT),
        0.8..1.0,
    );
    check(
        "ZN-PI, amplifier comparable",
        &thesis_case(&law, COMPARABLE),
        0.25..0.75,
    );
}

#[test]
fn ms_pi_amplifier_noise_agrees_with_ten_seeded_runs() {
    let law = Law::Pid(ms_pi());
    check(
        "Ms PI, amplifier dominant",
        &thesis_case(&law, DOMINANT),
        0.8..1.0,
    );
    check(
        "Ms PI, amplifier comparable",
        &thesis_case(&law, COMPARABLE),
        0.25..0.75,
    );
}

#[test]
fn notch_pi_amplifier_noise_agrees_with_ten_seeded_runs() {
    let law = Law::General(notch_pi());
    check(
        "notch-PI, amplifier dominant",
        &thesis_case(&law, 3.0 * DOMINANT),
        0.8..1.0,
    );
    check(
        "notch-PI, amplifier comparable",
        &thesis_case(&law, 1e-4),
        0.25..0.75,
    );
}

/// The second rig: modes at 1.2 kHz (damping 0.02) and 4.5 kHz (0.01), static gain
/// 0.15 um/V, a first-order amplifier of 10 kHz bandwidth, H = +1; white sensor noise
/// of 10 pm/sqrt(Hz), no floor disturbance (tests/e2e/amplifier_noise.rs writes the
/// same rig as a plant file).
pub fn second_rig() -> Ss {
    let ss = |num: Vec<f64>, den: Vec<f64>| {
        Tf::new(num, den, Timebase::Continuous)
            .unwrap()
            .to_zpk()
            .unwrap()
            .to_ss()
            .unwrap()
    };
    let mode = |f: f64, z: f64, k: f64| {
        let w = TAU * f;
        ss(vec![k * w * w], vec![1.0, 2.0 * z * w, w * w])
    };
    let wa = TAU * 10_000.0;
    let modes = parallel(&mode(1_200.0, 0.02, 0.12), &mode(4_500.0, 0.01, 0.03)).unwrap();
    let p = series(&ss(vec![wa], vec![1.0, wa]), &modes).unwrap();
    p.to_zpk().unwrap().to_ss().unwrap()
}

#[test]
fn a_second_rig_under_its_ms_pi_agrees_with_ten_seeded_runs() {
    let p = second_rig();
    let pz = p.to_zpk().unwrap();
    let pid = ms_design(&pz, &MsOptions::default()).unwrap().pid;
    let noise = SensorNoise {
        sd_um: 1e-5 * (0.5 / TS).sqrt(),
        c: vec![1.0],
        d: vec![1.0],
    };
    let lp =
        BudgetLoop::of_sampled(&SampledLoop::new(&p, 1.0, &pid, Cut::Error, TS).unwrap()).unwrap();
    let sources = rig_sources([None; 3], Some(&noise), None);
    for (name, a, share) in [
        ("second rig, amplifier dominant", 6e-6, 0.8..1.0),
        ("second rig, amplifier comparable", 2e-6, 0.25..0.75),
    ] {
        let base = LoopConfig {
            noise: Some(noise.clone()),
            amplifier_v_per_rthz: Some(a),
            ..LoopConfig::ideal(p.clone(), 1.0, TS, Some((-50.0, 500.0)))
        };
        check(name, &ten_runs(&base, &Law::Pid(pid), &lp, &sources), share);
    }
}
