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
    // GM and PM with their frequencies on the Bode plot (the thesis's ZN loop:
    // GM 4.13 dB, PM 92.1 deg, tests/e2e/tune.rs).
    assert!(
        titles[0].contains("GM 4.13 dB at 2.48 kHz"),
        "{}",
        titles[0]
    );
    assert!(titles[0].contains("PM 92.1 deg at"), "{}", titles[0]);
    assert!(titles[4].contains("limits -50 .. 500 V"), "{}", titles[4]);
}

#[test]
fn frequencies_read_with_three_digits() {
    assert_eq!(hz(22.47), "22.5 Hz");
    assert_eq!(hz(2478.0), "2.48 kHz");
    assert_eq!(hz(512.3), "512 Hz");
    assert_eq!(hz(25e3), "25.0 kHz");
}
