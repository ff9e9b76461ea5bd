//! End-to-end tests of the noise objective for the damping designs (issue 16, item 2):
//! `tune --objective noise --method notch-pi|irc-pi|ppf-pi` with `--min-bandwidth` or
//! `--max-noise`, the trade-off curve in `--json` (units in the keys), the written
//! controller budgeted by `budget` to the same figure, on the thesis rig and on
//! data/plant/thesis_bj.toml; the refusals. The designs themselves:
//! crates/control/tests/noise_design.rs.

use crate::common::{fails, num, ok_json};

fn f(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

#[test]
fn the_noise_aware_notch_pi_is_budgeted_to_its_figure() {
    let dir = tempfile::tempdir().unwrap();
    let c = dir.path().join("notch_noise.toml");
    let cs = c.to_str().unwrap();
    let j = ok_json(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "notch-pi",
        "--min-bandwidth",
        "300Hz",
        "-o",
        cs,
        "--json",
    ]);
    assert_eq!(j["status"], "met", "{j}");
    assert_eq!(j["objective"]["min_bandwidth_hz"], 300.0);
    let d = &j["design"];
    let b = &j["bandwidth_design"];
    assert!(f(d, "bandwidth_hz") >= 0.995 * 300.0, "{d}");
    // Less bandwidth, less noise than the bandwidth design (1366 Hz, 1.208 nm).
    assert!(f(d, "rms_nm") < 0.6 * f(b, "rms_nm"), "{j}");
    assert!((f(d, "resolution_6sigma_nm") / f(d, "rms_nm") - 6.0).abs() < 1e-9);
    let curve = j["tradeoff"].as_array().unwrap();
    assert_eq!(curve.len(), 8);
    // Down the curve the bandwidth and the noise fall together.
    for w in curve.windows(2) {
        assert!(f(&w[1], "bandwidth_hz") < f(&w[0], "bandwidth_hz"), "{j}");
        assert!(f(&w[1], "rms_nm") < f(&w[0], "rms_nm"), "{j}");
    }
    // At the top, equal bandwidth: no worse than the bandwidth design.
    assert!(f(&curve[0], "rms_nm") <= f(b, "rms_nm"));
    assert!(f(&curve[0], "bandwidth_hz") >= 0.995 * f(b, "bandwidth_hz"));
    // The written file, budgeted without its converters' shares (the design had none).
    let bj = ok_json(&["budget", "--controller", cs, "--json"]);
    let rms = bj["sources"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| !s["name"].as_str().unwrap().contains("steps"))
        .map(|s| num(s, "rms_nm").powi(2))
        .sum::<f64>()
        .sqrt();
    assert!((rms / f(d, "rms_nm") - 1.0).abs() < 1e-6, "{rms} {d}");
}

#[test]
fn on_another_plant_file_the_noise_bound_is_met_with_the_bandwidth_maximised() {
    let plant = crate::common::root().join("data/plant/thesis_bj.toml");
    let p = plant.to_str().unwrap();
    let j = ok_json(&[
        "tune",
        "--plant",
        p,
        "--objective",
        "noise",
        "--method",
        "irc-pi",
        "--max-noise",
        "0.6nm",
        "--json",
    ]);
    assert_eq!(j["status"], "met", "{j}");
    let d = &j["design"];
    assert!(f(d, "rms_nm") <= 0.6, "{d}");
    // At least the bandwidth of every curve point under the bound.
    for c in j["tradeoff"].as_array().unwrap() {
        if f(c, "rms_nm") <= 0.6 {
            assert!(f(d, "bandwidth_hz") >= f(c, "bandwidth_hz") * 0.999, "{j}");
        }
    }
    // Equal bandwidth on this plant: no worse than the bandwidth design.
    let bw = f(&j["bandwidth_design"], "bandwidth_hz");
    let e = ok_json(&[
        "tune",
        "--plant",
        p,
        "--objective",
        "noise",
        "--method",
        "ppf-pi",
        "--min-bandwidth",
        &format!("{}Hz", 0.5 * bw),
        "--json",
    ]);
    let top = &e["tradeoff"][0];
    assert!(
        f(top, "rms_nm") <= f(&e["bandwidth_design"], "rms_nm"),
        "{e}"
    );
    assert!(f(top, "bandwidth_hz") >= 0.995 * f(&e["bandwidth_design"], "bandwidth_hz"));
}

#[test]
fn the_pi_trade_off_carries_the_damping_curves() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("tradeoff.png");
    let j = ok_json(&[
        "tune",
        "--objective",
        "noise",
        "--min-bandwidth",
        "30Hz",
        "--with-damping",
        "--plot",
        png.to_str().unwrap(),
        "--json",
    ]);
    let d = j["damping_tradeoff"].as_array().unwrap();
    let names: Vec<&str> = d.iter().map(|s| s["method"].as_str().unwrap()).collect();
    assert_eq!(names, ["notch-PI", "IRC-PI", "PPF-PI"]);
    for s in d {
        assert_eq!(s["tradeoff"].as_array().unwrap().len(), 8);
    }
    assert!(png.exists());
}

#[test]
fn the_damping_noise_objective_refuses_what_it_does_not_do() {
    let e = fails(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "notch-pi",
        "--min-bandwidth",
        "30Hz",
        "--with-damping",
    ]);
    assert!(e.contains("--with-damping"), "{e}");
    let e = fails(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "zn",
        "--min-bandwidth",
        "30Hz",
    ]);
    assert!(e.contains("--method ms"), "{e}");
}

#[test]
fn an_unreachable_bandwidth_is_a_failed_design() {
    let out = crate::common::run(&[
        "tune",
        "--objective",
        "noise",
        "--method",
        "notch-pi",
        "--min-bandwidth",
        "5kHz",
    ]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not met"));
}
