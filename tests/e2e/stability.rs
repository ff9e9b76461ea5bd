//! Issue 10 items 1, 2 and 6 and issue 11 item 3 (loops): the sampled loop's margins, the
//! verdict on an unstable loop (exit 3), the shipped plant's sensor sign, unstable
//! open-loop plants, root-locus crossings that exist, the grid that reaches |L| < 1, and
//! no panic on extreme controller values.

use std::process::Output;

use crate::common::{fails, ok_json, ok_text, rel, root, run};

fn path(rel_path: &str) -> String {
    root()
        .join(rel_path)
        .to_str()
        .expect("utf-8 path")
        .to_string()
}

fn stdout_json(out: &Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// `piezoctl ARGS...` that must exit 3 (ran, result failed) with its report on stdout
/// and the verdict on stderr.
fn unstable(args: &[&str]) -> (Output, String) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{args:?} should exit 3; stderr: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("UNSTABLE"), "{args:?}: {err}");
    assert!(!out.stdout.is_empty(), "{args:?}: the report comes first");
    (out, err)
}

#[test]
fn analyze_reports_the_sampled_zn_pi_loop_as_the_crosscheck_finds_it() {
    // Golden values: tests/crosscheck/sampled_margins.py (numpy/scipy, direct evaluation
    // of L(e^{jwTs}) and bisection on the characteristic polynomial's roots).
    let v = ok_json(&["analyze", "--controller", "zn-pi", "--json"]);
    let s = &v["sampled"];
    assert!(
        rel(s["gain_margin_db"].as_f64().unwrap(), 3.080565427627873) < 1e-6,
        "{s}"
    );
    assert!(rel(s["phase_margin_deg"].as_f64().unwrap(), 91.97627043844102) < 1e-6);
    assert!(rel(s["delay_margin_s"].as_f64().unwrap(), 0.011369651337800955) < 1e-6);
    assert!(
        rel(
            s["delay_margin_samples"].as_f64().unwrap(),
            568.4825668900477
        ) < 1e-6
    );
    assert!(rel(s["ms"]["value"].as_f64().unwrap(), 3.9191814029451697) < 1e-6);
    assert!(rel(s["mt"]["value"].as_f64().unwrap(), 3.065411848089389) < 1e-6);
    assert!(rel(s["critical"]["gain"].as_f64().unwrap(), 1.5281225210511833) < 1e-6);
    assert!(rel(s["critical"]["f_hz"].as_f64().unwrap(), 2480.606901350452) < 1e-6);
    assert_eq!(s["phase_crossovers"].as_array().unwrap().len(), 3);
    assert_eq!(s["closed_loop"]["stable"], true);
    assert!(
        rel(
            s["closed_loop"]["max_abs"].as_f64().unwrap(),
            0.9986920444615328
        ) < 1e-6
    );
    // Beside the continuous figures, in the text too.
    let t = ok_text(&["analyze", "--controller", "zn-pi"]);
    assert!(t.contains("gain crossovers (|L| = 1):"), "{t}");
    assert!(t.contains("sampled loop as it runs"), "{t}");
    assert!(t.contains("3.081 dB at 2465.05 Hz"), "{t}");
    assert!(t.contains("Kcr = 1.528123 at 2480.61 Hz"), "{t}");
    assert!(t.contains("verdict: the sampled loop is stable"), "{t}");
}

#[test]
fn ise_pi_and_pi_d_are_unstable_sampled_and_every_command_says_so() {
    // sampled_margins.py: largest closed-loop |z| 3.7816624294489314 (ISE-PI) and
    // 4.111648188438576 (PI-D) on the thesis rig at 50 kHz.
    for (c, max_abs) in [("ise-pi", 3.7816624294489314), ("pi-d", 4.111648188438576)] {
        let (out, _) = unstable(&["analyze", "--controller", c, "--json"]);
        let v = stdout_json(&out);
        let cl = &v["sampled"]["closed_loop"];
        assert_eq!(cl["stable"], false, "{c}");
        assert!(
            rel(cl["max_abs"].as_f64().unwrap(), max_abs) < 1e-6,
            "{c}: {cl}"
        );
        assert!(v["sampled"]["delay_margin_s"].is_null(), "{c}");
        let (out, _) = unstable(&["analyze", "--controller", c]);
        let t = String::from_utf8_lossy(&out.stdout);
        assert!(t.contains("verdict: UNSTABLE LOOP"), "{t}");
        unstable(&["simulate", "--controller", c]);
        unstable(&["tune", "--method", "manual", "--controller", c]);
        // On the actuator alone (thesis chapter 4) the continuous loop is stable, the
        // sampled one is not.
        let (out, _) = unstable(&["analyze", "--no-amplifier", "--controller", c, "--json"]);
        let v = stdout_json(&out);
        assert_eq!(v["margins"]["closed_loop"]["stable"], true, "{c}");
        assert_eq!(v["sampled"]["closed_loop"]["stable"], false, "{c}");
    }
}

#[test]
fn an_unstable_run_still_writes_what_was_asked_and_exits_3() {
    let dir = tempfile::tempdir().unwrap();
    let trace = dir.path().join("ise.csv");
    let ctl = dir.path().join("ise.toml");
    unstable(&[
        "simulate",
        "--controller",
        "ise-pi",
        "-o",
        trace.to_str().unwrap(),
    ]);
    let text = std::fs::read_to_string(&trace).expect("the trace is written");
    assert!(text.lines().count() > 100);
    let (out, err) = unstable(&[
        "tune",
        "--method",
        "manual",
        "--kp",
        "3030.85",
        "--ki",
        "0.1",
        "-o",
        ctl.to_str().unwrap(),
    ]);
    assert!(ctl.exists(), "the controller asked for is written");
    assert!(String::from_utf8_lossy(&out.stdout).contains("sampled loop as it runs"));
    assert!(
        err.contains("closed-loop pole(s) on or outside the unit circle"),
        "{err}"
    );
    // The ZN-PI run is an ordinary success.
    let v = ok_json(&["simulate", "--controller", "zn-pi", "--json"]);
    assert!(v["overshoot_pct"].as_f64().unwrap() < 10.0, "{v}");
}

#[test]
fn the_shipped_bj_plant_has_the_sensor_reversal() {
    // thesis 2.6.1: H = -1 (OVD-20); identify -o writes -1 for these records. With H = +1
    // the default controller gave positive feedback (2441 % undershoot, exit 0).
    let bj = path("data/plant/actuator_bj.toml");
    let v = ok_json(&["analyze", &bj, "--controller", "zn-pi", "--json"]);
    assert_eq!(v["plant"]["sensor_gain"], -1.0);
    assert!(
        v["plant"]["dc_gain_um_per_v"].as_f64().unwrap() > 0.0,
        "{v}"
    );
    assert_eq!(v["sampled"]["closed_loop"]["stable"], true);
    let s = ok_json(&["simulate", "--plant", &bj, "--json"]);
    assert!(s["overshoot_pct"].as_f64().unwrap() < 1.0, "{s}");
    assert!(
        s["steady_state_error_um"].as_f64().unwrap().abs() < 1e-3,
        "{s}"
    );
}

#[test]
fn an_unstable_open_loop_plant_is_accepted_with_a_warning_only_where_feedback_applies() {
    let dir = tempfile::tempdir().unwrap();
    let plant = dir.path().join("unstable.toml");
    std::fs::write(
        &plant,
        "version = 1\nname = \"pole at +100 rad/s\"\n\n[actuator]\nsource = \"test\"\n\
         form = \"tf\"\nnum = [-2000.0]\nden = [1.0, -100.0]\n\n[sensor]\nsource = \"test\"\n\
         gain = -1.0\n\n[limits]\nsource = \"test\"\noperating_v = [-50.0, 500.0]\n\
         absolute_v = [-100.0, 1250.0]\n",
    )
    .unwrap();
    let ctl = dir.path().join("p.toml");
    std::fs::write(
        &ctl,
        "version = 1\nname = \"P\"\nsource = \"test\"\n[pid]\nkp = 1.0\nki = 0.0\nkd = 0.0\n\
         tf_s = 0.0\nderivative_on = \"error\"\nanti_windup = { kind = \"none\" }\n",
    )
    .unwrap();
    let (p, c) = (plant.to_str().unwrap(), ctl.to_str().unwrap());
    // Feedback stabilises it: accepted, with a warning, exit 0.
    for args in [
        vec!["analyze", p, "--controller", c],
        vec!["simulate", "--plant", p, "--controller", c],
    ] {
        let out = run(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {err}");
        assert!(err.contains("unstable in open loop"), "{args:?}: {err}");
    }
    // Without feedback, or a method that needs a stable plant: refused as input.
    assert!(fails(&["simulate", "--plant", p, "--open-loop"]).contains("unstable"));
    assert!(fails(&["tune", "--method", "zn", "--plant", p]).contains("unstable"));
    assert!(fails(&["tune", "--method", "ise", "--plant", p]).contains("unstable"));
}

#[test]
fn root_locus_crossings_exist_at_their_gain() {
    // tune --method ise listed K = -1.8e28 at 1.6e10 Hz (kp = 1.7e-13, a controller zero
    // at 9e16 rad/s): rounding in Im L near a -360 deg asymptote.
    let v = ok_json(&["tune", "--method", "ise", "--json"]);
    let rl = v["report"]["root_locus"].as_array().unwrap();
    assert!(!rl.is_empty());
    for c in rl {
        let (k, f) = (c["gain"].as_f64().unwrap(), c["f_hz"].as_f64().unwrap());
        assert!(k.abs() < 1e6 && f < 1e6, "{c}");
        assert!(c["residual"].as_f64().unwrap() <= 1e-6, "{c}");
    }
    // The genuine ones stay (ZN's critical point, thesis Table 5.2's input).
    let z = ok_json(&["tune", "--method", "zn", "--json"]);
    let kcr = z["zn"]["critical"]["gain"].as_f64().unwrap();
    assert!((kcr - 1.92182).abs() < 1e-4, "{kcr}");
}

#[test]
fn the_grid_is_extended_until_the_loop_gain_is_below_one() {
    // 1e9 / (s + 1) under K = 1: |L| = 1 at 1e9 rad/s, six decades above the default grid's
    // end (1000 x the pole). It used to be a warning; now the crossover is found.
    let dir = tempfile::tempdir().unwrap();
    let plant = dir.path().join("fast.toml");
    std::fs::write(
        &plant,
        "version = 1\nname = \"fast\"\n\n[actuator]\nsource = \"test\"\nform = \"tf\"\n\
         num = [-1e9]\nden = [1.0, 1.0]\n\n[sensor]\nsource = \"test\"\ngain = -1.0\n\n\
         [limits]\nsource = \"test\"\noperating_v = [-50.0, 500.0]\n\
         absolute_v = [-100.0, 1250.0]\n",
    )
    .unwrap();
    let out = run(&["analyze", plant.to_str().unwrap(), "--json"]);
    assert!(matches!(out.status.code(), Some(0 | 3)), "{out:?}");
    let v = stdout_json(&out);
    let m = &v["margins"];
    assert!(m["warnings"].as_array().unwrap().is_empty(), "{m}");
    let gc = m["gain_crossovers"].as_array().unwrap();
    assert_eq!(gc.len(), 1, "{m}");
    // |1e9 / (j w + 1)| = 1 at w = sqrt(1e18 - 1).
    let w = gc[0]["omega_rad_s"].as_f64().unwrap();
    assert!(rel(w, (1e18f64 - 1.0).sqrt()) < 1e-9, "{w}");
}

#[test]
fn extreme_controller_values_and_sensor_gains_do_not_panic() {
    // issue 11 item 3: kp, ki or tf_s of 1e308 / 1e-308 panicked in freqgrid.rs:84; a
    // sensor gain of 5e-324 panicked in tune.
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(root().join("data/controllers/zn_pi.toml")).unwrap();
    for (key, value) in [
        ("kp", "1e308"),
        ("kp", "1e-308"),
        ("ki", "1e308"),
        ("ki", "1e-308"),
        ("tf_s", "1e308"),
        ("tf_s", "1e-308"),
    ] {
        let mut text: String = base
            .lines()
            .map(|l| {
                if l.starts_with(&format!("{key} =")) {
                    format!("{key} = {value}")
                } else if key == "tf_s" && l.starts_with("kd =") {
                    "kd = 1e-5".to_string()
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        text.push('\n');
        let c = dir.path().join(format!("{key}_{value}.toml"));
        std::fs::write(&c, text).unwrap();
        for cmd in ["analyze", "simulate"] {
            let out = run(&[cmd, "--controller", c.to_str().unwrap()]);
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(
                matches!(out.status.code(), Some(0 | 2 | 3)) && !err.contains("panicked"),
                "{cmd} {key} = {value}: {:?} {err}",
                out.status
            );
        }
    }
    let thesis = std::fs::read_to_string(root().join("data/plant/thesis.toml")).unwrap();
    let tiny = thesis.replace("\ngain = -1.0\n", "\ngain = 5e-324\n");
    assert_ne!(tiny, thesis);
    let p = dir.path().join("tiny_sensor.toml");
    std::fs::write(&p, tiny).unwrap();
    for m in ["zn", "ise", "ms"] {
        let out = run(&["tune", "--method", m, "--plant", p.to_str().unwrap()]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            matches!(out.status.code(), Some(0 | 2 | 3)) && !err.contains("panicked"),
            "tune --method {m}: {:?} {err}",
            out.status
        );
    }
}
