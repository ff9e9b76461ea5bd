//! The acceptance on the thesis rig: 50 kHz, -50..500 V, 16-bit converters,
//! the OVD-20's 8 nm decoder, floor disturbance and sensor noise (data/plant/thesis.toml,
//! thesis 2.2, 2.6, 2.7), a 1 um triangle at 100 Hz under the ZN-PI (Eq 5.6).

use control::scan::{self, InverseOptions, LearningSource, LoopModel, ScanPlan, ilc};
use control::{LoopConfig, Pid, Reference};

const TS: f64 = 20e-6;

fn rig(gain: f64) -> LoopConfig {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let mut c = LoopConfig::ideal(scan::scaled_plant(&p, gain), -1.0, TS, Some((-50.0, 500.0)));
    c.dac = Some(control::rig::dac());
    c.adc = Some(control::rig::adc());
    c.decoder = Some(control::rig::decoder());
    c.disturbance = Some(control::rig::disturbance());
    c.noise = Some(control::rig::sensor_noise());
    c
}

fn zn() -> Pid {
    Pid::pi(0.864, 2894.0)
}

fn plan(gain: f64) -> ScanPlan {
    let r = Reference::ScanTriangle {
        amplitude_um: 1.0,
        period_s: 0.01,
        rounding: 0.1,
    };
    let (period_um, lines) = scan::period_of(&r, TS).unwrap();
    ScanPlan {
        cfg: rig(gain),
        pid: zn(),
        period_um,
        lines,
        warmup_periods: 10,
        periods: 2,
        central: 0.8,
    }
}

fn model() -> LoopModel {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    LoopModel::new(&p, -1.0, &zn(), TS).unwrap()
}

/// Feedback alone, inverse feedforward alone, and learning at the nominal plant and
/// with the plant gain off by -20 % and +20 % (the filters from the nominal model).
/// Golden: the acceptance (ILC <= 1 % of range within 10 iterations, >= 20x
/// below feedback only, no saturation; the inverse >= 5x below).
#[test]
fn acceptance_on_the_thesis_rig() {
    let pl = plan(1.0);
    let fb = pl.trial(None, 0, false).unwrap();
    let fb_rms = fb.metrics.all.rms_error_um;
    assert!(fb_rms > 0.1 && fb_rms < 0.5, "feedback only {fb_rms}");
    let m = model();
    let (uff, z) =
        scan::inverse_feedforward(&m, &pl.period_um, &InverseOptions::default()).unwrap();
    // The ZOH plant of relative degree 3 has its sampling zero outside the unit circle.
    let z = z.unwrap();
    assert_eq!(z.uncancelled_zeros.len(), 1);
    assert!(z.uncancelled_zeros[0].re < -1.0);
    let inv = pl.trial(Some(&uff), 0, false).unwrap();
    assert_eq!(inv.saturation_fraction, 0.0);
    assert!(fb_rms / inv.metrics.all.rms_error_um >= 5.0);
    let d = ilc::design(&m, &LearningSource::Model, pl.n(), &Default::default()).unwrap();
    assert!(d.check.holds && d.check.dc_excluded, "{:?}", d.check);
    for g in [1.0, 0.8, 1.2] {
        let pl = plan(g);
        let mut seen = 0;
        let l = scan::learn(&pl, &d, 10, vec![0.0; pl.n()], false, &mut |_| seen += 1).unwrap();
        assert_eq!(seen, 11);
        let last = l.iterations[10];
        assert!(last.rms_error_pct_of_range <= 1.0, "gain {g}: {last:?}");
        assert!(
            l.iterations[0].rms_error_um / last.rms_error_um >= 20.0,
            "gain {g}"
        );
        assert!(l.iterations.iter().all(|f| f.saturation_fraction == 0.0));
        assert_eq!(l.status, scan::LearningStatus::Finished);
    }
}

/// A learning gain of 1.9 with a 20 % gain band: `|1 - 1.9 * 1.2| = 1.28` at low
/// frequency, where `Q` is 1 and the feedback makes `T` follow the plant's gain: the
/// check fails (before anything runs).
#[test]
fn an_aggressive_learning_gain_fails_the_check() {
    let pl = plan(1.0);
    let o = ilc::IlcOptions {
        learning_gain: 1.9,
        ..Default::default()
    };
    let d = ilc::design(&model(), &LearningSource::Model, pl.n(), &o).unwrap();
    assert!(!d.check.holds);
    assert!(d.check.worst > 1.0 && d.check.nominal_worst < 1.0);
}

/// A measured FRF (the model's response on a log grid to 10 kHz with 3 % magnitude
/// and 3 deg phase errors, as Welch estimates scatter) learns as well as the model.
#[test]
fn learning_on_a_measured_frf() {
    let pl = plan(1.0);
    let m = model();
    let f: Vec<f64> = plant::freq::logspace(10.0, 10_000.0, 300);
    let mut rng = plant::signal::Rng::new(3);
    let h: Vec<_> = f
        .iter()
        .map(|&fh| {
            let e = num_complex::Complex64::from_polar(
                1.0 + 0.03 * rng.normal(),
                (3.0f64 * rng.normal()).to_radians(),
            );
            m.hp_at(fh) * e
        })
        .collect();
    let frf = plant::Frf::new(f, h, None).unwrap();
    let d = ilc::design(&m, &LearningSource::Frf(frf), pl.n(), &Default::default()).unwrap();
    assert!(d.check.holds);
    assert_eq!(d.check.learnt_up_to_hz, Some(10_000.0));
    let dm = ilc::design(&m, &LearningSource::Model, pl.n(), &Default::default()).unwrap();
    let a = scan::learn(&pl, &d, 10, vec![0.0; pl.n()], false, &mut |_| {}).unwrap();
    let b = scan::learn(&pl, &dm, 10, vec![0.0; pl.n()], false, &mut |_| {}).unwrap();
    let (ra, rb) = (a.iterations[10].rms_error_um, b.iterations[10].rms_error_um);
    assert!(ra <= 0.01 && ra <= 1.5 * rb, "frf {ra} model {rb}");
}
