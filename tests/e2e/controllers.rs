//! Issue 13 item 4: controller files of the general form in simulate and analyze.

use crate::common::{fails, ok_json};

const NOTCH_PI: &str = r#"version = 1
name = "notch-PI (hand)"
source = "e2e"

[[tracking]]
name = "notch 1"
kind = "notch"
f_hz = 2440.0
zeta_zero = 0.015
zeta_pole = 1.0

[[tracking]]
name = "PI"
kind = "pid"
kp = 2.0
ki = 30000.0
"#;

fn file(name: &str, text: &str) -> (tempfile::TempDir, String) {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(name);
    std::fs::write(&p, text).unwrap();
    (d, p.to_str().unwrap().to_string())
}

#[test]
fn a_general_controller_runs_in_simulate_and_analyze() {
    let (_d, p) = file("notch_pi.toml", NOTCH_PI);
    let s = ok_json(&[
        "simulate",
        "--step",
        "1um",
        "--controller",
        &p,
        "--duration",
        "20ms",
        "--json",
    ]);
    let fin = s["final_position_um"].as_f64().unwrap();
    assert!((fin - 1.0).abs() < 1e-3, "{s}");
    let a = ok_json(&["analyze", "--controller", &p, "--json"]);
    assert_eq!(a["controller_form"], "general");
    let bw = a["bandwidth_hz"].as_f64().unwrap();
    // The same loop as crates/control/src/sampled/general/tests.rs's notch-PI.
    assert!(bw > 200.0 && bw < 400.0, "{bw}");
    assert_eq!(a["sampled"]["closed_loop"]["stable"], true);
}

#[test]
fn a_bad_part_is_refused_with_the_file() {
    let bad = NOTCH_PI.replace("f_hz = 2440.0", "f_hz = 40000.0");
    let (_d, p) = file("bad.toml", &bad);
    let e = fails(&["simulate", "--step", "1um", "--controller", &p]);
    assert!(e.contains("bad.toml") && e.contains("Nyquist"), "{e}");
}
