use super::*;
use crate::mcap_out::{Layout, Signal, encode};

#[test]
fn rate_flag_checks() {
    let p = Path::new("r.csv");
    assert!(check_rate_flag(p, 1e-3).is_ok() && check_rate_flag(p, 1e9).is_ok());
    for bad in [9.9e-4, 1.000001e9, 1e300, f64::NAN] {
        assert!(check_rate_flag(p, bad).is_err(), "{bad}");
    }
    assert_eq!(agree_rate(p, None, 5e4, "x").unwrap(), 5e4);
    assert_eq!(
        agree_rate(p, Some(5e4 * (1.0 + 9e-7)), 5e4, "x").unwrap(),
        5e4
    );
    let e = agree_rate(p, Some(5.0), 5e4, "time stamps in column t")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("--sample-rate 5 Hz disagrees with the time stamps in column t (50000 Hz)"),
        "{e}"
    );
}

#[test]
fn read_io_decodes_only_named_channels_and_messages_list_the_rest() {
    let v: Vec<f64> = (0..500).map(|k| (k as f64 * 0.1).sin()).collect();
    let sig = |topic| Signal {
        topic,
        unit: "V",
        quantity: "x",
        values: &v,
    };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("three.mcap");
    let bytes = encode(&[sig("/u"), sig("/y"), sig("/z")], 1e3, Layout::Block(100)).unwrap();
    std::fs::write(&p, bytes).unwrap();
    let all = Record::read_io(&p, None, None, None, None).unwrap();
    assert_eq!(all.channels.len(), 3);
    let e = all.select(None, None).unwrap_err().to_string();
    assert!(
        e.contains("3 channels") && e.contains("/z (500 samples"),
        "{e}"
    );
    let two = Record::read_io(&p, None, None, Some("u"), Some("/y")).unwrap();
    assert_eq!(two.channels.len(), 2);
    assert_eq!(two.skipped[0].name, "/z");
    let pair = two.select(Some("u"), Some("/y")).unwrap();
    assert_eq!((pair.data.len(), pair.notes.len()), (500, 0));
    let e = two.find("/w", "--input-channel").unwrap_err().to_string();
    assert!(
        e.contains("no channel `/w`") && e.contains("/z (not read"),
        "{e}"
    );
    // One name given: every channel is needed to tell which is the other.
    let one = Record::read_io(&p, None, None, Some("/u"), None).unwrap();
    assert_eq!(one.channels.len(), 3);
}

#[test]
fn choosing_two_channels_says_which_were_left_out() {
    let ch = |name: &str| Channel {
        name: name.into(),
        unit: None,
        sample_rate_hz: 1e3,
        t0_s: 1.7e9,
        t0_ns: Some(1_700_000_000_000_000_000),
        values: vec![0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
        stamps_s: None,
    };
    let rec = Record {
        path: "r.mcap".into(),
        channels: vec![ch("/u"), ch("/y")],
        skipped: vec![Skipped {
            name: "/rosout".into(),
            why: "not numeric: rcl_interfaces/msg/Log".into(),
        }],
        notes: Vec::new(),
        nominal_rate_hz: None,
        physical_rate: true,
    };
    let p = rec.select(None, None).unwrap();
    assert_eq!(
        p.notes[1],
        "left out: /rosout (not numeric: rcl_interfaces/msg/Log)"
    );
    let e = rec
        .find("rosout", "--output-channel")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("`rosout` (from --output-channel) is not numeric"),
        "{e}"
    );
    // Log times since 1970 at 100 kHz, /y 3 samples late: exact in ns, while the
    // f64 seconds (0.24 us apart there) make it 2.98 samples, "not aligned".
    let mut late = rec.clone();
    let t0_ns = 1_718_000_000_123_456_789u64;
    for (c, t) in late.channels.iter_mut().zip([t0_ns, t0_ns + 30_000]) {
        c.sample_rate_hz = 100e3;
        c.t0_ns = Some(t);
        c.t0_s = t as f64 * 1e-9;
    }
    let f64_offset = (late.channels[1].t0_s - late.channels[0].t0_s) * 100e3;
    assert!((f64_offset - 3.0).abs() > 0.01, "{f64_offset}");
    let p = late.select(None, None).unwrap();
    assert!(
        p.notes[2].contains("/y starts 3 samples after /u"),
        "{:?}",
        p.notes
    );
    // Moving the samples pairs them as copying does (dropped start, common length).
    late.channels[0].values = (0..9).map(f64::from).collect();
    late.channels[1].values = (10..16).map(f64::from).collect();
    let copied = late.select(None, None).unwrap();
    let moved = late.into_selected(None, None).unwrap();
    assert_eq!(copied.data.u(), &[3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
    assert_eq!(copied.data.y(), &[10.0, 11.0, 12.0, 13.0, 14.0, 15.0]);
    assert_eq!((moved.data, moved.notes), (copied.data, copied.notes));
}

#[test]
fn csv_records_take_the_time_column_in_its_unit_and_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.csv");
    std::fs::write(
        &p,
        "# made by hand\ntime [ms],u [V],y [um]\n0,1,0\n0.02,2,1\n\n0.04,1,2\n",
    )
    .unwrap();
    let rec = Record::read(&p, None, None).unwrap();
    let names: Vec<(&str, Option<&str>)> = rec
        .channels
        .iter()
        .map(|c| (c.name.as_str(), c.unit.as_deref()))
        .collect();
    assert_eq!(names, [("u", Some("V")), ("y", Some("um"))]);
    assert_eq!(rec.channels[0].sample_rate_hz, 50e3);
    assert_eq!(rec.channels[1].values, [0.0, 1.0, 2.0]);
    // The file's own line numbers, the comment and the blank line counted.
    std::fs::write(&p, "# note\ntime_s,u\n\n0,1\n0.00002,2\n0.0001,3\n").unwrap();
    let e = Record::read(&p, None, None).unwrap_err().to_string();
    assert!(
        e.contains("r.csv, line 5: non-uniform time stamps in column time_s: this sample is")
            && e.contains("at most 10.000 % is accepted"),
        "{e}"
    );
    // Without a time column the rate is --sample-rate's; without either, none.
    std::fs::write(&p, "u,y\n1,0\n2,1\n").unwrap();
    let rec = Record::read(&p, None, None).unwrap();
    assert!(!rec.physical_rate);
    assert!(rec.notes[0].starts_with(NO_RATE), "{:?}", rec.notes);
    let e = rec.find("v", "--input-channel").unwrap_err().to_string();
    assert!(e.contains("u (2 samples at no stated rate)"), "{e}");
    let rec = Record::read(&p, None, Some(1e3)).unwrap();
    assert_eq!(rec.channels.len(), 2);
    assert!(rec.physical_rate && rec.notes.is_empty());
}

#[test]
fn jittered_csv_stamps_go_on_a_grid_and_drift_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("j.csv");
    // 1 kHz with +-3 % jitter (a fixed pattern); 200 samples.
    let jit = |k: usize| [0.03, -0.03, 0.01, -0.02, 0.0][k % 5];
    let mut text = String::from("t,u,y\n");
    for k in 0..200 {
        text.push_str(&format!(
            "{},{},{}\n",
            (k as f64 + jit(k)) * 1e-3,
            k % 7,
            k % 3
        ));
    }
    std::fs::write(&p, &text).unwrap();
    let rec = Record::read(&p, None, None).unwrap();
    assert_eq!(rec.channels[0].sample_rate_hz, 1e3);
    let sel = rec.select(None, None).unwrap();
    assert_eq!(sel.data.len(), 200);
    let note = sel
        .notes
        .iter()
        .find(|n| n.contains("uniform grid"))
        .unwrap();
    assert!(
        note.contains("at 1000 Hz") && note.contains("u max 3.200 %"),
        "{note}"
    );
    // A nominal rate 1 % off drifts 2 periods over the record: refused.
    let e = Record::read(&p, None, Some(1010.0))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("non-uniform time stamps in column t") && e.contains("uniform grid at 1010 Hz"),
        "{e}"
    );
}
