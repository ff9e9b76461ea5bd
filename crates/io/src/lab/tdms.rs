//! LabVIEW TDMS files (NI, "TDMS File Format Internal Structure"): segments of a 28-byte
//! lead-in (`TDSm`, table of contents, version, next segment and raw data offsets),
//! metadata (objects `/'group'/'channel'` with their raw data index and properties) and
//! raw data in chunks, contiguous or interleaved, either byte order. An object whose
//! raw data index is `0` keeps the previous segment's; a segment without `kTocNewObjList`
//! keeps the previous object list.
//!
//! Channels are named by their channel name (or `group/channel` where two groups share a
//! name). The rate comes from the `wf_increment` property (s), the start from
//! `wf_start_time` (and `wf_start_offset`), the unit from `unit_string`; a channel without
//! `wf_increment` takes its timebase from a channel `time`/`t`/`time_s` of its group.
//! DAQmx raw data, strings, timestamps, booleans and complex channels are not read.
//!
//! Every count and offset in the file is checked against the bytes present; the samples
//! of a channel are allocated only once all its chunks were found inside the file.

use std::collections::HashMap;
use std::path::Path;

use super::{Cur, Group, Num, Signal, TIME_NAMES, Timebase, bad, read_all, to_f64};
use crate::error::Result;
use crate::record::Skipped;

pub(crate) const TOC_META: u32 = 1 << 1;
const TOC_NEW_OBJ_LIST: u32 = 1 << 2;
const TOC_RAW: u32 = 1 << 3;
const TOC_INTERLEAVED: u32 = 1 << 5;
const TOC_BIG_ENDIAN: u32 = 1 << 6;
const TOC_DAQMX: u32 = 1 << 7;

/// Seconds from 1904-01-01 (TDMS's epoch) to 1970-01-01.
const EPOCH_1904_TO_1970_S: i64 = 2_082_844_800;

/// A property value.
#[derive(Debug, Clone, PartialEq)]
enum Prop {
    Num(f64),
    Text(String),
    /// Seconds since 1904 and fractions of 2^-64 s.
    Time(i64, u64),
    Other,
}

/// Where some of an object's values are: offset, count, stride (bytes), byte order.
#[derive(Debug, Clone, Copy)]
struct Piece {
    at: usize,
    count: usize,
    stride: usize,
    be: bool,
}

/// What is known of an object (root, group or channel).
#[derive(Debug, Default)]
struct Obj {
    path: String,
    ty: u32,
    /// Values per chunk in the current segment, `None` when it has no raw data there.
    count: Option<u64>,
    /// Values per chunk of its last raw data index (what index `0` repeats).
    last: Option<u64>,
    /// Bytes per chunk of a string channel (its index's total size).
    string_bytes: u64,
    props: HashMap<String, Prop>,
    pieces: Vec<Piece>,
}

/// The element type of a TDMS data type code, or `None` when it is not numeric.
fn num(ty: u32) -> Option<Num> {
    Some(match ty {
        1 => Num::I8,
        2 => Num::I16,
        3 => Num::I32,
        4 => Num::I64,
        5 => Num::U8,
        6 => Num::U16,
        7 => Num::U32,
        8 => Num::U64,
        9 | 0x19 => Num::F32,
        10 | 0x1A => Num::F64,
        _ => return None,
    })
}

/// Bytes of one value of a fixed-size type (numeric or not).
fn fixed_size(ty: u32) -> Option<usize> {
    num(ty).map(Num::size).or(match ty {
        0x21 => Some(1),
        0x44 | 0x10_000d | 11 => Some(16),
        0x08_000c => Some(8),
        _ => None,
    })
}

/// The name of a TDMS data type, for messages.
fn type_name(ty: u32) -> String {
    match ty {
        0x20 => "text".into(),
        0x21 => "boolean".into(),
        0x44 => "timestamps".into(),
        0x08_000c | 0x10_000d => "complex".into(),
        11 => "extended float".into(),
        t => format!("data type 0x{t:x}"),
    }
}

/// The components of an object path: `/'g'/'c'` -> `["g", "c"]` (`''` is a quote).
fn components(path: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut chars = path.chars().peekable();
    while let Some(c) = chars.next() {
        if c != '\'' {
            continue;
        }
        let mut s = String::new();
        while let Some(c) = chars.next() {
            if c == '\'' {
                if chars.peek() == Some(&'\'') {
                    chars.next();
                    s.push('\'');
                } else {
                    break;
                }
            } else {
                s.push(c);
            }
        }
        out.push(s);
    }
    out
}

/// A string: u32 length, then UTF-8.
fn string(c: &mut Cur<'_>) -> Option<String> {
    let n = c.u32()? as usize;
    Some(String::from_utf8_lossy(c.take(n)?).into_owned())
}

/// A property's value of type `ty`.
fn prop(c: &mut Cur<'_>, ty: u32) -> Option<Prop> {
    Some(match ty {
        0x20 => Prop::Text(string(c)?),
        0x44 => {
            let (frac, secs) = if c.be {
                let s = c.i64()?;
                (c.u64()?, s)
            } else {
                let f = c.u64()?;
                (f, c.i64()?)
            };
            Prop::Time(secs, frac)
        }
        t => match num(t) {
            Some(n) => Prop::Num(to_f64(c.take(n.size())?, n, c.be)[0]),
            None => {
                c.take(fixed_size(t)?)?;
                Prop::Other
            }
        },
    })
}

/// Parse the segments of a TDMS file: its objects, in order of appearance.
fn objects(path: &Path, b: &[u8]) -> Result<Vec<Obj>> {
    let mut objs: Vec<Obj> = Vec::new();
    let mut index: HashMap<String, usize> = HashMap::new();
    let mut active: Vec<usize> = Vec::new();
    let mut pos = 0usize;
    while pos < b.len() {
        let e = |m: String| bad(path, "", format!("segment at byte {pos}: {m}"));
        if b.len() - pos < 28 || &b[pos..pos + 4] != b"TDSm" {
            return Err(e(if pos == 0 {
                "not a TDMS file (no TDSm lead-in)".into()
            } else {
                "truncated or damaged: no TDSm lead-in".into()
            }));
        }
        let toc = u32::from_le_bytes([b[pos + 4], b[pos + 5], b[pos + 6], b[pos + 7]]);
        let be = toc & TOC_BIG_ENDIAN != 0;
        let mut c = Cur::new(b, be);
        c.pos = pos + 8;
        let _version = c.u32();
        let (next, raw) = (c.u64().unwrap_or(0), c.u64().unwrap_or(0));
        let lead_end = pos + 28;
        let left = (b.len() - lead_end) as u64;
        let seg_len = if next == u64::MAX { left } else { next };
        if seg_len > left || raw > seg_len {
            return Err(e(format!(
                "truncated: the segment claims {seg_len} bytes (raw data at {raw}), {left} are left"
            )));
        }
        let (seg_end, raw_start) = (lead_end + seg_len as usize, lead_end + raw as usize);
        if toc & TOC_META != 0 {
            if toc & TOC_NEW_OBJ_LIST != 0 {
                active.clear();
            }
            let mut m = Cur::new(&b[..raw_start], be);
            m.pos = lead_end;
            let trunc = || e("truncated metadata".into());
            let n = m.u32().ok_or_else(trunc)? as usize;
            if n > m.left() / 12 {
                return Err(e(format!(
                    "{n} objects claimed in {} bytes of metadata",
                    m.left()
                )));
            }
            for _ in 0..n {
                let p = string(&mut m).ok_or_else(trunc)?;
                let id = *index.entry(p.clone()).or_insert_with(|| {
                    objs.push(Obj {
                        path: p.clone(),
                        ..Obj::default()
                    });
                    objs.len() - 1
                });
                let o = &mut objs[id];
                match m.u32().ok_or_else(trunc)? {
                    0xffff_ffff => o.count = None,
                    0 => {
                        if o.last.is_none() {
                            return Err(e(format!(
                                "object {p} repeats a raw data index it never had"
                            )));
                        }
                        o.count = o.last;
                    }
                    0x6912_0000 | 0x6913_0000 | 0x0000_1269 | 0x0000_1369 => {
                        return Err(bad(
                            path,
                            format!("channel {p}"),
                            "DAQmx raw data is not read",
                        ));
                    }
                    len => {
                        let info = m.take((len as usize).saturating_sub(4)).ok_or_else(trunc)?;
                        let mut i = Cur::new(info, be);
                        o.ty = i.u32().ok_or_else(trunc)?;
                        let dim = i.u32().ok_or_else(trunc)?;
                        if dim != 1 {
                            return Err(bad(
                                path,
                                format!("channel {p}"),
                                format!("array dimension {dim} (1 expected)"),
                            ));
                        }
                        o.count = Some(i.u64().ok_or_else(trunc)?);
                        o.last = o.count;
                        o.string_bytes = if o.ty == 0x20 {
                            i.u64().ok_or_else(trunc)?
                        } else {
                            0
                        };
                    }
                }
                if o.count.is_some() && !active.contains(&id) {
                    active.push(id);
                }
                let np = m.u32().ok_or_else(trunc)? as usize;
                if np > m.left() / 9 {
                    return Err(e(format!("{np} properties claimed in {} bytes", m.left())));
                }
                for _ in 0..np {
                    let name = string(&mut m).ok_or_else(trunc)?;
                    let ty = m.u32().ok_or_else(trunc)?;
                    let v = prop(&mut m, ty)
                        .ok_or_else(|| e(format!("property {name} of {p}: unreadable value")))?;
                    objs[id].props.insert(name, v);
                }
            }
        }
        if toc & TOC_RAW != 0 && raw_start < seg_end {
            if toc & TOC_DAQMX != 0 {
                return Err(e("DAQmx raw data is not read".into()));
            }
            raw_data(
                path,
                pos,
                &mut objs,
                &active,
                raw_start,
                seg_end,
                toc & TOC_INTERLEAVED != 0,
                be,
            )?;
        }
        pos = seg_end;
        if next == u64::MAX {
            break;
        }
    }
    Ok(objs)
}

/// Record where the values of the active objects are in the raw data `start..end`.
#[allow(clippy::too_many_arguments)]
fn raw_data(
    path: &Path,
    pos: usize,
    objs: &mut [Obj],
    active: &[usize],
    start: usize,
    end: usize,
    interleaved: bool,
    be: bool,
) -> Result<()> {
    let e = |m: String| bad(path, "", format!("segment at byte {pos}: {m}"));
    let len = (end - start) as u64;
    let mut chunk = 0u64;
    let mut row = 0usize;
    for &id in active {
        let o = &objs[id];
        let Some(n) = o.count else { continue };
        let bytes = match fixed_size(o.ty) {
            Some(s) => {
                row += s;
                n.checked_mul(s as u64)
            }
            None if o.ty == 0x20 => Some(o.string_bytes),
            None => {
                return Err(bad(
                    path,
                    format!("channel {}", o.path),
                    format!("data type 0x{:x} is unknown", o.ty),
                ));
            }
        };
        chunk = bytes
            .and_then(|x| chunk.checked_add(x))
            .filter(|&c| c <= len)
            .ok_or_else(|| {
                e(format!(
                    "object {} claims more values than the {len} bytes of raw data hold",
                    o.path
                ))
            })?;
    }
    if chunk == 0 {
        return Ok(());
    }
    if len % chunk != 0 {
        return Err(e(format!(
            "{len} bytes of raw data are not a whole number of {chunk}-byte chunks (truncated?)"
        )));
    }
    let mut at = start;
    for _ in 0..len / chunk {
        let mut col = 0usize;
        for &id in active {
            let o = &mut objs[id];
            let Some(n) = o.count else { continue };
            let n = n as usize;
            match fixed_size(o.ty) {
                Some(s) if interleaved => {
                    o.pieces.push(Piece {
                        at: at + col,
                        count: n,
                        stride: row,
                        be,
                    });
                    col += s;
                }
                Some(s) => {
                    o.pieces.push(Piece {
                        at,
                        count: n,
                        stride: s,
                        be,
                    });
                    at += n * s;
                }
                None => at += o.string_bytes as usize,
            }
        }
        if interleaved {
            at += chunk as usize;
        }
    }
    Ok(())
}

/// The values of a numeric object.
fn values(b: &[u8], o: &Obj, n: Num) -> Vec<f64> {
    let total: usize = o.pieces.iter().map(|p| p.count).sum();
    let mut v = Vec::with_capacity(total);
    let s = n.size();
    for p in &o.pieces {
        if p.stride == s {
            v.extend(to_f64(&b[p.at..p.at + p.count * s], n, p.be));
        } else {
            for k in 0..p.count {
                let a = p.at + k * p.stride;
                v.extend(to_f64(&b[a..a + s], n, p.be));
            }
        }
    }
    v
}

/// Read a TDMS file: one group per channel (each with its own timebase) and the
/// channels not read.
pub fn read(path: &Path) -> Result<(Vec<Group>, Vec<Skipped>)> {
    let b = read_all(path)?;
    let objs = objects(path, &b)?;
    let chans: Vec<(&Obj, Vec<String>)> = objs
        .iter()
        .map(|o| (o, components(&o.path)))
        .filter(|(_, c)| c.len() == 2)
        .collect();
    let name_of = |c: &[String]| {
        if chans.iter().filter(|(_, d)| d[1] == c[1]).count() > 1 {
            format!("{}/{}", c[0], c[1])
        } else {
            c[1].clone()
        }
    };
    let mut groups = Vec::new();
    let mut skipped = Vec::new();
    for (o, c) in &chans {
        let name = name_of(c);
        let Some(n) = num(o.ty) else {
            skipped.push(Skipped {
                name,
                why: format!("not numeric ({})", type_name(o.ty)),
            });
            continue;
        };
        if TIME_NAMES.contains(&c[1].as_str()) {
            continue;
        }
        let place = format!("channel '{}'/'{}'", c[0], c[1]);
        let prop_num = |k: &str| match o.props.get(k) {
            Some(Prop::Num(x)) => Some(*x),
            _ => None,
        };
        let offset = prop_num("wf_start_offset").unwrap_or(0.0);
        let (time, t0_ns) = match prop_num("wf_increment") {
            Some(dt) => {
                let t0_ns = match o.props.get("wf_start_time") {
                    Some(Prop::Time(s, f)) if *s >= EPOCH_1904_TO_1970_S => {
                        let ns = (*s - EPOCH_1904_TO_1970_S) as u128 * 1_000_000_000
                            + ((u128::from(*f) * 1_000_000_000) >> 64);
                        u64::try_from(ns)
                            .ok()
                            .map(|ns| ns.saturating_add((offset * 1e9).round() as u64))
                    }
                    _ => None,
                };
                let t0 = t0_ns.map_or(offset, |ns| ns as f64 * 1e-9);
                (
                    Timebase::Period(format!("{place}, property wf_increment"), dt, t0),
                    t0_ns,
                )
            }
            None => match chans.iter().find(|(t, d)| {
                d[0] == c[0] && TIME_NAMES.contains(&d[1].as_str()) && num(t.ty).is_some()
            }) {
                Some((t, d)) => (
                    Timebase::Vector(
                        format!("channel '{}'/'{}'", d[0], d[1]),
                        values(&b, t, num(t.ty).expect("numeric")),
                    ),
                    None,
                ),
                None => (Timebase::None, None),
            },
        };
        let unit = match o.props.get("unit_string") {
            Some(Prop::Text(u)) if !u.is_empty() => Some(u.clone()),
            _ => None,
        };
        groups.push(Group {
            place: place.clone(),
            signals: vec![Signal {
                name,
                place,
                unit,
                values: values(&b, o, n),
            }],
            time,
            t0_ns,
        });
    }
    Ok((groups, skipped))
}
