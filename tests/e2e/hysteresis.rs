//! Issue 14 end to end: excite a triangle in amplitude steps, run it through the
//! synthetic hysteretic actuator (data/plant/thesis_hysteresis.toml: 15.0 % loop plus
//! creep in front of the thesis loop, with its noise), identify the hysteresis from the
//! record, write the plant file, compute the compensating voltage for a scan and check
//! that it tracks, open loop, far better than the uncompensated drive.

use std::path::Path;

use crate::common::{fails, num, ok, ok_json, ok_text, root};

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn excite_simulate_identify_compensate_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f);
    let actuator = root().join("data/plant/thesis_hysteresis.toml");
    let (tri, rec, fitted) = (d("tri.csv"), d("rec.csv"), d("fitted.toml"));
    ok(&[
        "excite",
        "--signal",
        "triangle",
        "--freq",
        "5Hz",
        "--samples",
        "100000",
        "--levels",
        "5",
        "--range=-50V,500V",
        "-o",
        s(&tri),
    ]);
    ok(&[
        "simulate",
        "--plant",
        s(&actuator),
        "--input",
        s(&tri),
        "--noise",
        "-o",
        s(&rec),
    ]);
    let plot = d("loop.svg");
    let j = ok_json(&[
        "hysteresis",
        s(&rec),
        "--input-channel",
        "voltage_v",
        "--output-channel",
        "measured_um",
        "--plant",
        "thesis",
        "--creep",
        "50ms,500ms",
        "--plot",
        s(&plot),
        "-o",
        s(&fitted),
        "--json",
    ]);
    // The actuator's loop is 15.00 % of range (crates/io/src/plant_file/hysteresis.rs).
    let width = num(&j, "loop_width_pct_of_range");
    assert!((width - 15.0).abs() < 1.0, "{j}");
    assert!(num(&j, "fit_pct") > 99.0, "{j}");
    assert!(num(&j, "rms_error_nm") < 50.0, "{j}");
    assert!(std::fs::read_to_string(&plot).unwrap().contains("<svg"));
    let text = std::fs::read_to_string(&fitted).unwrap();
    assert!(
        text.contains("[hysteresis]") && text.contains("[creep]"),
        "{text}"
    );

    // A scan reference (a 10 Hz triangle over 0..20 um, the first columns of a
    // simulate trace), its compensating voltage, and that voltage driving the actuator.
    let scan = d("scan.csv");
    ok(&[
        "simulate",
        "--triangle",
        "20um",
        "--period",
        "100ms",
        "--duration",
        "300ms",
        "-o",
        s(&scan),
    ]);
    let volts = d("voltage.csv");
    let c = ok_json(&[
        "compensate",
        "--reference",
        s(&scan),
        "--plant",
        s(&fitted),
        "-o",
        s(&volts),
        "--json",
    ]);
    assert_eq!(num(&c, "saturated_samples"), 0.0, "{c}");
    let driven = d("driven.csv");
    ok(&[
        "simulate",
        "--plant",
        s(&actuator),
        "--input",
        s(&volts),
        "-o",
        s(&driven),
    ]);
    let csv = std::fs::read_to_string(&driven).unwrap();
    let want = std::fs::read_to_string(&scan).unwrap();
    let col = |text: &str, name: &str| -> Vec<f64> {
        let mut lines = text.lines();
        let i = lines
            .next()
            .unwrap()
            .split(',')
            .position(|h| h == name)
            .unwrap();
        lines
            .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
            .collect()
    };
    let (r, y) = (col(&want, "reference_um"), col(&csv, "position_um"));
    assert_eq!(r.len(), y.len());
    // After the first period, within 1 % of the 26.8 um range.
    let worst = r[5000..]
        .iter()
        .zip(&y[5000..])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 0.268, "compensated open-loop peak error {worst} um");

    // simulate --compensate-hysteresis with the identified model, open loop and under
    // the ZN-PI: the report's figures.
    for extra in [&["--open-loop"][..], &[][..]] {
        let mut args = vec![
            "simulate",
            "--plant",
            s(&actuator),
            "--triangle",
            "20um",
            "--period",
            "100ms",
            "--duration",
            "300ms",
            "--compensate-hysteresis",
            s(&fitted),
            "--json",
        ];
        args.extend_from_slice(extra);
        let j = ok_json(&args);
        let (without, with) = (
            num(&j["without"], "peak_error_um"),
            num(&j["with"], "peak_error_um"),
        );
        assert!(without > 10.0 * with, "{extra:?}: {j}");
        // Open loop, without: the 15 % loop, more than 10 % of the range.
        if !extra.is_empty() {
            assert!(without > 0.1 * 26.8, "{j}");
            assert!(with < 0.01 * 26.8, "{j}");
        }
    }
}

#[test]
fn simulate_runs_a_plant_files_chain_and_says_so() {
    let text = ok_text(&[
        "simulate",
        "--plant",
        "thesis-hysteresis",
        "--open-loop",
        "--triangle",
        "20um",
        "--json",
    ]);
    let with: serde_json::Value = serde_json::from_str(&text).unwrap();
    let linear = ok_json(&["simulate", "--open-loop", "--triangle", "20um", "--json"]);
    // The same open-loop drive: the linear plant follows, the hysteretic one does not.
    let (e_h, e_l) = (
        num(&with, "max_abs_error_um"),
        num(&linear, "max_abs_error_um"),
    );
    assert!(
        e_h > 2.0 && e_l < 0.1,
        "{e_h} um with the chain, {e_l} um without"
    );
    let report = ok_text(&["simulate", "--plant", "thesis-hysteresis", "--step", "1um"]);
    assert!(
        report.contains("hysteresis: 20 plays, 2 creep lags"),
        "{report}"
    );
}

#[test]
fn a_quasi_static_fit_writes_a_hysteresis_file() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f);
    let (tri, rec, model) = (d("tri.csv"), d("rec.csv"), d("h.toml"));
    ok(&[
        "excite",
        "--signal",
        "decaying-sine",
        "--freq",
        "2Hz",
        "--samples",
        "50000",
        "-o",
        s(&tri),
    ]);
    ok(&[
        "simulate",
        "--plant",
        "thesis-hysteresis",
        "--input",
        s(&tri),
        "-o",
        s(&rec),
    ]);
    let j = ok_json(&[
        "hysteresis",
        s(&rec),
        "--quasi-static",
        "--limits=-50V,500V",
        "--creep",
        "50ms,500ms",
        "-o",
        s(&model),
        "--json",
    ]);
    // A 2 Hz sine through the loop is nearly quasi-static: the loop is still 15 %.
    assert!(
        (num(&j, "loop_width_pct_of_range") - 15.0).abs() < 1.0,
        "{j}"
    );
    let text = std::fs::read_to_string(&model).unwrap();
    assert!(
        text.contains("[hysteresis]") && text.contains("[fit]") && !text.contains("[actuator]"),
        "{text}"
    );
    assert!(text.contains("output = \"position_um\""), "{text}");
    // compensate with this model of the position: divided by the plant's DC gain once
    // (it was divided twice: the voltage reached a few volts only), then it tracks a
    // 0..20 um triangle open loop within 1 % of the 26.8 um range after the first period.
    let (scan, volts, driven) = (d("scan.csv"), d("v.csv"), d("driven.csv"));
    ok(&[
        "simulate",
        "--triangle",
        "20um",
        "--period",
        "100ms",
        "--duration",
        "300ms",
        "-o",
        s(&scan),
    ]);
    let c = ok_json(&[
        "compensate",
        "--reference",
        s(&scan),
        "--plant",
        "thesis",
        "--hysteresis",
        s(&model),
        "-o",
        s(&volts),
        "--json",
    ]);
    assert!(
        c["model_output"].as_str().unwrap().contains("position_um"),
        "{c}"
    );
    assert_eq!(num(&c, "saturated_samples"), 0.0, "{c}");
    assert!(num(&c, "voltage_max_v") > 300.0, "{c}");
    ok(&[
        "simulate",
        "--plant",
        "thesis-hysteresis",
        "--input",
        s(&volts),
        "-o",
        s(&driven),
    ]);
    let col = |p: &Path, name: &str| -> Vec<f64> {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines();
        let i = lines
            .next()
            .unwrap()
            .split(',')
            .position(|h| h == name)
            .unwrap();
        lines
            .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
            .collect()
    };
    let (r, y) = (col(&scan, "reference_um"), col(&driven, "position_um"));
    let worst = r[5000..]
        .iter()
        .zip(&y[5000..])
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.268,
        "quasi-static model, open-loop peak error {worst} um"
    );
}

#[test]
fn hysteresis_and_compensate_refuse_bad_input_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let d = |f: &str| dir.path().join(f);
    let tri = d("tri.csv");
    ok(&[
        "excite",
        "--signal",
        "decaying-sine",
        "--freq",
        "5Hz",
        "--samples",
        "20000",
        "-o",
        s(&tri),
    ]);
    // Neither a plant nor --quasi-static.
    let e = fails(&["hysteresis", s(&tri)]);
    assert!(e.contains("--plant") && e.contains("--quasi-static"), "{e}");
    // excite's range and levels.
    let e = fails(&[
        "excite",
        "--signal",
        "triangle",
        "--range=500V,-50V",
        "-o",
        s(&d("x.csv")),
    ]);
    assert!(e.contains("--range"), "{e}");
    let e = fails(&[
        "excite",
        "--signal",
        "triangle",
        "--levels",
        "0",
        "-o",
        s(&d("x.csv")),
    ]);
    assert!(e.contains("--levels"), "{e}");
    assert!(!d("x.csv").exists());
    // A plant file without [hysteresis] has nothing to compensate.
    let scan = d("scan.csv");
    ok(&["simulate", "--triangle", "1um", "-o", s(&scan)]);
    let out = d("v.csv");
    let e = fails(&[
        "compensate",
        "--reference",
        s(&scan),
        "--plant",
        "thesis",
        "-o",
        s(&out),
    ]);
    assert!(e.contains("no [hysteresis]"), "{e}");
    assert!(!out.exists());
    // A bad [hysteresis] table: the file, the table and the key.
    let text = std::fs::read_to_string(root().join("data/plant/thesis_hysteresis.toml"))
        .unwrap()
        .replace("weights = [0.49385,", "weights = [-0.49385,");
    let bad = d("bad.toml");
    std::fs::write(&bad, text).unwrap();
    let e = fails(&[
        "compensate",
        "--reference",
        s(&scan),
        "--plant",
        s(&bad),
        "-o",
        s(&out),
    ]);
    assert!(
        e.contains("bad.toml") && e.contains("hysteresis.weights"),
        "{e}"
    );
    let e = fails(&["simulate", "--plant", s(&bad), "--step", "1um"]);
    assert!(e.contains("hysteresis.weights"), "{e}");
    // --compensate-hysteresis on a linear plant names what is missing.
    let e = fails(&["simulate", "--triangle", "1um", "--compensate-hysteresis"]);
    assert!(e.contains("no [hysteresis]"), "{e}");
}
