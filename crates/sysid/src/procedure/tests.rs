//! Tests of the whole procedure on small synthetic records (the rules have their own
//! tests in `rules.rs`).

use super::*;
use crate::iddata::io;
use crate::signals::white_noise;

/// A lightly damped second-order OE plant with delay `nk`, white noise of sd `sd` on
/// the output: `n` samples at 1 kHz.
fn record(nk: usize, n: usize, sd: f64, seed: u64) -> (PolyModel, IoData) {
    let truth = PolyModel::new(
        Structure::Oe,
        &[],
        &[0.1, 0.05],
        &[],
        &[],
        &[-1.6, 0.9],
        nk,
        1e-3,
    );
    let u = white_noise(n, 1.0, seed);
    let y: Vec<f64> = truth
        .simulate(&u)
        .iter()
        .zip(white_noise(n, sd, seed + 1))
        .map(|(a, e)| a + e)
        .collect();
    (truth, io(&u, &y, 1e-3))
}

/// Run `identify`, counting the progress events that end a unit of work.
fn run(
    est: &IoData,
    valid: Option<&IoData>,
    opts: &Options,
) -> (Result<IdentifyReport, Error>, u64) {
    let mut units = 0;
    let r = identify(est, valid, opts, &mut |p| {
        if let Progress::Finished(s) = p
            && s != Stage::DelayCheck
        {
            units += 1;
        }
    });
    (r, units)
}

#[test]
fn the_procedure_finds_the_delay_and_reports_three_candidates() {
    let (_, est) = record(2, 6000, 0.02, 1);
    let (_, valid) = record(2, 6000, 0.02, 11);
    // Second-order candidates: only the true delay puts both B coefficients at the
    // right lags (with nb = 4, delays 1 and 2 would both contain the truth and tie).
    let opts = Options {
        na: 2,
        nb: 2,
        nf: 2,
        ..Options::default()
    };
    let (r, units) = run(&est, Some(&valid), &opts);
    let r = r.unwrap();
    let scan = r.arx_scan.as_ref().unwrap().nk;
    let ks: Vec<usize> = r.delay_check.iter().map(|d| d.0).collect();
    assert_eq!(ks, [scan - 1, scan, scan + 1]);
    // The scan's orders first, then the options' (when they differ).
    let o = r.arx_scan.as_ref().unwrap().chosen.model.orders();
    let mut expect = vec![
        format!("ARX [{} {} 2]", o.na, o.nb),
        format!("OE [{} {} 2]", o.nb, o.na),
        format!("BJ [{} 1 1 {} 2]", o.nb, o.na),
    ];
    if (o.na, o.nb) != (2, 2) {
        expect.extend(["ARX [2 2 2]", "OE [2 2 2]", "BJ [2 1 1 2 2]"].map(String::from));
    }
    let names: Vec<String> = r.candidates.iter().map(|c| c.name.clone()).collect();
    assert_eq!(names, expect);
    assert_eq!(units, 2 + names.len() as u64);
    assert!(units <= opts.work_units());
    // The true delay's IV estimate validates best.
    let best = r
        .delay_check
        .iter()
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap();
    assert_eq!(best.0, 2);
    assert_eq!(r.model.as_ref().unwrap().nk, 2);
    assert!(
        r.candidates.iter().all(|c| c.fit_percent > 90.0),
        "{:?}",
        r.candidates
    );
    // 6000 samples: segments of 256 (8192 halved five times), and the report says so.
    assert_eq!(r.nperseg, 256);
    assert!(matches!(
        r.notes[0],
        Note::ShorterSegments {
            samples: 6000,
            nperseg: 256,
            ..
        }
    ));
    // The chosen model has one sample of delay beyond the first split off.
    assert_eq!(r.forms.extra_delay_samples, 1);
    assert!(r.forms.matched_continuous.is_some());
    assert!(r.innovation_sd.unwrap() < 0.05);
}

#[test]
fn the_innovation_sd_of_a_chosen_prediction_error_fit_is_its_residuals_rms_bit_for_bit() {
    // The report takes it from the fit's loss instead of filtering the record again:
    // the same number as the residuals' mean square taken afresh.
    for (structures, nk) in [
        (Structures::Auto, 2),
        (Structures::Oe, 1),
        (Structures::Bj, 1),
        (Structures::Armax, 1),
        (Structures::Arx, 1),
    ] {
        let (_, est) = record(nk, 4000, 0.02, 11);
        let o = Options {
            structures,
            ..Options::default()
        };
        let r = identify(&est, None, &o, &mut |_| {}).expect("identify");
        let m = r.model.as_ref().expect("a discrete model");
        let mut ws = crate::pem::pieces::Work::default();
        let afresh = crate::pem::pieces::cost_of(m, est.u(), est.y(), &mut ws).sqrt();
        let got = r.innovation_sd.expect("an innovation sd");
        assert_eq!(
            got.to_bits(),
            afresh.to_bits(),
            "{structures:?}: {got} vs {afresh}"
        );
    }
}

#[test]
fn a_given_delay_skips_the_scan_and_the_check() {
    let (_, est) = record(1, 3000, 0.01, 3);
    let opts = Options {
        structures: Structures::Arx,
        na: 2,
        nb: 2,
        nk: Some(1),
        ..Options::default()
    };
    let (r, units) = run(&est, None, &opts);
    let r = r.unwrap();
    assert_eq!((units, opts.work_units()), (2, 2));
    assert!(r.arx_scan.is_none() && r.delay_check.is_empty());
    assert_eq!(r.chosen, "ARX [2 2 1]");
    assert_eq!(r.candidates[0].status, None);
    assert_eq!(r.forms.extra_delay_samples, 0);
}

#[test]
fn a_fit_stopped_at_max_iter_carries_its_status() {
    let (_, est) = record(1, 3000, 0.05, 5);
    let opts = Options {
        structures: Structures::Oe,
        nb: 2,
        nf: 2,
        nk: Some(1),
        max_iter: 1,
        ..Options::default()
    };
    let r = run(&est, None, &opts).0.unwrap();
    let c = &r.candidates[0];
    assert_eq!(c.name, "OE [2 2 1]");
    assert_eq!(c.iterations, Some(1));
    assert_eq!(c.status, Some(FitStatus::MaxIterations), "{c:?}");
    // The best iterate is the chosen model, not an error.
    assert_eq!(r.chosen, "OE [2 2 1]");
    assert!(r.model.is_some());
}

#[test]
fn the_tf_fit_is_validated_behind_a_hold() {
    let (truth, est) = record(1, 8000, 0.001, 7);
    let opts = Options {
        structures: Structures::Tf,
        nf: 2,
        nperseg: Some(512),
        ..Options::default()
    };
    let (r, units) = run(&est, None, &opts);
    let r = r.unwrap();
    assert_eq!((units, opts.work_units()), (2, 2));
    assert_eq!(r.chosen, "continuous tf");
    assert!(r.model.is_none());
    let t = r.tf_fit.as_ref().unwrap();
    assert_eq!((t.zpk.poles.len(), t.zpk.zeros.len()), (2, 1));
    assert_eq!(
        r.candidates[0].name,
        "continuous tf (2 poles, 1 zeros; ZOH)"
    );
    assert!(r.candidates[0].fit_percent > 70.0, "{:?}", r.candidates);
    // The resonance (about 90 Hz) is found to 2 %.
    let f_true = truth.g_continuous().unwrap().pole_modes()[0].f_hz;
    let f_fit = t.modes[0].f_hz;
    assert!(
        (f_fit - f_true).abs() < 0.02 * f_true,
        "{f_fit} vs {f_true} Hz"
    );
    assert_eq!(r.notes, [Note::HoldLagRemoved { lag_s: 0.5e-3 }]);
    assert_eq!(r.forms.matched_continuous, None);
    assert_eq!(r.forms.zpk, t.zpk);
}

#[test]
fn records_at_other_rates_are_refused() {
    let (_, est) = record(1, 1000, 0.01, 9);
    let other = io(est.u(), est.y(), 2e-3);
    let e = run(&est, Some(&other), &Options::default()).0.unwrap_err();
    assert_eq!(
        e,
        Error::RateMismatch {
            est_s: 1e-3,
            valid_s: 2e-3
        }
    );
}

#[test]
fn estimator_errors_name_their_step() {
    let (_, est) = record(1, 1000, 0.01, 9);
    let opts = Options {
        nperseg: Some(2000),
        ..Options::default()
    };
    match run(&est, None, &opts).0.unwrap_err() {
        Error::Sysid {
            step: Step::FrequencyResponse { nperseg: 2000 },
            source: SysidError::TooShort { .. },
        } => {}
        e => panic!("{e:?}"),
    }
    let bad = Options {
        max_iter: 0,
        ..Options::default()
    };
    assert!(matches!(
        bad.validate(),
        Err(SysidError::BadOption {
            name: "max_iter",
            ..
        })
    ));
    assert!(matches!(run(&est, None, &bad).0, Err(Error::Options(_))));
}

#[test]
fn default_options_are_the_thesis_procedure() {
    let o = Options::default();
    assert_eq!((o.na, o.nb, o.nc, o.nd, o.nf, o.nk), (4, 4, 1, 1, 4, None));
    assert_eq!((o.arx.order, o.arx.max_order, o.arx.nk_max), (4, 6, 5));
    assert_eq!(o.max_iter, 50);
    assert!(o.validate().is_ok());
    // The spectra, the scan, and ARX/OE/BJ at two order sets at most.
    assert_eq!(o.work_units(), 8);
}
