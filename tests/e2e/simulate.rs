//! End-to-end tests of `piezoctl simulate`: the thesis's numbers (docs/golden.md 2,
//! thesis Table 5.3 and 5.1), the output files, and the error messages of bad input.

use std::path::Path;
use std::process::{Command, Output};

use crate::common::{self, num};

fn run(args: &[&str]) -> Output {
    common::run(&common::with("simulate", args))
}

fn json(args: &[&str]) -> serde_json::Value {
    common::ok_json(&common::with("simulate", &[args, &["--json"]].concat()))
}

fn fails(args: &[&str]) -> String {
    common::fails(&common::with("simulate", args))
}

#[test]
fn default_step_reproduces_table_5_3() {
    // docs/golden.md: ZN-PI unit step, settling 29.33 ms, rise 15.89 ms (10-90 %), overshoot
    // 0.002 %, ess 1e-7 um (continuous analysis). The 50 kHz sampled loop with ZOH:
    // settling within 2 %, rise within 2.5 % (tests/crosscheck/sampled_loop.py gives
    // 29.80 ms and 15.54 ms on the same loop with python-control).
    let v = json(&["--step", "1um"]);
    let ts = num(&v, "settling_time_s");
    assert!((ts - 29.33e-3).abs() < 0.02 * 29.33e-3, "settling {ts}");
    let tr = num(&v, "rise_time_s");
    assert!((tr - 15.89e-3).abs() < 0.025 * 15.89e-3, "rise {tr}");
    assert!(num(&v, "overshoot_pct") < 0.05);
    assert!(num(&v, "steady_state_error_um").abs() < 1e-5);
    assert_eq!(v["controller"], "ZN-PI, thesis Eq 5.6 as printed");
    assert!(num(&v, "u_max_v") < 500.0);
    // The same loop with the actuator straight from the BJ model (matched d2c).
    let b = json(&["--step", "1um", "--plant", "thesis-bj"]);
    assert!((num(&b, "settling_time_s") - 29.33e-3).abs() < 0.01 * 29.33e-3);
    assert!((num(&b, "rise_time_s") - 15.89e-3).abs() < 0.01 * 15.89e-3);
}

#[test]
fn human_table_has_units() {
    let out = run(&["--step", "1um"]);
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    for want in [
        "settling time (2 %)",
        " ms",
        "overshoot",
        "voltage range",
        " V",
        "steady-state error",
    ] {
        assert!(s.contains(want), "missing {want:?} in\n{s}");
    }
}

#[test]
fn ise_pi_oscillates_in_saturation_as_on_hardware() {
    // Thesis 5.1: the ISE-PI (Eq 4.6) oscillates on the real loop, voltage at the limits.
    // The sampled loop is unstable: the report comes, then exit 3 (tests/e2e/stability.rs).
    let out = run(&[
        "--step",
        "1um",
        "--controller",
        "ise-pi",
        "--duration",
        "50ms",
        "--json",
    ]);
    assert_eq!(out.status.code(), Some(3));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(num(&v, "saturation_fraction") > 0.95);
    // It never settles: against its final value (the last sample, as step_info takes
    // it) it enters the band only at the end of the run.
    assert!(
        v["settling_time_s"].as_f64().is_none_or(|t| t > 0.049),
        "never settles: {v}"
    );
    assert!((num(&v, "u_min_v") + 50.0).abs() < 1e-9 && (num(&v, "u_max_v") - 500.0).abs() < 1e-9);
    // Without the amplifier's poles and without limits the same controller gives the
    // continuous analysis's ~10 % overshoot only on the 4th-order actuator: not here.
}

#[test]
fn staircase_of_fig_5_14_runs_and_writes_files() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("stair.csv");
    let mcap = dir.path().join("stair.mcap");
    let svg = dir.path().join("stair.svg");
    let out = run(&[
        "--staircase",
        "0.25um",
        "-o",
        csv.to_str().unwrap(),
        "--plot",
        svg.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert_eq!(
        lines.next().unwrap(),
        "time_s,reference_um,position_um,measured_um,voltage_v,command_v,error_um"
    );
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 45_000, "0.9 s at 50 kHz");
    // Each level is reached: 1 um at the top (t = 0.4..0.5 s), back to 0 at the end.
    let at = |t: f64| rows.iter().find(|r| r[0] >= t).unwrap()[2];
    assert!((at(0.49) - 1.0).abs() < 0.01, "{}", at(0.49));
    assert!((at(0.29) - 0.5).abs() < 0.01);
    assert!((at(0.69) - 0.5).abs() < 0.01, "on the way down");
    assert!(at(0.899).abs() < 0.01);
    let svg_text = std::fs::read_to_string(&svg).unwrap();
    assert!(svg_text.starts_with("<svg") && svg_text.contains("position (um)"));
    let out = run(&["--staircase", "0.25um", "-o", mcap.to_str().unwrap()]);
    assert!(out.status.success());
    let bytes = std::fs::read(&mcap).unwrap();
    assert_eq!(&bytes[..8], b"\x89MCAP0\r\n");
}

#[test]
fn other_references_run() {
    for args in [
        vec!["--triangle", "1um", "--period", "50ms"],
        vec![
            "--sine",
            "0.5um",
            "--freq",
            "20Hz",
            "--offset",
            "1um",
            "--duration",
            "100ms",
        ],
        vec!["--doublet", "1um", "--width", "40ms"],
        vec!["--step", "250nm", "--open-loop", "--duration", "50ms"],
        vec![
            "--step",
            "1um",
            "--controller",
            "pi-d",
            "--duration",
            "20ms",
        ],
        vec![
            "--step",
            "1um",
            "--quantization",
            "--noise",
            "--seed",
            "3",
            "--duration",
            "60ms",
        ],
        vec![
            "--step",
            "1um",
            "--rate",
            "100kHz",
            "--oversample",
            "4",
            "--duration",
            "40ms",
        ],
        vec!["--step", "1um", "--no-limits", "--duration", "40ms"],
        vec!["--step", "1um", "--limits=-50V,300V", "--duration", "40ms"],
    ] {
        let out = run(&args);
        // The PI-D's sampled loop is unstable: it runs, reports and exits 3.
        let want = if args.contains(&"pi-d") { 3 } else { 0 };
        assert_eq!(
            out.status.code(),
            Some(want),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

#[test]
fn reference_and_input_files() {
    let dir = tempfile::tempdir().unwrap();
    let r = dir.path().join("r.csv");
    let mut text = String::from("time_s,reference_um\n");
    for k in 0..2000 {
        text.push_str(&format!(
            "{},{}\n",
            k as f64 * 2e-5,
            if k < 500 { 0.0 } else { 0.5 }
        ));
    }
    std::fs::write(&r, &text).unwrap();
    let v = json(&["--reference", r.to_str().unwrap()]);
    assert!((num(&v, "duration_s") - 0.04).abs() < 1e-3);
    let u = dir.path().join("u.csv");
    std::fs::write(&u, "time_s,voltage_v\n0,0\n0.001,5\n0.01,5\n").unwrap();
    let v = json(&["--input", u.to_str().unwrap()]);
    assert_eq!(v["open_loop"], true);
    // Refuses to overwrite its input.
    let err = fails(&["--input", u.to_str().unwrap(), "-o", u.to_str().unwrap()]);
    assert!(err.contains("also an input"), "{err}");
    assert_eq!(
        std::fs::read_to_string(&u).unwrap(),
        "time_s,voltage_v\n0,0\n0.001,5\n0.01,5\n"
    );
    std::fs::write(&u, "time_s,voltage_v\n0,0\n0.001,nan\n").unwrap();
    let err = fails(&["--input", u.to_str().unwrap()]);
    assert!(err.contains("line 3") && err.contains("voltage_v"), "{err}");
    // The only column is the input (as identify chooses channels); not in V: refused.
    std::fs::write(&u, "time_s,position_um\n0,0\n0.001,1\n").unwrap();
    let err = fails(&["--input", u.to_str().unwrap()]);
    assert!(
        err.contains("position_um is in um, expected a voltage in V"),
        "{err}"
    );
}

#[test]
fn bad_input_is_named_and_exits_2() {
    let e = fails(&["--step", "1"]);
    assert!(e.contains("no unit") && e.contains("um"), "{e}");
    let e = fails(&["--step", "1furlong"]);
    assert!(e.contains("unknown unit 'furlong'"), "{e}");
    let e = fails(&["--step", "1um", "--rate", "0Hz"]);
    assert!(e.contains("positive"), "{e}");
    let e = fails(&["--step", "1um", "--duration=-1s"]);
    assert!(e.contains("positive"), "{e}");
    let e = fails(&["--step", "1um", "--limits=500V,-50V"]);
    assert!(e.contains("lower limit"), "{e}");
    let e = fails(&["--step", "1um", "--limits=-500V,500V"]);
    assert!(e.contains("absolute range"), "{e}");
    let e = fails(&["--step", "1um", "--controller", "nope"]);
    assert!(e.contains("zn-pi") && e.contains("nope"), "{e}");
    let e = fails(&["--step", "1um", "--plant", "/nonexistent/plant.toml"]);
    assert!(e.contains("/nonexistent/plant.toml"), "{e}");
    let e = fails(&["--step", "1um", "-o", "/nonexistent-dir/out.csv"]);
    assert!(e.contains("/nonexistent-dir"), "{e}");
    let e = fails(&["--step", "1um", "-o", "out.txt"]);
    assert!(e.contains("extension"), "{e}");
}

#[test]
fn bad_plant_files_name_file_line_and_key() {
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/plant/thesis.toml"),
    )
    .unwrap();
    let cases = [
        (
            base.replace(
                "operating_v = [-50.0, 500.0]",
                "operating_v = [500.0, -50.0]",
            ),
            "limits.operating_v",
        ),
        (
            base.replace(
                "[1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]",
                "[1.0, -1552.0, 2.953e9, 1.487e12, 6.37e17]",
            ),
            "unstable",
        ),
        (
            base.replace(
                "num = [-307.4, -5.294e7, -1.867e11, -3.105e16]",
                "num = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]",
            ),
            "improper",
        ),
        (base.replace("gain = -1.0", ""), "gain"),
        (base[..base.len() / 2].to_string(), "line"),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let p = dir.path().join(format!("p{i}.toml"));
        std::fs::write(&p, text).unwrap();
        let args = [
            "--step",
            "1um",
            "--plant",
            p.to_str().unwrap(),
            "--open-loop",
        ];
        let e = fails(&args);
        assert!(
            e.contains(p.to_str().unwrap()) && e.contains(want),
            "case {i}: {e}"
        );
    }
}

#[test]
fn failed_runs_leave_no_output_file() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("out.csv");
    let _ = fails(&[
        "--step",
        "1um",
        "--controller",
        "nope",
        "-o",
        o.to_str().unwrap(),
    ]);
    assert!(!o.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

#[test]
fn closed_stdout_does_not_panic() {
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .args(["simulate", "--staircase", "0.25um"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take()); // the reader goes away, as `| head -0` would
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}
