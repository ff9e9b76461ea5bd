//! MCAP recordings: piezoctl's block layout, one JSON message per sample, and ROS 2
//! `std_msgs/msg/Float64`, `Float32` and `Float64MultiArray` in CDR (`decode` and `cdr`
//! say how each is decoded and timed); chunks uncompressed or compressed with zstd or lz4.
//!
//! # Reading without loading the file
//!
//! The file is read with ordinary seeks and reads, never loaded whole nor memory-mapped
//! (so a file truncated while it is being read is an I/O error, not a crash):
//!
//! 1. The footer, then the summary section it points to: channels, schemas, statistics
//!    and the chunk indexes.
//! 2. With chunk indexes, the chunks in file order, each streamed from the file and
//!    decompressed record by record; chunks that hold none of the channels being
//!    decoded (by their message indexes) are not read at all, and other channels'
//!    messages are passed over.
//! 3. Without a summary or chunk indexes (files written without them, or truncated
//!    ones), or when the statistics count messages that the chunks do not hold, a
//!    linear scan from the start, streaming one record at a time.
//!
//! Memory is the decoded samples of the selected channels plus one record and the
//! decompressor's window, whatever the chunk size. Message counts from the statistics
//! are only compared with what was read, never used to size a buffer.
//!
//! # Corrupt files
//!
//! A damaged header field cannot make the reader allocate without bound: every chunk
//! index is checked before any chunk is read (its bytes must lie inside the file, and
//! its declared uncompressed size must be at most 64 times the file size and 4 GiB),
//! and the same bound limits every record length, in chunks and in the linear scan.
//! Chunk CRCs are checked (when the writer stored one). Any record error reads
//! "corrupt or truncated MCAP file" and names the file.

mod cdr;
mod decode;

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use crate::error::{Error, Result};
use mcap::records::{ChunkIndex, Record, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::record::{Channel, Skipped, name_matches};
use decode::Acc;

/// What to decode: `field` is the JSON field path of per-sample messages; with `only`,
/// just the channels it names (by topic, a leading `/` optional).
struct Selection<'a> {
    field: &'a str,
    only: Option<&'a [&'a str]>,
}

enum Entry {
    Read(Box<Acc>),
    Skip(String),
}

/// The channels met so far, by channel id.
struct Channels<'a> {
    sel: &'a Selection<'a>,
    path: &'a Path,
    by_id: BTreeMap<u16, Entry>,
}

impl<'a> Channels<'a> {
    fn new(sel: &'a Selection<'a>, path: &'a Path) -> Self {
        Channels {
            sel,
            path,
            by_id: BTreeMap::new(),
        }
    }

    fn add(&mut self, ch: &mcap::Channel<'_>) {
        let sel = self.sel;
        self.by_id.entry(ch.id).or_insert_with(|| {
            let named = sel
                .only
                .is_none_or(|names| names.iter().any(|n| name_matches(&ch.topic, n)));
            if !named {
                return Entry::Skip("not read: not asked for".into());
            }
            match Acc::new(ch, sel.field) {
                Ok(acc) => Entry::Read(Box::new(acc)),
                Err(why) => Entry::Skip(format!("not numeric: {why}")),
            }
        });
    }

    /// Ids of the channels being decoded.
    fn reading(&self) -> BTreeSet<u16> {
        self.by_id
            .iter()
            .filter(|(_, e)| matches!(e, Entry::Read(_)))
            .map(|(id, _)| *id)
            .collect()
    }

    fn message(&mut self, id: u16, log_time: u64, data: &[u8]) -> Result<()> {
        if let Some(Entry::Read(acc)) = self.by_id.get_mut(&id) {
            let path = self.path;
            acc.push(log_time, data).map_err(|source| Error::Decode {
                path: path.to_path_buf(),
                channel: acc.topic().to_string(),
                source,
            })?;
        }
        Ok(())
    }

    fn messages(&self, id: u16) -> u64 {
        match self.by_id.get(&id) {
            Some(Entry::Read(acc)) => acc.messages(),
            _ => 0,
        }
    }

    fn finish(self, topics: impl Fn(u16) -> String) -> Result<(Vec<Channel>, Vec<Skipped>)> {
        let mut channels = Vec::new();
        let mut skipped = Vec::new();
        for (id, e) in self.by_id {
            match e {
                Entry::Skip(why) => skipped.push(Skipped {
                    name: topics(id),
                    why,
                }),
                Entry::Read(acc) => {
                    if let Some(why) = acc.not_numeric() {
                        skipped.push(Skipped {
                            name: acc.topic().to_string(),
                            why: format!("not numeric: {why}"),
                        });
                    } else if acc.messages() == 0 {
                        skipped.push(Skipped {
                            name: acc.topic().to_string(),
                            why: "empty: no messages".into(),
                        });
                    } else {
                        let topic = acc.topic().to_string();
                        channels.push(acc.finish().map_err(|source| Error::Decode {
                            path: self.path.to_path_buf(),
                            channel: topic,
                            source,
                        })?);
                    }
                }
            }
        }
        channels.sort_by(|a, b| a.name.cmp(&b.name));
        skipped.sort_by(|a, b| a.name.cmp(&b.name));
        Ok((channels, skipped))
    }
}

fn corrupt(path: &Path) -> impl Fn(mcap::McapError) -> Error + '_ {
    move |source| Error::McapCorrupt {
        path: path.to_path_buf(),
        source,
    }
}

fn cannot_read(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Read {
        path: path.to_path_buf(),
        source,
    }
}

/// `return Err(Error::Mcap { path, message: format!(..) })`.
macro_rules! bail_mcap {
    ($path:expr, $($t:tt)*) => {
        return Err(Error::Mcap {
            path: $path.to_path_buf(),
            message: format!($($t)*),
        })
    };
}

/// Read the numeric channels of an MCAP file (all of them, or those `only` names), and
/// the channels left out with the reason.
pub fn read(
    path: &Path,
    field: Option<&str>,
    only: Option<&[&str]>,
) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    read_how(path, field, only).map(|(ch, sk, _)| (ch, sk))
}

/// How a file was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum How {
    /// Through the summary's chunk indexes.
    Indexed,
    /// From the start, record by record.
    Linear,
}

fn read_how(
    path: &Path,
    field: Option<&str>,
    only: Option<&[&str]>,
) -> Result<(Vec<Channel>, Vec<Skipped>, How)> {
    let mut file = File::open(path).map_err(cannot_read(path))?;
    let size = file.metadata().map_err(cannot_read(path))?.len();
    check_magic(&mut file, size, path)?;
    let limit = usize::try_from(size.saturating_mul(64).min(4 << 30)).unwrap_or(usize::MAX);
    let sel = Selection {
        field: field.unwrap_or("value"),
        only,
    };
    if let Ok(Some(summary)) = read_summary(&mut file, size, limit) {
        if !summary.chunk_indexes.is_empty() {
            if let Some((ch, sk)) = read_indexed(&mut file, size, limit, &summary, &sel, path)? {
                return Ok((ch, sk, How::Indexed));
            }
        }
    }
    let (ch, sk) = read_linear(file, limit, &sel, path)?;
    Ok((ch, sk, How::Linear))
}

fn check_magic(file: &mut File, size: u64, path: &Path) -> Result<()> {
    let mut head = [0u8; 8];
    let n = (size.min(8)) as usize;
    file.read_exact(&mut head[..n]).map_err(cannot_read(path))?;
    if head[..n] != mcap::MAGIC[..n] {
        bail_mcap!(
            path,
            "not an MCAP file (it does not start with the MCAP magic)"
        );
    }
    if n < 8 {
        bail_mcap!(
            path,
            "corrupt or truncated MCAP file: {size} bytes, not even the MCAP magic"
        );
    }
    Ok(())
}

/// The summary section, if the file has a footer pointing to one.
fn read_summary(
    file: &mut File,
    size: u64,
    limit: usize,
) -> mcap::McapResult<Option<mcap::Summary>> {
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(limit),
    );
    while let Some(event) = reader.next_event() {
        match event? {
            SummaryReadEvent::ReadRequest(n) => {
                let got = file.read(reader.insert(n))?;
                reader.notify_read(got);
            }
            SummaryReadEvent::SeekRequest(to) => {
                let pos = file.seek(to)?;
                reader.notify_seeked(pos);
            }
        }
    }
    Ok(reader.finish())
}

/// Read through the chunk indexes, one chunk at a time in file order, skipping the
/// chunks that hold none of the selected channels; `None` when the statistics count
/// messages of a selected channel that the chunks do not hold.
fn read_indexed(
    file: &mut File,
    size: u64,
    limit: usize,
    summary: &mcap::Summary,
    sel: &Selection<'_>,
    path: &Path,
) -> Result<Option<(Vec<Channel>, Vec<Skipped>)>> {
    for ci in &summary.chunk_indexes {
        let end = ci
            .compressed_data_offset()
            .ok()
            .and_then(|o| o.checked_add(ci.compressed_size));
        let record_end = ci.chunk_start_offset.checked_add(ci.chunk_length);
        if end.is_none_or(|e| e > size) || record_end.is_none_or(|e| e > size) {
            bail_mcap!(
                path,
                "corrupt or truncated MCAP file: the chunk at byte {} ({} bytes) extends past the end of the file ({size} bytes)",
                ci.chunk_start_offset,
                ci.chunk_length
            );
        }
        if ci.uncompressed_size > limit as u64 {
            bail_mcap!(
                path,
                "a chunk claims {} uncompressed bytes, more than 64 times the file size: the file is corrupt",
                ci.uncompressed_size
            );
        }
    }
    let mut chans = Channels::new(sel, path);
    for ch in summary.channels.values() {
        chans.add(ch);
    }
    let ids = chans.reading();
    // Without message indexes a chunk's channels are unknown: it is read.
    let mut chunks: Vec<&ChunkIndex> = summary
        .chunk_indexes
        .iter()
        .filter(|ci| {
            !ids.is_empty()
                && (ci.message_index_offsets.is_empty()
                    || ci.message_index_offsets.keys().any(|id| ids.contains(id)))
        })
        .collect();
    chunks.sort_by_key(|ci| ci.chunk_start_offset);
    for ci in chunks {
        read_chunk(file, ci, limit, path, &mut chans)?;
    }
    if let Some(stats) = &summary.stats {
        for id in &ids {
            if stats
                .channel_message_counts
                .get(id)
                .is_some_and(|&n| n != chans.messages(*id))
            {
                return Ok(None);
            }
        }
    }
    let topic_of = |id: u16| {
        summary
            .channels
            .get(&id)
            .map_or_else(|| format!("channel {id}"), |c| c.topic.clone())
    };
    chans.finish(topic_of).map(Some)
}

/// Stream the records of the chunk `ci` from the file, decompressing as they are
/// needed, and check the chunk's CRC at its end; memory is one record, not the chunk.
fn read_chunk(
    file: &mut File,
    ci: &ChunkIndex,
    limit: usize,
    path: &Path,
    chans: &mut Channels<'_>,
) -> Result<()> {
    let io_err = |e: std::io::Error| corrupt(path)(e.into());
    file.seek(SeekFrom::Start(ci.chunk_start_offset))
        .map_err(io_err)?;
    let mut region = BufReader::new(file.take(ci.chunk_length));
    if region.fill_buf().map_err(io_err)?.first() != Some(&op::CHUNK) {
        bail_mcap!(
            path,
            "corrupt or truncated MCAP file: the chunk index points to byte {}, where no chunk starts",
            ci.chunk_start_offset
        );
    }
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(true)
            .with_skip_end_magic(true)
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(limit),
    );
    while let Some(event) = reader.next_event() {
        match event.map_err(corrupt(path))? {
            LinearReadEvent::ReadRequest(n) => {
                let got = region.read(reader.insert(n)).map_err(io_err)?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode == op::MESSAGE {
                    if let Record::Message { header, data } =
                        mcap::parse_record(opcode, data).map_err(corrupt(path))?
                    {
                        chans.message(header.channel_id, header.log_time, &data)?;
                    }
                }
            }
        }
    }
    Ok(())
}

/// Read every record from the start, one at a time.
fn read_linear(
    mut file: File,
    limit: usize,
    sel: &Selection<'_>,
    path: &Path,
) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    file.seek(SeekFrom::Start(0)).map_err(cannot_read(path))?;
    let opts = LinearReaderOptions::default()
        .with_record_length_limit(limit)
        .with_validate_chunk_crcs(true);
    let reader = mcap::io::MessageReader::new_with_options(BufReader::new(file), opts);
    let mut chans = Channels::new(sel, path);
    let mut topics = BTreeMap::new();
    for msg in reader {
        let msg = msg.map_err(corrupt(path))?;
        if let std::collections::btree_map::Entry::Vacant(e) = topics.entry(msg.channel.id) {
            e.insert(msg.channel.topic.clone());
            chans.add(&msg.channel);
        }
        chans.message(msg.channel.id, msg.log_time, &msg.data)?;
    }
    chans.finish(|id| topics.get(&id).cloned().unwrap_or_default())
}

#[cfg(test)]
mod tests {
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
}
