//! `excite` and `noise` (issue 12 items 9, 11, 12): `--json` on both, names a person reads
//! (the signal as typed, not its Rust name), and MCAP that Foxglove plots (one message per
//! sample on request) from a real start time.

use crate::common::ok;

fn json(args: &[&str]) -> serde_json::Value {
    serde_json::from_slice(&ok(args).stdout).expect("JSON on stdout")
}

#[test]
fn excite_names_its_signal_as_typed_and_speaks_json() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("p.csv");
    let c = csv.to_str().unwrap();
    let text = String::from_utf8(
        ok(&[
            "excite",
            "--signal",
            "log-chirp",
            "--samples",
            "100",
            "-o",
            c,
        ])
        .stdout,
    )
    .unwrap();
    assert!(text.contains(": log-chirp, 100 samples"), "{text}");
    assert!(!text.contains("LogChirp"), "{text}");
    let v = json(&[
        "excite",
        "--signal",
        "prbs",
        "--bits",
        "8",
        "--samples",
        "1000",
        "-o",
        c,
        "--json",
    ]);
    assert_eq!(v["signal"], "prbs");
    assert_eq!(v["samples"], 1000);
    assert_eq!(v["sample_rate_hz"], 50000.0);
    assert!((v["duration_s"].as_f64().unwrap() - 0.02).abs() < 1e-12);
    assert_eq!(v["peak_v"], 6.0);
}

#[test]
fn excite_writes_per_sample_mcap_from_a_start_time() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.mcap");
    let s = p.to_str().unwrap();
    ok(&[
        "excite",
        "--signal",
        "sine",
        "--samples",
        "500",
        "--mcap-per-sample",
        "--start-time",
        "2026-12-16T17:00:00Z",
        "-o",
        s,
    ]);
    let bytes = std::fs::read(&p).unwrap();
    let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect();
    assert_eq!(msgs.len(), 500, "one message per sample");
    // `date -u -d 2026-12-16T17:00:00Z +%s` = 1797440400; 50 kHz: 20 us apart.
    assert_eq!(msgs[0].log_time, 1_797_440_400_000_000_000);
    assert_eq!(msgs[1].log_time - msgs[0].log_time, 20_000);
    assert_eq!(msgs[0].channel.metadata["layout"], "sample");
    let v: serde_json::Value = serde_json::from_slice(&msgs[1].data).unwrap();
    assert!(v["value"].is_number());
    // A bad start time: exit 2, the flag and the expected form named, no file.
    let bad = dir.path().join("b.mcap");
    let out = crate::common::run(&[
        "excite",
        "--start-time",
        "2026-12-16",
        "-o",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--start-time") && err.contains("2026-12-16T17:00:00Z"),
        "{err}"
    );
    assert!(!bad.exists());
}

#[test]
fn noise_speaks_json() {
    let dir = tempfile::tempdir().unwrap();
    let sine = dir.path().join("sine.mcap");
    let rec = dir.path().join("rec.mcap");
    let (si, re) = (sine.to_str().unwrap(), rec.to_str().unwrap());
    ok(&["excite", "--signal", "sine", "--samples", "65536", "-o", si]);
    let plant = crate::common::root().join("data/plant/actuator_bj.toml");
    ok(&[
        "simulate",
        "--input",
        si,
        "--plant",
        plant.to_str().unwrap(),
        "--noise",
        "-o",
        re,
    ]);
    let text = String::from_utf8(ok(&["noise", re]).stdout).unwrap();
    let v = json(&["noise", re, "--json"]);
    assert_eq!(v["unit"], "um");
    let r = &v["records"][0];
    assert_eq!(r["channel"], "/y");
    assert!(
        (r["reference_f_hz"].as_f64().unwrap() - 210.0).abs() < 1.0,
        "{r}"
    );
    // The same numbers as the text report.
    let line = format!(
        "smallest displacement with worst-case SNAR >= 10: {:.4} um",
        v["min_displacement"].as_f64().unwrap()
    );
    assert!(text.contains(&line), "{text}\n{line}");
    assert!(r["snar_worst_case"].as_f64().unwrap() > 1.0);
}

#[test]
fn simulate_writes_mcap_from_a_start_time() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("run.mcap");
    let s = p.to_str().unwrap();
    ok(&[
        "simulate",
        "--step",
        "1um",
        "--duration",
        "2ms",
        "--start-time",
        "2026-12-16T17:00:00.5Z",
        "-o",
        s,
    ]);
    let bytes = std::fs::read(&p).unwrap();
    let first = mcap::MessageStream::new(&bytes)
        .unwrap()
        .next()
        .unwrap()
        .unwrap();
    // 1797440400 s (`date -u -d 2026-12-16T17:00:00Z +%s`) and half a second.
    assert_eq!(first.log_time, 1_797_440_400_500_000_000);
    let v: serde_json::Value = serde_json::from_slice(&first.data).unwrap();
    assert_eq!(v["t0_ns"].as_u64(), Some(1_797_440_400_500_000_000));
}
