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

/// The messages of an MCAP file, in file order.
fn messages(bytes: &[u8]) -> Vec<mcap::Message<'_>> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(|m| m.unwrap())
        .collect()
}

/// What Foxglove's plot panel needs to draw a channel as a time series out of the box:
/// one message per sample, stamped at the sample's time (`period_ns` apart from
/// `t0_ns`), whose JSON has a number at `.value` (the path a user types), messages in
/// time order in the file, and a jsonschema that says so.
fn assert_plottable(msgs: &[mcap::Message<'_>], topic: &str, n: usize, t0_ns: u64, period_ns: u64) {
    let mine: Vec<_> = msgs.iter().filter(|m| m.channel.topic == topic).collect();
    assert_eq!(mine.len(), n, "{topic}: one message per sample");
    for (k, m) in mine.iter().enumerate() {
        assert_eq!(
            m.log_time,
            t0_ns + k as u64 * period_ns,
            "{topic}: sample {k}"
        );
        let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
        assert!(v["value"].is_number(), "{topic}: sample {k}: {v}");
    }
    assert!(
        msgs.windows(2).all(|w| w[0].log_time <= w[1].log_time),
        "time order"
    );
    let schema = mine[0].channel.schema.as_ref().unwrap();
    assert_eq!(schema.encoding, "jsonschema");
    let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
    assert_eq!(s["properties"]["value"]["type"], "number");
    assert_eq!(mine[0].channel.message_encoding, "json");
    assert_eq!(mine[0].channel.metadata["layout"], "sample");
}

#[test]
fn excite_writes_a_layout_foxglove_plots_from_a_start_time() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("s.mcap");
    let s = p.to_str().unwrap();
    // The default layout, with no layout flag.
    ok(&[
        "excite",
        "--signal",
        "sine",
        "--samples",
        "500",
        "--start-time",
        "2026-12-16T17:00:00Z",
        "-o",
        s,
    ]);
    let bytes = std::fs::read(&p).unwrap();
    // `date -u -d 2026-12-16T17:00:00Z +%s` = 1797440400; 50 kHz: 20 us apart.
    assert_plottable(
        &messages(&bytes),
        "/u",
        500,
        1_797_440_400_000_000_000,
        20_000,
    );
    // The flag of earlier releases gives the same file.
    let old = dir.path().join("old.mcap");
    ok(&[
        "excite",
        "--signal",
        "sine",
        "--samples",
        "500",
        "--start-time",
        "2026-12-16T17:00:00Z",
        "--mcap-per-sample",
        "-o",
        old.to_str().unwrap(),
    ]);
    assert_eq!(std::fs::read(&old).unwrap(), bytes);
    // Blocks on request: 1000 samples a message, read back to the same samples.
    let blk = dir.path().join("blk.mcap");
    ok(&[
        "excite",
        "--signal",
        "sine",
        "--samples",
        "2500",
        "--mcap-layout",
        "block",
        "-o",
        blk.to_str().unwrap(),
    ]);
    let bb = std::fs::read(&blk).unwrap();
    let bm = messages(&bb);
    assert_eq!(bm.len(), 3);
    assert_eq!(bm[0].channel.metadata["layout"], "block");
    let per = dir.path().join("per.mcap");
    ok(&[
        "excite",
        "--signal",
        "sine",
        "--samples",
        "2500",
        "-o",
        per.to_str().unwrap(),
    ]);
    let a = json(&["noise", blk.to_str().unwrap(), "--json"]);
    let b = json(&["noise", per.to_str().unwrap(), "--json"]);
    // The same samples read from either layout: the same analysis to the bit.
    for key in ["noise_amplitude", "reference_amplitude", "reference_f_hz"] {
        assert_eq!(
            a["records"][0][key], b["records"][0][key],
            "{key}: {a}\n{b}"
        );
    }
    assert!(a["records"][0]["reference_amplitude"].as_f64().unwrap() > 5.0);
    // A bad start time or layout: exit 2, the flag and the expected form named, no file.
    let bad = dir.path().join("b.mcap");
    for (flag, value, expect) in [
        ("--start-time", "2026-12-16", "2026-12-16T17:00:00Z"),
        ("--mcap-layout", "blocks", "sample"),
    ] {
        let out = crate::common::run(&["excite", flag, value, "-o", bad.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag) && err.contains(expect), "{err}");
        assert!(!bad.exists());
    }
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
fn simulate_writes_a_layout_foxglove_plots_from_a_start_time() {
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
    let msgs = messages(&bytes);
    // 1797440400 s (`date -u -d 2026-12-16T17:00:00Z +%s`) and half a second; 2 ms at
    // 50 kHz is 100 samples (and the sample at t = 0).
    let t0 = 1_797_440_400_500_000_000;
    let topics: std::collections::BTreeSet<&str> =
        msgs.iter().map(|m| m.channel.topic.as_str()).collect();
    assert!(
        topics.contains("/position") && topics.contains("/voltage"),
        "{topics:?}"
    );
    let n = msgs
        .iter()
        .filter(|m| m.channel.topic == "/position")
        .count();
    assert!((100..=102).contains(&n), "{n} samples");
    for t in &topics {
        assert_plottable(&msgs, t, n, t0, 20_000);
    }
    // Blocks on request, from the same start.
    let b = dir.path().join("blk.mcap");
    ok(&[
        "simulate",
        "--step",
        "1um",
        "--duration",
        "2ms",
        "--start-time",
        "2026-12-16T17:00:00.5Z",
        "--mcap-layout",
        "block",
        "-o",
        b.to_str().unwrap(),
    ]);
    let bb = std::fs::read(&b).unwrap();
    let first = &messages(&bb)[0];
    assert_eq!(first.log_time, t0);
    let v: serde_json::Value = serde_json::from_slice(&first.data).unwrap();
    assert_eq!(v["t0_ns"].as_u64(), Some(t0));
}
