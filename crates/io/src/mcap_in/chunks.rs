//! The chunks of an indexed file, decoded on every core and merged in file order.
//!
//! Workers (one per core) each take the next chunk: read its record whole, decompress
//! it in one call into a buffer of its declared size (reused, not zero-filled), check
//! its CRC, split its records and read ahead the selected channels' JSON messages
//! ([`fast_json`]: blocks and one-number samples). They hand the chunks over in file
//! order through a window of a few chunks (memory: that many chunks, whatever the
//! file's length). The merge, on the calling thread, makes every stateful check as
//! [`super::read_chunk`] does, in the same order: block continuity and layout in
//! [`super::decode::Acc`], message numbers in errors, the deferred decoding error once
//! the chunk's CRC has passed.
//!
//! A worker accepts a chunk only when everything about it is as the streaming reader
//! would accept it: the record fills its index entry exactly, zstd or no compression,
//! its declared size that of the index (checked against the file size before anything
//! is read) and reached exactly, the CRC (when stored) right, every record
//! inside it whole and within the record length limit, every message record long
//! enough for its header, and at most [`FAST_MAX`] bytes. Any other chunk is replayed
//! through [`super::read_chunk`] when its turn comes, so damage reads as before, with
//! the same messages; so is a message the read-ahead does not take (CDR, other JSON),
//! through [`super::decode::Acc::push`] with the message's own bytes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::ops::Range;
use std::path::Path;
use std::sync::{Condvar, Mutex, MutexGuard};

use crc32fast::Hasher;
use mcap::records::{ChunkIndex, op};

use super::decode::Parsed;
use super::{Channels, Entry, fast_json, spans};
use crate::error::{Error, Result};

/// The largest chunk record (and declared uncompressed size) taken by a worker: larger
/// ones are streamed record by record, as before.
const FAST_MAX: u64 = 64 << 20;

/// Chunks decoded ahead of the merge, per worker.
const AHEAD: usize = 2;

/// Tests: every chunk replayed through the streaming reader, for comparison (other
/// tests running meanwhile read the same, only slower).
#[cfg(test)]
pub(super) static STREAM_ALL: std::sync::atomic::AtomicBool =
    std::sync::atomic::AtomicBool::new(false);

/// A selected channel's message, as a worker leaves it for the merge.
enum What {
    Block {
        t0_ns: Option<u64>,
        rate: f64,
        unit: Option<String>,
        samples: Range<usize>,
    },
    Sample(f64),
    /// The message's bytes in [`Decoded::records`], for [`super::decode::Acc::push`].
    Raw(Range<usize>),
}

struct Msg {
    id: u16,
    log_time: u64,
    what: What,
}

/// A chunk as a worker decoded it: its records, the selected channels' messages in
/// order, and the samples of its blocks.
#[derive(Default)]
struct Decoded {
    records: Vec<u8>,
    msgs: Vec<Msg>,
    samples: Vec<f64>,
}

/// What every worker knows: the chunks, and for each channel being read whether its
/// messages are JSON (read ahead) or not (handed over as bytes).
struct Job<'a> {
    chunks: &'a [&'a ChunkIndex],
    /// Where each chunk's span of the data section ends, when the workers hash them
    /// ([`super::spans`]).
    ends: Option<&'a [u64]>,
    json: BTreeMap<u16, bool>,
    field: &'a str,
    limit: usize,
}

/// One worker's file handle and reused buffers.
struct Worker {
    file: Option<File>,
    raw: Vec<u8>,
    /// The bytes of a span after its chunk record (message indexes), while hashed.
    tail: Vec<u8>,
    zstd: Option<zstd::bulk::Decompressor<'static>>,
}

/// What a worker made of a chunk: the chunk decoded (`None`: to be replayed) and its
/// span hashed (`None`: not asked for, or not readable).
type Took = (Option<Decoded>, Option<Hasher>);

fn u64_at(b: &[u8], i: usize) -> Option<u64> {
    Some(u64::from_le_bytes(
        b.get(i..i.checked_add(8)?)?.try_into().ok()?,
    ))
}

fn u32_at(b: &[u8], i: usize) -> Option<u32> {
    Some(u32::from_le_bytes(
        b.get(i..i.checked_add(4)?)?.try_into().ok()?,
    ))
}

impl Worker {
    fn new(path: &Path) -> Worker {
        Worker {
            file: File::open(path).ok(),
            raw: Vec::new(),
            tail: Vec::new(),
            zstd: None,
        }
    }

    /// Chunk `k` of `job`: decoded into `out` (given back unless replayed), and its span
    /// hashed when `job` asks.
    fn take(&mut self, k: usize, job: &Job<'_>, mut out: Decoded) -> Took {
        let ci = job.chunks[k];
        let end = job.ends.and_then(|e| e.get(k).copied());
        let small = ci.chunk_length <= FAST_MAX && ci.uncompressed_size <= FAST_MAX;
        if !small {
            // Streamed when it is replayed; its span is only hashed here.
            let h = end.and_then(|e| self.hash(ci.chunk_start_offset, e, Hasher::new()));
            return (None, h);
        }
        let read = self.read_raw(ci).is_some();
        let h = match end {
            Some(e) if read => {
                let mut h = Hasher::new();
                h.update(&self.raw);
                self.hash(ci.chunk_start_offset + ci.chunk_length, e, h)
            }
            _ => None,
        };
        #[cfg(test)]
        if STREAM_ALL.load(std::sync::atomic::Ordering::Relaxed) {
            return (None, h);
        }
        let ok = read && self.decode(ci, job, &mut out).is_some();
        (ok.then_some(out), h)
    }

    /// `h` updated with bytes `from..to` of the file.
    fn hash(&mut self, from: u64, to: u64, h: Hasher) -> Option<Hasher> {
        let file = self.file.as_mut()?;
        spans::hash_range(file, from, to, h, &mut self.tail)
    }

    /// The chunk record of `ci` into `self.raw`, whole.
    fn read_raw(&mut self, ci: &ChunkIndex) -> Option<()> {
        let file = self.file.as_mut()?;
        file.seek(SeekFrom::Start(ci.chunk_start_offset)).ok()?;
        self.raw.clear();
        // One read into room for the whole record (its length is inside the file and at
        // most FAST_MAX), not a growing buffer's probe reads and copies.
        self.raw.reserve(ci.chunk_length as usize);
        file.take(ci.chunk_length).read_to_end(&mut self.raw).ok()?;
        (self.raw.len() as u64 == ci.chunk_length).then_some(())
    }

    /// Decode the chunk record of `ci` in `self.raw` into `out`; `None` when the chunk is
    /// to be replayed.
    fn decode(&mut self, ci: &ChunkIndex, job: &Job<'_>, out: &mut Decoded) -> Option<()> {
        let raw = &self.raw[..];
        // Chunk record: opcode, length, start and end times, uncompressed size and CRC,
        // compression, records length, records; nothing after them.
        if raw.len() as u64 != ci.chunk_length
            || raw.first() != Some(&op::CHUNK)
            || u64_at(raw, 1)?.checked_add(9)? != ci.chunk_length
        {
            return None;
        }
        let size = u64_at(raw, 25)?;
        let crc = u32_at(raw, 33)?;
        let clen = usize::try_from(u32_at(raw, 37)?).ok()?;
        let compression = raw.get(41..41usize.checked_add(clen)?)?;
        let at = 41 + clen;
        let len = usize::try_from(u64_at(raw, at)?).ok()?;
        let data = raw.get(at + 8..(at + 8).checked_add(len)?)?;
        // The size allocated is the index's, checked against the file's size.
        if at + 8 + len != raw.len() || size != ci.uncompressed_size || size > job.limit as u64 {
            return None;
        }
        let size = size as usize;
        out.records.clear();
        match compression {
            b"" if data.len() == size => out.records.extend_from_slice(data),
            b"zstd" => {
                out.records.reserve(size);
                let z = match &mut self.zstd {
                    Some(z) => z,
                    none => none.insert(zstd::bulk::Decompressor::new().ok()?),
                };
                z.decompress_to_buffer(data, &mut out.records).ok()?;
            }
            _ => return None,
        }
        if out.records.len() != size || (crc != 0 && crc32fast::hash(&out.records) != crc) {
            return None;
        }
        split(job, out)
    }
}

/// The records of `out.records`: each whole and within the length limit, each message
/// long enough for its header; the selected channels' messages into `out.msgs`.
fn split(job: &Job<'_>, out: &mut Decoded) -> Option<()> {
    out.msgs.clear();
    out.samples.clear();
    let recs = &out.records;
    let mut i = 0;
    while i < recs.len() {
        let opcode = recs[i];
        let len = u64_at(recs, i + 1)?;
        if len > job.limit as u64 {
            return None;
        }
        let start = i + 9;
        let end = start.checked_add(usize::try_from(len).ok()?)?;
        if end > recs.len() {
            return None;
        }
        if opcode == op::MESSAGE {
            // Message header: channel id, sequence, log time, publish time.
            if len < 22 {
                return None;
            }
            let id = u16::from_le_bytes([recs[start], recs[start + 1]]);
            let log_time = u64_at(recs, start + 6)?;
            if let Some(&json) = job.json.get(&id) {
                let body = start + 22..end;
                let what = if json {
                    read_ahead(&recs[body.clone()], job.field, &mut out.samples)
                } else {
                    None
                };
                out.msgs.push(Msg {
                    id,
                    log_time,
                    what: what.unwrap_or(What::Raw(body)),
                });
            }
        }
        i = end;
    }
    Some(())
}

/// A JSON message read ahead: a one-number sample or a block (its samples into
/// `samples`), or `None` for the general path.
fn read_ahead(data: &[u8], field: &str, samples: &mut Vec<f64>) -> Option<What> {
    if let Some(x) = fast_json::sample(data, field) {
        return Some(What::Sample(x));
    }
    let from = samples.len();
    let b = fast_json::block(data, samples)?;
    Some(What::Block {
        t0_ns: b.t0_ns,
        rate: b.rate,
        unit: b.unit.map(str::to_string),
        samples: from..samples.len(),
    })
}

impl Channels<'_> {
    /// The messages of a decoded chunk, in order, as [`Channels::message`] would take
    /// their bytes.
    fn merge(&mut self, d: &Decoded) {
        for m in &d.msgs {
            let msg = match &m.what {
                What::Raw(r) => {
                    self.message(m.id, m.log_time, &d.records[r.clone()]);
                    continue;
                }
                What::Sample(x) => Parsed::Sample(*x),
                What::Block {
                    t0_ns,
                    rate,
                    unit,
                    samples,
                } => Parsed::Block(
                    fast_json::Block {
                        t0_ns: *t0_ns,
                        rate: *rate,
                        unit: unit.as_deref(),
                    },
                    &d.samples[samples.clone()],
                ),
            };
            if self.failed.is_some() {
                return;
            }
            if let Some(Entry::Read(acc)) = self.by_id.get_mut(&m.id) {
                if let Err(source) = acc.push_parsed(m.log_time, msg) {
                    self.failed = Some(Error::Decode {
                        path: self.path.to_path_buf(),
                        channel: acc.topic().to_string(),
                        source,
                    });
                }
            }
        }
    }
}

/// The hand-over between the workers and the merge.
struct Window {
    state: Mutex<State>,
    changed: Condvar,
    ahead: usize,
}

#[derive(Default)]
struct State {
    /// The next chunk to hand to a worker.
    next: usize,
    /// The next chunk the merge takes.
    merging: usize,
    /// Chunks decoded (`None`: to be replayed) and their spans' CRCs, by position.
    done: BTreeMap<usize, Took>,
    /// Buffers the merge is done with.
    spare: Vec<Decoded>,
    stop: bool,
}

impl Window {
    fn lock(&self) -> MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn wait<'a>(&self, g: MutexGuard<'a, State>) -> MutexGuard<'a, State> {
        self.changed.wait(g).unwrap_or_else(|p| p.into_inner())
    }

    /// Decode chunks until there are none left or the merge stopped.
    fn work(&self, job: &Job<'_>, path: &Path) {
        let mut w = Worker::new(path);
        loop {
            let (k, d) = {
                let mut st = self.lock();
                while !st.stop && st.next < job.chunks.len() && st.next >= st.merging + self.ahead {
                    st = self.wait(st);
                }
                if st.stop || st.next >= job.chunks.len() {
                    return;
                }
                st.next += 1;
                (st.next - 1, st.spare.pop().unwrap_or_default())
            };
            let took = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| w.take(k, job, d)))
                .unwrap_or((None, None));
            let mut st = self.lock();
            st.done.insert(k, took);
            self.changed.notify_all();
        }
    }

    /// Chunk `k` once a worker has it.
    fn take(&self, k: usize) -> Took {
        let mut st = self.lock();
        loop {
            if let Some(d) = st.done.remove(&k) {
                st.merging = k + 1;
                self.changed.notify_all();
                return d;
            }
            st = self.wait(st);
        }
    }

    fn give_back(&self, d: Decoded) {
        self.lock().spare.push(d);
    }

    fn stop(&self) {
        self.lock().stop = true;
        self.changed.notify_all();
    }
}

/// Read `chunks` (in file order) into `chans`: decoded on up to
/// `available_parallelism` workers, merged in order; each chunk a worker did not take
/// is read by [`super::read_chunk`] from `file`. Errors are those of that reading.
/// With `ends`, the workers hash each chunk's span of the data section (from its start
/// to `ends[k]`): their CRCs, by position (`None` where a span was not read).
pub(super) fn read_all(
    file: &mut File,
    chunks: &[&ChunkIndex],
    ends: Option<&[u64]>,
    limit: usize,
    path: &Path,
    chans: &mut Channels<'_>,
) -> Result<Vec<Option<Hasher>>> {
    let json = chans
        .by_id
        .iter()
        .filter_map(|(id, e)| match e {
            Entry::Read(acc) => Some((*id, acc.is_json())),
            Entry::Skip(_) => None,
        })
        .collect();
    let job = Job {
        chunks,
        ends,
        json,
        field: chans.sel.field,
        limit,
    };
    let mut crcs = Vec::with_capacity(chunks.len());
    let mut one = |chans: &mut Channels<'_>, k: usize, d: Option<&Decoded>| -> Result<()> {
        match d {
            Some(d) => chans.merge(d),
            None => super::read_chunk(file, chunks[k], limit, path, chans)?,
        }
        chans.check()
    };
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(chunks.len());
    if workers <= 1 {
        let (mut w, mut spare) = (Worker::new(path), Decoded::default());
        for k in 0..chunks.len() {
            let (d, h) = w.take(k, &job, std::mem::take(&mut spare));
            crcs.push(h);
            one(chans, k, d.as_ref())?;
            spare = d.unwrap_or_default();
        }
        return Ok(crcs);
    }
    let window = Window {
        state: Mutex::new(State::default()),
        changed: Condvar::new(),
        ahead: workers * AHEAD,
    };
    std::thread::scope(|s| {
        for _ in 0..workers {
            s.spawn(|| window.work(&job, path));
        }
        let mut merged = || -> Result<()> {
            for k in 0..chunks.len() {
                let (d, h) = window.take(k);
                crcs.push(h);
                one(chans, k, d.as_ref())?;
                if let Some(d) = d {
                    window.give_back(d);
                }
            }
            Ok(())
        };
        let r = merged();
        window.stop();
        r
    })?;
    Ok(crcs)
}
