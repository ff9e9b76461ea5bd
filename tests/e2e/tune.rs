//! End-to-end tests of `piezoctl tune` and `piezoctl analyze` (thesis chapters 4 and 5.3,
//! issue 4). Golden figures: docs/golden.md 2 (reproduced independently with
//! python-control 0.10.2) and python-control's margin tests.

use std::path::Path;

use num_complex::Complex64;
use plant::{Tf, Timebase};

use crate::common::{fails, ok, ok_json, ok_text, rel};

/// `piezoctl ARGS...` that ran but whose sampled loop is unstable: exit 3 after the report
/// (tests/e2e/stability.rs); stdout.
fn ran_unstable(args: &[&str]) -> std::process::Output {
    let out = crate::common::run(args);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn unstable_json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ran_unstable(args).stdout).expect("JSON on stdout")
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// A plant file with the actuator `num/den`, no amplifier and sensor gain `h`.
fn plant_file(dir: &Path, name: &str, num: &str, den: &str, h: f64) -> String {
    let text = format!(
        "version = 1\nname = \"{name}\"\n\n[actuator]\nform = \"tf\"\nnum = {num}\nden = {den}\n\n\
         [sensor]\ngain = {h:?}\n\n[limits]\noperating_v = [-50.0, 500.0]\n"
    );
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    p.to_string_lossy().into_owned()
}

#[test]
fn zn_reproduces_the_thesis_critical_point_and_zn_pi() {
    let v = ok_json(&["tune", "--method", "zn", "--json"]);
    let c = &v["zn"]["critical"];
    // docs/golden.md: Kcr 1.9218 at 2497.8 Hz (Pcr 0.4004 ms), within 0.1 %.
    assert!(rel(f(&c["gain"]), 1.9218) < 1e-3, "{c}");
    assert!(rel(f(&c["f_hz"]), 2497.8) < 1e-3, "{c}");
    assert!(rel(f(&c["period_s"]), 0.4004e-3) < 1e-3, "{c}");
    let pos: Vec<&serde_json::Value> = v["zn"]["crossings"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| f(&x["gain"]) > 0.0)
        .collect();
    // The second pair crosses at 2.682 at 8284 Hz.
    assert!(rel(f(&pos[1]["gain"]), 2.682) < 1e-3, "{pos:?}");
    assert!(rel(f(&pos[1]["f_hz"]), 8284.0) < 1e-3, "{pos:?}");
    // Thesis ZN-PI 0.864 + 2894/s: PM 92.14 deg at 22.47 Hz, GM 4.13 dB at 2476 Hz,
    // bandwidth 21.63 Hz, peak 7.98 dB at 2461 Hz; within 0.1 deg, 0.02 dB, 0.5 %.
    let t = &v["zn_thesis_printed"];
    let m = &t["margins"];
    assert!(
        (f(&m["phase"]["phase_margin_deg"]) - 92.14).abs() < 0.1,
        "{m}"
    );
    assert!(rel(f(&m["phase"]["f_hz"]), 22.47) < 5e-3);
    assert!((f(&m["gain"]["gain_margin_db"]) - 4.13).abs() < 0.02);
    assert!(rel(f(&m["gain"]["f_hz"]), 2476.0) < 5e-3);
    assert!(rel(f(&m["bandwidth_hz"]), 21.63) < 5e-3);
    assert!((f(&m["mt"]["db"]) - 7.98).abs() < 0.02);
    assert!(rel(f(&m["mt"]["f_hz"]), 2461.0) < 5e-3);
    // Step (Table 5.3, docs/golden.md): overshoot 0.002 %, settling 29.33 ms, rise 15.89 ms
    // (10-90) / 16.43 ms (0-90), for the continuous loop.
    let s = &t["step"]["continuous"];
    assert!(f(&s["overshoot_pct"]) < 0.01, "{s}");
    assert!(rel(f(&s["settling_time_s"]), 29.33e-3) < 5e-3, "{s}");
    assert!(rel(f(&s["rise_time_s"]), 15.89e-3) < 5e-3, "{s}");
    assert!(rel(f(&s["rise_time_0_s"]), 16.43e-3) < 5e-3, "{s}");
    // The sampled-data loop at the voltage limits stays inside them.
    let sm = &t["step"]["metrics"];
    assert!(f(&sm["u_max_v"]) <= 500.0 && f(&sm["u_min_v"]) >= -50.0);
    // Table 5.2 on the model's critical point: K 0.8648, Ti 3.323e-4 s.
    assert!(rel(f(&v["controller"]["kp"]), 0.8648) < 1e-3);
    let note = v["zn_note"].as_str().unwrap();
    assert!(note.contains("2894") && note.contains("2497"), "{note}");
}

#[test]
fn zn_text_explains_the_two_printed_forms() {
    let t = ok_text(&["tune", "--method", "zn"]);
    assert!(t.contains("Kcr = 1.9218"), "{t}");
    assert!(t.contains("1/Ti without the factor K"), "{t}");
    assert!(
        t.contains("standard: C(s) = 0.864000 (1 + 1/(2.9855e-4 s)"),
        "{t}"
    );
}

#[test]
fn analyze_lists_every_crossing_of_the_p_and_ise_pi_loops() {
    // docs/golden.md: P, K = 1 on G H: PM 73.44 deg at 2450.7 Hz and a second 0 dB crossing at
    // 2419.6 Hz (120 deg); GM infinite.
    let v = ok_json(&["analyze", "--no-amplifier", "--json"]);
    let g = v["margins"]["gain_crossovers"].as_array().unwrap();
    assert_eq!(g.len(), 2, "{g:?}");
    assert!(rel(f(&g[0]["f_hz"]), 2419.6) < 5e-4);
    assert!((f(&g[0]["phase_margin_deg"]) - 120.0).abs() < 0.5);
    assert!(rel(f(&g[1]["f_hz"]), 2450.7) < 5e-4);
    assert!((f(&g[1]["phase_margin_deg"]) - 73.44).abs() < 0.1);
    assert!(v["margins"]["gain"].is_null());
    // Table 4.2: poles at 2435 Hz (0.015) and 8292 Hz (0.011).
    let poles = v["plant"]["poles"].as_array().unwrap();
    assert!(poles.iter().any(|p| rel(f(&p["f_hz"]), 2436.4) < 1e-3));
    // ISE-PI 3030.85 + 0.10/s: 47.60 deg at 3843.9 Hz; further crossings at 3867.8 Hz
    // and 151 kHz (the continuous loop; the sampled one is unstable: exit 3).
    let v = unstable_json(&[
        "analyze",
        "--no-amplifier",
        "--controller",
        "ise-pi",
        "--json",
    ]);
    let g = v["margins"]["gain_crossovers"].as_array().unwrap();
    assert_eq!(g.len(), 3, "{g:?}");
    assert!(rel(f(&g[0]["f_hz"]), 3843.9) < 5e-4);
    assert!((f(&g[0]["phase_margin_deg"]) - 47.60).abs() < 0.1);
    assert!(rel(f(&g[1]["f_hz"]), 3867.8) < 5e-4);
    assert!(rel(f(&g[2]["f_hz"]), 151e3) < 5e-3);
}

#[test]
fn analyze_says_where_the_pi_d_loop_is_cut() {
    // docs/golden.md: PI-D 48.90 deg cutting the outer loop, 55.5 deg at the plant input
    // (continuous; the sampled loop is unstable: exit 3).
    let v = unstable_json(&[
        "analyze",
        "--no-amplifier",
        "--controller",
        "pi-d",
        "--json",
    ]);
    assert!((f(&v["margins"]["phase"]["phase_margin_deg"]) - 48.90).abs() < 0.1);
    assert!(
        v["cut_description"]
            .as_str()
            .unwrap()
            .contains("error signal")
    );
    let v = unstable_json(&[
        "analyze",
        "--no-amplifier",
        "--controller",
        "pi-d",
        "--cut",
        "plant-input",
        "--json",
    ]);
    assert!((f(&v["margins"]["phase"]["phase_margin_deg"]) - 55.5).abs() < 0.1);
    assert!(
        v["cut_description"]
            .as_str()
            .unwrap()
            .contains("plant input")
    );
}

#[test]
fn analyze_python_control_golden_case() {
    // python-control stability_margins of 1 / (s^3 + 2 s^2 + 3 s + 4): gm 2.0, pm inf,
    // sm 0.4170, phase crossover 1.7321 rad/s, min |1 + L| at 1.6620 rad/s.
    let dir = tempfile::tempdir().unwrap();
    let p = plant_file(dir.path(), "golden", "[1.0]", "[1.0, 2.0, 3.0, 4.0]", 1.0);
    let v = ok_json(&["analyze", &p, "--json"]);
    let m = &v["margins"];
    assert!((f(&m["gain"]["gain_margin"]) - 2.0).abs() < 1e-6, "{m}");
    assert!((f(&m["gain"]["omega_rad_s"]) - 1.7321).abs() < 1e-4);
    assert!(m["phase"].is_null() && m["gain_crossovers"].as_array().unwrap().is_empty());
    assert!((f(&m["stability_margin"]["value"]) - 0.4170).abs() < 1e-4);
    assert!((f(&m["stability_margin"]["omega_rad_s"]) - 1.6620).abs() < 1e-3);
    let t = ok_text(&["analyze", &p]);
    assert!(t.contains("none (phase margin infinite)"), "{t}");
}

#[test]
fn ise_finds_the_wrong_signed_optimum_and_an_admissible_one() {
    let v = ok_json(&["tune", "--method", "ise", "--json"]);
    // docs/golden.md: unconstrained Kp -3.312, Ki +31317, exact ISE 4.79e-4 um^2 s.
    let u = &v["ise_unconstrained"];
    assert!(rel(f(&u["pid"]["kp"]), -3.312) < 2e-3, "{u}");
    assert!(rel(f(&u["pid"]["ki"]), 31317.0) < 2e-3, "{u}");
    assert!(rel(f(&u["ise_um2_s"]), 4.79e-4) < 5e-3, "{u}");
    assert_eq!(u["wrong_sign"], serde_json::json!(["kp"]));
    // Constrained: right-signed, within -50..500 V for the 1 um step, a larger ISE.
    let c = &v["ise_constrained"];
    assert!(c["wrong_sign"].as_array().unwrap().is_empty(), "{c}");
    assert!(f(&c["pid"]["kp"]) >= 0.0 && f(&c["pid"]["ki"]) > 0.0);
    assert!(f(&c["ise_um2_s"]) > f(&u["ise_um2_s"]));
    let r = c["voltage_range_v"].as_array().unwrap();
    assert!(f(&r[0]) >= -50.0 && f(&r[1]) <= 500.0);
    assert_eq!(v["controller"], c["pid"]);
    let t = ok_text(&["tune", "--method", "ise"]);
    assert!(t.contains("gains of the wrong sign: kp"), "{t}");
    assert!(t.contains("right half plane"), "{t}");
}

#[test]
fn ise_on_the_actuator_alone_is_unbounded() {
    // The design at the search bound is unstable sampled: exit 3 after the report.
    let out = ran_unstable(&[
        "tune",
        "--method",
        "ise",
        "--no-amplifier",
        "--unconstrained",
    ]);
    let t = String::from_utf8_lossy(&out.stdout);
    assert!(t.contains("unbounded"), "{t}");
}

#[test]
fn ms_design_respects_the_bounds_from_the_model_and_from_data() {
    let v = ok_json(&["tune", "--method", "ms", "--json"]);
    let r = &v["ms"];
    assert_eq!(r["status"]["status"], "converged", "{r}");
    // Measured on the dense margins grid of the model.
    assert!(f(&v["report"]["margins"]["ms"]["value"]) <= 1.4 * (1.0 + 1e-6));
    assert!(f(&v["report"]["margins"]["mt"]["value"]) <= 1.4 * (1.0 + 1e-6));
    assert!(f(&v["controller"]["ki"]) > 0.0);
    let bw_ms = f(&v["report"]["margins"]["bandwidth_hz"]);
    let zn = ok_json(&["tune", "--method", "zn", "--json"]);
    assert!(bw_ms > f(&zn["zn_thesis_printed"]["margins"]["bandwidth_hz"]));
    // From a frequency response of H P (what `identify` estimates): 4000 points.
    let dir = tempfile::tempdir().unwrap();
    let g = Tf::new(
        vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
        vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
        Timebase::Continuous,
    )
    .unwrap()
    .to_zpk()
    .unwrap();
    let a = Tf::new(
        vec![1.374e9],
        vec![1.0, 51900.0, 1.374e9],
        Timebase::Continuous,
    )
    .unwrap()
    .to_zpk()
    .unwrap();
    let hp = a.series(&g).unwrap().scaled(-1.0);
    let mut csv = String::from("f_hz,re,im\n");
    for fr in plant::freq::logspace(5.0, 20e3, 4000) {
        let h = hp.eval(Complex64::new(0.0, 2.0 * std::f64::consts::PI * fr));
        csv.push_str(&format!("{fr},{},{}\n", h.re, h.im));
    }
    let path = dir.path().join("frf.csv");
    std::fs::write(&path, csv).unwrap();
    let v = ok_json(&[
        "tune",
        "--method",
        "ms",
        "--frf",
        path.to_str().unwrap(),
        // The response above is A G H: taken with the amplifier.
        "--frf-with-amplifier",
        "--json",
    ]);
    let r = &v["ms"];
    assert!(f(&r["ms_achieved"]) <= 1.4 * (1.0 + 1e-6), "{r}");
    assert!(f(&r["mt_achieved"]) <= 1.4 * (1.0 + 1e-6), "{r}");
    // On the model the data-designed controller stays within 1 % of the bound.
    assert!(
        f(&v["report"]["margins"]["ms"]["value"]) <= 1.4 * 1.01,
        "{v}"
    );
}

#[test]
fn written_controller_is_read_back_by_analyze() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("zn.toml");
    let plot = dir.path().join("zn.svg");
    let t = ok_text(&[
        "tune",
        "--method",
        "zn",
        "--thesis-variant",
        "-o",
        out.to_str().unwrap(),
        "--plot",
        plot.to_str().unwrap(),
    ]);
    assert!(t.contains("controller written to"), "{t}");
    let toml = std::fs::read_to_string(&out).unwrap();
    assert!(
        toml.contains("[discrete]") && toml.contains("kp = 0.864"),
        "{toml}"
    );
    assert!(std::fs::metadata(&plot).unwrap().len() > 1000);
    let v = ok_json(&["analyze", "--controller", out.to_str().unwrap(), "--json"]);
    assert!((f(&v["margins"]["phase"]["phase_margin_deg"]) - 92.14).abs() < 0.1);
    // Manual gains give the same loop.
    let v = ok_json(&[
        "tune", "--method", "manual", "--kp", "0.864", "--ki", "2894", "--json",
    ]);
    assert!((f(&v["report"]["margins"]["gain"]["gain_margin_db"]) - 4.13).abs() < 0.02);
}

#[test]
fn a_controller_file_for_another_rate_is_refused() {
    // `tune` records [discrete] at --rate 50kHz; the loop at another rate would not
    // run the recorded coefficients: simulate and analyze refuse it, naming the file,
    // both rates and the flag.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("zn.toml");
    let file = out.to_str().unwrap();
    ok(&["tune", "--method", "zn", "--thesis-variant", "-o", file]);
    let e = fails(&["simulate", "--controller", file, "--rate", "100kHz"]);
    assert!(
        e.contains(file)
            && e.contains("50 kHz")
            && e.contains("100 kHz")
            && e.contains("--rate 50kHz"),
        "{e}"
    );
    let e = fails(&["analyze", "--controller", file, "--rate", "100kHz"]);
    assert!(
        e.contains(file) && e.contains("--rate 50kHz") && e.contains("100 kHz"),
        "{e}"
    );
    // The old spelling `--ts` (a period) is a hidden alias of `--rate`.
    let e = fails(&["analyze", "--controller", file, "--ts", "10us"]);
    assert!(e.contains("--rate 50kHz") && e.contains("100 kHz"), "{e}");
    // At the recorded rate the file is used.
    ok(&[
        "simulate",
        "--controller",
        file,
        "--rate",
        "50kHz",
        "--duration",
        "10ms",
    ]);
}

#[test]
fn bad_input_gets_a_message_and_exit_code_2() {
    // ZN on the actuator alone (thesis 4.3.2: the negative-gain case): GM infinite.
    let e = fails(&["tune", "--method", "zn", "--no-amplifier"]);
    assert!(
        e.contains("gain margin is infinite") && e.contains("actuator alone"),
        "{e}"
    );
    let dir = tempfile::tempdir().unwrap();
    let improper = plant_file(
        dir.path(),
        "improper",
        "[1.0, 0.0, 0.0]",
        "[1.0, 1.0]",
        -1.0,
    );
    let e = fails(&["analyze", &improper]);
    assert!(e.contains("improper"), "{e}");
    let unstable = plant_file(dir.path(), "unstable", "[1.0]", "[1.0, -1.0, 4.0]", 1.0);
    let e = fails(&["tune", "--method", "zn", "--plant", &unstable]);
    assert!(e.contains("unstable"), "{e}");
    let e = fails(&["tune", "--method", "ise", "--plant", &unstable]);
    assert!(e.contains("unstable"), "{e}");
    let empty = plant_file(dir.path(), "empty", "[]", "[1.0, 1.0]", 1.0);
    let e = fails(&["analyze", &empty]);
    assert!(e.contains("empty"), "{e}");
    let e = fails(&["tune", "--method", "ms", "--ms", "1.0"]);
    assert!(e.contains("infeasible"), "{e}");
    let e = fails(&["tune", "--method", "manual"]);
    assert!(e.contains("--kp"), "{e}");
    let e = fails(&["tune", "--method", "zn", "--step", "1"]);
    assert!(e.contains("unit") || e.contains("um"), "{e}");
}

#[test]
fn a_grid_that_misses_a_crossing_is_reported() {
    // The P loop on G H has |L| > 1 between 2419.6 and 2450.7 Hz: a grid ending at
    // 2430 Hz cannot see the second crossing.
    let t = ok_text(&["analyze", "--no-amplifier", "--f-max", "2430Hz"]);
    assert!(t.contains("may lie beyond the grid"), "{t}");
    // A measured response too coarse for the 2.4 kHz mode.
    let dir = tempfile::tempdir().unwrap();
    let g = Tf::new(
        vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
        vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
        Timebase::Continuous,
    )
    .unwrap()
    .to_zpk()
    .unwrap()
    .scaled(-1.0);
    let mut csv = String::from("f_hz,re,im\n");
    for fr in plant::freq::logspace(100.0, 10e3, 20) {
        let h = g.eval(Complex64::new(0.0, 2.0 * std::f64::consts::PI * fr));
        csv.push_str(&format!("{fr},{},{}\n", h.re, h.im));
    }
    let path = dir.path().join("coarse.csv");
    std::fs::write(&path, csv).unwrap();
    let t = ok_text(&["analyze", "--no-amplifier", "--frf", path.to_str().unwrap()]);
    assert!(t.contains("too coarse"), "{t}");
    let bad = dir.path().join("bad.csv");
    std::fs::write(&bad, "freq,re\n1,2\n").unwrap();
    let e = fails(&["analyze", "--frf", bad.to_str().unwrap()]);
    assert!(e.contains("f_hz, re, im"), "{e}");
}

#[test]
fn zn_on_the_actuator_alone_asks_for_the_amplifier_not_the_sensor_sign() {
    let dir = tempfile::tempdir().unwrap();
    // The thesis actuator alone with the sensor reversal (H P(0) > 0): GM inf for K > 0.
    // (The shipped file has H = -1 now; the copy keeps the file name the message names.)
    let bj =
        std::fs::read_to_string(crate::common::root().join("data/plant/actuator_bj.toml")).unwrap();
    let reversed = bj.replace("\ngain = 1.0\n", "\ngain = -1.0\n");
    assert!(reversed.contains("\ngain = -1.0\n"));
    let p = dir.path().join("actuator_h_minus_1.toml");
    std::fs::write(&p, reversed).unwrap();
    let e = fails(&["tune", "--method", "zn", "--plant", p.to_str().unwrap()]);
    assert!(
        e.contains("actuator_h_minus_1.toml (the actuator alone)")
            && e.contains("the gain margin is infinite for K > 0")
            && e.contains("(G H; thesis: P control K = 1 on G H, GM inf)")
            && e.contains("the amplifier's poles (A G H, Eq 5.3)")
            && e.contains("[amplifier] table")
            && e.contains("--method ms"),
        "{e}"
    );
    assert!(
        !e.contains("sign"),
        "the sensor's sign is not the cause: {e}"
    );
    // The suggested alternative works there.
    let v = ok_json(&[
        "tune",
        "--method",
        "ms",
        "--plant",
        p.to_str().unwrap(),
        "--json",
    ]);
    assert_eq!(v["report"]["margins"]["closed_loop"]["stable"], true, "{v}");
    assert_eq!(v["warnings"], serde_json::json!([]));
    // So does adding the thesis's amplifier (Eq 5.2) to the file.
    let with_amp = format!(
        "{}\n[amplifier]\nnum = [1.374e9]\nden = [1.0, 51900.0, 1.374e9]\n",
        std::fs::read_to_string(&p).unwrap()
    );
    let pa = dir.path().join("with_amplifier.toml");
    std::fs::write(&pa, with_amp).unwrap();
    let v = ok_json(&[
        "tune",
        "--method",
        "zn",
        "--plant",
        pa.to_str().unwrap(),
        "--json",
    ]);
    assert!(f(&v["zn"]["critical"]["gain"]) > 0.0, "{v}");
    assert_eq!(v["report"]["margins"]["closed_loop"]["stable"], true, "{v}");
    // A file that has the amplifier, left out with --no-amplifier.
    let e = fails(&["tune", "--method", "zn", "--no-amplifier"]);
    assert!(
        e.contains("drop --no-amplifier") && !e.contains("sign"),
        "{e}"
    );
    // A negative DC loop gain and no oscillation: there the sensor's sign is the cause.
    let neg = plant_file(dir.path(), "negative_dc", "[-1.0]", "[1.0e-3, 1.0]", 1.0);
    let e = fails(&["tune", "--method", "zn", "--plant", &neg]);
    assert!(
        e.contains("H P(0) = -1.0000 is negative")
            && e.contains("check the sign of the sensor gain (H = 1)"),
        "{e}"
    );
}

#[test]
fn ms_from_a_response_of_p_names_the_wrong_signed_gains_and_warns() {
    // The thesis actuator's response G (negative DC gain) given for H P, while the
    // plant's loop is H P = -G (H = -1): the design follows the data's sign.
    let dir = tempfile::tempdir().unwrap();
    let g = Tf::new(
        vec![-307.4, -5.294e7, -1.867e11, -3.105e16],
        vec![1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
        Timebase::Continuous,
    )
    .unwrap()
    .to_zpk()
    .unwrap();
    let mut csv = String::from("f_hz,re,im\n");
    for fr in plant::freq::logspace(5.0, 20e3, 4000) {
        let h = g.eval(Complex64::new(0.0, 2.0 * std::f64::consts::PI * fr));
        csv.push_str(&format!("{fr},{},{}\n", h.re, h.im));
    }
    let path = dir.path().join("p_not_hp.csv");
    std::fs::write(&path, csv).unwrap();
    let args = [
        "tune",
        "--method",
        "ms",
        "--frf",
        path.to_str().unwrap(),
        "--no-amplifier",
    ];
    let out = ran_unstable(&args);
    let (text, err) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    // kp < 0 and ki < 0 against H P(0) > 0; the design's own list (against the data's
    // sign) is empty, and the text used to say nothing.
    assert!(
        text.contains("wrong-signed gains (against the sign of the model's H P(0)): kp, ki\n"),
        "{text}"
    );
    assert!(
        err.contains("p_not_hp.csv: the measured response and the model's H P have opposite signs")
            && err.contains("without the sensor gain H = -1")
            && err.contains("warning: Ms/Mt-constrained PI (Ms 1.4, Mt 1.4): UNSTABLE closed loop")
            && err.contains("do not use this controller")
            && err.contains("wrong-signed gains against H P(0): kp, ki"),
        "{err}"
    );
    let mut json = args.to_vec();
    json.push("--json");
    let v = unstable_json(&json);
    assert_eq!(v["report"]["margins"]["closed_loop"]["stable"], false);
    assert_eq!(v["wrong_sign"], serde_json::json!(["kp", "ki"]));
    assert_eq!(v["ms"]["wrong_sign"], serde_json::json!([]));
    let w = v["warnings"].as_array().unwrap();
    assert_eq!(w.len(), 2, "{v}");
    assert!(w[1].as_str().unwrap().contains("UNSTABLE"), "{v}");
    // The same data as H P (negated): a stable design and no warning.
    let hp = dir.path().join("hp.csv");
    let negated: String = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return format!("{l}\n");
            }
            let c: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            format!("{},{},{}\n", c[0], -c[1], -c[2])
        })
        .collect();
    std::fs::write(&hp, negated).unwrap();
    let v = ok_json(&[
        "tune",
        "--method",
        "ms",
        "--frf",
        hp.to_str().unwrap(),
        "--no-amplifier",
        "--json",
    ]);
    assert_eq!(v["report"]["margins"]["closed_loop"]["stable"], true, "{v}");
    assert_eq!(v["warnings"], serde_json::json!([]));
}

#[test]
fn an_unstable_designed_loop_is_a_warning_on_stderr() {
    // Table 5.2's PID on the thesis loop is unstable (GM -0.52 dB at 8.3 kHz).
    // The sampled loop that runs is stable (largest |z| 0.99873, checked independently with
    // tests/crosscheck/sampled_margins.py's polynomials): a warning, exit 0.
    let out = crate::common::run(&["tune", "--method", "zn", "--structure", "pid"]);
    assert_eq!(out.status.code(), Some(0));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(
            "warning: ZN-PID (thesis Table 5.2): UNSTABLE closed loop on <embedded data/plant/thesis.toml> (2 closed-loop pole(s) in the right half plane)"
        ),
        "{err}"
    );
    let v = ok_json(&["tune", "--method", "zn", "--structure", "pid", "--json"]);
    assert_eq!(v["warnings"].as_array().unwrap().len(), 1, "{v}");
    assert_eq!(v["wrong_sign"], serde_json::json!([]));
    // The ZN-PI is stable: no warning.
    let out = crate::common::run(&["tune", "--method", "zn"]);
    assert!(out.status.success());
    assert!(!String::from_utf8_lossy(&out.stderr).contains("warning"));
    // With the sensor's sign wrong (H P(0) < 0), the warning says so (the shipped file
    // has H = -1, thesis 2.6.1: a copy with H = +1).
    let dir = tempfile::tempdir().unwrap();
    let shipped =
        std::fs::read_to_string(crate::common::root().join("data/plant/actuator_bj.toml")).unwrap();
    let wrong = shipped.replace("\ngain = -1.0\n", "\ngain = 1.0\n");
    assert_ne!(wrong, shipped);
    let bj = dir.path().join("actuator_h_plus_1.toml");
    std::fs::write(&bj, wrong).unwrap();
    let out = ran_unstable(&["tune", "--method", "zn", "--plant", bj.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("UNSTABLE closed loop")
            && err.contains("H P(0) = -0.0485 is negative")
            && err.contains("check the sign of the sensor gain (H = 1)"),
        "{err}"
    );
}
