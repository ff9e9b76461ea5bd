//! `piezoctl scan` (issue 15): the acceptance on the thesis rig, the convergence check
//! before running, learning on a measured FRF, the feedforward file replayed by
//! `simulate --feedforward`, other profiles and plant files, and bad input.

use std::path::Path;

use crate::common::{fails, ok, ok_json, run};

const RIG: [&str; 6] = [
    "--triangle",
    "1um",
    "--freq",
    "100Hz",
    "--quantization",
    "--noise",
];

fn scan_json(extra: &[&str]) -> serde_json::Value {
    let mut a = vec!["scan"];
    a.extend_from_slice(&RIG);
    a.extend_from_slice(extra);
    a.push("--json");
    ok_json(&a)
}

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The acceptance: feedback alone reported; ILC at most 1 % of the range
/// within 10 iterations and at least 20 x below, no saturation; the inverse alone at
/// least 5 x below.
#[test]
fn thesis_rig_acceptance() {
    let j = scan_json(&["--ilc", "10"]);
    let fb = f(&j["feedback"]["rms_error_um"]);
    assert!(fb > 0.1, "feedback only {fb} um");
    assert_eq!(j["convergence_check"]["holds"], true);
    let it = j["ilc"]["iterations"].as_array().unwrap();
    assert_eq!(it.len(), 11);
    let last = &it[10];
    assert!(f(&last["rms_error_pct_of_range"]) <= 1.0, "{last}");
    assert!(fb / f(&last["rms_error_um"]) >= 20.0);
    assert!(it.iter().all(|i| f(&i["saturation_fraction"]) == 0.0));
    assert_eq!(j["verdict"], "ok");
    let j = scan_json(&["--inverse"]);
    assert!(
        f(&j["inverse"]["improvement_factor"]) >= 5.0,
        "{}",
        j["inverse"]
    );
    assert_eq!(j["inverse"]["would_saturate"], false);
    assert_eq!(j["inverse"]["run"]["saturation_fraction"], 0.0);
}

/// The plant gain off by -20 % and +20 %: the check (made over that band) holds and
/// the learning converges there too.
#[test]
fn plant_gain_off_by_20_percent() {
    for e in ["--plant-gain-error=-20%", "--plant-gain-error=20%"] {
        let j = scan_json(&["--ilc", "10", e]);
        assert_eq!(j["convergence_check"]["holds"], true);
        let it = j["ilc"]["iterations"].as_array().unwrap();
        let (first, last) = (f(&it[0]["rms_error_um"]), f(&it[10]["rms_error_um"]));
        assert!(
            last <= 0.01 && first / last >= 20.0,
            "{e}: {first} -> {last}"
        );
    }
}

/// A learning gain of 1.9 fails the check: reported before running, nothing learnt,
/// exit 3 (and --force learns anyway).
#[test]
fn failing_check_is_reported_before_running() {
    let out = run(&["scan", "--ilc", "10", "--learning-gain", "1.9"]);
    assert_eq!(out.status.code(), Some(3));
    let text = String::from_utf8_lossy(&out.stdout);
    let check = text
        .find("FAILS: nothing is learnt")
        .expect("the check's verdict");
    assert!(!text.contains("iteration   1/10"), "{text}");
    assert!(text[..check].contains("worst"), "{text}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("convergence check fails"));
    let forced = run(&["scan", "--ilc", "2", "--learning-gain", "1.9", "--force"]);
    assert!(String::from_utf8_lossy(&forced.stdout).contains("iteration   2/2"));
}

/// Learning on the FRF that `identify --frf-out` measured (a chirp through the thesis
/// loop plant) works as well as on the model.
#[test]
fn learning_on_a_measured_frf() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_string_lossy().into_owned();
    let (chirp, rec, frf) = (p("chirp.csv"), p("rec.csv"), p("frf.csv"));
    ok(&[
        "excite",
        "--signal",
        "chirp",
        "--samples",
        "65536",
        "--amplitude",
        "6V",
        "--f0",
        "50Hz",
        "--f1",
        "10kHz",
        "-o",
        &chirp,
    ]);
    ok(&["simulate", "--input", &chirp, "-o", &rec]);
    ok(&[
        "identify",
        &rec,
        "--input-channel",
        "voltage_v",
        "--output-channel",
        "measured_um",
        "--structure",
        "arx",
        "--frf-out",
        &frf,
    ]);
    let a = scan_json(&["--ilc", "10", "--frf", &frf]);
    let b = scan_json(&["--ilc", "10"]);
    assert_eq!(a["convergence_check"]["holds"], true);
    assert!(f(&a["convergence_check"]["learnt_up_to_hz"]) > 5000.0);
    let last = |j: &serde_json::Value| f(&j["ilc"]["iterations"][10]["rms_error_um"]);
    assert!(
        last(&a) <= 0.01 && last(&a) <= 1.5 * last(&b),
        "{} {}",
        last(&a),
        last(&b)
    );
}

/// The feedforward written by `scan` is replayed by `simulate --feedforward` with its
/// own reference: the error is the scan's, far below feedback alone.
#[test]
fn feedforward_file_replays_in_simulate() {
    let dir = tempfile::tempdir().unwrap();
    let ff = dir.path().join("ff.csv");
    let ffs = ff.to_string_lossy().into_owned();
    ok(&["scan", "--inverse", "--feedforward-out", &ffs]);
    let text = std::fs::read_to_string(&ff).unwrap();
    assert!(text.contains("# rate_hz = 50000") && text.contains("# periodic = true"));
    let with = ok_json(&[
        "simulate",
        "--feedforward",
        &ffs,
        "--duration",
        "120ms",
        "--json",
    ]);
    let plain = ok_json(&[
        "simulate",
        "--triangle",
        "1um",
        "--period",
        "10ms",
        "--duration",
        "120ms",
        "--json",
    ]);
    let (a, b) = (f(&with["max_abs_error_um"]), f(&plain["max_abs_error_um"]));
    assert!(a < 0.005 && b > 0.3, "with {a}, without {b}");
    // Another rate is refused, naming the flag.
    let e = fails(&["simulate", "--feedforward", &ffs, "--rate", "25kHz"]);
    assert!(e.contains("--feedforward") && e.contains("50000 Hz"), "{e}");
}

/// A raster's fast and slow axes, a sine, a user profile and another plant file.
#[test]
fn other_profiles_and_plants() {
    let dir = tempfile::tempdir().unwrap();
    let prof = dir.path().join("profile.csv");
    let mut s = String::from("time_s,reference_um\n");
    for k in 0..1000 {
        let ph = k as f64 / 1000.0;
        s.push_str(&format!(
            "{},{}\n",
            k as f64 * 20e-6,
            0.5 - 0.5 * (2.0 * std::f64::consts::PI * ph).cos().powi(3)
        ));
    }
    std::fs::write(&prof, s).unwrap();
    let ps = prof.to_string_lossy().into_owned();
    for extra in [
        vec!["--raster", "1um", "--lines", "4", "--freq", "200Hz"],
        vec![
            "--raster",
            "1um",
            "--lines",
            "4",
            "--freq",
            "200Hz",
            "--slow-axis",
            "--step-over",
            "0.2um",
        ],
        vec!["--sine", "0.5um", "--freq", "50Hz"],
        vec!["--reference", &ps],
        vec!["--plant", "data/plant/thesis_bj.toml"],
    ] {
        let mut a = vec!["scan", "--ilc", "5", "--inverse", "--json"];
        a.extend_from_slice(&extra);
        let out = crate::common::run_at_root(&a);
        assert_eq!(
            out.status.code(),
            Some(0),
            "{extra:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let fb = f(&j["feedback"]["rms_error_um"]);
        let it = f(&j["ilc"]["iterations"][5]["rms_error_um"]);
        assert!(it < 0.2 * fb, "{extra:?}: {fb} -> {it}");
        assert!(j["feedback"]["periods"].as_array().unwrap().len() == 2);
    }
}

/// -o writes one set of topics per iteration; --plot draws; bad input exits 2 naming
/// the flag, with nothing written.
#[test]
fn outputs_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("scan.mcap");
    let png = dir.path().join("scan.png");
    let (ms, ps) = (
        m.to_string_lossy().into_owned(),
        png.to_string_lossy().into_owned(),
    );
    ok(&["scan", "--ilc", "2", "-o", &ms, "--plot", &ps]);
    let bytes = std::fs::read(&m).unwrap();
    for t in [
        "/feedback/position",
        "/iteration_00/error",
        "/iteration_02/voltage",
    ] {
        assert!(bytes.windows(t.len()).any(|w| w == t.as_bytes()), "{t}");
    }
    assert!(png.exists());
    let bad = dir.path().join("bad.mcap").to_string_lossy().into_owned();
    for (args, want) in [
        (vec!["scan", "--rounding", "150%"], "--rounding"),
        (vec!["scan", "--rounding", "10"], "percentage"),
        (vec!["scan", "--triangle", "1"], "--triangle"),
        (
            vec!["scan", "--feedforward-out", "ff.csv"],
            "no feedforward",
        ),
        (vec!["scan", "--ilc", "2", "-o", "x.csv"], "-o"),
        (vec!["scan", "--freq", "20kHz", "-o", &bad], "period"),
        (
            vec!["scan", "--ilc", "2", "--frf", "/nonexistent.csv"],
            "nonexistent",
        ),
        (
            vec!["scan", "--ilc", "2", "--phase-band", "200deg"],
            "phase band",
        ),
    ] {
        let e = fails(&args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
    assert!(!Path::new(&bad).exists());
}
