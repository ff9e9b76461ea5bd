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
//! 2. With chunk indexes, the chunks in file order, decoded on every core (`chunks`:
//!    each read whole and decompressed in one call, merged in order through a window of
//!    a few chunks; a chunk over 64 MiB, or one that is not as the streaming reader
//!    would accept it, is streamed from the file and decompressed record by record, as
//!    are all chunks of a linear scan); chunks that hold none of the channels being
//!    decoded (by their message indexes) are not read at all, and other channels'
//!    messages are passed over.
//! 3. Without a summary, or without chunk indexes (files written so), a linear scan
//!    from the start, streaming one record at a time.
//!
//! Memory is the decoded samples of the selected channels plus a few chunks (at most
//! 64 MiB each; a larger chunk is streamed: one record and the decompressor's window). Message counts from the statistics
//! are only compared with what was read, never used to size a buffer.
//!
//! # Corrupt files
//!
//! A damaged header field cannot make the reader allocate without bound: every chunk
//! index is checked before any chunk is read (its bytes must lie inside the file, and
//! its declared uncompressed size must be at most 64 times the file size and 4 GiB),
//! and the same bound limits every record length, in chunks and in the linear scan.
//!
//! Every CRC the file carries is checked (those the writer stored; a zero CRC means
//! none): the Header record must lie inside the file and parse; the Footer's summary
//! CRC and the DataEnd's data section CRC are checked before anything is decoded (a
//! streamed pass over the file, `integrity`; on the indexed path the data section's CRC
//! is instead combined from the chunk workers' reads, `spans`, and the streamed pass
//! runs only when that read fails or its CRC does not match, so that a mismatch is still
//! the error reported, whatever else is wrong); each chunk's CRC is checked at the end of
//! the chunk, and a message that does not decode in a chunk is reported only once the
//! chunk's CRC has passed, so that damage reads "chunk CRC mismatch", not "not valid
//! JSON". The message counts of the Statistics record must equal those read. Any of
//! these failing reads "corrupt or truncated MCAP file: ..." and names the file and
//! what failed.
//!
//! With [`set_recover`] (`--recover`), a damaged file is read instead by a linear scan
//! that stops at the first damaged record and keeps what came before; a warning
//! ([`take_warnings`]) says what failed, how many messages of each channel were read
//! and, when the Statistics record was reached, how many were lost.

mod cdr;
mod chunks;
mod decode;
mod fast_json;
mod integrity;
mod linear;
mod spans;
mod times;

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{BufRead, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use crate::error::{Error, Result};
use mcap::records::{ChunkIndex, Record, Statistics, op};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use super::record::{Channel, Skipped, name_matches, par};
use decode::Acc;
use integrity::{damaged, mcap_error};
pub use integrity::{set_recover, take_warnings};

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
    /// The first message that did not decode: reported once the CRC that covers it has
    /// passed (damage is a CRC mismatch, not a decoding error); no message is decoded
    /// after it.
    failed: Option<Error>,
}

impl<'a> Channels<'a> {
    fn new(sel: &'a Selection<'a>, path: &'a Path) -> Self {
        Channels {
            sel,
            path,
            by_id: BTreeMap::new(),
            failed: None,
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

    fn message(&mut self, id: u16, log_time: u64, data: &[u8]) {
        if self.failed.is_some() {
            return;
        }
        if let Some(Entry::Read(acc)) = self.by_id.get_mut(&id) {
            if let Err(source) = acc.push(log_time, data) {
                self.failed = Some(Error::Decode {
                    path: self.path.to_path_buf(),
                    channel: acc.topic().to_string(),
                    source,
                });
            }
        }
    }

    /// The deferred decoding error, if a message failed.
    fn check(&mut self) -> Result<()> {
        self.failed.take().map_or(Ok(()), Err)
    }

    /// Messages read of each channel being decoded: (id, topic, count).
    fn counts(&self) -> Vec<(u16, String, u64)> {
        self.by_id
            .iter()
            .filter_map(|(id, e)| match e {
                Entry::Read(acc) => Some((*id, acc.topic().to_string(), acc.messages())),
                Entry::Skip(_) => None,
            })
            .collect()
    }

    /// Where the Statistics record's message counts differ from those read:
    /// `channel /u: 2048 in the statistics, 1523 read`, `; `-separated.
    fn disagreements(&self, stats: &Statistics) -> Option<String> {
        let off: Vec<String> = self
            .counts()
            .into_iter()
            .filter_map(|(id, topic, n)| {
                let want = *stats.channel_message_counts.get(&id)?;
                (want != n).then(|| format!("channel {topic}: {want} in the statistics, {n} read"))
            })
            .take(4)
            .collect();
        (!off.is_empty()).then(|| off.join("; "))
    }

    /// The channels read (their timing finished one per core, see
    /// [`crate::record::par`]; the first channel's error first) and those left out.
    fn finish(self, topics: impl Fn(u16) -> String) -> Result<(Vec<Channel>, Vec<Skipped>)> {
        let mut accs = Vec::new();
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
                        accs.push(acc);
                    }
                }
            }
        }
        let big = accs.iter().map(|a| a.stamps()).sum::<usize>() >= par::PAR_MIN;
        let path = self.path;
        let done = par::map(big, accs, |acc| {
            let topic = acc.topic().to_string();
            acc.finish().map_err(|source| Error::Decode {
                path: path.to_path_buf(),
                channel: topic,
                source,
            })
        });
        let mut channels = done.into_iter().collect::<Result<Vec<_>>>()?;
        channels.sort_by(|a, b| a.name.cmp(&b.name));
        skipped.sort_by(|a, b| a.name.cmp(&b.name));
        Ok((channels, skipped))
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
    read_with(path, field, only, integrity::recovering())
}

/// [`read`], recovering a damaged file (see [`set_recover`]) when `recover` is true,
/// whatever the process-wide switch says.
pub fn read_with(
    path: &Path,
    field: Option<&str>,
    only: Option<&[&str]>,
    recover: bool,
) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    read_how(path, field, only, recover).map(|(ch, sk, _)| (ch, sk))
}

/// How a file was read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum How {
    /// Through the summary's chunk indexes.
    Indexed,
    /// From the start, record by record.
    Linear,
    /// A damaged file, by a linear scan up to the damage (`--recover`).
    Recovered,
}

fn read_how(
    path: &Path,
    field: Option<&str>,
    only: Option<&[&str]>,
    recover: bool,
) -> Result<(Vec<Channel>, Vec<Skipped>, How)> {
    read_how_as(path, field, only, recover, !recover)
}

/// [`read_how`]; with `hashed`, the data section's CRC of an indexed file comes from
/// the chunk workers' reads ([`spans`]) instead of a pass of its own before them.
fn read_how_as(
    path: &Path,
    field: Option<&str>,
    only: Option<&[&str]>,
    recover: bool,
    hashed: bool,
) -> Result<(Vec<Channel>, Vec<Skipped>, How)> {
    let mut file = File::open(path).map_err(cannot_read(path))?;
    let size = file.metadata().map_err(cannot_read(path))?.len();
    check_magic(&mut file, size, path)?;
    let limit = usize::try_from(size.saturating_mul(64).min(4 << 30)).unwrap_or(usize::MAX);
    let sel = Selection {
        field: field.unwrap_or("value"),
        only,
    };
    match read_checked(&mut file, size, limit, &sel, path, hashed) {
        Err(e @ (Error::Mcap { .. } | Error::McapCorrupt { .. } | Error::Decode { .. }))
            if recover =>
        {
            let (ch, sk) = linear::recover(file, limit, &sel, path, &e)?;
            Ok((ch, sk, How::Recovered))
        }
        Err(Error::Mcap { path, message }) => Err(Error::Mcap {
            path,
            message: format!("{message} (--recover reads what a linear scan of the records can)"),
        }),
        other => other,
    }
}

/// Read a file whose integrity data (CRCs, Header, Footer, Statistics) all check out.
///
/// The data section's CRC is checked before anything else is read, and its mismatch
/// is the error reported. With `hashed`, an indexed file's is instead combined from
/// the chunk workers' reads; the streamed check then runs only when that read fails
/// (its mismatch is still the error reported, else the read's error) or its CRC does
/// not come out as DataEnd's.
fn read_checked(
    file: &mut File,
    size: u64,
    limit: usize,
    sel: &Selection<'_>,
    path: &Path,
    hashed: bool,
) -> Result<(Vec<Channel>, Vec<Skipped>, How)> {
    integrity::header(file, size, limit, path)?;
    let footer = integrity::footer(file, size, path)?;
    integrity::summary_crc(file, &footer, path)?;
    let mut data_end = integrity::data_end(file, &footer, path)?;
    if !hashed {
        if let Some(d) = data_end.take() {
            integrity::data_crc(file, &d, path)?;
        }
    }
    // The streamed check's error, if any, before `e`.
    let crc_first = |file: &mut File, e: Error| match &data_end {
        Some(d) => integrity::data_crc(file, d, path).err().unwrap_or(e),
        None => e,
    };
    let summary = match read_summary(file, size, limit) {
        Ok(s) => s,
        Err(e) => {
            let e = damaged(path, format!("the summary section is unreadable: {e}"));
            return Err(crc_first(file, e));
        }
    };
    match summary {
        Some(s) if !s.chunk_indexes.is_empty() => {
            match read_indexed(file, size, limit, &s, sel, path, data_end.as_ref()) {
                Ok((ch, sk, got)) => {
                    if let Some(d) = data_end.filter(|d| got != Some(d.saved)) {
                        integrity::data_crc(file, &d, path)?;
                        if let Some(got) = got {
                            // The file changed between the two reads.
                            return Err(integrity::data_crc_mismatch(path, d.saved, got));
                        }
                    }
                    Ok((ch, sk, How::Indexed))
                }
                Err(e) => Err(crc_first(file, e)),
            }
        }
        s => {
            if let Some(d) = &data_end {
                integrity::data_crc(file, d, path)?;
            }
            let f = file.try_clone().map_err(cannot_read(path))?;
            let stats = s.and_then(|s| s.stats);
            let (ch, sk) = linear::read(f, limit, sel, path, stats)?;
            Ok((ch, sk, How::Linear))
        }
    }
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
/// chunks that hold none of the selected channels; the statistics' message counts of
/// the selected channels must equal those read. With `data_end`, the data section's
/// CRC as read ([`spans`]; `None` when some piece could not be hashed).
fn read_indexed(
    file: &mut File,
    size: u64,
    limit: usize,
    summary: &mcap::Summary,
    sel: &Selection<'_>,
    path: &Path,
    data_end: Option<&integrity::DataEnd>,
) -> Result<(Vec<Channel>, Vec<Skipped>, Option<u32>)> {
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
    let plan = data_end.and_then(|d| spans::plan(&summary.chunk_indexes, &chunks, d.at));
    let ends = plan.as_ref().map(|p| &p.ends[..]);
    // What no worker reads is hashed meanwhile when it is more than a few pieces, else
    // after the chunks.
    let gaps = |p: &spans::Plan| spans::hash_gaps(p, path);
    let (spans, gaps) = std::thread::scope(|s| {
        let big = plan.as_ref().filter(|p| p.gap_bytes() > 4 * spans::PIECE);
        let thread = big.map(|p| s.spawn(move || gaps(p)));
        let spans = chunks::read_all(file, &chunks, ends, limit, path, &mut chans);
        let gaps = match thread {
            Some(t) => t.join().ok().flatten(),
            None => plan.as_ref().filter(|_| spans.is_ok()).and_then(gaps),
        };
        (spans, gaps)
    });
    let spans = spans?;
    let crc = plan.and_then(|p| p.combine(&spans, gaps.as_deref()));
    if let Some(off) = summary.stats.as_ref().and_then(|s| chans.disagreements(s)) {
        return Err(damaged(
            path,
            format!("the Statistics record and the chunks disagree: {off}"),
        ));
    }
    let topic_of = |id: u16| {
        summary
            .channels
            .get(&id)
            .map_or_else(|| format!("channel {id}"), |c| c.topic.clone())
    };
    let (ch, sk) = chans.finish(topic_of)?;
    Ok((ch, sk, crc))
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
    let at = ci.chunk_start_offset;
    let io_err = |e: std::io::Error| mcap_error(path, e.into(), Some(at));
    file.seek(SeekFrom::Start(at)).map_err(io_err)?;
    let mut region = BufReader::new(file.take(ci.chunk_length));
    if region.fill_buf().map_err(io_err)?.first() != Some(&op::CHUNK) {
        bail_mcap!(
            path,
            "corrupt or truncated MCAP file: the chunk index points to byte {at}, where no chunk starts",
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
        match event.map_err(|e| mcap_error(path, e, Some(at)))? {
            LinearReadEvent::ReadRequest(n) => {
                let got = region.read(reader.insert(n)).map_err(io_err)?;
                reader.notify_read(got);
            }
            LinearReadEvent::Record { opcode, data } => {
                if opcode == op::MESSAGE {
                    if let Record::Message { header, data } = mcap::parse_record(opcode, data)
                        .map_err(|e| mcap_error(path, e, Some(at)))?
                    {
                        chans.message(header.channel_id, header.log_time, &data);
                    }
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests;
