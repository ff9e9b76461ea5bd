//! End-to-end tests of what a step test reports and what the loop commands accept:
//! step metrics as `step_info` / `stepinfo` define them, one default for the converters in
//! every command, limits that hold after the DAC, and sizes, frequencies and reference
//! values checked against stated limits where they are read (issue 10 items 3, 4, 5, 13;
//! issue 11 items 2 and 4).

use std::path::Path;

use crate::common::{fails, num, ok, ok_json, ok_text, rel, run};

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// The voltage column of a trace CSV written by `simulate -o`.
fn voltages(path: &Path) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "voltage_v").unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().parse().unwrap())
        .collect()
}

#[test]
fn p_only_step_metrics_are_step_infos() {
    // Golden values: tests/crosscheck/step_info.py, python-control 0.10.2 `step_info` on
    // the same sampled response (its final value: the last sample) and on the continuous
    // loop (its final value: the DC gain). python-control takes crossing times at samples
    // where piezoctl interpolates between them: times agree to one sample period.
    let v = ok_json(&[
        "tune", "--method", "manual", "--kp", "0.96", "--ki", "0", "--json",
    ]);
    let st = &v["report"]["step"];
    let d = &st["metrics"]["step"];
    assert!(
        rel(num(d, "overshoot_pct"), 116.26844711236971) < 2e-5,
        "{d}"
    );
    assert!(rel(num(d, "peak"), 0.0788652543141924) < 1e-5, "{d}");
    assert!(
        rel(num(d, "final_value"), 0.03646637101583998) < 1e-5,
        "{d}"
    );
    assert!((num(d, "peak_time_s") - 0.00022).abs() < 1e-12, "{d}");
    let ts = 20e-6;
    assert!((num(d, "rise_time_s") - 6e-5).abs() <= ts, "{d}");
    // python-control's last exit is 4.98 ms of this 4.98 ms run (tests/crosscheck/
    // step_info.py): the run does not settle within it (stepinfo::SETTLED_SHARE).
    assert!(d["settling_time_s"].is_null(), "{d}");
    let c = &st["continuous"];
    assert!(rel(num(c, "overshoot_pct"), 75.8089687420133) < 1e-6, "{c}");
    assert!(
        rel(num(c, "final_value"), 0.044702523065110196) < 1e-9,
        "{c}"
    );
    let dt = 5e-3 / 40_000.0;
    assert!((num(c, "rise_time_s") - 8.95e-5).abs() <= dt, "{c}");
    assert!(c["settling_time_s"].is_null(), "{c}");
    // The text says the same, and against what; the tracking error stays separate.
    let t = ok_text(&["tune", "--method", "manual", "--kp", "0.96", "--ki", "0"]);
    assert!(t.contains("overshoot 75.809 %, rise 0.0895 ms"), "{t}");
    assert!(t.contains("against the final value 0.0447 um"), "{t}");
    assert!(t.contains("steady-state error 9.640e-1 um"), "{t}");
    // simulate runs the same loop from the controller file tune writes: the same answer.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("p.toml");
    ok(&[
        "tune",
        "--method",
        "manual",
        "--kp",
        "0.96",
        "--ki",
        "0",
        "-o",
        &s(&file),
    ]);
    let m = ok_json(&[
        "simulate",
        "--controller",
        &s(&file),
        "--duration",
        "5ms",
        "--json",
    ]);
    assert!(
        rel(num(&m, "overshoot_pct"), num(d, "overshoot_pct")) < 1e-12,
        "{m}"
    );
    assert!(
        rel(num(&m, "final_value_um"), num(d, "final_value")) < 1e-12,
        "{m}"
    );
    assert!(
        rel(num(&m, "steady_state_error_um"), 0.964025) < 1e-5,
        "{m}"
    );
}

#[test]
fn every_command_models_the_same_converters() {
    // ZN-PI: tune and analyze quantised by default and simulate did not (5.17 % / 39.1 ms
    // against 0.025 % / 29.8 ms). Now none does unless asked, and all say what ran.
    for q in [false, true] {
        let flag: &[&str] = if q { &["--quantization"] } else { &[] };
        let t = ok_json(&[&["tune", "--method", "zn", "--json"], flag].concat());
        // The thesis's printed ZN-PI (Eq 5.6), simulate's default controller.
        let st = &t["zn_thesis_printed"]["step"];
        let dur = format!("{}s", num(st, "duration_s"));
        let sim = ok_json(&[&["simulate", "--duration", &dur, "--json"], flag].concat());
        let d = &st["metrics"]["step"];
        for (a, b) in [
            ("overshoot_pct", "overshoot_pct"),
            ("settling_time_s", "settling_time_s"),
        ] {
            assert!(rel(num(d, a), num(&sim, b)) < 1e-12, "{a}: {d} {sim}");
        }
        assert_eq!(st["dac"].is_null(), !q, "{st}");
        assert_eq!(sim["converters"]["dac_step_v"].is_null(), !q, "{sim}");
        let os = num(d, "overshoot_pct");
        assert!(if q { os > 4.0 } else { os < 0.05 }, "{os}");
    }
    let t = ok_text(&["tune", "--method", "zn"]);
    assert!(t.contains("limits -50..500 V, ideal converters)"), "{t}");
    let t = ok_text(&["tune", "--method", "zn", "--quantization"]);
    assert!(
        t.contains("DAC step 0.305 V, decoder step 8.0 nm, ADC step 0.61 nm"),
        "{t}"
    );
    assert!(!t.contains("DAC/ADC/decoder quantised"), "{t}");
    // A plant file with no converters: nothing is quantised, and the report says so.
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("g.toml");
    std::fs::write(
        &p,
        "version = 1\nname = \"G\"\n\n[actuator]\nform = \"tf\"\n\
         num = [-307.4, -5.294e7, -1.867e11, -3.105e16]\n\
         den = [1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]\n\n[sensor]\ngain = -1.0\n\n\
         [limits]\noperating_v = [-50.0, 500.0]\n",
    )
    .unwrap();
    let out = run(&["analyze", &s(&p), "--controller", "zn-pi", "--quantization"]);
    let (so, se) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(so.contains("ideal converters)"), "{so}");
    assert!(!so.contains("quantised"), "{so}");
    assert!(se.contains("declares no converters"), "{se}");
    let out = run(&["simulate", "--plant", &s(&p), "--quantization"]);
    let so = String::from_utf8_lossy(&out.stdout);
    assert!(
        so.contains("no converters in the plant file (nothing quantised)"),
        "{so}"
    );
}

#[test]
fn voltage_limits_hold_after_the_dac() {
    // A -5 um step asks the ZN-PI for about -100 V: it saturates at the -50 V limit, which
    // the DAC (0.305 V steps) rounded to -50.05 V. The limits are now the DAC's levels
    // inside them: -163 steps = -49.74 V, 1638 steps = 499.88 V.
    let v = ok_json(&["simulate", "--step=-5um", "--quantization", "--json"]);
    let lo = num(&v, "u_min_v");
    assert!((-50.0..=-49.7).contains(&lo), "{v}");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("t.csv");
    ok(&["simulate", "--step=-5um", "--quantization", "-o", &s(&out)]);
    let u = voltages(&out);
    assert!(
        u.iter().all(|x| (-50.0..=500.0).contains(x)),
        "{:?}",
        u.iter().cloned().fold(f64::INFINITY, f64::min)
    );
    // The discrete Box-Jenkins actuator driven by a recorded voltage: the same rule.
    let inp = dir.path().join("u.csv");
    let mut text = String::from("time_s,voltage_v\n");
    for k in 0..200 {
        let u = if k % 2 == 0 { -60.0 } else { 600.0 };
        text.push_str(&format!("{},{u}\n", k as f64 * 20e-6));
    }
    std::fs::write(&inp, text).unwrap();
    let bj_out = dir.path().join("bj.csv");
    let plant = crate::common::root().join("data/plant/actuator_bj.toml");
    ok(&[
        "simulate",
        "--input",
        &s(&inp),
        "--plant",
        &s(&plant),
        "--quantization",
        "-o",
        &s(&bj_out),
    ]);
    let u = voltages(&bj_out);
    assert!(u.iter().all(|x| (-50.0..=500.0).contains(x)), "{u:?}");
    assert!(
        u.iter().any(|x| *x < -49.0) && u.iter().any(|x| *x > 499.0),
        "{u:?}"
    );
}

#[test]
fn excite_refuses_tones_above_nyquist() {
    let dir = tempfile::tempdir().unwrap();
    let o = s(&dir.path().join("x.csv"));
    // 50 kHz: Nyquist 25 kHz. Every shape refuses a frequency above it, naming the flag.
    for (args, flag) in [
        (&["--signal", "sine", "--freq", "30kHz"][..], "--freq"),
        (&["--signal", "chirp", "--f1", "30kHz"][..], "--f1"),
        (&["--signal", "log-chirp", "--f1", "30kHz"][..], "--f1"),
        (&["--signal", "multisine", "--f1", "30kHz"][..], "--f1"),
    ] {
        let err = fails(&[&["excite", "-o", &o], args].concat());
        assert!(
            err.contains(flag) && err.contains("Nyquist frequency 25000 Hz"),
            "{err}"
        );
    }
    assert!(!dir.path().join("x.csv").exists());
    // At Nyquist a chirp may end; a sine there is zero at every sample and is refused.
    ok(&[
        "excite",
        "-o",
        &o,
        "--signal",
        "chirp",
        "--f1",
        "25kHz",
        "--samples",
        "1000",
    ]);
    fails(&[
        "excite",
        "-o",
        &o,
        "--signal",
        "sine",
        "--freq",
        "25kHz",
        "--samples",
        "100",
    ]);
}

#[test]
fn excite_sizes_are_checked_against_their_limits() {
    let dir = tempfile::tempdir().unwrap();
    let o = s(&dir.path().join("x.mcap"));
    for n in ["1000000000000", "18446744073709551615", "16777217"] {
        let err = fails(&["excite", "-o", &o, "--samples", n]);
        assert!(
            err.contains("--samples") && err.contains("16777216"),
            "{err}"
        );
    }
    // More tones than the band has DFT lines is refused at once (it ran O(tones x samples)).
    let err = fails(&[
        "excite",
        "-o",
        &o,
        "--signal",
        "multisine",
        "--tones",
        "1000000000",
    ]);
    assert!(
        err.contains("--tones") && err.contains("103809 DFT lines"),
        "{err}"
    );
    assert!(!dir.path().join("x.mcap").exists());
    // A large multisine is one inverse DFT: all 103809 lines of the default band.
    let v = ok_text(&[
        "excite",
        "-o",
        &o,
        "--signal",
        "multisine",
        "--tones",
        "103809",
    ]);
    assert!(v.contains("multisine, 524288 samples"), "{v}");
}

#[test]
fn noise_names_the_channel_it_analyses() {
    // Two channels, the drive first: the first name containing `y` was taken silently
    // (the drive here). Now the second of two is the displacement, as `identify` takes
    // its output, and the report says which; three channels need --output-channel.
    let dir = tempfile::tempdir().unwrap();
    let two = dir.path().join("two.csv");
    let three = dir.path().join("three.csv");
    let (mut a, mut b) = (
        String::from("time_s,drive_y_v,disp_um\n"),
        String::from("time_s,drive_y_v,disp_um,temp_c\n"),
    );
    for k in 0..5000 {
        let t = k as f64 / 5000.0;
        let x = (2.0 * std::f64::consts::PI * 210.0 * t).sin();
        let d = 0.5 * x + 0.01 * (2.0 * std::f64::consts::PI * 37.0 * t).sin();
        a.push_str(&format!("{t},{},{d}\n", 6.0 * x));
        b.push_str(&format!("{t},{},{d},21.0\n", 6.0 * x));
    }
    std::fs::write(&two, a).unwrap();
    std::fs::write(&three, b).unwrap();
    let t = ok_text(&["noise", &s(&two)]);
    assert!(
        t.contains("took disp_um as the displacement channel"),
        "{t}"
    );
    assert!(t.contains("(disp_um): reference 0.5000 um"), "{t}");
    let err = fails(&["noise", &s(&three)]);
    assert!(
        err.contains("--output-channel") && err.contains("drive_y_v, disp_um, temp_c"),
        "{err}"
    );
    let t = ok_text(&["noise", &s(&three), "--output-channel", "disp_um"]);
    assert!(t.contains("(disp_um): reference 0.5000 um"), "{t}");
    let err = fails(&["noise", &s(&three), "--output-channel", "pos"]);
    assert!(err.contains("pos"), "{err}");
}

#[test]
fn simulate_checks_sizes_from_files_before_allocating() {
    // Two-row files whose time span claims 1e6 s or 1e300 s (5e10 and 5e304 samples at
    // 50 kHz) aborted allocating or panicked; the limit is 2e7 held samples (400 s).
    let dir = tempfile::tempdir().unwrap();
    let plant = crate::common::root().join("data/plant/actuator_bj.toml");
    for span in ["1000000", "1e300"] {
        let r = dir.path().join("r.csv");
        std::fs::write(&r, format!("time_s,reference_um\n0,0\n{span},1\n")).unwrap();
        let err = fails(&["simulate", "--reference", &s(&r)]);
        assert!(err.contains("r.csv") && err.contains("more than"), "{err}");
        let u = dir.path().join("u.csv");
        std::fs::write(&u, format!("time_s,voltage_v\n0,0\n{span},1\n")).unwrap();
        let err = fails(&["simulate", "--input", &s(&u)]);
        assert!(err.contains("u.csv") && err.contains("more than"), "{err}");
        // The discrete Box-Jenkins path had no limit at all.
        let err = fails(&["simulate", "--input", &s(&u), "--plant", &s(&plant)]);
        assert!(err.contains("u.csv") && err.contains("more than"), "{err}");
    }
    let u = dir.path().join("u.csv");
    let err = fails(&[
        "simulate",
        "--input",
        &s(&u),
        "--plant",
        &s(&plant),
        "--duration",
        "1000s",
    ]);
    assert!(
        err.contains("--duration") && err.contains("more than"),
        "{err}"
    );
}

#[test]
fn reference_values_are_checked_where_they_are_read() {
    // `--step 1e300um` exited 2 ("diverged") without -o and 0 with it (ISE inf).
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("t.csv");
    for extra in [&[][..], &["-o", &s(&o)][..]] {
        let err = fails(&[&["simulate", "--step", "1e300um"], extra].concat());
        assert!(
            err.contains("--step 1.0000e300um") && err.contains("1 m"),
            "{err}"
        );
    }
    assert!(!o.exists());
    for (flag, v) in [
        ("--sine", "2m"),
        ("--doublet", "-1e7um"),
        ("--triangle", "1e300um"),
    ] {
        let err = fails(&["simulate", &format!("{flag}={v}")]);
        assert!(err.contains(flag), "{err}");
    }
    let err = fails(&[
        "simulate",
        "--staircase",
        "1um",
        "--steps",
        "18446744073709551615",
    ]);
    assert!(
        err.contains("--staircase") && err.contains("--steps"),
        "{err}"
    );
    let r = dir.path().join("r.csv");
    std::fs::write(&r, "time_s,reference_um\n0,0\n0.01,1e300\n").unwrap();
    let err = fails(&["simulate", "--reference", &s(&r)]);
    assert!(err.contains("r.csv") && err.contains("data row 2"), "{err}");
}
