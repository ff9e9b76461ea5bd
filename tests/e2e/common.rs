//! Helpers shared by the end-to-end tests: run the `piezoctl` binary, check its exit code
//! and decode what it printed.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root (data files are found from here).
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// `piezoctl ARGS...`, run from the current directory.
pub fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .args(args)
        .output()
        .expect("run piezoctl")
}

/// `piezoctl ARGS...` run from the repository root (for relative data paths).
pub fn run_at_root(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_piezoctl"))
        .current_dir(root())
        .args(args)
        .output()
        .expect("run piezoctl")
}

/// [`run_at_root`], asserting success.
pub fn ok_at_root(args: &[&str]) -> Output {
    succeeded(args, run_at_root(args))
}

/// `piezoctl ARGS...`, asserting success; stdout.
pub fn ok(args: &[&str]) -> Output {
    succeeded(args, run(args))
}

/// `out`, after asserting that `piezoctl ARGS...` succeeded (stderr in the message).
fn succeeded(args: &[&str], out: Output) -> Output {
    assert!(
        out.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `piezoctl ARGS...`, asserting success, stdout decoded as one JSON value.
pub fn ok_json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ok(args).stdout).expect("JSON on stdout")
}

/// `piezoctl ARGS...`, asserting success, stdout as text.
pub fn ok_text(args: &[&str]) -> String {
    String::from_utf8_lossy(&ok(args).stdout).into_owned()
}

/// `piezoctl ARGS...`, asserting exit code 2 without a panic; stderr.
pub fn fails(args: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(
        out.status.code(),
        Some(2),
        "{args:?} should exit 2; stdout: {}; stderr: {err}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(!err.contains("panicked"), "{err}");
    err
}

/// The subcommand `cmd` followed by `args`.
pub fn with<'a>(cmd: &'a str, args: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![cmd];
    v.extend_from_slice(args);
    v
}

/// A JSON number, or a panic naming what is missing.
pub fn num(v: &serde_json::Value, k: &str) -> f64 {
    v[k].as_f64()
        .unwrap_or_else(|| panic!("{k} missing in {v}"))
}

/// Relative difference |a - b| / |b|.
pub fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// The denominator factor `1 - 2 r cos(w) q^-1 + r^2 q^-2` of a mode at `f_hz` with pole
/// radius `r`, at the sample time `ts_s`.
pub fn mode(f_hz: f64, r: f64, ts_s: f64) -> [f64; 3] {
    let w = 2.0 * std::f64::consts::PI * f_hz * ts_s;
    [1.0, -2.0 * r * w.cos(), r * r]
}

/// Two CSV records `time_s,u_V,y_um` at 50 kHz in `dir` (`r{seed}.csv`): `n` samples of
/// white input (sd 1, seed `seed`) through `truth`, plus white output noise of sd `sd`
/// (seed `seed + 100`), plant::signal's seeded generator.
pub fn noisy_records(
    dir: &Path,
    truth: &sysid::model::PolyModel,
    n: usize,
    sd: f64,
    seeds: [u64; 2],
) -> Vec<PathBuf> {
    seeds
        .iter()
        .map(|&seed| {
            let u = plant::signal::white_noise(n, 1.0, seed);
            let e = plant::signal::white_noise(n, sd, seed + 100);
            let y: Vec<f64> = truth
                .simulate(&u)
                .iter()
                .zip(&e)
                .map(|(a, b)| a + b)
                .collect();
            let mut text = String::from("time_s,u_V,y_um\n");
            for (i, (a, b)) in u.iter().zip(&y).enumerate() {
                text.push_str(&format!("{:?},{a:?},{b:?}\n", i as f64 * 20e-6));
            }
            let p = dir.join(format!("r{seed}.csv"));
            std::fs::write(&p, text).expect("write CSV");
            p
        })
        .collect()
}
