//! The figure test of the loop report (issue 12 items 2 and 5), on a fixed case: the
//! thesis's actuator (Eq 3.15) under its ZN PI controller (Eq 5.6), sampled at 50 kHz.

use super::*;
use crate::plot::tests::check_figure;
use control::Cut;
use control::Pid;
use control::report::{ReportOptions, analyze_loop};

fn thesis_zn_pi() -> LoopAnalysis {
    // The embedded thesis plant (amplifier and actuator), as `analyze` loads it.
    let lp = crate::args::loops::load_loop_plant(None, false)
        .unwrap()
        .rig;
    let opts = ReportOptions {
        cut: Cut::Error,
        grid: GridOptions::default(),
        step_um: 1.0,
        ts_s: 2e-5,
        duration_s: Some(0.01),
    };
    analyze_loop(&lp, Some(("ZN PI", Pid::pi(0.864, 2894.0))), None, &opts).unwrap()
}

#[test]
fn loop_figure_as_a_person_sees_it() {
    let b = thesis_zn_pi();
    let titles = with_panels(&b, |panels| {
        let drawn = check_figure(panels);
        assert_eq!(drawn.len(), 5);
        // Both loops drawn, labelled: the sampled one (solid) and the continuous one.
        let labels: Vec<&str> = panels[0].series.iter().map(|s| s.label.as_str()).collect();
        assert!(labels.contains(&"sampled L(e^jwTs)") && labels.contains(&"continuous L(jw)"));
        // Bode: the frequency axis ends at the Nyquist frequency of the 50 kHz loop.
        let fx = drawn[0].x;
        assert!((fx.hi - 25e3).abs() < 1e-6 * 25e3, "{fx:?}");
        // Nyquist: one data unit as long across as up, the -1 point inside.
        let (x, y) = (drawn[2].x, drawn[2].y);
        assert!((x.units_per_px() / y.units_per_px() - 1.0).abs() < 1e-9);
        assert!(x.lo < -1.0 && x.hi > -1.0 && y.lo < 0.0 && y.hi > 0.0);
        // The voltage panel follows the signal (about 1..20 V), not the limits -50..500 V.
        let v = drawn[4].y;
        assert!(v.lo > -10.0 && v.hi < 40.0, "{v:?}");
        Ok(panels.iter().map(|p| p.title.clone()).collect::<Vec<_>>())
    })
    .unwrap();
    // GM and PM with their frequencies on the Bode plot: those of the sampled loop, which
    // the report gives (the thesis's ZN loop at 50 kHz: GM 3.08 dB), the continuous
    // loop's GM beside them (4.13 dB, tests/e2e/tune.rs).
    let sm = b.report.sampled.as_ref().expect("sampled margins");
    let gm = format!(
        "GM {:.2} dB at {}",
        sm.gain_margin_db.unwrap(),
        hz(sm.gain_margin_f_hz.unwrap())
    );
    assert!(gm.starts_with("GM 3.08 dB"), "{gm}");
    assert!(
        titles[0].starts_with(&format!("Sampled loop |L|: {gm}, PM ")),
        "{}",
        titles[0]
    );
    assert!(
        titles[0].contains("(continuous L: GM 4.13 dB)"),
        "{}",
        titles[0]
    );
    assert!(titles[4].contains("limits -50 .. 500 V"), "{}", titles[4]);
}

#[test]
fn frequencies_read_with_three_digits() {
    assert_eq!(hz(22.47), "22.5 Hz");
    assert_eq!(hz(2478.0), "2.48 kHz");
    assert_eq!(hz(512.3), "512 Hz");
    assert_eq!(hz(25e3), "25.0 kHz");
}
