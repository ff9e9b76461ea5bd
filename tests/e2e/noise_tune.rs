//! End-to-end tests of `piezoctl tune --objective noise` (issue 16, item 2) and of
//! `budget --json`'s prediction flag, on the embedded thesis rig.

use crate::common::{fails, ok_json, run};

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

#[test]
fn the_noise_design_is_no_worse_than_the_ms_design_and_gives_its_curve() {
    // The Ms design (Ms = Mt = 1.4) reaches about 38 Hz: at 30 Hz it is a candidate,
    // so the noise design can be no worse (the library's test holds them at the Ms
    // design's own bandwidth).
    let j = ok_json(&[
        "tune",
        "--objective",
        "noise",
        "--min-bandwidth",
        "30Hz",
        "--json",
    ]);
    let bw = 30.0;
    assert!(
        f(&j["ms_design"]["bandwidth_hz"]) > bw,
        "{}",
        j["ms_design"]
    );
    let d = &j["design"];
    assert!(f(&d["bandwidth_hz"]) >= bw, "{d}");
    assert!(f(&d["rms_nm"]) <= f(&j["ms_design"]["rms_nm"]), "{j}");
    assert!(f(&d["ms"]) <= 1.4 && f(&d["mt"]) <= 1.4, "{d}");
    assert_eq!(d["prediction"], true);
    // The trade-off curve: each point at its bandwidth (within 2 %).
    let pts = j["tradeoff"].as_array().unwrap();
    assert!(pts.len() >= 10, "{pts:?}");
    for p in pts {
        let (b, got) = (f(&p["min_bandwidth_hz"]), f(&p["design"]["bandwidth_hz"]));
        assert!(got >= b && got <= 1.02 * b, "{p}");
    }
}

#[test]
fn an_unreachable_bandwidth_is_a_failed_result_and_bad_flags_are_refused() {
    let out = run(&["tune", "--objective", "noise", "--min-bandwidth", "100Hz"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("infeasible"), "{text}");
    let e = fails(&["tune", "--objective", "noise"]);
    assert!(e.contains("--min-bandwidth"), "{e}");
    let e = fails(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "zn",
        "--min-bandwidth",
        "10Hz",
    ]);
    assert!(e.contains("--objective noise"), "{e}");
    let e = fails(&["tune", "--objective", "noise", "--min-bandwidth", "10"]);
    assert!(e.contains("--min-bandwidth"), "{e}");
}

#[test]
fn with_the_thesis_converters_the_hunting_is_predicted() {
    // The 0.305 V DAC step is far coarser than the command's motion: the white model is
    // flagged and the loop's hunting predicted instead (quasi-static limit cycle; the
    // flagged path: tests/e2e/limit_cycle.rs).
    let out = run(&["budget", "--json"]);
    assert!(out.status.success());
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["prediction"], true, "{j}");
    assert_eq!(j["limit_cycle"]["quasi_static"], true, "{j}");
    let out = run(&[
        "tune",
        "--objective",
        "noise",
        "--min-bandwidth",
        "10Hz",
        "--quantization",
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["design"]["prediction"], true, "{j}");
}
