//! The linear scan: every record from the start, one at a time, with every CRC the
//! file carries checked as it goes (chunks, data section, summary section); and the
//! recovering scan of `--recover`, which stops at the first damaged record, keeps what
//! came before and leaves a warning saying what was lost.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

use mcap::records::{Record, Statistics};
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::integrity::{damaged, mcap_error, warn};
use super::{Channels, Selection, cannot_read};
use crate::error::{Error, Result};
use crate::record::{Channel, Skipped};

/// What a scan met: the channels, their topics, the Statistics record (if it was
/// reached) and, for a recovering scan, the error it stopped at.
struct Scan<'a> {
    chans: Channels<'a>,
    topics: BTreeMap<u16, String>,
    stats: Option<Statistics>,
    stopped: Option<Error>,
}

impl Scan<'_> {
    fn finish(self) -> Result<(Vec<Channel>, Vec<Skipped>)> {
        let topics = self.topics;
        self.chans
            .finish(|id| topics.get(&id).cloned().unwrap_or_default())
    }
}

/// Scan `file` from the start. With `recover`, an error ends the scan and is kept in
/// [`Scan::stopped`]; without it, it is returned.
fn scan<'a>(
    mut file: File,
    limit: usize,
    sel: &'a Selection<'a>,
    path: &'a Path,
    recover: bool,
) -> Result<Scan<'a>> {
    file.seek(SeekFrom::Start(0)).map_err(cannot_read(path))?;
    let mut input = BufReader::new(file);
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(limit)
            .with_validate_chunk_crcs(true)
            // A recovering scan reads a file whose damage it was told of: the chunks'
            // own CRCs still hold it to what they cover, but the data and summary CRCs
            // (checked at their ends, after everything they cover) would only stop it
            // there.
            .with_validate_data_section_crc(!recover)
            .with_validate_summary_section_crc(!recover),
    );
    let mut s = Scan {
        chans: Channels::new(sel, path),
        topics: BTreeMap::new(),
        stats: None,
        stopped: None,
    };
    let mut schemas: BTreeMap<u16, Arc<mcap::Schema<'static>>> = BTreeMap::new();
    while let Some(event) = reader.next_event() {
        let rec = match event {
            Ok(LinearReadEvent::ReadRequest(n)) => {
                match input.read(reader.insert(n)) {
                    Ok(got) => reader.notify_read(got),
                    Err(e) => {
                        s.stopped = Some(mcap_error(path, e.into(), None));
                        break;
                    }
                }
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => mcap::parse_record(opcode, data),
            Err(e) => Err(e),
        };
        match rec {
            Ok(Record::Schema { header, data }) => {
                schemas.entry(header.id).or_insert_with(|| {
                    Arc::new(mcap::Schema {
                        id: header.id,
                        name: header.name,
                        encoding: header.encoding,
                        data: std::borrow::Cow::Owned(data.into_owned()),
                    })
                });
            }
            Ok(Record::Channel(c)) => {
                let ch = mcap::Channel {
                    id: c.id,
                    topic: c.topic,
                    schema: schemas.get(&c.schema_id).cloned(),
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                };
                s.topics.entry(ch.id).or_insert_with(|| ch.topic.clone());
                s.chans.add(&ch);
            }
            Ok(Record::Message { header, data }) => {
                s.chans.message(header.channel_id, header.log_time, &data);
            }
            Ok(Record::Statistics(st)) => s.stats = Some(st),
            Ok(_) => {}
            Err(e) => {
                s.stopped = Some(mcap_error(path, e, None));
                break;
            }
        }
    }
    // A CRC failure is reported before a message that did not decode.
    if let Some(e) = s.stopped.take().or_else(|| s.chans.failed.take()) {
        if !recover {
            return Err(e);
        }
        s.stopped = Some(e);
    }
    Ok(s)
}

/// Read every record from the start, one at a time; the message counts of the
/// Statistics record (`stats` from the summary, or the one met on the way) must equal
/// those read.
pub(super) fn read(
    file: File,
    limit: usize,
    sel: &Selection<'_>,
    path: &Path,
    stats: Option<Statistics>,
) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    let s = scan(file, limit, sel, path, false)?;
    if let Some(off) = stats
        .or(s.stats.clone())
        .and_then(|st| s.chans.disagreements(&st))
    {
        return Err(damaged(
            path,
            format!("the Statistics record and the messages disagree: {off}"),
        ));
    }
    s.finish()
}

/// `--recover`: read a damaged file (`why` is what the checked read found) as far as a
/// linear scan gets, and leave a warning naming what was lost.
pub(super) fn recover(
    file: File,
    limit: usize,
    sel: &Selection<'_>,
    path: &Path,
    why: &Error,
) -> Result<(Vec<Channel>, Vec<Skipped>)> {
    let s = scan(file, limit, sel, path, true)?;
    let read: Vec<String> = s
        .chans
        .counts()
        .iter()
        .take(6)
        .map(|(_, topic, n)| format!("{n} messages of {topic}"))
        .collect();
    let mut w = format!(
        "{}; --recover: read by a linear scan: {}",
        chain(why),
        if read.is_empty() {
            "no messages".to_string()
        } else {
            read.join(", ")
        }
    );
    match &s.stopped {
        Some(e) => w.push_str(&format!("; the scan stopped at: {}", chain(e))),
        None => w.push_str("; the scan reached the end"),
    }
    match &s.stats {
        Some(st) => match s.chans.disagreements(st) {
            Some(off) => w.push_str(&format!("; lost: {off}")),
            None => w.push_str("; the Statistics record counts the same messages"),
        },
        None => w.push_str(
            "; the Statistics record was not reached, so what the damaged part held is unknown",
        ),
    }
    warn(w);
    s.finish()
}

/// An error and its causes, `: `-separated.
fn chain(e: &Error) -> String {
    let mut s = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        s.push_str(&format!(": {c}"));
        cause = c.source();
    }
    s
}
