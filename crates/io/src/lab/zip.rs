//! The zip container of NumPy's `.npz` files (PKWARE APPNOTE 6.3): the central
//! directory (with Zip64 sizes, which `numpy.savez` writes), members stored or
//! deflated. Each member's sizes are checked against the file before it is read; a
//! deflated member is inflated with its declared size as the bound (itself bounded by
//! [`super::decoded_limit`]) and must match it and its CRC-32. Encrypted members, other
//! compression methods and archives split over several disks are refused.

use std::borrow::Cow;
use std::path::Path;

use super::{Cur, bad, decoded_limit};
use crate::error::Result;

/// One member, as the central directory describes it.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// Its name.
    pub name: String,
    /// 0 (stored) or 8 (deflated); others are refused when read.
    pub method: u16,
    /// General purpose flags (bit 0: encrypted).
    pub flags: u16,
    /// CRC-32 of the data.
    pub crc: u32,
    /// Compressed size.
    pub csize: u64,
    /// Uncompressed size.
    pub usize: u64,
    /// Offset of its local header.
    pub offset: u64,
}

const EOCD: u32 = 0x0605_4b50;
const EOCD64: u32 = 0x0606_4b50;
const LOCATOR64: u32 = 0x0706_4b50;
const CENTRAL: u32 = 0x0201_4b50;
const LOCAL: u32 = 0x0403_4b50;

/// The members listed in the central directory of the archive `b`.
pub fn entries(path: &Path, b: &[u8]) -> Result<Vec<Entry>> {
    let trunc = |what: &str| bad(path, "", format!("not a zip archive, or truncated: {what}"));
    // The end of central directory record: 22 bytes and a comment of up to 64 KiB.
    let lo = b.len().saturating_sub(22 + 0xffff);
    let at = (lo..b.len().saturating_sub(21))
        .rev()
        .find(|&i| b[i..i + 4] == EOCD.to_le_bytes())
        .ok_or_else(|| trunc("no end of central directory record"))?;
    let mut c = Cur::new(b, false);
    c.pos = at + 4;
    let (disk, _, _, total) = (c.u16(), c.u16(), c.u16(), c.u16());
    let (mut count, mut size, mut start) = (
        u64::from(total.unwrap_or(0)),
        u64::from(c.u32().unwrap_or(0)),
        u64::from(c.u32().unwrap_or(0)),
    );
    if disk.unwrap_or(0) != 0 {
        return Err(bad(
            path,
            "",
            "an archive split over several disks is not read",
        ));
    }
    if (count == 0xffff || size == 0xffff_ffff || start == 0xffff_ffff) && at >= 20 {
        let mut l = Cur::new(b, false);
        l.pos = at - 20;
        if l.u32() == Some(LOCATOR64) {
            let _ = l.u32();
            let off = l.u64().ok_or_else(|| trunc("Zip64 locator"))?;
            let mut z = Cur::new(b, false);
            z.pos = usize::try_from(off).unwrap_or(usize::MAX).min(b.len());
            if z.u32() != Some(EOCD64) {
                return Err(trunc("no Zip64 end of central directory record"));
            }
            z.take(20).ok_or_else(|| trunc("Zip64 end record"))?;
            let _ = z.u64();
            count = z.u64().ok_or_else(|| trunc("Zip64 end record"))?;
            size = z.u64().ok_or_else(|| trunc("Zip64 end record"))?;
            start = z.u64().ok_or_else(|| trunc("Zip64 end record"))?;
        }
    }
    let end = start.checked_add(size).filter(|&e| e <= b.len() as u64);
    let Some(end) = end else {
        return Err(trunc("the central directory lies outside the file"));
    };
    let dir = &b[start as usize..end as usize];
    // Each entry takes at least 46 bytes: the count is bounded by the directory's size.
    if count > dir.len() as u64 / 46 {
        return Err(trunc(&format!(
            "{count} members claimed in a {} byte directory",
            dir.len()
        )));
    }
    let mut c = Cur::new(dir, false);
    let mut out = Vec::new();
    for i in 0..count {
        let e = || trunc(&format!("central directory entry {i}"));
        if c.u32() != Some(CENTRAL) {
            return Err(e());
        }
        let f = c.take(42).ok_or_else(e)?;
        let mut h = Cur::new(f, false);
        h.take(4);
        let flags = h.u16().ok_or_else(e)?;
        let method = h.u16().ok_or_else(e)?;
        h.take(4);
        let crc = h.u32().ok_or_else(e)?;
        let mut csize = u64::from(h.u32().ok_or_else(e)?);
        let mut usize_ = u64::from(h.u32().ok_or_else(e)?);
        let (nl, xl, cl) = (
            h.u16().ok_or_else(e)?,
            h.u16().ok_or_else(e)?,
            h.u16().ok_or_else(e)?,
        );
        h.take(8);
        let mut offset = u64::from(h.u32().ok_or_else(e)?);
        let name = String::from_utf8_lossy(c.take(nl.into()).ok_or_else(e)?).into_owned();
        let mut x = Cur::new(c.take(xl.into()).ok_or_else(e)?, false);
        c.take(cl.into()).ok_or_else(e)?;
        while x.left() >= 4 {
            let (id, n) = (x.u16().unwrap_or(0), x.u16().unwrap_or(0));
            let Some(d) = x.take(n.into()) else { break };
            if id == 1 {
                let mut z = Cur::new(d, false);
                for v in [&mut usize_, &mut csize, &mut offset] {
                    if *v == 0xffff_ffff {
                        *v = z.u64().ok_or_else(e)?;
                    }
                }
            }
        }
        out.push(Entry {
            name,
            method,
            flags,
            crc,
            csize,
            usize: usize_,
            offset,
        });
    }
    Ok(out)
}

/// The data of member `e` of the archive `b`: checked against the file's size, inflated
/// with its declared size as the bound, and checked against its CRC-32.
pub fn extract<'a>(path: &Path, b: &'a [u8], e: &Entry) -> Result<Cow<'a, [u8]>> {
    let place = format!("member {}", e.name);
    let err = |m: String| bad(path, &place, m);
    if e.flags & 1 != 0 {
        return Err(err("encrypted: not read".into()));
    }
    let mut c = Cur::new(b, false);
    c.pos = usize::try_from(e.offset).unwrap_or(usize::MAX).min(b.len());
    if c.u32() != Some(LOCAL) {
        return Err(err(
            "no local header where the central directory points".into()
        ));
    }
    let h = c
        .take(26)
        .ok_or_else(|| err("truncated local header".into()))?;
    let skip = usize::from(u16::from_le_bytes([h[22], h[23]]))
        + usize::from(u16::from_le_bytes([h[24], h[25]]));
    c.take(skip)
        .ok_or_else(|| err("truncated local header".into()))?;
    let left = c.left();
    let data = usize::try_from(e.csize)
        .ok()
        .and_then(|n| c.take(n))
        .ok_or_else(|| {
            err(format!(
                "truncated: {} compressed bytes claimed, {left} left",
                e.csize
            ))
        })?;
    let limit = decoded_limit(b.len());
    if e.usize > limit as u64 {
        return Err(err(format!(
            "claims {} bytes uncompressed, more than the {limit} a file of this size may hold",
            e.usize
        )));
    }
    let out: Cow<[u8]> = match e.method {
        0 if e.csize == e.usize => Cow::Borrowed(data),
        0 => return Err(err("a stored member whose sizes differ".into())),
        8 => {
            let v = miniz_oxide::inflate::decompress_to_vec_with_limit(data, e.usize as usize)
                .map_err(|x| {
                    err(format!(
                        "does not inflate to its declared {} bytes: {:?}",
                        e.usize, x.status
                    ))
                })?;
            if v.len() as u64 != e.usize {
                return Err(err(format!(
                    "inflates to {} bytes, {} declared",
                    v.len(),
                    e.usize
                )));
            }
            Cow::Owned(v)
        }
        m => {
            return Err(err(format!(
                "compression method {m} is not read (stored or deflated only)"
            )));
        }
    };
    if crc32fast::hash(&out) != e.crc {
        return Err(err("CRC-32 mismatch: the data is damaged".into()));
    }
    Ok(out)
}
