use super::*;
use crate::mcap_out::{Layout, Signal, encode};

fn signals<'a>(u: &'a [f64], y: &'a [f64]) -> [Signal<'a>; 2] {
    [
        Signal {
            topic: "/u",
            unit: "V",
            quantity: "u",
            values: u,
        },
        Signal {
            topic: "/y",
            unit: "um",
            quantity: "y",
            values: y,
        },
    ]
}

fn uy() -> (Vec<f64>, Vec<f64>) {
    let u: Vec<f64> = (0..3000).map(|k| (k as f64 * 0.01).sin()).collect();
    let y: Vec<f64> = u.iter().map(|v| 2.0 * v).collect();
    (u, y)
}

#[test]
fn block_layout_round_trip_with_the_writer_and_truncation() {
    let (u, y) = uy();
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("r.mcap");
    std::fs::write(
        &p,
        encode(&signals(&u, &y), 50e3, Layout::Block(1000)).unwrap(),
    )
    .unwrap();
    let (ch, skipped) = read(&p, None, None).unwrap();
    assert_eq!(ch.len(), 2);
    assert!(skipped.is_empty());
    assert_eq!(ch[0].values, u);
    assert_eq!(ch[1].unit.as_deref(), Some("um"));
    assert_eq!(ch[1].sample_rate_hz, 50e3);
    // Only the named channel is decoded; the other is listed as not read.
    let (ch, skipped) = read(&p, None, Some(&["y"])).unwrap();
    assert_eq!((ch.len(), ch[0].name.as_str()), (1, "/y"));
    assert_eq!(skipped[0].name, "/u");
    assert!(skipped[0].why.contains("not read"), "{}", skipped[0].why);
    // Truncated anywhere: an error naming the file, no panic.
    let bytes = std::fs::read(&p).unwrap();
    for cut in [
        0,
        4,
        8,
        100,
        bytes.len() / 2,
        bytes.len() - 9,
        bytes.len() - 1,
    ] {
        std::fs::write(&p, &bytes[..cut]).unwrap();
        let e = format!("{:#}", read(&p, None, None).unwrap_err());
        assert!(e.contains("r.mcap"), "{e}");
        assert!(e.contains("corrupt or truncated"), "cut {cut}: {e}");
    }
    std::fs::write(&p, b"time_s,u\n0,1\n").unwrap();
    let e = format!("{:#}", read(&p, None, None).unwrap_err());
    assert!(e.contains("not an MCAP file"), "{e}");
}

#[test]
fn indexed_and_linear_reads_agree() {
    let (u, y) = uy();
    let dir = tempfile::tempdir().unwrap();
    let mut got = Vec::new();
    // Per-sample JSON with small chunks: many chunk indexes.
    for (name, summary) in [("indexed.mcap", true), ("plain.mcap", false)] {
        let mut w = mcap::WriteOptions::new()
            .chunk_size(Some(4096))
            .emit_summary_records(summary)
            .emit_summary_offsets(summary)
            .emit_message_indexes(summary)
            .emit_chunk_indexes(summary)
            .emit_statistics(summary)
            .create(std::io::Cursor::new(Vec::new()))
            .unwrap();
        let sid = w.add_schema("s", "jsonschema", b"{}").unwrap();
        let md = |unit: &str| [("unit".to_string(), unit.to_string())].into();
        let ids = [
            w.add_channel(sid, "/u", "json", &md("V")).unwrap(),
            w.add_channel(sid, "/y", "json", &md("um")).unwrap(),
            w.add_channel(sid, "/log", "json", &md("")).unwrap(),
        ];
        for k in 0..u.len() {
            let t = 20_000 * k as u64;
            for (i, v) in [(0, u[k]), (1, y[k])] {
                let h = mcap::records::MessageHeader {
                    channel_id: ids[i],
                    sequence: k as u32,
                    log_time: t,
                    publish_time: t,
                };
                w.write_to_known_channel(&h, format!("{{\"value\":{v}}}").as_bytes())
                    .unwrap();
            }
            if k % 1000 == 0 {
                let h = mcap::records::MessageHeader {
                    channel_id: ids[2],
                    sequence: 0,
                    log_time: t,
                    publish_time: t,
                };
                w.write_to_known_channel(&h, br#"{"text":"hello"}"#)
                    .unwrap();
            }
        }
        w.finish().unwrap();
        let p = dir.path().join(name);
        std::fs::write(&p, w.into_inner().into_inner()).unwrap();
        got.push(read_how(&p, None, None).unwrap());
    }
    assert_eq!(got[0].2, How::Indexed);
    assert_eq!(got[1].2, How::Linear);
    assert_eq!((&got[0].0, &got[0].1), (&got[1].0, &got[1].1));
    let (ch, skipped, _) = &got[0];
    assert_eq!(ch[0].values, u);
    assert_eq!(ch[1].values, y);
    assert_eq!(ch[0].sample_rate_hz, 50_000.0);
    assert_eq!(skipped.len(), 1);
    assert!(skipped[0].why.contains("no field `value`"), "{:?}", skipped);
}
