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

use std::f64::consts::TAU;

use control::budget::{Budget, BudgetLoop, Path, Source, Spectrum, budget, rig_sources};
use control::controller::{Controller, Part, PartKind};
use control::design::structures::notch;
use control::loops::Cut;
use control::sampled::general::GeneralLoop;
use control::sampled::margins::SampledLoop;
use control::sampled::{
    Disturbance, Drive, LoopConfig, Quantizer, SensorNoise, draw_disturbance, simulate,
};
use control::tuning::ms::{MsOptions, ms_design};
use control::{Pid, Reference};
use plant::discretize::Method as Disc;
use plant::signal::Rng;
use plant::{Ss, thesis};

const TS: f64 = 20e-6;
const SETTLE_S: f64 = 0.2;
/// Long enough for a whole half period of the slowest drawn sine (0.1 Hz) after the
/// settling, and for a standard error below 1 % (0.42 % under the ZN-PI).
const RUN_S: f64 = 6.0;

fn plant() -> Ss {
    thesis::plant_eq_5_3().to_ss().unwrap()
}

fn zn_pi() -> Pid {
    Pid::pi(0.864, 2894.0)
}

fn ms_pi() -> Pid {
    let hp = thesis::plant_eq_5_3().scaled(thesis::SENSOR_GAIN);
    ms_design(&hp, &MsOptions::default()).unwrap().pid
}

/// The notch-PI `piezoctl tune --method notch-pi` designs on the thesis rig (issue 13's
/// bounds; its report prints these parameters): a notch at 2522 Hz (zeros, damping
/// 0.00335) over poles at 1943 Hz (damping 0.523), Tustin prewarped at the zeros, in
/// series with PI kp 2.897 V/um, ki 73597 V/(um s); 1366 Hz sampled bandwidth.
fn notch_pi() -> Controller {
    let (fz, fp) = (2_522.168_781, 1_943.416_726);
    Controller::series(vec![
        Part::new(
            "notch 1",
            PartKind::Zpk {
                zpk: notch(TAU * fz, 0.003_353, TAU * fp, 0.522_918),
                method: Disc::Tustin {
                    prewarp_hz: Some(fz),
                },
            },
        ),
        Part::new("PI", PartKind::Pid(Pid::pi(2.897_233, 73_596.754))),
    ])
}

/// The law under test: a PID-family controller or a general one.
#[derive(Clone)]
enum Law {
    Pid(Pid),
    General(Controller),
}

impl Law {
    fn drive(&self) -> Drive {
        match self {
            Law::Pid(p) => Drive::Closed(*p),
            Law::General(c) => Drive::General(Box::new(c.clone())),
        }
    }
}

fn noise() -> SensorNoise {
    SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, thesis::BJ_C[0]],
        d: vec![1.0, thesis::BJ_D[0]],
    }
}

fn disturbance() -> Disturbance {
    Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    }
}

/// The thesis rig's converters as the plant file gives them: DAC 16 bit over +-10 V
/// times 1000 V/V, OVD-20 decoder 8 nm, ADC 16 bit over +-10 V at 2 um/V.
fn thesis_converters() -> [Option<Quantizer>; 3] {
    [
        Some(Quantizer::bits(16, -10_000.0, 10_000.0).unwrap()),
        Some(Quantizer {
            lsb: 0.008,
            min: -16.0,
            max: 16.0,
        }),
        Some(Quantizer::bits(16, -20.0, 20.0).unwrap()),
    ]
}

fn config(pid_seed: u64, converters: [Option<Quantizer>; 3]) -> LoopConfig {
    let [dac, decoder, adc] = converters;
    LoopConfig {
        dac,
        decoder,
        adc,
        disturbance: Some(disturbance()),
        noise: Some(noise()),
        seed: pid_seed,
        ..LoopConfig::ideal(plant(), thesis::SENSOR_GAIN, TS, Some((-50.0, 500.0)))
    }
}

fn budget_loop(law: &Law) -> BudgetLoop {
    match law {
        Law::Pid(pid) => {
            let sl = SampledLoop::new(&plant(), thesis::SENSOR_GAIN, pid, Cut::Error, TS).unwrap();
            BudgetLoop::of_sampled(&sl).unwrap()
        }
        Law::General(c) => {
            let gl =
                GeneralLoop::new(&plant(), thesis::SENSOR_GAIN, &c.realise(TS).unwrap()).unwrap();
            assert!(gl.closed_loop().unwrap().stable);
            BudgetLoop::of_general(&gl).unwrap()
        }
    }
}

/// The budget of the stochastic sources plus the disturbance as drawn for `seed`, and
/// the drawn frequency (Hz).
fn conditional_budget(
    lp: &BudgetLoop,
    converters: [Option<Quantizer>; 3],
    seed: u64,
) -> (Budget, f64) {
    let mut sources = rig_sources(converters, Some(&noise()), None);
    let cfg = config(seed, converters);
    let (w, amp, _) = draw_disturbance(&cfg, &mut Rng::new(seed)).unwrap();
    let f = w / (2.0 * std::f64::consts::PI);
    sources.push(Source {
        name: "the drawn sine".into(),
        path: Path::Stage,
        spectrum: Spectrum::RandomSine {
            band_hz: (f, f),
            amplitude_mean: amp,
            amplitude_sd: 0.0,
        },
    });
    (budget(lp, &sources).unwrap(), f)
}

/// Mean square of a run's position after `SETTLE_S`, over a whole number of half
/// periods of the drawn sine (at least one second of data).
fn run_mean_square(
    law: &Law,
    converters: [Option<Quantizer>; 3],
    seed: u64,
    f_hz: f64,
    duration_s: f64,
) -> f64 {
    let cfg = config(seed, converters);
    let r = Reference::Step {
        amplitude_um: 0.0,
        t0_s: 0.0,
    };
    let (tr, m) = simulate(&cfg, &law.drive(), &r, duration_s).unwrap();
    m.status.check().unwrap();
    let half = 0.5 / f_hz;
    let window = ((duration_s - SETTLE_S) / half).floor() * half;
    assert!(window >= 1.0, "window {window} s");
    let (k0, n) = ((SETTLE_S / TS) as usize, (window / TS).round() as usize);
    tr.position_um[k0..k0 + n]
        .iter()
        .map(|x| x * x)
        .sum::<f64>()
        / n as f64
}

struct Comparison {
    predicted_nm: f64,
    measured_nm: f64,
    standard_error: f64,
}

/// Ten seeded runs against their conditional budgets: pooled RMS (nm) of both and the
/// relative standard error of the measured RMS.
fn compare(law: &Law, converters: [Option<Quantizer>; 3], duration_s: f64) -> Comparison {
    let lp = budget_loop(law);
    let (mut pred, mut meas) = (Vec::new(), Vec::new());
    for seed in 1..=10 {
        let (b, f) = conditional_budget(&lp, converters, seed);
        assert!(b.doubtful.is_empty(), "{:?}", b.doubtful);
        pred.push(b.total_rms_um.powi(2));
        meas.push(run_mean_square(law, converters, seed, f, duration_s));
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    // The ratio of each run to its own prediction removes the draw's spread from the
    // spread of the runs, which is then the estimate's.
    let ratios: Vec<f64> = meas.iter().zip(&pred).map(|(m, p)| m / p).collect();
    let rm = mean(&ratios);
    let sd = (ratios.iter().map(|r| (r - rm).powi(2)).sum::<f64>() / 9.0).sqrt();
    Comparison {
        predicted_nm: mean(&pred).sqrt() * 1e3,
        measured_nm: mean(&meas).sqrt() * 1e3,
        // Of the RMS: half the variance's relative error.
        standard_error: 0.5 * sd / rm / 10f64.sqrt(),
    }
}

fn check(name: &str, c: &Comparison) {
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
