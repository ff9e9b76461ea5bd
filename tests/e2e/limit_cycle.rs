//! `budget` and `tune --objective noise --quantization` where the white model flags the
//! DAC (issue 16): the loop's hunting between two DAC levels is predicted by the
//! quasi-static limit-cycle average (control::budget::limit_cycle), named in the
//! breakdown, and flagged where the floor disturbance moves the level too fast for it.

use crate::common::*;

/// The thesis plant file with its DAC at `bits` bits.
fn plant_with_dac(dir: &std::path::Path, bits: u32) -> String {
    let text = std::fs::read_to_string(root().join("data/plant/thesis.toml")).unwrap();
    let i = text.find("[dac]").unwrap();
    let j = i + text[i..].find("bits = 16").unwrap();
    let text = format!("{}bits = {bits}{}", &text[..j], &text[j + 9..]);
    let p = dir.join(format!("dac{bits}.toml"));
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

#[test]
fn budget_names_the_dac_limit_cycle_on_the_thesis_rig() {
    let t = ok_text(&["budget"]);
    assert!(t.contains("DAC limit cycle (14.9 nm steps"), "{t}");
    assert!(t.contains("the DAC hunts between two levels"), "{t}");
    assert!(!t.contains("warning"), "{t}");
    let j = ok_json(&["budget", "--json"]);
    let lc = &j["limit_cycle"];
    assert_eq!(lc["levels"], 21, "{j}");
    assert!((num(lc, "step_nm") - 14.876).abs() < 0.01, "{j}");
    // The hunting dominates: the white model said 12 nm (docs/noise.md).
    assert!(num(&j, "total_rms_nm") > 50.0, "{j}");
    let dac = j["sources"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"].as_str().unwrap().starts_with("DAC limit cycle"))
        .unwrap();
    assert!((num(dac, "rms_nm") / num(lc, "dac_rms_nm") - 1.0).abs() < 1e-9);
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("b.png");
    ok(&["budget", "--plot", png.to_str().unwrap()]);
    assert!(png.exists());
}

#[test]
fn a_finer_dac_that_still_hunts_is_flagged_and_tune_exits_3() {
    // 19 bits: the white model flags the DAC, and the level moves 8x faster in steps:
    // not quasi-static (measured 26 % off under the ZN-PI).
    let dir = tempfile::tempdir().unwrap();
    let p = plant_with_dac(dir.path(), 19);
    let j = ok_json(&["budget", &p, "--json"]);
    assert_eq!(j["prediction"], false, "{j}");
    assert_eq!(j["limit_cycle"]["quasi_static"], false, "{j}");
    assert!(
        j["limit_cycle"]["not_valid"]
            .as_str()
            .unwrap()
            .contains("not quasi-static")
    );
    let t = ok_text(&["budget", &p]);
    assert!(t.contains("warning: DAC limit cycle"), "{t}");
    let out = run(&[
        "tune",
        "--objective",
        "noise",
        "--min-bandwidth",
        "10Hz",
        "--quantization",
        "--plant",
        &p,
        "--json",
    ]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // A DAC the white model holds for: no hunting table.
    let p = plant_with_dac(dir.path(), 28);
    let j = ok_json(&["budget", &p, "--json", "--controller", "zn-pi"]);
    assert!(j["limit_cycle"].is_null(), "{j}");
}

#[test]
fn damping_designs_with_the_thesis_converters_are_scored_by_the_hunting() {
    // The notch-PI's noise design on the thesis rig with its own converters: the white
    // model flags the DAC; the design is re-predicted by the hunting (it used to exit 3),
    // and the written controller budgets to the same figure.
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("quiet.toml");
    let cs = c.to_str().unwrap();
    let j = ok_json(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "notch-pi",
        "--min-bandwidth",
        "300Hz",
        "--quantization",
        "--json",
        "-o",
        cs,
    ]);
    let d = &j["design"];
    assert_eq!(d["prediction"], true, "{j}");
    assert_eq!(j["bandwidth_design"]["prediction"], true, "{j}");
    let b = ok_json(&["budget", "--controller", cs, "--json"]);
    assert_eq!(b["prediction"], true, "{b}");
    assert!(!b["limit_cycle"].is_null(), "{b}");
    assert!(
        rel(num(&b, "total_rms_nm"), num(d, "rms_nm")) < 1e-6,
        "budget {b} vs design {d}"
    );
    // A noise bound the white model met but the hunting does not: exit 3, named.
    let out = run(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "notch-pi",
        "--max-noise",
        "5nm",
        "--quantization",
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(err.contains("the DAC's hunting predicts"), "{err}");
}
