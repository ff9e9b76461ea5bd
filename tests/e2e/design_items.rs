//! Issue 13 small items: a PID file's `[discrete]` table must be the law of its `[pid]`
//! (exit 2 naming the key otherwise), and `tune --method ms --frf` designs on the loop's
//! plant `A P`, the amplifier multiplied into a record taken without it.

use crate::common::{fails, ok, ok_json};
use num_complex::Complex64;

#[test]
fn a_pid_file_whose_discrete_table_is_not_its_pid_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("zn.toml");
    ok(&["tune", "--method", "zn", "-o", good.to_str().unwrap()]);
    let text = std::fs::read_to_string(&good).unwrap();
    assert!(text.contains("[discrete]"), "{text}");
    // The file as written runs.
    ok(&["simulate", "--controller", good.to_str().unwrap()]);
    // kp edited by hand, the table left: refused, the key and the remedy named.
    let line = text
        .lines()
        .find(|l| l.starts_with("kp = "))
        .unwrap()
        .to_string();
    let edited = text.replacen(&line, "kp = 0.5", 1);
    let bad = dir.path().join("edited.toml");
    std::fs::write(&bad, edited).unwrap();
    for cmd in ["simulate", "analyze"] {
        let err = fails(&[cmd, "--controller", bad.to_str().unwrap()]);
        assert!(
            err.contains("edited.toml") && err.contains("discrete.num_z") && err.contains("[pid]"),
            "{err}"
        );
    }
}

/// Thesis Eq 3.15 (actuator, V -> um) and Eq 5.2 (amplifier) at `f` Hz.
fn thesis(f: f64) -> (Complex64, Complex64) {
    let s = Complex64::new(0.0, 2.0 * std::f64::consts::PI * f);
    let poly = |c: &[f64]| c.iter().fold(Complex64::new(0.0, 0.0), |a, &v| a * s + v);
    let g = poly(&[-307.4, -5.294e7, -1.867e11, -3.105e16])
        / poly(&[1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17]);
    let a = poly(&[1.374e9]) / poly(&[1.0, 51900.0, 1.374e9]);
    (g, a)
}

#[test]
fn tune_ms_from_an_frf_multiplies_the_amplifier_in() {
    let dir = tempfile::tempdir().unwrap();
    let (raw, with) = (dir.path().join("raw.csv"), dir.path().join("with.csv"));
    let mut a = String::from("f_hz,re,im\n");
    let mut b = a.clone();
    for k in 0..300 {
        let f = 10f64.powf(1.0 + 3.3 * k as f64 / 299.0);
        // H = -1 (the thesis sensor's sign), as identify --frf-out writes H P.
        let (g, amp) = thesis(f);
        let (h, ha) = (-g, -g * amp);
        a += &format!("{f:e},{:e},{:e}\n", h.re, h.im);
        b += &format!("{f:e},{:e},{:e}\n", ha.re, ha.im);
    }
    std::fs::write(&raw, a).unwrap();
    std::fs::write(&with, b).unwrap();
    let design = |p: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "tune",
            "--method",
            "ms",
            "--frf",
            p.to_str().unwrap(),
            "--json",
        ];
        args.extend_from_slice(extra);
        let j = ok_json(&args);
        (
            j["controller"]["kp"].as_f64().unwrap(),
            j["controller"]["ki"].as_f64().unwrap(),
        )
    };
    let (kp, ki) = design(&raw, &[]);
    let (kp_a, ki_a) = design(&with, &["--frf-with-amplifier"]);
    assert!(
        (kp - kp_a).abs() <= 1e-6 * kp_a.abs() && (ki - ki_a).abs() <= 1e-6 * ki_a.abs(),
        "raw x amplifier: kp {kp} ki {ki}; recorded with it: kp {kp_a} ki {ki_a}"
    );
    // Without the amplifier in the loop, the record is the loop's plant as it is.
    let (_, ki_n) = design(&raw, &["--no-amplifier"]);
    assert!((ki_n - ki).abs() > 1e-3 * ki.abs(), "{ki_n} {ki}");
}

#[test]
fn with_the_converters_the_notch_design_that_settles_is_preferred() {
    // docs/design.md: with the 16-bit DAC the one-notch design's step never settles (a
    // one-LSB limit cycle rings the second mode, +-38 nm against the +-20 nm band); a
    // second notch settles it in 0.703 ms: that design is the one reported.
    let j = ok_json(&["tune", "--method", "notch-pi", "--quantization", "--json"]);
    assert_eq!(j["treated_modes"], 2, "{}", j["preferred"]);
    assert!(
        j["preferred"].as_str().unwrap().contains("does not settle"),
        "{}",
        j["preferred"]
    );
    assert_eq!(j["design"]["status"]["status"], "met");
    let model = &j["table"][0]["cases"][0];
    let ts = model["step"]["step"]["settling_time_s"].as_f64().unwrap();
    assert!(ts < 1e-3, "{model}");
    assert!(model["bandwidth_hz"].as_f64().unwrap() >= 1100.0, "{model}");
}

const NOTCH_PI: &str = r#"version = 1
name = "notch-PI"
[[tracking]]
name = "notch 1"
kind = "notch"
f_hz = 2440.0
zeta_zero = 0.015
zeta_pole = 1.0
[[tracking]]
name = "PI"
kind = "pid"
kp = 2.0
ki = 30000.0
"#;

#[test]
fn the_integrators_pole_is_noted_once_where_it_helps() {
    let d = tempfile::tempdir().unwrap();
    let parts = d.path().join("parts.toml");
    std::fs::write(&parts, NOTCH_PI).unwrap();
    // The file with its [discrete] sections (the PI's integrator: z = 1 in Cr and Cy).
    let file = d.path().join("notch_pi.toml");
    ok(&[
        "export",
        parts.to_str().unwrap(),
        "-o",
        file.to_str().unwrap(),
    ]);
    let h = d.path().join("ctrl.h");
    let out = ok(&["export", file.to_str().unwrap(), "-o", h.to_str().unwrap()]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.matches("z = 1").count(), 1, "{text}");
    // Running it: nothing to say about a working integrator.
    for cmd in ["simulate", "analyze"] {
        let out = ok(&[cmd, "--controller", file.to_str().unwrap()]);
        let all = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!all.contains("pole at"), "{cmd}: {all}");
    }
}

#[test]
fn tune_help_shows_the_designers_and_the_readme_too() {
    let help = String::from_utf8(ok(&["tune", "--help"]).stdout).unwrap();
    let readme = std::fs::read_to_string(crate::common::root().join("README.md")).unwrap();
    // Run by tests/e2e/help.rs (every example runs).
    for e in [
        "piezoctl tune --method notch-pi -o notch.toml",
        "piezoctl tune --method irc-pi --quantization",
    ] {
        assert!(help.contains(e), "tune --help lacks `{e}`");
        assert!(readme.contains(e), "README lacks `{e}`");
    }
}
