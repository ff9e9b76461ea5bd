//! End-to-end tests of `tune --method notch-pi|irc-pi|ppf-pi` (issue 13): the design
//! on the thesis rig meets the acceptance bounds on the sampled loop, and a bad --frf
//! is refused with exit 2. Independent figures: tests/crosscheck/damping.py.

use crate::common::{fails, ok_json};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn notch_pi_on_the_thesis_rig_meets_issue_13() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("notch.toml");
    let j = ok_json(&[
        "tune",
        "--method",
        "notch-pi",
        "-o",
        out.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(j["design"]["status"]["status"], "met", "{j}");
    let table = j["table"].as_array().unwrap();
    assert_eq!(
        table.len(),
        4,
        "the design beside ZN-PI, ISE-PI and the Ms design"
    );
    let cases = table[0]["cases"].as_array().unwrap();
    let model = &cases[0];
    // Issue 13: bandwidth >= 1.1 kHz (the hand search: 1.06 kHz), GM >= 6 dB,
    // PM >= 45 deg, Ms <= 1.6; settling under 1 ms inside -50..500 V.
    assert!(f(&model["bandwidth_hz"]) >= 1100.0, "{model}");
    let m = &model["margins"];
    assert!(f(&m["gain_margin_db"]) >= 6.0, "{m}");
    assert!(f(&m["phase_margin_deg"]).abs() >= 45.0, "{m}");
    assert!(f(&m["ms"]["value"]) <= 1.6, "{m}");
    let st = &model["step"];
    assert!(f(&st["step"]["settling_time_s"]) < 1e-3, "{st}");
    assert!(
        f(&st["u_min_v"]) >= -50.0 && f(&st["u_max_v"]) <= 500.0,
        "{st}"
    );
    for c in &cases[1..] {
        let m = &c["margins"];
        assert_eq!(m["closed_loop"]["stable"], true, "{c}");
        assert!(f(&m["gain_margin_db"]).abs() >= 4.0, "{m}");
        assert!(f(&m["phase_margin_deg"]).abs() >= 35.0, "{m}");
    }
    let text = std::fs::read_to_string(&out).unwrap();
    assert!(text.contains("[discrete]") && text.contains("cy"), "{text}");
}

#[test]
fn a_missing_frf_file_is_refused_with_its_name() {
    let err = fails(&[
        "tune",
        "--method",
        "irc-pi",
        "--frf",
        "no_such_response.csv",
    ]);
    assert!(err.contains("no_such_response.csv"), "{err}");
}
