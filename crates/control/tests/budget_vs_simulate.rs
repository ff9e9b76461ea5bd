//! Issue 16, acceptance 1: the budget's predicted RMS position noise against the RMS of
//! 10 seeded runs of the sampled loop (`simulate --noise [--quantization]`), on the
//! thesis rig (Eq 5.3, H = -1, 50 kHz) under the thesis's printed ZN-PI (Eq 5.6), the
//! Ms/Mt design (Ms = Mt = 1.4, the default of `tune --method ms`) and a damping design
//! (the notch-PI of `tune --method notch-pi`, a general law `u = Cr r - Cy y` budgeted
//! through its `Cy`).
//!
//! The floor disturbance is one random sine per run (thesis 2.7): its amplitude's spread
//! (sd 18.5 nm on a 34.8 nm mean) makes ten draws a poor estimate of its expected power,
//! so each run is compared with the budget *given its draw* (the sine it drew, as a
//! source of zero spread; [`control::sampled::draw_disturbance`]) and measured over a
//! whole number of the sine's half periods. The runs are long enough that the standard
//! error of the pooled RMS, from the spread of the ten runs, is below 1 %; the test
//! asserts that too.
//!
//! Where a quantiser breaks the white model (the thesis's 0.305 V DAC step and 8 nm
//! decoder step are far coarser than the signals they quantise), the budget flags it and
//! the run shows why: the test asserts both.

mod noise_runs;

use std::f64::consts::TAU;

use control::Pid;
use control::controller::{Controller, Part, PartKind};
use control::design::structures::notch;
use control::sampled::Quantizer;
use plant::discretize::Method as Disc;

use noise_runs::*;

fn check(name: &str, c: &Comparison) {
    assert_eq!(c.doubtful, 0, "{name}: a budget flags a quantiser");
    eprintln!(
        "{name}: predicted {:.4} nm, 10 runs {:.4} nm (standard error {:.2} %)",
        c.predicted_nm,
        c.measured_nm,
        100.0 * c.standard_error
    );
    assert!(
        c.standard_error < 0.01,
        "{name}: standard error {}",
        c.standard_error
    );
    assert!(
        (c.measured_nm / c.predicted_nm - 1.0).abs() < 0.05,
        "{name}: predicted {} nm, measured {} nm",
        c.predicted_nm,
        c.measured_nm
    );
}

/// The coarsest converters on the thesis rig for which the white model holds (the
/// budget flags none): a 15-bit ADC over +-10 V at 2 um/V (1.22 nm; the measurement
/// moves by about 2.5 of its steps) and a 24-bit DAC over +-10 V times 1000 V/V (1.19
/// mV); no decoder (its 8 nm step is not white under 3 nm of noise).
fn white_converters() -> [Option<Quantizer>; 3] {
    [
        Some(Quantizer::bits(24, -10_000.0, 10_000.0).unwrap()),
        None,
        Some(Quantizer::bits(15, -20.0, 20.0).unwrap()),
    ]
}

#[test]
fn zn_pi_noise_agrees_with_ten_seeded_runs() {
    check(
        "ZN-PI, --noise",
        &compare(&Law::Pid(zn_pi()), [None; 3], RUN_S),
    );
}

#[test]
fn ms_design_noise_agrees_with_ten_seeded_runs() {
    check(
        "Ms PI, --noise",
        &compare(&Law::Pid(ms_pi()), [None; 3], RUN_S),
    );
}

#[test]
fn zn_pi_noise_and_white_converters_agree_with_ten_seeded_runs() {
    check(
        "ZN-PI, --noise --quantization (ADC, fine DAC)",
        &compare(&Law::Pid(zn_pi()), white_converters(), RUN_S),
    );
}

#[test]
fn ms_design_noise_and_white_converters_agree_with_ten_seeded_runs() {
    check(
        "Ms PI, --noise --quantization (ADC, fine DAC)",
        &compare(&Law::Pid(ms_pi()), white_converters(), RUN_S),
    );
}

#[test]
fn the_thesis_converters_are_flagged_and_the_run_shows_why() {
    for (name, law) in [
        ("ZN-PI", Law::Pid(zn_pi())),
        ("Ms PI", Law::Pid(ms_pi())),
        ("notch-PI", Law::General(notch_pi())),
    ] {
        let lp = budget_loop(&law);
        let (b, f) = conditional_budget(&lp, thesis_converters(), 1);
        let names: Vec<&str> = b.doubtful.iter().map(|(n, _)| n.as_str()).collect();
        assert!(
            names.iter().any(|n| n.starts_with("DAC")),
            "{name}: {names:?}"
        );
        assert!(
            names.iter().any(|n| n.starts_with("decoder")),
            "{name}: {names:?}"
        );
        let measured = run_mean_square(&law, thesis_converters(), 1, f, 2.0).sqrt();
        eprintln!(
            "{name}, thesis converters: white model {:.3} nm, run {:.3} nm",
            b.total_rms_um * 1e3,
            measured * 1e3
        );
        // The white figure is no prediction: the run is far from it.
        assert!(
            (measured / b.total_rms_um - 1.0).abs() > 0.5,
            "{name}: white {} um, run {measured} um",
            b.total_rms_um
        );
    }
}

#[test]
fn notch_pi_noise_agrees_with_ten_seeded_runs() {
    check(
        "notch-PI, --noise",
        &compare(&Law::General(notch_pi()), [None; 3], RUN_S),
    );
}

#[test]
fn notch_pi_noise_and_white_converters_agree_with_ten_seeded_runs() {
    check(
        "notch-PI, --noise --quantization (ADC, fine DAC)",
        &compare(&Law::General(notch_pi()), white_converters(), RUN_S),
    );
}

/// The noise-aware notch-PI of `tune --objective noise --method notch-pi --min-bandwidth
/// 300Hz` on the thesis rig (issue 16, item 2; parameters copied from the file it
/// writes): notch zeros 2194.5 Hz (damping 0.00847) over poles 276.6 Hz (0.442), PI kp
/// 6.479 V/um, ki 12473 V/(um s); predicted 0.5151 nm RMS at 301.7 Hz (no converters).
fn quiet_notch_pi() -> Controller {
    let (fz, fp) = (2_194.495_429, 276.646_063);
    Controller::series(vec![
        Part::new(
            "notch 1",
            PartKind::Zpk {
                zpk: notch(TAU * fz, 0.008_469_6, TAU * fp, 0.442_166),
                method: Disc::Tustin {
                    prewarp_hz: Some(fz),
                },
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(6.478_629, 12_472.585))),
    ])
}

#[test]
fn noise_aware_notch_pi_noise_agrees_with_ten_seeded_runs() {
    check(
        "noise-aware notch-PI (300 Hz), --noise",
        &compare(&Law::General(quiet_notch_pi()), [None; 3], RUN_S),
    );
}
