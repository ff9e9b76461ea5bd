//! The data section's CRC of an indexed file, from the pieces that are read anyway.
//!
//! The data section (every byte before the DataEnd record) is cut at the chunks'
//! starts. Each chunk being decoded has a span, from its start to the next chunk's
//! start (its message indexes included; the last one's to DataEnd), which its chunk
//! worker hashes as it reads the chunk (`chunks`). What no worker reads (before the
//! first chunk, the chunks not decoded, after the last) is hashed by [`hash_gaps`].
//! The pieces' CRCs are combined in file order ([`crc32fast::Hasher::combine`]):
//! the CRC of the whole section, without a pass of its own over the file.
//!
//! The chunk indexes must lie one after another inside the data section for the
//! spans to cover it exactly once; when they do not (a damaged summary), there is no
//! plan, and the section is streamed as before.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use crc32fast::Hasher;
use mcap::records::ChunkIndex;

/// Bytes read at a time for a piece that is only hashed.
pub(super) const PIECE: u64 = 1 << 20;

/// One piece of the data section, in file order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Piece {
    /// The span of the decoded chunk with this position among those decoded.
    Chunk(usize),
    /// Bytes `from..to` no worker reads.
    Gap(u64, u64),
}

/// How the data section `0..at` is cut into pieces.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Plan {
    /// Where the span of each decoded chunk ends (it starts at the chunk's start).
    pub ends: Vec<u64>,
    pieces: Vec<Piece>,
}

/// The pieces of the data section `0..at` for the chunks `all` of the summary, of
/// which `decoded` (in file order) are read; `None` when the chunks overlap or
/// extend past the data section.
pub(super) fn plan(all: &[ChunkIndex], decoded: &[&ChunkIndex], at: u64) -> Option<Plan> {
    let mut chunks: Vec<(u64, u64)> = all
        .iter()
        .map(|c| (c.chunk_start_offset, c.chunk_length))
        .collect();
    chunks.sort_unstable();
    let mut end = 0;
    for &(start, len) in &chunks {
        if start < end {
            return None;
        }
        end = start.checked_add(len)?;
    }
    if end > at {
        return None;
    }
    let mut ends = vec![0; decoded.len()];
    let mut pieces = Vec::new();
    let mut next_decoded = decoded.iter().enumerate().peekable();
    let mut done = 0;
    for (i, &(start, _)) in chunks.iter().enumerate() {
        let Some(&(k, c)) = next_decoded.peek() else {
            break;
        };
        if c.chunk_start_offset != start {
            continue;
        }
        next_decoded.next();
        if done < start {
            pieces.push(Piece::Gap(done, start));
        }
        done = chunks.get(i + 1).map_or(at, |n| n.0);
        ends[k] = done;
        pieces.push(Piece::Chunk(k));
    }
    if next_decoded.next().is_some() {
        return None;
    }
    if done < at {
        pieces.push(Piece::Gap(done, at));
    }
    Some(Plan { ends, pieces })
}

impl Plan {
    /// The bytes [`hash_gaps`] reads.
    pub fn gap_bytes(&self) -> u64 {
        self.gaps().map(|(a, b)| b - a).sum()
    }

    fn gaps(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        self.pieces.iter().filter_map(|p| match *p {
            Piece::Gap(a, b) => Some((a, b)),
            Piece::Chunk(_) => None,
        })
    }

    /// The CRC of the data section from the decoded chunks' spans (`chunks`, by
    /// position) and the gaps' ([`hash_gaps`]); `None` when a piece went unhashed.
    pub fn combine(&self, chunks: &[Option<Hasher>], gaps: Option<&[Hasher]>) -> Option<u32> {
        let mut gaps = gaps?.iter();
        let mut total = Hasher::new();
        for p in &self.pieces {
            match p {
                Piece::Chunk(k) => total.combine(chunks.get(*k)?.as_ref()?),
                Piece::Gap(..) => total.combine(gaps.next()?),
            }
        }
        Some(total.finalize())
    }
}

/// The CRCs of the gaps of `plan`, in order, read from the file at `path`; `None` when
/// one cannot be read.
pub(super) fn hash_gaps(plan: &Plan, path: &Path) -> Option<Vec<Hasher>> {
    let mut file = File::open(path).ok()?;
    let mut buf = Vec::new();
    plan.gaps()
        .map(|(from, to)| hash_range(&mut file, from, to, Hasher::new(), &mut buf))
        .collect()
}

/// `h` updated with bytes `from..to` of `file`, read [`PIECE`] bytes at a time into
/// `buf`; `None` when they cannot be read.
pub(super) fn hash_range(
    file: &mut File,
    from: u64,
    to: u64,
    mut h: Hasher,
    buf: &mut Vec<u8>,
) -> Option<Hasher> {
    file.seek(SeekFrom::Start(from)).ok()?;
    let mut left = to.checked_sub(from)?;
    buf.resize(left.min(PIECE) as usize, 0);
    while left > 0 {
        let n = left.min(PIECE) as usize;
        file.read_exact(&mut buf[..n]).ok()?;
        h.update(&buf[..n]);
        left -= n as u64;
    }
    Some(h)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(start: u64, len: u64) -> ChunkIndex {
        ChunkIndex {
            message_start_time: 0,
            message_end_time: 0,
            chunk_start_offset: start,
            chunk_length: len,
            message_index_offsets: Default::default(),
            message_index_length: 0,
            compression: String::new(),
            compressed_size: 0,
            uncompressed_size: 0,
        }
    }

    #[test]
    fn the_pieces_cover_the_data_section_once_in_file_order() {
        let all = [chunk(300, 50), chunk(100, 100), chunk(500, 20)];
        // Decoded: the chunks at 100 and 500; the one at 300 is a gap.
        let p = plan(&all, &[&all[1], &all[2]], 700).unwrap();
        assert_eq!(p.ends, [300, 700]);
        assert_eq!(
            p.pieces,
            [
                Piece::Gap(0, 100),
                Piece::Chunk(0),
                Piece::Gap(300, 500),
                Piece::Chunk(1)
            ]
        );
        assert_eq!(p.gap_bytes(), 300);
        let p = plan(&all, &[&all[0]], 700).unwrap();
        assert_eq!(p.ends, [500]);
        assert_eq!(
            p.pieces,
            [Piece::Gap(0, 300), Piece::Chunk(0), Piece::Gap(500, 700)]
        );
        // Nothing decoded: one gap, the whole section.
        assert_eq!(plan(&all, &[], 700).unwrap().pieces, [Piece::Gap(0, 700)]);
        // Overlapping chunks, or one past DataEnd: no plan.
        assert!(plan(&[chunk(100, 100), chunk(150, 10)], &[], 700).is_none());
        assert!(plan(&all, &[], 510).is_none());
        assert!(plan(&[chunk(u64::MAX, 2)], &[], 700).is_none());
    }

    #[test]
    fn combined_pieces_are_the_crc_of_the_whole() {
        let bytes: Vec<u8> = (0..5000u32).map(|i| (i * 7 % 251) as u8).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b");
        std::fs::write(&path, &bytes).unwrap();
        let all = [chunk(1000, 700), chunk(2000, 100), chunk(3000, 1)];
        let p = plan(&all, &[&all[0], &all[2]], 4500).unwrap();
        let mut f = File::open(&path).unwrap();
        let mut buf = Vec::new();
        let spans: Vec<Option<Hasher>> = [(1000, p.ends[0]), (3000, p.ends[1])]
            .iter()
            .map(|&(a, b)| hash_range(&mut f, a, b, Hasher::new(), &mut buf))
            .collect();
        let gaps = hash_gaps(&p, &path).unwrap();
        assert_eq!(
            p.combine(&spans, Some(&gaps)),
            Some(crc32fast::hash(&bytes[..4500]))
        );
        // A piece not hashed: no CRC.
        assert_eq!(p.combine(&[spans[0].clone(), None], Some(&gaps)), None);
        assert_eq!(p.combine(&spans, None), None);
        // A gap past the end of the file cannot be read.
        let p = plan(&all, &[], 9000).unwrap();
        assert!(hash_gaps(&p, &path).is_none());
    }
}
