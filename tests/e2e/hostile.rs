//! End-to-end tests of issue 11 (hostile and damaged files): every CRC an MCAP file
//! carries is checked and damage is refused with exit 2 unless `--recover` is given;
//! numbers in plant, controller and FRF files are range-checked where they are read,
//! naming the file, line and key; several outputs are all or nothing; SIGINT and
//! SIGTERM leave no temporary file; an `-o` naming a directory is refused first.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use crate::common::{fails, root, run};

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

/// An MCAP file of /u (a pseudo-random sequence, V) and /y (its first-order response,
/// um) in piezoctl's block layout, 4096 samples at 50 kHz in 256 blocks of 16 per
/// channel, uncompressed chunks of about 4 KiB, every CRC stored.
fn uy_mcap() -> Vec<u8> {
    let mut w = mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(4096))
        .create(std::io::Cursor::new(Vec::new()))
        .expect("writer");
    let sid = w
        .add_schema("piezoctl.Block", "jsonschema", b"{}")
        .expect("schema");
    let md = |unit: &str| [("unit".to_string(), unit.to_string())].into();
    let ids = [
        w.add_channel(sid, "/u", "json", &md("V")).expect("u"),
        w.add_channel(sid, "/y", "json", &md("um")).expect("y"),
    ];
    let mut state = 0x2545_f491_u32;
    let u: Vec<f64> = (0..4096)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 17;
            state ^= state << 5;
            if state & 1 == 1 { 1.0 } else { -1.0 }
        })
        .collect();
    let mut y = vec![0.0; u.len()];
    for k in 1..u.len() {
        y[k] = 0.9 * y[k - 1] + 0.05 * u[k - 1] + 0.01 * ((k * 7919 % 101) as f64 / 101.0 - 0.5);
    }
    for b in 0..256 {
        let t0 = b as u64 * 16 * 20_000;
        for (i, v) in [(0, &u), (1, &y)] {
            let vals: Vec<String> = v[b * 16..b * 16 + 16]
                .iter()
                .map(|x| format!("{x}"))
                .collect();
            let body = format!(
                "{{\"t0_ns\":{t0},\"sample_rate_hz\":50000.0,\"unit\":\"x\",\"values\":[{}]}}",
                vals.join(",")
            );
            let h = mcap::records::MessageHeader {
                channel_id: ids[i],
                sequence: b as u32,
                log_time: t0,
                publish_time: t0,
            };
            w.write_to_known_channel(&h, body.as_bytes())
                .expect("message");
        }
    }
    w.finish().expect("finish");
    w.into_inner().into_inner()
}

fn summary_start(b: &[u8]) -> usize {
    let f = b.len() - 8 - 20;
    u64::from_le_bytes(b[f..f + 8].try_into().expect("8 bytes")) as usize
}

fn identify(p: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "identify",
        s(p),
        "--structure",
        "arx",
        "--nk",
        "1",
        "--json",
    ];
    args.extend_from_slice(extra);
    run(&args)
}

// Issue 11, item 1: each reproducer is refused with exit 2 and a message naming the CRC
// or record at fault; the intact file is read.
#[test]
fn damaged_mcap_files_are_refused_naming_what_is_damaged() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = uy_mcap();
    let p = dir.path().join("rec.mcap");
    std::fs::write(&p, &good).expect("write");
    assert!(identify(&p, &[]).status.success());

    // A one-bit flip in the summary's Channel topic: /u -> ?u.
    let mut flip = good.clone();
    let ss = summary_start(&flip);
    let at = ss
        + flip[ss..]
            .windows(2)
            .position(|w| w == b"/u")
            .expect("/u in the summary");
    flip[at] ^= 0x10;
    let bad = dir.path().join("topic.mcap");
    std::fs::write(&bad, &flip).expect("write");
    let e = fails(&["identify", s(&bad), "--nk", "1"]);
    assert!(
        e.contains("topic.mcap: corrupt or truncated MCAP file: summary CRC mismatch"),
        "{e}"
    );

    // A Header record whose length field says 2^62.
    let mut head = good.clone();
    head[9..17].copy_from_slice(&(1u64 << 62).to_le_bytes());
    std::fs::write(&bad, &head).expect("write");
    let e = fails(&["identify", s(&bad), "--nk", "1"]);
    assert!(
        e.contains("the Header record claims 4611686018427387904 bytes"),
        "{e}"
    );

    // A bit flipped in a sample of a message.
    let mut msg = good.clone();
    let at = msg
        .windows(9)
        .position(|w| w == b"\"values\":")
        .expect("a block")
        + 10;
    msg[at] ^= 0x01;
    std::fs::write(&bad, &msg).expect("write");
    let e = fails(&["identify", s(&bad), "--nk", "1"]);
    assert!(e.contains("data section CRC mismatch"), "{e}");
}

// Issue 11, item 1: the last chunk cut out was read as a shorter record with no
// warning; now it is refused, and --recover reads what precedes the damage with a
// warning that counts what was lost.
#[test]
fn a_cut_out_chunk_is_refused_and_recover_warns_what_was_lost() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = uy_mcap();
    let summary = mcap::Summary::read(&good)
        .expect("summary")
        .expect("present");
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .expect("chunks");
    let mut cut = good[..last.chunk_start_offset as usize].to_vec();
    cut.extend_from_slice(&good[summary_start(&good) - 13..]);
    let p = dir.path().join("cut.mcap");
    std::fs::write(&p, &cut).expect("write");
    let e = fails(&["identify", s(&p), "--nk", "1"]);
    assert!(
        e.contains("cut.mcap: corrupt or truncated MCAP file"),
        "{e}"
    );
    assert!(e.contains("--recover"), "{e}");
    let out = identify(&p, &["--recover"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("warning: "), "{err}");
    assert!(err.contains("--recover: read by a linear scan"), "{err}");
    assert!(
        err.contains("lost: channel /u: 256 in the statistics,"),
        "{err}"
    );
}

fn plant_with(dir: &Path, name: &str, from: &str, to: &str) -> PathBuf {
    let text = std::fs::read_to_string(root().join("data/plant/thesis.toml")).expect("plant");
    assert!(text.contains(from), "{from} in thesis.toml");
    let p = dir.join(name);
    std::fs::write(&p, text.replacen(from, to, 1)).expect("write");
    p
}

fn line_of(p: &Path, needle: &str) -> usize {
    let text = std::fs::read_to_string(p).expect("read");
    text.lines()
        .position(|l| l.contains(needle))
        .expect("the line")
        + 1
}

// Issue 11, items 3 and 4: numbers in plant and controller files are checked where they
// are read; a polynomial of 2001 coefficients no longer hangs.
#[test]
fn plant_and_controller_numbers_out_of_range_are_refused_at_their_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let big: Vec<String> = (0..2001)
        .map(|k| if k == 0 { "1.0".into() } else { "1e-3".into() })
        .collect();
    let text = std::fs::read_to_string(root().join("data/plant/thesis.toml")).expect("plant");
    let den_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("den = "))
        .expect("den")
        .to_string();
    let p = plant_with(
        dir.path(),
        "order.toml",
        &den_line,
        &format!("den = [{}]", big.join(", ")),
    );
    for args in [
        vec!["simulate", "--plant", s(&p)],
        vec!["analyze", s(&p)],
        vec!["tune", "--method", "zn", "--plant", s(&p)],
    ] {
        let cmd = args[0];
        let e = fails(&args);
        assert!(e.contains("order.toml, line"), "{cmd}: {e}");
        assert!(
            e.contains("2001 entries: models of order up to 100 are accepted"),
            "{cmd}: {e}"
        );
    }

    let p = plant_with(dir.path(), "gain.toml", "gain = -1.0", "gain = 5e-324");
    let e = fails(&["tune", "--method", "zn", "--plant", s(&p)]);
    let line = line_of(&p, "gain = 5e-324");
    assert!(
        e.contains(&format!("gain.toml, line {line}, key sensor.gain")),
        "{e}"
    );

    let p = dir.path().join("kp.toml");
    let c =
        std::fs::read_to_string(root().join("data/controllers/zn_pi.toml")).expect("controller");
    let kp_line = c
        .lines()
        .find(|l| l.trim_start().starts_with("kp = "))
        .expect("kp")
        .to_string();
    std::fs::write(&p, c.replacen(&kp_line, "kp = 1e308", 1)).expect("write");
    let e = fails(&["analyze", "--controller", s(&p)]);
    let line = line_of(&p, "kp = 1e308");
    assert!(
        e.contains(&format!("kp.toml, line {line}, key pid.kp")) && e.contains("1e308"),
        "{e}"
    );
}

#[test]
fn an_infinite_disturbance_amplitude_is_refused_at_its_key() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(root().join("data/plant/thesis.toml")).expect("plant");
    let Some(l) = text
        .lines()
        .find(|l| l.trim_start().starts_with("amplitude_mean_um"))
    else {
        // The shipped plant has no [disturbance]: add one.
        let p = dir.path().join("dist.toml");
        std::fs::write(
            &p,
            format!("{text}\n[disturbance]\nfreq_hz = [1.0, 10.0]\namplitude_mean_um = inf\namplitude_sd_um = 0.0\n"),
        )
        .expect("write");
        let e = fails(&["simulate", "--plant", s(&p)]);
        assert!(
            e.contains("dist.toml, line") && e.contains("key disturbance.amplitude_mean_um"),
            "{e}"
        );
        return;
    };
    let p = plant_with(dir.path(), "dist.toml", l, "amplitude_mean_um = inf");
    let e = fails(&["simulate", "--plant", s(&p)]);
    assert!(
        e.contains("dist.toml, line") && e.contains("key disturbance.amplitude_mean_um"),
        "{e}"
    );
}

// Issue 11, items 5 and 6: an -o naming a directory, or a plot into a directory that
// does not exist, is refused before the work; nothing is written.
#[test]
fn outputs_are_checked_first_and_written_all_or_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let a = dir.path().join("a.csv");
    let plot = dir.path().join("full/p.png");
    let sim = ["simulate", "--staircase", "0.25um", "--duration", "20ms"];
    let mut args = sim.to_vec();
    args.extend(["-o", s(&a), "--plot", s(&plot)]);
    let e = fails(&args);
    assert!(e.contains("full"), "{e}");
    assert!(!a.exists(), "a.csv left behind");
    let c = dir.path().join("c.toml");
    let e = fails(&["tune", "--method", "zn", "-o", s(&c), "--plot", s(&plot)]);
    assert!(e.contains("full"), "{e}");
    assert!(!c.exists(), "c.toml left behind");
    let d = dir.path().join("out.csv");
    std::fs::create_dir(&d).expect("mkdir");
    let mut args = sim.to_vec();
    args.extend(["-o", s(&d)]);
    let e = fails(&args);
    assert!(
        e.contains("out.csv is a directory: name a file to write"),
        "{e}"
    );
    assert_eq!(std::fs::read_dir(dir.path()).expect("dir").count(), 1);
    assert_eq!(std::fs::read_dir(&d).expect("dir").count(), 0);
}

fn temporaries(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(".piezoctl-"))
        .collect()
}

// Issue 11, item 5: SIGINT or SIGTERM while a long `simulate -o` writes its output
// leaves no temporary file (and no output); a temporary that a killed run left (its
// pid gone) is removed by the next run that writes there.
#[cfg(unix)]
#[test]
fn a_signal_during_a_long_write_leaves_no_temporary() {
    let dir = tempfile::tempdir().expect("tempdir");
    let stale = dir.path().join(".piezoctl-4194305-AbCdEf.tmp");
    std::fs::write(&stale, "left by a killed run").expect("write");
    for (sig, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGINT, "SIGINT")] {
        let out = dir.path().join(format!("big-{name}.csv"));
        let mut child = Command::new(env!("CARGO_BIN_EXE_piezoctl"))
            .args([
                "simulate",
                "--staircase",
                "0.25um",
                "--duration",
                "4s",
                "-o",
                s(&out),
            ])
            .stderr(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .spawn()
            .expect("spawn");
        // Until the temporary is open or the run has ended (it always ends).
        let mut seen = false;
        loop {
            if temporaries(dir.path())
                .iter()
                .any(|n| n.ends_with(".tmp") && !n.contains("4194305"))
            {
                seen = true;
                break;
            }
            if child.try_wait().expect("wait").is_some() {
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        assert!(
            seen,
            "{name}: the run never had its temporary open (too fast to test?)"
        );
        // SAFETY: signalling the child this test spawned, by its pid.
        unsafe {
            libc::kill(child.id() as libc::pid_t, sig);
        }
        let status = child.wait().expect("wait");
        use std::os::unix::process::ExitStatusExt;
        assert_eq!(status.signal(), Some(sig), "{name}: {status:?}");
        assert!(
            temporaries(dir.path()).is_empty(),
            "{name}: left {:?}",
            temporaries(dir.path())
        );
        assert!(!out.exists(), "{name}: a half-written output");
        assert!(
            !stale.exists(),
            "the stale temporary of a dead pid is removed"
        );
    }
}
