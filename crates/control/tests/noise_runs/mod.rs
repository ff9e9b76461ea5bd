//! The runs behind issue 16's acceptance 1, shared by `tests/budget_vs_simulate.rs` (which
//! asserts the agreement) and `examples/noise_converters.rs` (which measures where it
//! fails): the thesis rig, its three loops (ZN-PI, Ms PI, notch-PI), its noise and
//! disturbance, and ten seeded runs of the sampled loop against their conditional budgets.

#![allow(dead_code)]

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

pub const TS: f64 = 20e-6;
pub const SETTLE_S: f64 = 0.2;
/// Long enough for a whole half period of the slowest drawn sine (0.1 Hz) after the
/// settling, and for a standard error below 1 % (0.42 % under the ZN-PI).
pub const RUN_S: f64 = 6.0;

pub fn plant() -> Ss {
    thesis::plant_eq_5_3().to_ss().unwrap()
}

pub fn zn_pi() -> Pid {
    Pid::pi(0.864, 2894.0)
}

pub fn ms_pi() -> Pid {
    let hp = thesis::plant_eq_5_3().scaled(thesis::SENSOR_GAIN);
    ms_design(&hp, &MsOptions::default()).unwrap().pid
}

/// The notch-PI `piezoctl tune --method notch-pi` designs on the thesis rig (issue 13's
/// bounds; its report prints these parameters): a notch at 2522 Hz (zeros, damping
/// 0.00335) over poles at 1943 Hz (damping 0.523), Tustin prewarped at the zeros, in
/// series with PI kp 2.897 V/um, ki 73597 V/(um s); 1366 Hz sampled bandwidth.
pub fn notch_pi() -> Controller {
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
pub enum Law {
    Pid(Pid),
    General(Controller),
}

impl Law {
    pub fn drive(&self) -> Drive {
        match self {
            Law::Pid(p) => Drive::Closed(*p),
            Law::General(c) => Drive::General(Box::new(c.clone())),
        }
    }
}

pub fn noise() -> SensorNoise {
    SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, thesis::BJ_C[0]],
        d: vec![1.0, thesis::BJ_D[0]],
    }
}

pub fn disturbance() -> Disturbance {
    Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    }
}

/// The thesis rig's converters as the plant file gives them: DAC 16 bit over +-10 V
/// times 1000 V/V, OVD-20 decoder 8 nm, ADC 16 bit over +-10 V at 2 um/V.
pub fn thesis_converters() -> [Option<Quantizer>; 3] {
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

pub fn config(pid_seed: u64, converters: [Option<Quantizer>; 3]) -> LoopConfig {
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

pub fn budget_loop(law: &Law) -> BudgetLoop {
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
pub fn conditional_budget(
    lp: &BudgetLoop,
    converters: [Option<Quantizer>; 3],
    seed: u64,
) -> (Budget, f64) {
    let mut sources = rig_sources(converters, Some(&noise()), None);
    let (sine, w, _, _) = drawn_sine(&config(seed, converters), seed);
    sources.push(sine);
    (
        budget(lp, &sources).unwrap(),
        w / (2.0 * std::f64::consts::PI),
    )
}

/// The floor sine `cfg` draws for `seed` as a budget source, and the draw: angular
/// frequency (rad/s), peak (um), phase.
pub fn drawn_sine(cfg: &LoopConfig, seed: u64) -> (Source, f64, f64, f64) {
    let (w, amp, ph) = draw_disturbance(cfg, &mut Rng::new(seed)).unwrap();
    let f = w / (2.0 * std::f64::consts::PI);
    let sine = Source {
        name: "the drawn sine".into(),
        path: Path::Stage,
        spectrum: Spectrum::RandomSine {
            band_hz: (f, f),
            amplitude_mean: amp,
            amplitude_sd: 0.0,
        },
    };
    (sine, w, amp, ph)
}

/// Mean square of a run's position after `SETTLE_S`, over a whole number of half
/// periods of the drawn sine (at least one second of data).
pub fn run_mean_square(
    law: &Law,
    converters: [Option<Quantizer>; 3],
    seed: u64,
    f_hz: f64,
    duration_s: f64,
) -> f64 {
    run_mean_square_of(&config(seed, converters), law, f_hz, duration_s)
}

/// [`run_mean_square`] of the loop `cfg` (at period [`TS`]).
pub fn run_mean_square_of(cfg: &LoopConfig, law: &Law, f_hz: f64, duration_s: f64) -> f64 {
    let r = Reference::Step {
        amplitude_um: 0.0,
        t0_s: 0.0,
    };
    let (tr, m) = simulate(cfg, &law.drive(), &r, duration_s).unwrap();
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

pub struct Comparison {
    pub predicted_nm: f64,
    pub measured_nm: f64,
    pub standard_error: f64,
    /// Of the ten seeds, how many budgets flag a quantiser the white model does not hold
    /// for.
    pub doubtful: usize,
}

/// Ten seeded runs against their conditional budgets: pooled RMS (nm) of both and the
/// relative standard error of the measured RMS.
pub fn compare(law: &Law, converters: [Option<Quantizer>; 3], duration_s: f64) -> Comparison {
    let lp = budget_loop(law);
    let (mut pred, mut meas) = (Vec::new(), Vec::new());
    let mut doubtful = 0;
    for seed in 1..=10 {
        let (b, f) = conditional_budget(&lp, converters, seed);
        doubtful += usize::from(!b.doubtful.is_empty());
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
        doubtful,
    }
}
pub mod hunting;
