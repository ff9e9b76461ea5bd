//! End-to-end tests of issue 10 items 7-11 and issue 11 item 3 (helper `ident`): the
//! identified plant file carrying the rig, `compare` on every model `identify -o`
//! writes, the initial-state estimate on short lightly damped records, the procedure's
//! orders and starts, validation records with their own channels, and the data
//! preparation flags (`--range`, `--detrend`, `--skip`).

use std::path::{Path, PathBuf};

use crate::common::{fails, mode, noisy_records, num, ok_json, ok_text, root};

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

fn fixture(name: &str) -> PathBuf {
    root().join("tests/fixtures").join(name)
}

/// A plant file with the discrete output-error actuator `B/F` (`q^-1`) at 50 kHz.
fn oe_plant_file(dir: &Path, b: &[f64], f: &[f64]) -> PathBuf {
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let path = dir.join("oe.toml");
    let text = format!(
        "version = 1\nname = \"test model\"\n\n[actuator]\nform = \"bj\"\nts_s = 20e-6\n\
         b = [{}]\nf = [{}]\n\n[sensor]\ngain = 1.0\n\n[limits]\noperating_v = [-50.0, 500.0]\n",
        list(b),
        list(f)
    );
    std::fs::write(&path, text).expect("write plant file");
    path
}

/// The model of tests/crosscheck/initial_state.py (two modes, |p| = 0.998 and 0.996).
fn lightly_damped_model(dir: &Path) -> PathBuf {
    oe_plant_file(
        dir,
        &[0.0, 0.02, -0.01, 0.015, 0.004],
        &[
            1.0,
            -3.6176556164604197,
            5.232732424973817,
            -3.595328799375661,
            0.988051904064,
        ],
    )
}

#[test]
fn estimated_initial_state_of_an_undecayed_response_matches_the_least_squares() {
    // Issue 10 item 8: 400 samples of a model whose free response keeps 45 % of its
    // amplitude at the record's end. Golden values: tests/crosscheck/initial_state.py
    // (numpy lstsq of y - G u on the observability rows C A^t over all 400 samples).
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = lightly_damped_model(dir.path());
    let rec = fixture("lightly_damped_400.csv");
    let c = ok_json(&["compare", s(&model), s(&rec), "--json"]);
    let est = num(&c, "fit_estimated_initial_state_pct");
    let zero = num(&c, "fit_zero_initial_state_pct");
    eprintln!("estimated {est:.10} %, zero {zero:.10} %");
    assert!((est - 99.9911160667).abs() < 1e-6, "estimated {est}");
    assert!((zero - -10.2737241316).abs() < 1e-6, "zero {zero}");
}

#[test]
fn subnormal_output_data_is_compared_without_a_panic() {
    // Issue 11 item 3: outputs of order 1e-310 (subnormal) square to zero. With the
    // model scaled alike the fit is the crosscheck's (fit % is a ratio); against the
    // unscaled model the error is 1e310 times the output's variation: exit 2, no panic.
    let dir = tempfile::tempdir().expect("temporary directory");
    let text = std::fs::read_to_string(fixture("lightly_damped_400.csv")).expect("fixture");
    let mut out = String::from("time_s,u_V,y_um\n");
    for line in text.lines().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|x| x.parse().expect("number"))
            .collect();
        out.push_str(&format!("{:?},{:?},{:?}\n", v[0], v[1], v[2] * 1e-310));
    }
    let rec = dir.path().join("tiny.csv");
    std::fs::write(&rec, out).expect("write");
    let model = lightly_damped_model(dir.path());
    let err = fails(&["compare", s(&model), s(&rec)]);
    assert!(err.contains("1e308") && err.contains("tiny.csv"), "{err}");
}

fn text_of(p: &Path) -> String {
    std::fs::read_to_string(p).expect("read file")
}

#[test]
fn identified_file_carries_the_rig_so_tune_and_simulate_take_it_as_it_is() {
    // Issue 10 item 7, on the shipped records: identify -o, tune --method zn on it,
    // simulate with the tuned controller; no file edited.
    let dir = tempfile::tempdir().expect("temporary directory");
    let m = dir.path().join("m.toml");
    let c = dir.path().join("c.toml");
    let at = |p: &str| root().join(p).to_str().expect("UTF-8").to_string();
    let (ident, valid) = (at("data/records/ident.mcap"), at("data/records/valid.mcap"));
    let r = ok_json(&[
        "identify",
        &ident,
        "--validate",
        &valid,
        "--structure",
        "bj",
        "-o",
        s(&m),
        "--json",
    ]);
    let rig = r["rig"].as_str().expect("the report names the rig");
    assert!(rig.contains("<embedded data/plant/thesis.toml>"), "{rig}");
    let text = text_of(&m);
    for part in [
        "[amplifier]",
        "[dac]",
        "[adc]",
        "rig = \"amplifier, sensor, DAC, ADC, limits from <embedded data/plant/thesis.toml>",
        "absolute_v = [-100.0, 1250.0]",
    ] {
        assert!(text.contains(part), "missing {part} in {text}");
    }
    let t = ok_json(&[
        "tune",
        "--method",
        "zn",
        "--plant",
        s(&m),
        "-o",
        s(&c),
        "--json",
    ]);
    assert!(c.exists(), "{t}");
    let v = ok_json(&[
        "simulate",
        "--plant",
        s(&m),
        "--controller",
        s(&c),
        "--step",
        "1um",
        "--json",
    ]);
    let e = num(&v, "steady_state_error_um");
    assert!(e.abs() < 0.01, "steady-state error {e} um: {v}");
    // compare takes the file back: the same fit as identify's.
    let back = ok_json(&["compare", s(&m), &valid, "--json"]);
    let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
    assert!((num(&back, "fit_estimated_initial_state_pct") - fit).abs() < 1e-6);
    // --rig none: the actuator alone, as before (tune's ZN needs an amplifier).
    let bare = dir.path().join("bare.toml");
    let r = ok_json(&[
        "identify",
        &ident,
        "--nk",
        "1",
        "--structure",
        "arx",
        "--rig",
        "none",
        "-o",
        s(&bare),
        "--json",
    ]);
    assert!(r["rig"].as_str().expect("rig").starts_with("none"), "{r}");
    assert!(!text_of(&bare).contains("[amplifier]"));
    // A rig file that is not a plant file: exit 2 naming --rig, nothing written.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "version = 1\n").expect("write");
    let out = dir.path().join("never.toml");
    let err = fails(&[
        "identify",
        &ident,
        "--nk",
        "1",
        "--structure",
        "arx",
        "--rig",
        s(&bad),
        "-o",
        s(&out),
    ]);
    assert!(err.contains("--rig") && err.contains("bad.toml"), "{err}");
    assert!(!out.exists());
}

#[test]
fn compare_takes_every_model_identify_writes_and_the_thesis_name() {
    // Issue 10 item 7: the continuous tf fit is compared behind a zero-order hold at
    // the record's rate, exactly as identify validated it; `thesis` is the embedded
    // Eq 3.15 actuator.
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = fixture("ident_4k.csv");
    let tf = dir.path().join("tf.toml");
    let r = ok_json(&[
        "identify",
        s(&rec),
        "--structure",
        "tf",
        "-o",
        s(&tf),
        "--json",
    ]);
    let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
    let c = ok_json(&["compare", s(&tf), s(&rec), "--json"]);
    let back = num(&c, "fit_estimated_initial_state_pct");
    eprintln!("tf fit: identify {fit:.6} %, compare {back:.6} %");
    assert!((fit - back).abs() < 1e-6, "{fit} vs {back}");
    assert!(
        c["notes"]
            .to_string()
            .contains("zero-order hold at the record's 50000 Hz"),
        "{c}"
    );
    // The record is of Eq 3.12 with noise (true fit about 82 %); Eq 3.15 as printed
    // is its matched d2c, whose zeros and gain differ from the hold's: lower.
    for (name, lo, hi) in [("thesis-bj", 81.5, 83.0), ("thesis", 65.0, 80.0)] {
        let c = ok_json(&["compare", name, s(&rec), "--json"]);
        let f = num(&c, "fit_estimated_initial_state_pct");
        eprintln!("{name}: {f:.3} %");
        assert!(f > lo && f < hi, "{name}: {f}");
    }
}

#[test]
fn procedure_fits_at_the_scans_orders_from_several_starts() {
    // Issue 10 item 9: 1500 samples of two lightly damped modes (2.4 kHz at |p| =
    // 0.9995, 8.3 kHz at 0.999, the numerator of Eq 3.12), white input, output noise sd
    // 0.02 um (plant::signal's seeded generator, seeds 3/103 and 4/104). The ARX scan
    // chooses order [6 5]; at the thesis's order 4 the IV-started OE and BJ stop near
    // 76 % (what the procedure reported before), the true model fits 95.9 %.
    use sysid::model::{PolyModel, Structure};
    let ts = 20e-6;
    let f = sysid::filt::conv(&mode(2400.0, 0.9995, ts), &mode(8300.0, 0.999, ts));
    let b = [-0.0199, 0.03581, -0.02098, 0.0006357];
    let truth = PolyModel::new(Structure::Oe, &[], &b, &[], &[], &f[1..], 1, ts);
    let dir = tempfile::tempdir().expect("temporary directory");
    let recs = noisy_records(dir.path(), &truth, 1500, 0.02, [3, 4]);
    let r = ok_json(&["identify", s(&recs[0]), "--validate", s(&recs[1]), "--json"]);
    let cands = r["candidates"].as_array().expect("candidates");
    let fit_of = |name: &str| {
        cands
            .iter()
            .find(|c| c["name"] == name)
            .and_then(|c| c["fit_percent"].as_f64())
    };
    let chosen = r["chosen"].as_str().expect("chosen");
    let best = fit_of(chosen).expect("chosen fit");
    eprintln!("chosen {chosen} {best:.2} %; {}", r["candidates"]);
    assert_eq!(r["arx_order_chosen"], serde_json::json!([6, 5]));
    assert!(best > 95.0, "chosen {chosen} at {best} %");
    // Both order sets were fitted, OE and BJ from more than one start.
    assert!(
        fit_of("OE [5 6 1]").is_some() && fit_of("OE [4 4 1]").is_some(),
        "{cands:?}"
    );
    for c in cands
        .iter()
        .filter(|c| c["name"].as_str().is_some_and(|n| !n.starts_with("ARX")))
    {
        let minima = c["local_minima"].as_array().expect("local minima");
        assert!(minima.len() >= 2, "{c}");
        assert_eq!(c["start"], minima[0]["start"], "{c}");
    }
    let text = ok_text(&["identify", s(&recs[0]), "--validate", s(&recs[1])]);
    assert!(
        text.contains("local minima:") || text.contains("every start reached"),
        "{text}"
    );
}

#[test]
fn validation_record_has_channels_of_its_own_across_formats() {
    // Issue 10 item 10: the same 4096 samples as an MCAP (topics /u, /y) and a CSV
    // (columns voltage_v, output_um): each validates a model of the other, with the
    // validation record's channels named by --validate-*-channel; the fit is the same
    // whichever file holds which role.
    let (mcap, csv) = (fixture("json_value.mcap"), fixture("ident_4k.csv"));
    let base = ["--structure", "oe", "--nk", "1", "--json"];
    let fit = |args: &[&str]| {
        let mut a = vec!["identify"];
        a.extend_from_slice(args);
        a.extend_from_slice(&base);
        let r = ok_json(&a);
        r["candidates"][0]["fit_percent"].as_f64().expect("fit")
    };
    let mc = fit(&[
        s(&mcap),
        "--input-channel",
        "/u",
        "--output-channel",
        "/y",
        "--validate",
        s(&csv),
        "--validate-input-channel",
        "voltage_v",
        "--validate-output-channel",
        "output_um",
    ]);
    let cm = fit(&[
        s(&csv),
        "--input-channel",
        "voltage_v",
        "--output-channel",
        "output_um",
        "--validate",
        s(&mcap),
        "--validate-input-channel",
        "/u",
        "--validate-output-channel",
        "/y",
    ]);
    let cc = fit(&[s(&csv), "--validate", s(&csv)]);
    eprintln!("MCAP/CSV {mc:.9} %, CSV/MCAP {cm:.9} %, CSV/CSV {cc:.9} %");
    assert!((mc - cc).abs() < 1e-9 && (cm - cc).abs() < 1e-9);
    // A validation channel that the file does not have is named in the error.
    let err = fails(&[
        "identify",
        s(&mcap),
        "--validate",
        s(&csv),
        "--validate-input-channel",
        "/u",
        "--structure",
        "oe",
        "--nk",
        "1",
    ]);
    assert!(err.contains("ident_4k.csv") && err.contains("/u"), "{err}");
}

#[test]
fn compare_scores_with_range_skip_and_rms_error() {
    // Issue 10 item 11, golden values from tests/crosscheck/initial_state.py.
    let dir = tempfile::tempdir().expect("temporary directory");
    let model = lightly_damped_model(dir.path());
    let rec = fixture("lightly_damped_400.csv");
    let c = ok_json(&["compare", s(&model), s(&rec), "--json"]);
    let rms = num(&c, "rms_error_estimated_initial_state");
    assert!((rms / 2.0361018205e-03 - 1.0).abs() < 1e-8, "RMS {rms}");
    assert_eq!(c["output_unit"], "um");
    let text = ok_text(&["compare", s(&model), s(&rec)]);
    assert!(text.contains("RMS error: 2.0361e-3 um"), "{text}");
    let c = ok_json(&["compare", s(&model), s(&rec), "--skip", "50", "--json"]);
    let f = num(&c, "fit_estimated_initial_state_pct");
    assert!((f - 99.9904797575).abs() < 1e-6, "skip 50: {f}");
    assert_eq!(c["skipped_samples"], 50);
    // --range in samples and in seconds, and the same rows written alone.
    let text = text_of(&rec);
    let lines: Vec<&str> = text.lines().collect();
    let mut cut = String::from("time_s,u_V,y_um\n");
    for (i, l) in lines[101..301].iter().enumerate() {
        let v: Vec<&str> = l.split(',').collect();
        cut.push_str(&format!("{:?},{},{}\n", i as f64 * 20e-6, v[1], v[2]));
    }
    let part = dir.path().join("part.csv");
    std::fs::write(&part, cut).expect("write");
    let alone = num(
        &ok_json(&["compare", s(&model), s(&part), "--json"]),
        "fit_estimated_initial_state_pct",
    );
    for range in ["100:300", "2ms:6ms"] {
        let c = ok_json(&["compare", s(&model), s(&rec), "--range", range, "--json"]);
        assert_eq!(c["samples"], 200, "{range}");
        let f = num(&c, "fit_estimated_initial_state_pct");
        assert!((f - alone).abs() < 1e-9, "{range}: {f} vs {alone}");
    }
    for bad in ["300:100", "0:401", "100", "1.5:2"] {
        let err = fails(&["compare", s(&model), s(&rec), "--range", bad]);
        assert!(err.contains("--range"), "{bad}: {err}");
    }
    let err = fails(&["compare", s(&model), s(&rec), "--skip", "399"]);
    assert!(err.contains("--skip 399"), "{err}");
}

#[test]
fn a_drift_is_said_and_detrending_takes_it_out() {
    // Issue 10 item 11: the shipped model's record with 2 um/s of drift added to the
    // output. compare says the record is poor validation data (a straight line is
    // most of the error); with --detrend linear the fit comes back and nothing is said.
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = fixture("ident_4k.csv");
    let model = dir.path().join("m.toml");
    ok_json(&[
        "identify",
        s(&rec),
        "--structure",
        "oe",
        "--nk",
        "1",
        "-o",
        s(&model),
        "--json",
    ]);
    let text = text_of(&rec);
    let mut out = String::from("time_s,voltage_v,output_um\n");
    for l in text.lines().skip(1) {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().expect("number")).collect();
        out.push_str(&format!("{:?},{:?},{:?}\n", v[0], v[1], v[2] + 50.0 * v[0]));
    }
    let drift = dir.path().join("drift.csv");
    std::fs::write(&drift, out).expect("write");
    let clean = num(
        &ok_json(&["compare", s(&model), s(&rec), "--json"]),
        "fit_estimated_initial_state_pct",
    );
    let c = ok_json(&["compare", s(&model), s(&drift), "--json"]);
    let poor = c["poor_validation_data"].to_string();
    eprintln!(
        "clean {clean:.3} %, drifting {} %: {poor}",
        c["fit_estimated_initial_state_pct"]
    );
    assert!(
        num(&c, "fit_estimated_initial_state_pct") < clean - 20.0,
        "{c}"
    );
    assert!(poor.contains("a straight line explains"), "{poor}");
    let c = ok_json(&[
        "compare",
        s(&model),
        s(&drift),
        "--detrend",
        "linear",
        "--json",
    ]);
    let f = num(&c, "fit_estimated_initial_state_pct");
    eprintln!("detrended {f:.3} %");
    assert!((f - clean).abs() < 1.0, "{f} vs {clean}");
    assert_eq!(c["poor_validation_data"], serde_json::json!([]), "{c}");
    assert!(
        c["notes"].to_string().contains("taken out (--detrend)"),
        "{c}"
    );
    // identify --detrend and --range: the model of the cut, detrended record is that
    // of the same cut of the record without the drift.
    let fit_of = |file: &Path, extra: &[&str]| {
        let mut a = vec![
            "identify",
            s(file),
            "--structure",
            "oe",
            "--nk",
            "1",
            "--range",
            "0:3000",
            "--json",
        ];
        a.extend_from_slice(extra);
        let r = ok_json(&a);
        assert_eq!(r["samples"], 3000);
        r["candidates"][0]["fit_percent"].as_f64().expect("fit")
    };
    let (f, f_clean) = (fit_of(&drift, &["--detrend", "linear"]), fit_of(&rec, &[]));
    eprintln!("identify on the cut: detrended {f:.4} %, clean {f_clean:.4} %");
    assert!((f - f_clean).abs() < 1.0, "{f} vs {f_clean}");
}

#[test]
fn a_step_record_is_poor_validation_data() {
    // Issue 10 item 11: the shipped 5 V step validates the thesis model's DC gain and
    // little else; compare says so (the chirp record draws no such warning).
    let step = root().join("data/records/step5v.mcap");
    let c = ok_json(&["compare", "thesis-bj", s(&step), "--json"]);
    let poor = c["poor_validation_data"].as_array().expect("list");
    assert!(
        poor.iter().any(|w| w
            .as_str()
            .is_some_and(|w| w.contains("persistently exciting of order"))),
        "{c}"
    );
    let c = ok_json(&[
        "compare",
        "thesis-bj",
        s(&fixture("ident_4k.csv")),
        "--json",
    ]);
    assert_eq!(c["poor_validation_data"], serde_json::json!([]), "{c}");
}

#[test]
fn identify_skip_scores_as_compare_skip_does() {
    // Issue 10 item 11: --skip leaves the first samples out of the validation score
    // in identify as in compare (the same model, the same record, the same fit).
    let dir = tempfile::tempdir().expect("temporary directory");
    let rec = fixture("ident_4k.csv");
    let model = dir.path().join("m.toml");
    let r = ok_json(&[
        "identify",
        s(&rec),
        "--structure",
        "oe",
        "--nk",
        "1",
        "--skip",
        "500",
        "-o",
        s(&model),
        "--json",
    ]);
    let fit = r["candidates"][0]["fit_percent"].as_f64().expect("fit");
    let c = ok_json(&["compare", s(&model), s(&rec), "--skip", "500", "--json"]);
    let back = num(&c, "fit_estimated_initial_state_pct");
    let all = num(
        &ok_json(&["compare", s(&model), s(&rec), "--json"]),
        "fit_estimated_initial_state_pct",
    );
    eprintln!("skip 500: identify {fit:.6} %, compare {back:.6} %; no skip {all:.6} %");
    assert!((fit - back).abs() < 1e-6 && (fit - all).abs() > 1e-3);
}
