use super::*;
use crate::pid::Pid;
use crate::reference::Reference;
use crate::sampled::{Drive, LoopConfig, simulate};

const TS: f64 = 20e-6;

fn triangle() -> Vec<f64> {
    (0..500)
        .map(|k| crate::scan::profile::rounded_triangle(k as f64 / 500.0, 0.1))
        .collect()
}

fn thesis() -> (plant::Ss, LoopModel) {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let m = LoopModel::new(&p, -1.0, &Pid::pi(0.864, 2894.0), TS).unwrap();
    (p, m)
}

#[test]
fn gaussian_q_is_zero_phase_unit_at_dc_and_one_half_at_the_cut_off() {
    let q = ZeroPhaseFir::gaussian(1000.0, TS).unwrap();
    let h = q.half_width();
    assert_eq!(q.taps.len(), 2 * h + 1);
    assert!((q.taps.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    for i in 0..h {
        assert_eq!(q.taps[i], q.taps[2 * h - i]);
        assert!(q.taps[i] > 0.0);
    }
    let w = |f: f64| 2.0 * std::f64::consts::PI * f * TS;
    assert!((q.response(0.0) - 1.0).abs() < 1e-14);
    assert!((q.response(w(1000.0)) - 0.5).abs() < 1e-3);
    for i in 0..=400 {
        assert!(q.response(std::f64::consts::PI * i as f64 / 400.0).abs() <= 1.0 + 1e-15);
    }
    assert!(ZeroPhaseFir::gaussian(20_000.0, TS).is_err());
}

#[test]
fn delay_line_answers_an_impulse_with_kr_q_one_period_less_the_lead_later() {
    let q = ZeroPhaseFir {
        taps: vec![0.25, 0.5, 0.25],
    };
    let (n, m, kr) = (10, 3, 0.8);
    let rc = Repetitive::new(n, m, kr, q).unwrap();
    let mut s = rc.start();
    let v: Vec<f64> = (0..30)
        .map(|k| s.step(if k == 0 { 1.0 } else { 0.0 }))
        .collect();
    // v = Q z^-N (v + kr z^m e): v(N - m + i) = kr q_i, then each period Q again.
    let mut want = vec![0.0; 30];
    for (i, qi) in [0.25, 0.5, 0.25].iter().enumerate() {
        want[n - m - 1 + i] = kr * qi;
    }
    for k in 0..20usize {
        let prev = [k + 1, k, k.wrapping_sub(1)];
        if k + n < 30 {
            let add: f64 = [0.25, 0.5, 0.25]
                .iter()
                .zip(prev)
                .map(|(q, j)| if j < 30 { q * want[j] } else { 0.0 })
                .sum();
            want[k + n] += add;
        }
    }
    for k in 0..30 {
        assert!(
            (v[k] - want[k]).abs() < 1e-15,
            "k {k}: {} vs {}",
            v[k],
            want[k]
        );
    }
    // The response is that of the recursion: at a harmonic with Q = 1 it is infinite.
    let rc1 = Repetitive::new(n, m, kr, ZeroPhaseFir { taps: vec![1.0] }).unwrap();
    assert!(rc1.response(2.0 * std::f64::consts::PI / n as f64).norm() > 1e12);
    assert!(rc1.response(std::f64::consts::PI / n as f64).norm() < 1.0);
    assert!(
        Repetitive::new(
            4,
            4,
            0.5,
            ZeroPhaseFir {
                taps: vec![0.25, 0.5, 0.25]
            }
        )
        .is_err()
    );
}

#[test]
fn the_check_holds_on_the_thesis_loop_and_fails_with_too_much_gain() {
    let (_, model) = thesis();
    let d = design(
        &model,
        &LearningSource::Model,
        &triangle(),
        10,
        &RepetitiveOptions::default(),
    )
    .unwrap();
    assert!(d.check.holds, "{:?}", d.check);
    assert!(d.lead_automatic);
    assert!(d.check.worst >= d.check.nominal_worst);
    // At DC Q = 1 and T = 1: the condition is |1 - kr| there.
    assert!(d.curve[0].1 < 1e-3, "{:?}", d.curve[0]);
    // Without the lead the condition fails (T lags by more than 90 degrees in Q's band).
    let no_lead = RepetitiveOptions {
        lead: Some(0),
        ..Default::default()
    };
    let f = design(&model, &LearningSource::Model, &triangle(), 10, &no_lead).unwrap();
    assert!(!f.check.holds, "{:?}", f.check);
    let hot = RepetitiveOptions {
        gain: 2.0,
        ..Default::default()
    };
    assert!(
        !design(&model, &LearningSource::Model, &triangle(), 10, &hot)
            .unwrap()
            .check
            .holds
    );
}

#[test]
fn the_loop_with_the_rc_learns_the_period_and_without_it_is_unchanged() {
    let (p, model) = thesis();
    let period = triangle();
    let r = Reference::Periodic {
        values_um: period.clone(),
    };
    let cfg = LoopConfig::ideal(p, -1.0, TS, Some((-50.0, 500.0)));
    let d = design(
        &model,
        &LearningSource::Model,
        &triangle(),
        10,
        &RepetitiveOptions::default(),
    )
    .unwrap();
    let drive = Drive::Closed(Pid::pi(0.864, 2894.0));
    let (a, _) = simulate(&cfg, &drive, &r, 0.2).unwrap();
    let with = LoopConfig {
        repetitive: Some(d.filter.clone()),
        ..cfg.clone()
    };
    let (b, _) = simulate(&with, &drive, &r, 0.2).unwrap();
    let rms = |t: &crate::sampled::Trace, p: usize| {
        let s = &t.error_um[p * 500..(p + 1) * 500];
        (s.iter().map(|e| e * e).sum::<f64>() / 500.0).sqrt()
    };
    // The line first answers at N - m - h with e(0) = 0, then with e(1): until its
    // command moves the position the loop is the feedback's alone.
    let quiet = 500 - d.filter.lead - d.filter.q.half_width();
    assert_eq!(a.error_um[..quiet + 2], b.error_um[..quiet + 2]);
    assert_ne!(a.error_um[quiet + 2], b.error_um[quiet + 2]);
    assert!(
        rms(&b, 19) < 0.2 * rms(&a, 19),
        "{} vs {}",
        rms(&b, 19),
        rms(&a, 19)
    );
}
