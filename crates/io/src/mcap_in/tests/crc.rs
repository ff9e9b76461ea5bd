//! The data section's CRC hashed by the chunk workers ([`spans`]): intact files read
//! without a pass of their own for it, and every damaged file reads as it did with the
//! streamed check before anything else (the same channels, or the same message).

use super::*;

/// `/u` then `/y`, `n` one-number JSON messages each, written channel after channel so
/// that each chunk (about 2 KiB) holds one channel.
fn channel_by_channel(opts: mcap::WriteOptions, n: u64) -> Vec<u8> {
    let mut w = opts.create(std::io::Cursor::new(Vec::new())).unwrap();
    let sid = w.add_schema("Sample", "jsonschema", b"{}").unwrap();
    let md = |unit: &str| [("unit".to_string(), unit.to_string())].into();
    let ids = [
        w.add_channel(sid, "/u", "json", &md("V")).unwrap(),
        w.add_channel(sid, "/y", "json", &md("um")).unwrap(),
    ];
    for (i, id) in ids.into_iter().enumerate() {
        for k in 0..n {
            let t = 1_000_000 + k * 20_000 + (k * 7 + i as u64) % 900;
            let body = format!("{{\"value\": {}}}", ((k + 3 * i as u64) as f64 * 0.1).sin());
            let h = mcap::records::MessageHeader {
                channel_id: id,
                sequence: k as u32,
                log_time: t,
                publish_time: t,
            };
            w.write_to_known_channel(&h, body.as_bytes()).unwrap();
        }
    }
    w.finish().unwrap();
    w.into_inner().into_inner()
}

fn small_chunks() -> mcap::WriteOptions {
    mcap::WriteOptions::new()
        .compression(None)
        .chunk_size(Some(2048))
}

/// A read's channels as bits and how, or the error's full text.
type Outcome = std::result::Result<(Vec<(Channel, Vec<u64>)>, How), String>;

/// What reading `p` gives, with the CRC hashed by the workers (`hashed`) or streamed
/// first, and the streamed checks it made.
fn outcome(p: &std::path::Path, only: Option<&[&str]>, hashed: bool) -> (Outcome, usize) {
    let before = integrity::STREAMED.with(|n| n.get());
    let r = read_how_as(p, None, only, false, hashed)
        .map(|(ch, _, how)| (bits(&ch), how))
        .map_err(|e| {
            let mut s = e.to_string();
            let mut c = std::error::Error::source(&e);
            while let Some(x) = c {
                s.push_str(&format!(": {x}"));
                c = x.source();
            }
            s
        });
    (r, integrity::STREAMED.with(|n| n.get()) - before)
}

/// Reads of `bytes` with the CRC hashed and streamed first agree; the hashed one's
/// result, and whether it streamed.
fn agree(bytes: &[u8], only: Option<&[&str]>, what: &str) -> (Result<How, String>, bool) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("d.mcap");
    std::fs::write(&p, bytes).unwrap();
    let (hashed, streamed) = outcome(&p, only, true);
    let (first, _) = outcome(&p, only, false);
    assert_eq!(hashed, first, "{what}");
    (hashed.map(|(_, how)| how), streamed > 0)
}

#[test]
fn intact_indexed_files_are_not_streamed_for_their_data_crc() {
    let u_only: &[&str] = &["/u"];
    let files = [
        (channel_by_channel(small_chunks(), 400), None),
        (channel_by_channel(small_chunks(), 400), Some(u_only)),
        (
            channel_by_channel(
                small_chunks().compression(Some(mcap::Compression::Zstd)),
                400,
            ),
            Some(u_only),
        ),
        (uy_file(chunked()), None),
        (
            uy_file(chunked().compression(Some(mcap::Compression::Zstd))),
            None,
        ),
    ];
    for (k, (b, only)) in files.iter().enumerate() {
        let summary = mcap::Summary::read(b).unwrap().unwrap();
        assert!(summary.chunk_indexes.len() > 4, "file {k}");
        let (r, streamed) = agree(b, *only, &format!("file {k}"));
        assert_eq!(r, Ok(How::Indexed), "file {k}");
        assert!(!streamed, "file {k}: the data section was streamed");
    }
    // Without a data section CRC there is nothing to check either way.
    let b = channel_by_channel(small_chunks().calculate_data_section_crc(false), 100);
    assert_eq!(agree(&b, None, "no CRC"), (Ok(How::Indexed), false));
    // A linear file keeps its streamed check.
    let b = channel_by_channel(small_chunks().emit_chunk_indexes(false), 100);
    assert_eq!(agree(&b, None, "linear"), (Ok(How::Linear), true));
}

/// Positions of the message index records between chunks and of the chunks of `/y`.
fn message_indexes_and_y_chunks(b: &[u8]) -> (Vec<usize>, Vec<(usize, usize)>) {
    let summary = mcap::Summary::read(b).unwrap().unwrap();
    let mut indexes = Vec::new();
    let mut y = Vec::new();
    for ci in &summary.chunk_indexes {
        indexes.extend(ci.message_index_offsets.values().map(|&o| o as usize));
        if ci.message_index_offsets.keys().all(|&id| id == 2) {
            let a = ci.chunk_start_offset as usize;
            y.push((a, a + ci.chunk_length as usize));
        }
    }
    (indexes, y)
}

#[test]
fn a_flipped_byte_in_a_message_index_or_an_unread_chunk_is_a_data_crc_mismatch() {
    let b = channel_by_channel(small_chunks(), 400);
    let (indexes, y_chunks) = message_indexes_and_y_chunks(&b);
    assert!(indexes.len() > 8 && y_chunks.len() > 4);
    let mismatch =
        "d.mcap: corrupt or truncated MCAP file: data section CRC mismatch (DataEnd says";
    // Inside a message index record (its entries), between two chunks: the indexed read
    // does not use it, only the data section's CRC covers it.
    for &at in [indexes[1], indexes[indexes.len() / 2]].iter() {
        let mut bad = b.clone();
        bad[at + 9 + 2 + 4 + 3] ^= 0x04;
        let (r, streamed) = agree(&bad, None, "message index");
        let e = r.unwrap_err();
        assert!(e.contains(mismatch) && e.contains("--recover"), "{e}");
        assert!(streamed);
    }
    // Inside a chunk of /y, when only /u is read.
    let (a, z) = y_chunks[y_chunks.len() / 2];
    let mut bad = b.clone();
    bad[(a + z) / 2] ^= 0x20;
    let (r, _) = agree(&bad, Some(&["/u"]), "unread chunk");
    let e = r.unwrap_err();
    assert!(e.contains(mismatch), "{e}");
    // Before the first chunk (the Header's library string), and in the last span.
    for at in [12, b.len() - summary_start_of(&b).1 - 16] {
        let mut bad = b.clone();
        bad[at] ^= 0x01;
        let e = agree(&bad, None, "head or tail").0.unwrap_err();
        assert!(e.contains("CRC mismatch") || e.contains("Header"), "{e}");
    }
}

/// The summary's start, and the bytes from it to the end of the file.
fn summary_start_of(b: &[u8]) -> (usize, usize) {
    let s = summary_start(b);
    (s, b.len() - s)
}

/// One flipped bit at positions all over a file: the hashed read gives exactly what the
/// read with the streamed check first gives (channels or message), whether the whole
/// file is read or only `/u`, and whatever the byte is (record lengths, chunk indexes,
/// message data, message indexes, the DataEnd record, chunk indexes the summary CRC
/// does not cover).
#[test]
fn a_flipped_bit_anywhere_reads_as_with_the_streamed_check_first() {
    for b in [
        channel_by_channel(small_chunks(), 120),
        channel_by_channel(
            small_chunks().compression(Some(mcap::Compression::Zstd)),
            120,
        ),
        // Damage in the chunk indexes reaches the reader (and the plan of the pieces).
        channel_by_channel(small_chunks().calculate_summary_section_crc(false), 120),
    ] {
        let step = (b.len() / 700).max(1);
        for at in (0..b.len()).step_by(step) {
            for (bit, only) in [(0x01u8, None), (0x80, Some(&["/u"][..]))] {
                let mut bad = b.clone();
                bad[at] ^= bit;
                let what = format!("bit {bit:#x} at byte {at} of {}", b.len());
                let _ = agree(&bad, only, &what);
            }
        }
    }
}
