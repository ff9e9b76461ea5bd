//! The checks of an MCAP file's own integrity data that the record readers of the
//! `mcap` crate do not make on the indexed path: the Header record, the Footer, the
//! summary section's CRC (in the Footer) and the data section's CRC (in DataEnd). Each
//! is streamed from the file in 64 KiB pieces: memory does not grow with the file (on
//! the indexed path the chunk workers hash the data section as they read it instead,
//! `spans`, and the streamed pass runs only when that fails).
//!
//! Also here: the process-wide `--recover` switch and the warnings a recovering read
//! leaves for the binary to print (the library prints nothing).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::error::{Error, Result};
use mcap::records::op;

static RECOVER: AtomicBool = AtomicBool::new(false);
static WARNINGS: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Read damaged MCAP files as far as a linear scan gets (`--recover`), with a warning
/// naming what was lost, instead of refusing them. Off by default; process-wide.
pub fn set_recover(on: bool) {
    RECOVER.store(on, Ordering::Relaxed);
}

pub(super) fn recovering() -> bool {
    RECOVER.load(Ordering::Relaxed)
}

/// The warnings left by recovering reads since the last call (for the binary to print).
pub fn take_warnings() -> Vec<String> {
    std::mem::take(&mut *WARNINGS.lock().unwrap_or_else(|p| p.into_inner()))
}

pub(super) fn warn(w: String) {
    WARNINGS.lock().unwrap_or_else(|p| p.into_inner()).push(w);
}

/// `Err(Error::Mcap)` with "corrupt or truncated MCAP file: " and the message.
pub(super) fn damaged(path: &Path, what: impl std::fmt::Display) -> Error {
    Error::Mcap {
        path: path.to_path_buf(),
        message: format!("corrupt or truncated MCAP file: {what}"),
    }
}

/// Footer record: opcode, length, then summary_start, summary_offset_start and the CRC.
const FOOTER_LEN: u64 = 1 + 8 + 20;
/// DataEnd record: opcode, length, then the data section CRC.
const DATA_END_LEN: u64 = 1 + 8 + 4;
const MAGIC_LEN: u64 = 8;

/// The Footer's fields, and where it starts.
#[derive(Debug, Clone, Copy)]
pub(super) struct Footer {
    pub at: u64,
    pub summary_start: u64,
    pub summary_crc: u32,
}

fn read_at(file: &mut File, at: u64, buf: &mut [u8], path: &Path) -> Result<()> {
    file.seek(SeekFrom::Start(at))
        .and_then(|_| file.read_exact(buf))
        .map_err(|e| {
            damaged(
                path,
                format!("cannot read {} bytes at byte {at}: {e}", buf.len()),
            )
        })
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

/// The Header record at byte 8: its length inside the file and its two strings readable.
pub(super) fn header(file: &mut File, size: u64, limit: usize, path: &Path) -> Result<()> {
    let mut head = [0u8; 9];
    if size < MAGIC_LEN + 9 {
        return Err(damaged(
            path,
            format!("{size} bytes, no room for a Header record"),
        ));
    }
    read_at(file, MAGIC_LEN, &mut head, path)?;
    if head[0] != op::HEADER {
        return Err(damaged(
            path,
            format!(
                "the first record (opcode 0x{:02x}) is not a Header",
                head[0]
            ),
        ));
    }
    let len = u64_at(&head, 1);
    let room = size.saturating_sub(MAGIC_LEN + 9 + FOOTER_LEN + MAGIC_LEN);
    if len > room || len > limit as u64 {
        return Err(damaged(
            path,
            format!("the Header record claims {len} bytes, the file has {size}"),
        ));
    }
    let mut body = vec![0u8; len as usize];
    read_at(file, MAGIC_LEN + 9, &mut body, path)?;
    mcap::parse_record(op::HEADER, &body)
        .map_err(|e| damaged(path, format!("the Header record is unreadable: {e}")))?;
    Ok(())
}

/// The Footer before the closing magic.
pub(super) fn footer(file: &mut File, size: u64, path: &Path) -> Result<Footer> {
    let tail = FOOTER_LEN + MAGIC_LEN;
    if size < MAGIC_LEN + tail {
        return Err(damaged(path, "no Footer record at the end"));
    }
    let at = size - tail;
    let mut b = [0u8; (FOOTER_LEN + MAGIC_LEN) as usize];
    read_at(file, at, &mut b, path)?;
    if b[FOOTER_LEN as usize..] != mcap::MAGIC[..] || b[0] != op::FOOTER || u64_at(&b, 1) != 20 {
        return Err(damaged(
            path,
            "it does not end with a Footer record and the MCAP magic (cut short, or not finished writing)",
        ));
    }
    let summary_start = u64_at(&b, 9);
    let crc = u32::from_le_bytes([b[25], b[26], b[27], b[28]]);
    if summary_start > at || (summary_start != 0 && summary_start < MAGIC_LEN + DATA_END_LEN) {
        return Err(damaged(
            path,
            format!("the Footer puts the summary at byte {summary_start}, outside the file"),
        ));
    }
    Ok(Footer {
        at,
        summary_start,
        summary_crc: crc,
    })
}

/// CRC-32 of bytes `from..to` of the file, streamed.
fn crc_of(file: &mut File, from: u64, to: u64, path: &Path) -> Result<u32> {
    file.seek(SeekFrom::Start(from))
        .map_err(|e| damaged(path, format!("cannot seek to byte {from}: {e}")))?;
    let mut hasher = crc32fast::Hasher::new();
    let mut left = to - from;
    let mut buf = vec![0u8; 64 << 10];
    while left > 0 {
        let n = left.min(buf.len() as u64) as usize;
        file.read_exact(&mut buf[..n])
            .map_err(|e| damaged(path, format!("cannot read the bytes a CRC covers: {e}")))?;
        hasher.update(&buf[..n]);
        left -= n as u64;
    }
    Ok(hasher.finalize())
}

/// The summary CRC of the Footer (when the writer stored one): it covers the summary
/// section and the Footer up to the CRC field.
pub(super) fn summary_crc(file: &mut File, f: &Footer, path: &Path) -> Result<()> {
    if f.summary_crc == 0 {
        return Ok(());
    }
    let from = if f.summary_start == 0 {
        f.at
    } else {
        f.summary_start
    };
    let got = crc_of(file, from, f.at + FOOTER_LEN - 4, path)?;
    if got != f.summary_crc {
        return Err(damaged(
            path,
            format!(
                "summary CRC mismatch (the Footer says {:08x}, the summary section has {got:08x}): the channels, statistics or indexes are damaged",
                f.summary_crc
            ),
        ));
    }
    Ok(())
}

/// Where the data section ends (the DataEnd record, which its CRC does not cover) and
/// the CRC the writer stored for it.
#[derive(Debug, Clone, Copy)]
pub(super) struct DataEnd {
    pub at: u64,
    pub saved: u32,
}

/// The DataEnd record that ends the data section, where the Footer says; `None` when
/// the writer stored no data section CRC (zero).
pub(super) fn data_end(file: &mut File, f: &Footer, path: &Path) -> Result<Option<DataEnd>> {
    let end = if f.summary_start == 0 {
        f.at
    } else {
        f.summary_start
    };
    let Some(at) = end.checked_sub(DATA_END_LEN).filter(|&a| a >= MAGIC_LEN) else {
        return Err(damaged(path, "no DataEnd record before the summary"));
    };
    let mut b = [0u8; DATA_END_LEN as usize];
    read_at(file, at, &mut b, path)?;
    if b[0] != op::DATA_END || u64_at(&b, 1) != 4 {
        return Err(damaged(
            path,
            format!("no DataEnd record at byte {at}, where the Footer says the data section ends"),
        ));
    }
    let saved = u32::from_le_bytes([b[9], b[10], b[11], b[12]]);
    Ok((saved != 0).then_some(DataEnd { at, saved }))
}

#[cfg(test)]
thread_local! {
    /// Tests: streamed data section checks made on this thread.
    pub(super) static STREAMED: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// The data section CRC of the DataEnd record (it covers every byte before DataEnd),
/// streamed from the file.
pub(super) fn data_crc(file: &mut File, d: &DataEnd, path: &Path) -> Result<()> {
    #[cfg(test)]
    STREAMED.with(|n| n.set(n.get() + 1));
    let got = crc_of(file, 0, d.at, path)?;
    if got != d.saved {
        return Err(data_crc_mismatch(path, d.saved, got));
    }
    Ok(())
}

/// The data section's CRC is `got`, DataEnd says `saved`.
pub(super) fn data_crc_mismatch(path: &Path, saved: u32, got: u32) -> Error {
    damaged(
        path,
        format!(
            "data section CRC mismatch (DataEnd says {saved:08x}, the data section has {got:08x}): records or messages are damaged"
        ),
    )
}

/// The error for a record error of the `mcap` crate, with its CRC failures in words.
pub(super) fn mcap_error(path: &Path, e: mcap::McapError, chunk_at: Option<u64>) -> Error {
    use mcap::McapError as M;
    let place = chunk_at.map_or_else(String::new, |a| format!(" in the chunk at byte {a}"));
    match e {
        M::BadChunkCrc { saved, calculated } => damaged(
            path,
            format!(
                "chunk CRC mismatch{place} (the chunk says {saved:08x}, its records have {calculated:08x})"
            ),
        ),
        M::BadDataCrc { saved, calculated } => damaged(
            path,
            format!(
                "data section CRC mismatch (DataEnd says {saved:08x}, the data section has {calculated:08x})"
            ),
        ),
        M::BadSummaryCrc { saved, calculated } => damaged(
            path,
            format!(
                "summary CRC mismatch (the Footer says {saved:08x}, the summary section has {calculated:08x})"
            ),
        ),
        M::RecordTooLarge { opcode, len } => damaged(
            path,
            format!(
                "a record (opcode 0x{opcode:02x}) claims {len} bytes, more than the file could hold"
            ),
        ),
        source => Error::McapCorrupt {
            path: path.to_path_buf(),
            source,
        },
    }
}
