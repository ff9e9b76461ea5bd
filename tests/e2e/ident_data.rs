//! End-to-end tests of issue 10 items 7-11 and issue 11 item 3 (helper `ident`): the
//! identified plant file carrying the rig, `compare` on every model `identify -o`
//! writes, the initial-state estimate on short lightly damped records, the procedure's
//! orders and starts, validation records with their own channels, and the data
//! preparation flags (`--range`, `--detrend`, `--skip`).

use std::path::{Path, PathBuf};

use crate::common::{fails, num, ok_json, root};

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
        let v: Vec<f64> = line.split(',').map(|x| x.parse().expect("number")).collect();
        out.push_str(&format!("{:?},{:?},{:?}\n", v[0], v[1], v[2] * 1e-310));
    }
    let rec = dir.path().join("tiny.csv");
    std::fs::write(&rec, out).expect("write");
    let model = lightly_damped_model(dir.path());
    let err = fails(&["compare", s(&model), s(&rec)]);
    assert!(err.contains("1e308") && err.contains("tiny.csv"), "{err}");
}
