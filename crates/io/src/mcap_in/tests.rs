use super::*;

mod crc;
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
        got.push(read_how(&p, None, None, false).unwrap());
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

/// An MCAP file of channels /u and /y, 4096 JSON blocks of 16 samples each... written by
/// the `mcap` crate with `opts` (chunks of about 4 KiB when chunked).
fn uy_file(opts: mcap::WriteOptions) -> Vec<u8> {
    let mut w = opts.create(std::io::Cursor::new(Vec::new())).unwrap();
    let sid = w.add_schema("piezoctl.Block", "jsonschema", b"{}").unwrap();
    let md = |unit: &str| [("unit".to_string(), unit.to_string())].into();
    let ids = [
        w.add_channel(sid, "/u", "json", &md("V")).unwrap(),
        w.add_channel(sid, "/y", "json", &md("um")).unwrap(),
    ];
    for k in 0..256u64 {
        let t0 = k * 16 * 20_000;
        for (i, gain) in [(0, 1.0), (1, -2.0)] {
            let vals: Vec<String> = (0..16)
                .map(|j| format!("{}", gain * ((k * 16 + j) as f64 * 0.01).sin()))
                .collect();
            let body = format!(
                "{{\"t0_ns\":{t0},\"sample_rate_hz\":50000.0,\"unit\":\"x\",\"values\":[{}]}}",
                vals.join(",")
            );
            let h = mcap::records::MessageHeader {
                channel_id: ids[i],
                sequence: k as u32,
                log_time: t0,
                publish_time: t0,
            };
            w.write_to_known_channel(&h, body.as_bytes()).unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn chunked() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(4096))
}

/// Read `bytes` as a file; the error's full text, or `Ok` with what was read.
fn try_read(bytes: &[u8]) -> std::result::Result<(Vec<Channel>, How), String> {
    try_read_with(bytes, false)
}

fn try_read_with(bytes: &[u8], recover: bool) -> std::result::Result<(Vec<Channel>, How), String> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.mcap");
    std::fs::write(&p, bytes).unwrap();
    read_how(&p, None, None, recover)
        .map(|(ch, _, how)| (ch, how))
        .map_err(|e| {
            let mut s = e.to_string();
            let mut c = std::error::Error::source(&e);
            while let Some(x) = c {
                s.push_str(&format!(": {x}"));
                c = x.source();
            }
            s
        })
}

fn summary_start(bytes: &[u8]) -> usize {
    let f = bytes.len() - 8 - 20;
    u64::from_le_bytes(bytes[f..f + 8].try_into().unwrap()) as usize
}

#[test]
fn intact_files_read_in_full_every_way() {
    for opts in [
        chunked(),
        chunked().compression(Some(mcap::Compression::Zstd)),
        mcap::WriteOptions::new().use_chunks(false),
        chunked()
            .emit_summary_records(false)
            .emit_summary_offsets(false)
            .emit_chunk_indexes(false)
            .emit_statistics(false),
    ] {
        let (ch, _) = try_read(&uy_file(opts)).unwrap();
        assert_eq!(ch.len(), 2);
        assert_eq!(ch[0].values.len(), 4096);
    }
}

// Issue 11, item 1: a one-bit flip in a summary Channel record's topic (/u -> ?u)
// swapped input and output; the Footer's summary CRC covers it.
#[test]
fn a_flipped_topic_in_the_summary_is_refused() {
    let mut b = uy_file(chunked());
    let s = summary_start(&b);
    let at = s + b[s..].windows(2).position(|w| w == b"/u").unwrap();
    b[at] ^= 0x10; // '/' (0x2f) -> '?' (0x3f)
    assert_eq!(b[at], b'?');
    let e = try_read(&b).unwrap_err();
    assert!(
        e.contains("d.mcap: corrupt or truncated MCAP file: summary CRC mismatch"),
        "{e}"
    );
    assert!(e.contains("--recover"), "{e}");
}

// Issue 11, item 1: a file with its last chunk cut out gave a model from 3047 of its
// 4096 samples; now refused, and --recover reads it with a warning naming the loss.
#[test]
fn a_file_with_its_last_chunk_cut_out_is_refused_or_recovered_with_a_warning() {
    let b = uy_file(chunked());
    let summary = mcap::Summary::read(&b).unwrap().unwrap();
    let last = summary
        .chunk_indexes
        .iter()
        .max_by_key(|c| c.chunk_start_offset)
        .unwrap();
    let (from, to) = (
        last.chunk_start_offset as usize,
        (last.chunk_start_offset + last.chunk_length) as usize,
    );
    // The chunk and the message indexes after it, up to the DataEnd record.
    let data_end = summary_start(&b) - 13;
    let mut cut = b[..from].to_vec();
    cut.extend_from_slice(&b[data_end..]);
    assert!(to <= data_end);
    let e = try_read(&cut).unwrap_err();
    assert!(e.contains("corrupt or truncated MCAP file"), "{e}");
    let (ch, how) = try_read_with(&cut, true).unwrap();
    assert_eq!(how, How::Recovered);
    assert!(ch[0].values.len() < 4096);
    let w = take_warnings().join("\n");
    assert!(w.contains("--recover: read by a linear scan"), "{w}");
    assert!(w.contains("lost: channel /u: 256 in the statistics"), "{w}");
}

// Issue 11, item 1: a bit flip in a message of an unchunked file with a data CRC was
// accepted; the DataEnd record's CRC covers it.
#[test]
fn a_flipped_bit_in_an_unchunked_message_is_refused() {
    let mut b = uy_file(mcap::WriteOptions::new().use_chunks(false));
    let at = b.windows(8).position(|w| w == b"\"values\"").unwrap() + 12;
    b[at] ^= 0x01;
    let e = try_read(&b).unwrap_err();
    assert!(e.contains("data section CRC mismatch"), "{e}");
}

// Issue 11, item 1: a Header record whose length field says 2^62 was accepted.
#[test]
fn a_header_claiming_2_to_the_62_bytes_is_refused() {
    let mut b = uy_file(chunked());
    b[9..17].copy_from_slice(&(1u64 << 62).to_le_bytes());
    let e = try_read(&b).unwrap_err();
    assert!(
        e.contains("the Header record claims 4611686018427387904 bytes"),
        "{e}"
    );
}

// Issue 11, item 1: damage in a chunk reads "chunk CRC mismatch", not "not valid JSON"
// (a file without a data section CRC, so that the chunk's own CRC is what catches it).
#[test]
fn damage_in_a_chunk_is_a_chunk_crc_mismatch_not_a_decoding_error() {
    let mut b = uy_file(chunked().calculate_data_section_crc(false));
    let at = b.windows(8).position(|w| w == b"\"values\"").unwrap();
    b[at + 9] = b'#'; // `"values":[` -> `"values":#`: not JSON
    let e = try_read(&b).unwrap_err();
    assert!(e.contains("chunk CRC mismatch in the chunk at byte"), "{e}");
    assert!(!e.contains("JSON"), "{e}");
}

// The Statistics record's counts must be those read (a summary without a CRC, so the
// count itself is what disagrees).
#[test]
fn statistics_that_disagree_with_the_chunks_are_refused() {
    let mut b = uy_file(chunked().calculate_summary_section_crc(false));
    let summary = mcap::Summary::read(&b).unwrap().unwrap();
    let n = summary.stats.as_ref().unwrap().channel_message_counts[&1];
    let s = summary_start(&b);
    let mut pat = 1u16.to_le_bytes().to_vec();
    pat.extend_from_slice(&n.to_le_bytes());
    let at = s
        + b[s..]
            .windows(10)
            .position(|w| w == pat.as_slice())
            .unwrap()
        + 2;
    b[at..at + 8].copy_from_slice(&(n + 1).to_le_bytes());
    let e = try_read(&b).unwrap_err();
    assert!(
        e.contains("the Statistics record and the chunks disagree: channel /u: 257 in the statistics, 256 read"),
        "{e}"
    );
}

// Issue 11, item 4: a block with sample_rate_hz = 1e-300 made a model with ts_s = 1e300.
#[test]
fn a_block_rate_outside_1_mhz_to_1_ghz_is_refused() {
    let b = uy_file(chunked().compression(None));
    let text = b"\"sample_rate_hz\":50000.0";
    let mut bad = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i..].starts_with(text) {
            bad.extend_from_slice(b"\"sample_rate_hz\":1e-300e");
            i += text.len();
        } else {
            bad.push(b[i]);
            i += 1;
        }
    }
    // Same lengths (24 bytes), so only the CRCs are wrong: write it without them.
    assert_eq!(bad.len(), b.len());
    let clean = uy_file(
        chunked()
            .calculate_chunk_crcs(false)
            .calculate_data_section_crc(false)
            .calculate_summary_section_crc(false),
    );
    let mut bad2 = Vec::new();
    let mut i = 0;
    while i < clean.len() {
        if clean[i..].starts_with(text) {
            bad2.extend_from_slice(b"\"sample_rate_hz\":1e-3000");
            i += text.len();
        } else {
            bad2.push(clean[i]);
            i += 1;
        }
    }
    let e = try_read(&bad2).unwrap_err();
    assert!(
        e.contains("outside the sample rates accepted, 1 mHz to 1 GHz"),
        "{e}"
    );
    assert!(try_read(&bad).unwrap_err().contains("CRC mismatch"));
}

/// A channel with its samples as bits, for comparing reads (NaN included).
fn bits(ch: &[Channel]) -> Vec<(Channel, Vec<u64>)> {
    ch.iter()
        .map(|c| {
            let v = c.values.iter().map(|x| x.to_bits()).collect();
            let mut c = c.clone();
            c.values.clear();
            (c, v)
        })
        .collect()
}

/// The chunks decoded on every core read exactly what the streaming chunk reader reads:
/// the shipped record (blocks, 20 chunks), blocks with nulls and per-sample messages.
#[test]
fn chunks_decoded_on_every_core_read_as_the_streaming_reader() {
    let dir = tempfile::tempdir().unwrap();
    let mut u: Vec<f64> = (0..40_000)
        .map(|k| (k as f64 * 0.37).sin() * 1e-3)
        .collect();
    u[7] = f64::NAN;
    let y: Vec<f64> = u.iter().map(|v| v * 3.0 + 1e-9).collect();
    let mut files = vec![
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/records/ident.mcap"),
    ];
    for (name, layout) in [
        ("b.mcap", Layout::Block(1000)),
        ("s.mcap", Layout::PerSample),
    ] {
        let p = dir.path().join(name);
        std::fs::write(&p, encode(&signals(&u, &y), 50e3, layout).unwrap()).unwrap();
        files.push(p);
    }
    for p in &files {
        let fast = read_how(p, None, None, false).unwrap();
        chunks::STREAM_ALL.store(true, std::sync::atomic::Ordering::Relaxed);
        let streamed = read_how(p, None, None, false);
        chunks::STREAM_ALL.store(false, std::sync::atomic::Ordering::Relaxed);
        let streamed = streamed.unwrap();
        assert_eq!(fast.2, How::Indexed, "{}", p.display());
        assert_eq!(bits(&fast.0), bits(&streamed.0), "{}", p.display());
        assert_eq!(fast.1, streamed.1);
        let n = fast.0[0].values.len();
        assert!(n == 1 << 19 || n == u.len(), "{n}");
    }
}
