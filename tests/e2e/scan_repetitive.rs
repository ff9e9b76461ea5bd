//! `piezoctl scan --repetitive` (issue 15 item 3, repetitive control): the stability
//! check before running, the error per period on the thesis rig, with the plant gain off
//! by -20 % and +20 %, a failing case reported before running, on another plant file,
//! the outputs, and bad input.

use std::path::Path;

use crate::common::{fails, ok, ok_json, run};

const RIG: [&str; 7] = [
    "scan",
    "--triangle",
    "1um",
    "--freq",
    "100Hz",
    "--quantization",
    "--noise",
];

fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn rig(extra: &[&str]) -> serde_json::Value {
    let mut a = RIG.to_vec();
    a.extend_from_slice(&["--repetitive", "--json"]);
    a.extend_from_slice(extra);
    ok_json(&a)
}

/// The RC's check holds on the thesis rig (and, over the band, with the plant gain off
/// by -20 % and +20 %); every run converges, well below the feedback alone, without
/// saturating.
#[test]
fn repetitive_on_the_thesis_rig_and_off_by_20_percent() {
    for (e, factor) in [("0%", 10.0), ("-20%", 8.0), ("20%", 10.0)] {
        let g = format!("--plant-gain-error={e}");
        let j = rig(&[&g]);
        let r = &j["repetitive"];
        assert_eq!(r["stability_check"]["holds"], true, "{e}: {r}");
        assert!(f(&r["stability_check"]["worst"]) < 1.0);
        assert_eq!(r["lead_automatic"], true);
        let run = &r["run"];
        assert_eq!(run["status"]["kind"], "converged", "{e}");
        let p = run["periods"].as_array().unwrap();
        assert_eq!(p.len(), 50);
        let (first, last) = (f(&p[0]["rms_error_um"]), f(&p[49]["rms_error_um"]));
        assert!(last < 0.1 * first, "{e}: {first} -> {last}");
        let fb = f(&j["feedback"]["rms_error_um"]);
        assert!(
            f(&run["improvement_factor"]) >= factor,
            "{e}: {fb} -> {}",
            run["final"]
        );
        assert_eq!(run["final"]["saturation_fraction"], 0.0);
        assert_eq!(j["verdict"], "ok");
    }
}

/// A Q cut-off of 1.5 kHz fails the check (at the 2.3 kHz resonance): reported before
/// running, nothing run, exit 3; in --json the run is null.
#[test]
fn failing_check_is_reported_before_running() {
    let out = run(&["scan", "--repetitive", "--q-cutoff", "1.5kHz"]);
    assert_eq!(out.status.code(), Some(3));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("FAILS: the RC is not run"), "{text}");
    assert!(!text.contains("period    1/"), "{text}");
    assert!(text.contains("verdict: the repetitive controller's stability check fails"));
    let out = run(&["scan", "--repetitive", "--q-cutoff", "1.5kHz", "--json"]);
    assert_eq!(out.status.code(), Some(3));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["repetitive"]["stability_check"]["holds"], false);
    assert!(f(&j["repetitive"]["stability_check"]["worst"]) > 1.0);
    assert!(j["repetitive"]["run"].is_null());
    // A lead given by hand that breaks the condition (nominally too: 1.11 at 146 Hz)
    // fails too; forced, the run's error grows from period to period: exit 3.
    let out = run(&["scan", "--repetitive", "--rc-lead", "200"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let a = [
        "scan",
        "--repetitive",
        "--rc-lead",
        "200",
        "--force",
        "--rc-periods",
        "200",
    ];
    let out = run(&[&a[..], &["--json"]].concat());
    assert_eq!(out.status.code(), Some(3));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let r = &j["repetitive"];
    assert!(f(&r["stability_check"]["nominal_worst"]) > 1.0);
    assert_eq!(
        r["run"]["status"]["kind"], "error_grew",
        "{}",
        r["run"]["status"]
    );
}

/// Other plant files: the Box-Jenkins thesis model's resonance fails the check with Q
/// one half at 1 kHz (reported, exit 3) and passes at 800 Hz; the actuator model passes.
#[test]
fn other_plant_files() {
    let scan = |extra: &[&str]| {
        let mut a = vec!["scan", "--repetitive", "--rc-periods", "30", "--json"];
        a.extend_from_slice(extra);
        let out = crate::common::run_at_root(&a);
        let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap_or_default();
        (out.status.code(), j)
    };
    let (code, j) = scan(&["--plant", "data/plant/thesis_bj.toml"]);
    assert_eq!(code, Some(3), "{j}");
    let c = &j["repetitive"]["stability_check"];
    assert_eq!(c["holds"], false);
    assert!((2000.0..3000.0).contains(&f(&c["worst_f_hz"])), "{c}");
    for extra in [
        &[
            "--plant",
            "data/plant/thesis_bj.toml",
            "--q-cutoff",
            "800Hz",
        ][..],
        &["--plant", "data/plant/actuator_bj.toml"][..],
    ] {
        let (code, j) = scan(extra);
        assert_eq!(code, Some(0), "{extra:?}: {j}");
        assert_eq!(j["repetitive"]["stability_check"]["holds"], true);
        assert!(
            f(&j["repetitive"]["run"]["improvement_factor"]) > 8.0,
            "{extra:?}: {j}"
        );
    }
}

/// -o writes the RC run's topics; --plot draws; bad input exits 2 naming the flag.
#[test]
fn outputs_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("rc.mcap");
    let png = dir.path().join("rc.png");
    let (ms, ps) = (
        m.to_string_lossy().into_owned(),
        png.to_string_lossy().into_owned(),
    );
    ok(&[
        "scan",
        "--repetitive",
        "--rc-periods",
        "5",
        "-o",
        &ms,
        "--plot",
        &ps,
    ]);
    let bytes = std::fs::read(&m).unwrap();
    for t in [
        "/feedback/position",
        "/repetitive/error",
        "/repetitive/voltage",
    ] {
        assert!(bytes.windows(t.len()).any(|w| w == t.as_bytes()), "{t}");
    }
    assert!(png.exists());
    let bad = dir.path().join("bad.mcap").to_string_lossy().into_owned();
    for (args, want) in [
        (
            vec!["scan", "--repetitive", "--rc-lead", "soon"],
            "--rc-lead",
        ),
        (
            vec!["scan", "--repetitive", "--rc-gain", "3"],
            "repetitive gain",
        ),
        (
            vec!["scan", "--repetitive", "--rc-periods", "1", "-o", &bad],
            "--rc-periods",
        ),
        (vec!["scan", "--repetitive", "--rc-lead", "499"], "lead"),
        (
            vec!["scan", "--repetitive", "--q-cutoff", "20kHz"],
            "Q cut-off",
        ),
    ] {
        let e = fails(&args);
        assert!(e.contains(want), "{args:?}: {e}");
    }
    assert!(!Path::new(&bad).exists());
}

/// The lead and the check from a measured FRF (`identify --frf-out` on a simulated
/// chirp record) work as well as from the model.
#[test]
fn repetitive_on_a_measured_frf() {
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
    let a = rig(&["--frf", &frf]);
    let b = rig(&[]);
    let (ca, cb) = (
        &a["repetitive"]["stability_check"],
        &b["repetitive"]["stability_check"],
    );
    assert_eq!(ca["holds"], true);
    assert!(f(&ca["known_up_to_hz"]) > 5000.0);
    assert!(
        (f(&ca["worst"]) - f(&cb["worst"])).abs() < 0.05,
        "{ca} {cb}"
    );
    let last = |j: &serde_json::Value| f(&j["repetitive"]["run"]["final"]["rms_error_um"]);
    assert!(last(&a) <= 1.5 * last(&b), "{} {}", last(&a), last(&b));
}
