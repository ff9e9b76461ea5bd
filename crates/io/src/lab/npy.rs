//! NumPy's `.npy` (format versions 1 to 3: a magic string, a header that is a Python
//! dict literal with `descr`, `fortran_order` and `shape`, then the data) and `.npz` (a
//! zip archive of `.npy` members, stored or deflated; see [`super::zip`]).
//!
//! Read: float32 and float64 arrays, either byte order, C or Fortran order. A `.npy` file
//! holds one array: a vector is one channel, a 2-D array of N samples by k columns is k
//! channels named `0` .. `k-1` (or by [`read_npy`]'s `columns`, where `t`, `time` or
//! `time_s` names the time column). An `.npz` archive's 1-D arrays are channels named
//! as the arrays, `t`/`time`/`time_s` is the time vector, `ts`/`dt` or `fs` a scalar
//! sample time or rate, and a text array `<name>_unit` the unit of `<name>`. Other
//! dtypes are listed as not read; object arrays (pickles) are never loaded.

use std::path::Path;

use super::{
    FS_NAMES, Group, Num, Signal, TIME_NAMES, TS_NAMES, Timebase, bad, read_all, to_f64, zip,
};
use crate::error::Result;
use crate::record::Skipped;

/// A 2-D array with at most this many columns (and more rows) is read as channels.
const MAX_COLUMNS: usize = 16;

/// A parsed `.npy` array: its dtype, shape and data.
#[derive(Debug, Clone, PartialEq)]
pub struct Array<'a> {
    /// The dtype string, e.g. `<f8`.
    pub descr: String,
    /// Column-major data.
    pub fortran: bool,
    /// The shape.
    pub shape: Vec<usize>,
    /// The data bytes (exactly the shape's size).
    pub data: &'a [u8],
}

/// The value after `'key':` in a header dict.
fn after<'h>(header: &'h str, key: &str) -> Option<&'h str> {
    let i = header.find(&format!("'{key}'"))?;
    let rest = &header[i + key.len() + 2..];
    Some(rest.trim_start().strip_prefix(':')?.trim_start())
}

/// Parse a `.npy` file's bytes (`place` names it in messages). The data must be exactly
/// what the shape claims: a file shorter (truncated) or longer is refused before any
/// element is read.
pub fn parse<'a>(path: &Path, place: &str, b: &'a [u8]) -> Result<Array<'a>> {
    let e = |m: String| bad(path, place, m);
    if b.len() < 10 || &b[..6] != b"\x93NUMPY" {
        return Err(e("not a .npy array: no \\x93NUMPY magic string".into()));
    }
    let (hlen, start) = match b[6] {
        1 => (usize::from(u16::from_le_bytes([b[8], b[9]])), 10usize),
        2 | 3 if b.len() >= 12 => (u32::from_le_bytes([b[8], b[9], b[10], b[11]]) as usize, 12),
        v => {
            return Err(e(format!(
                ".npy format version {v} is not read (1 to 3 are)"
            )));
        }
    };
    let header = b
        .get(start..start.saturating_add(hlen))
        .ok_or_else(|| e(format!("truncated: the header claims {hlen} bytes")))?;
    let header = std::str::from_utf8(header).map_err(|_| e("the header is not text".into()))?;
    let descr = after(header, "descr")
        .and_then(|s| {
            let q = s.chars().next().filter(|&c| c == '\'' || c == '"')?;
            s[1..].split(q).next()
        })
        .ok_or_else(|| {
            e(format!(
                "a structured or unreadable dtype in the header {}",
                header.trim()
            ))
        })?
        .to_string();
    let fortran = after(header, "fortran_order")
        .map(|s| s.starts_with("True"))
        .ok_or_else(|| e("no fortran_order in the header".into()))?;
    let shape_s = after(header, "shape")
        .and_then(|s| s.strip_prefix('('))
        .and_then(|s| s.split(')').next())
        .ok_or_else(|| e("no shape in the header".into()))?;
    let mut shape = Vec::new();
    for d in shape_s.split(',').map(str::trim).filter(|d| !d.is_empty()) {
        shape.push(
            d.parse::<usize>()
                .map_err(|_| e(format!("shape ({shape_s}): {d} is not a size")))?,
        );
    }
    let data = &b[start + hlen..];
    let size = match dtype(&descr) {
        Some((n, _)) => n.size(),
        None => {
            return Ok(Array {
                descr,
                fortran,
                shape,
                data,
            });
        }
    };
    let need = shape.iter().try_fold(size, |a, &d| a.checked_mul(d));
    if need != Some(data.len()) {
        return Err(e(format!(
            "shape ({shape_s}) of {descr} claims {} bytes of data, the file has {}{}",
            need.map_or("more than 2^64".to_string(), |n| n.to_string()),
            data.len(),
            if need.is_some_and(|n| n > data.len()) {
                " (truncated?)"
            } else {
                ""
            }
        )));
    }
    Ok(Array {
        descr,
        fortran,
        shape,
        data,
    })
}

/// The element type and byte order of a float32/float64 dtype string.
fn dtype(descr: &str) -> Option<(Num, bool)> {
    let (order, kind) = descr.split_at(descr.len().min(1));
    let be = match order {
        "<" | "=" | "|" => false,
        ">" => true,
        _ => return None,
    };
    match kind {
        "f8" => Some((Num::F64, be)),
        "f4" => Some((Num::F32, be)),
        _ => None,
    }
}

impl Array<'_> {
    /// Why it is not read, when its dtype is not float32/float64.
    pub fn unread(&self) -> Option<String> {
        if dtype(&self.descr).is_some() {
            return None;
        }
        Some(match self.descr.as_str() {
            d if d.contains('O') => "an object array (pickled): never loaded".to_string(),
            d if d.contains('U') || d.contains('S') => format!("text (dtype {d})"),
            d => format!("dtype {d}: float32 or float64 expected"),
        })
    }

    /// The columns of a vector (one) or of a 2-D array (one per column), as f64.
    pub fn columns(&self) -> Vec<Vec<f64>> {
        let (num, be) = dtype(&self.descr).expect("checked by unread");
        let all = to_f64(self.data, num, be);
        match self.shape.as_slice() {
            [n, k] if *k > 1 => {
                let (n, k) = (*n, *k);
                if self.fortran {
                    all.chunks_exact(n.max(1)).map(<[f64]>::to_vec).collect()
                } else {
                    (0..k)
                        .map(|j| (0..n).map(|i| all[i * k + j]).collect())
                        .collect()
                }
            }
            _ => vec![all],
        }
    }

    /// A text array's first string (`<U` or `|S` dtype), for units.
    pub fn text(&self) -> Option<String> {
        let d = &self.descr;
        if let Some(n) = d.strip_prefix("<U").and_then(|n| n.parse::<usize>().ok()) {
            let s: String = self
                .data
                .chunks_exact(4)
                .take(n)
                .map(|c| {
                    char::from_u32(u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
                        .unwrap_or('\u{fffd}')
                })
                .collect();
            return Some(s.trim_end_matches('\0').to_string());
        }
        let n = d.strip_prefix("|S")?.parse::<usize>().ok()?;
        let s = &self.data[..n.min(self.data.len())];
        Some(
            String::from_utf8_lossy(s)
                .trim_end_matches('\0')
                .to_string(),
        )
    }
}

/// Read a `.npy` file: one group, with `columns` naming a 2-D array's columns.
pub fn read_npy(path: &Path, columns: Option<&[String]>) -> Result<Vec<Group>> {
    let bytes = read_all(path)?;
    let a = parse(path, "", &bytes)?;
    if let Some(why) = a.unread() {
        return Err(bad(path, "", format!("the array is {why}")));
    }
    if a.shape.len() > 2 || a.shape.len() == 2 && a.shape[1] > MAX_COLUMNS {
        return Err(bad(
            path,
            "",
            format!(
                "shape {:?}: a vector or samples x columns (at most {MAX_COLUMNS}) expected",
                a.shape
            ),
        ));
    }
    let cols = a.columns();
    if let Some(names) = columns {
        if names.len() != cols.len() {
            return Err(bad(
                path,
                "",
                format!(
                    "--columns names {} columns, the array has {}",
                    names.len(),
                    cols.len()
                ),
            ));
        }
    }
    let mut time = Timebase::None;
    let mut signals = Vec::new();
    for (j, values) in cols.into_iter().enumerate() {
        let name = columns.map_or_else(|| j.to_string(), |c| c[j].clone());
        if TIME_NAMES.contains(&name.as_str()) && matches!(time, Timebase::None) {
            time = Timebase::Vector(format!("column {j} ({name})"), values);
            continue;
        }
        signals.push(Signal {
            place: format!("column {j} ({name})"),
            name,
            unit: None,
            values,
        });
    }
    Ok(vec![Group {
        place: "the array".into(),
        signals,
        time,
        t0_ns: None,
    }])
}

/// An `.npz` member, parsed.
struct Member {
    name: String,
    shape: Vec<usize>,
    /// Its columns, when float32/float64.
    cols: Option<Vec<Vec<f64>>>,
    /// Its text, when a text array.
    text: Option<String>,
    /// Why it is not read, when it is not.
    why: Option<String>,
}

/// Read an `.npz` archive: one group of its arrays, and those not read.
pub fn read_npz(path: &Path) -> Result<(Vec<Group>, Vec<Skipped>)> {
    let bytes = read_all(path)?;
    let mut arrays = Vec::new();
    let mut skipped = Vec::new();
    for e in zip::entries(path, &bytes)? {
        let Some(name) = e.name.strip_suffix(".npy") else {
            skipped.push(Skipped {
                name: e.name.clone(),
                why: "not a .npy member".into(),
            });
            continue;
        };
        let data = zip::extract(path, &bytes, &e)?;
        let place = format!("array {name}");
        let a = parse(path, &place, &data)?;
        let text = a.text();
        let why = a.unread();
        let cols = if why.is_none() {
            Some(a.columns())
        } else {
            None
        };
        arrays.push(Member {
            name: name.to_string(),
            shape: a.shape.clone(),
            cols,
            text,
            why,
        });
    }
    let find = |names: &[&str]| arrays.iter().find(|a| names.contains(&a.name.as_str()));
    let scalar = |a: &Member| {
        a.cols
            .as_ref()
            .filter(|c| c.len() == 1 && c[0].len() == 1)
            .map(|c| c[0][0])
    };
    let mut time = Timebase::None;
    if let Some(a) = find(&TIME_NAMES) {
        match &a.cols {
            Some(c) if c.len() == 1 => {
                time = Timebase::Vector(format!("array {}", a.name), c[0].clone())
            }
            _ => {
                return Err(bad(
                    path,
                    format!("array {}", a.name),
                    "the time vector is not a float vector",
                ));
            }
        }
    } else if let Some(a) = find(&TS_NAMES) {
        let ts = scalar(a).ok_or_else(|| {
            bad(
                path,
                format!("array {}", a.name),
                "the sample time is not a float scalar",
            )
        })?;
        time = Timebase::Period(format!("array {}", a.name), ts, 0.0);
    } else if let Some(a) = find(&FS_NAMES) {
        let fs = scalar(a).ok_or_else(|| {
            bad(
                path,
                format!("array {}", a.name),
                "the sample rate is not a float scalar",
            )
        })?;
        time = Timebase::Period(format!("array {}", a.name), 1.0 / fs, 0.0);
    }
    let is_meta = |n: &str| {
        TIME_NAMES.contains(&n)
            || TS_NAMES.contains(&n)
            || FS_NAMES.contains(&n)
            || n.ends_with("_unit")
    };
    let unit_of = |n: &str| {
        arrays
            .iter()
            .find(|a| a.name == format!("{n}_unit"))
            .and_then(|a| a.text.clone())
            .filter(|u| !u.is_empty())
    };
    let mut signals = Vec::new();
    for m in &arrays {
        let (name, shape) = (&m.name, &m.shape);
        if is_meta(name) {
            continue;
        }
        match (&m.cols, &m.why) {
            (_, Some(why)) => skipped.push(Skipped {
                name: name.clone(),
                why: why.clone(),
            }),
            (Some(c), None) if shape.len() == 1 && shape[0] >= 2 => signals.push(Signal {
                name: name.clone(),
                place: format!("array {name}"),
                unit: unit_of(name),
                values: c[0].clone(),
            }),
            (Some(c), None)
                if shape.len() == 2 && shape[1] <= MAX_COLUMNS && shape[0] > shape[1] =>
            {
                for (j, col) in c.iter().enumerate() {
                    signals.push(Signal {
                        name: format!("{name}[{j}]"),
                        place: format!("array {name}, column {j}"),
                        unit: None,
                        values: col.clone(),
                    });
                }
            }
            _ => skipped.push(Skipped {
                name: name.clone(),
                why: format!("shape {shape:?}, not a signal"),
            }),
        }
    }
    Ok((
        vec![Group {
            place: "the archive's arrays".into(),
            signals,
            time,
            t0_ns: None,
        }],
        skipped,
    ))
}
