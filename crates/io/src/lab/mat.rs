//! MATLAB MAT-files, version 5 (also what MATLAB's `-v6` and `-v7` save): the data
//! elements of the MAT-File Format reference (MathWorks, "MAT-File Format", 2023),
//! parsed into [`Value`]s. Compressed variables (`miCOMPRESSED`, MATLAB's default since
//! v7) are inflated with a bound ([`super::decoded_limit`]). Version 7.3 files (HDF5)
//! and version 4 files are recognised and refused with a message saying how to save a
//! version 5 file.
//!
//! Every size the file claims (an element's byte count, dimensions, the number of
//! fields or cells) is checked against the bytes present before it is used.

use std::path::Path;

use super::{Cur, MAX_DEPTH, Num, bad, decoded_limit, to_f64};
use crate::error::Result;

/// One variable (or struct field, or cell) of a MAT-file.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A real numeric array (any class), as f64, column-major.
    Numeric {
        /// Dimensions.
        dims: Vec<usize>,
        /// The elements.
        re: Vec<f64>,
    },
    /// A character array, one string per row (trailing blanks removed).
    Char(Vec<String>),
    /// A struct array: field names, and for each element the fields' values.
    Struct {
        /// Dimensions.
        dims: Vec<usize>,
        /// Field names.
        fields: Vec<String>,
        /// `elems[i][f]`: field `f` of element `i` (column-major).
        elems: Vec<Vec<Value>>,
    },
    /// A cell array (column-major).
    Cell(Vec<Value>),
    /// A class that is not read (complex, logical, sparse, object, function handle, ...).
    Other(String),
}

impl Value {
    /// The named field of a 1x1 struct.
    pub fn field(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Struct { fields, elems, .. } if elems.len() == 1 => {
                fields.iter().position(|f| f == name).map(|i| &elems[0][i])
            }
            _ => None,
        }
    }

    /// A row or column vector (or scalar) of numbers.
    pub fn vector(&self) -> Option<&[f64]> {
        match self {
            Value::Numeric { dims, re } if dims.iter().filter(|&&d| d != 1).count() <= 1 => {
                Some(re)
            }
            _ => None,
        }
    }

    /// A scalar number.
    pub fn scalar(&self) -> Option<f64> {
        self.vector().filter(|v| v.len() == 1).map(|v| v[0])
    }

    /// A one-line string (a char row vector).
    pub fn text(&self) -> Option<&str> {
        match self {
            Value::Char(rows) if rows.len() == 1 => Some(&rows[0]),
            _ => None,
        }
    }

    /// The strings of a char matrix (one per row) or a cell array of strings.
    pub fn texts(&self) -> Option<Vec<String>> {
        match self {
            Value::Char(rows) => Some(rows.clone()),
            Value::Cell(items) => items.iter().map(|v| v.text().map(String::from)).collect(),
            _ => None,
        }
    }

    /// What it is, for messages: `1x4096 double`, `char`, `1x3 struct`.
    pub fn kind(&self) -> String {
        let d = |dims: &[usize]| {
            dims.iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join("x")
        };
        match self {
            Value::Numeric { dims, .. } => format!("{} numeric", d(dims)),
            Value::Char(_) => "char".to_string(),
            Value::Struct { dims, .. } => format!("{} struct", d(dims)),
            Value::Cell(items) => format!("cell of {}", items.len()),
            Value::Other(what) => what.clone(),
        }
    }
}

/// A named top-level variable.
#[derive(Debug, Clone, PartialEq)]
pub struct Var {
    /// Its name.
    pub name: String,
    /// Its value.
    pub value: Value,
}

const MI_MATRIX: u32 = 14;
const MI_COMPRESSED: u32 = 15;

/// The element type of a MAT `mi*` data type code.
fn mi_num(ty: u32) -> Option<Num> {
    Some(match ty {
        1 => Num::I8,
        2 => Num::U8,
        3 => Num::I16,
        4 => Num::U16,
        5 => Num::I32,
        6 => Num::U32,
        7 => Num::F32,
        9 => Num::F64,
        12 => Num::I64,
        13 => Num::U64,
        _ => return None,
    })
}

/// The parser's context: the file (for messages), its byte order, its size.
struct Ctx<'p> {
    path: &'p Path,
    be: bool,
    limit: usize,
}

/// Read one data element (tag and data, small or not, with its padding skipped):
/// its type and data, or a message saying what is missing.
fn element<'a>(c: &mut Cur<'a>, padded: bool) -> std::result::Result<(u32, &'a [u8]), String> {
    let at = c.pos;
    let w = c
        .u32()
        .ok_or_else(|| format!("truncated at byte {at}: no room for a tag"))?;
    if w >> 16 != 0 {
        let n = (w >> 16) as usize;
        let d = c.take(4).ok_or_else(|| format!("truncated at byte {at}"))?;
        if n > 4 {
            return Err(format!(
                "a small data element at byte {at} claims {n} bytes (at most 4)"
            ));
        }
        return Ok((w & 0xffff, &d[..n]));
    }
    let n = c
        .u32()
        .ok_or_else(|| format!("truncated at byte {at}: no room for a tag"))? as usize;
    let left = c.left();
    let data = c.take(n).ok_or_else(|| {
        format!("truncated: the data element at byte {at} claims {n} bytes, {left} are left")
    })?;
    if padded {
        let pad = (8 - n % 8) % 8;
        c.pos += pad.min(c.left());
    }
    Ok((w, data))
}

/// Parse a MAT-file v5 held in `bytes`: its variables, in the file's order.
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Vec<Var>> {
    if bytes.len() >= 8 && &bytes[..8] == b"\x89HDF\r\n\x1a\n" || is_v73(bytes) {
        return Err(bad(
            path,
            "",
            "a MATLAB 7.3 MAT-file (HDF5), which is not read: save it as version 7 with \
             save(file, ..., '-v7'), or from Python with scipy.io.savemat",
        ));
    }
    if bytes.len() < 128 || !bytes.starts_with(b"MATLAB 5.0 MAT-file") && !is_v5_tail(bytes) {
        return Err(bad(
            path,
            "",
            "not a MAT-file version 5: no 'MATLAB 5.0 MAT-file' header (version 4 files \
             and other formats are not read)",
        ));
    }
    let be = &bytes[126..128] == b"MI";
    let ctx = Ctx {
        path,
        be,
        limit: decoded_limit(bytes.len()),
    };
    let mut c = Cur::new(bytes, be);
    c.pos = 128;
    let mut vars = Vec::new();
    while c.left() >= 8 {
        let at = c.pos;
        let (ty, data) = element(&mut c, true).map_err(|m| bad(path, "", m))?;
        if ty == MI_COMPRESSED {
            // Compressed elements are not padded.
            c.pos = at + 8 + data.len();
        }
        let (name, value) = match ty {
            MI_MATRIX => ctx.matrix(data, 0)?,
            MI_COMPRESSED => {
                let inner =
                    miniz_oxide::inflate::decompress_to_vec_zlib_with_limit(data, ctx.limit)
                        .map_err(|e| {
                            bad(
                                path,
                                "",
                                format!(
                                    "the compressed variable at byte {at} does not inflate: {e:?}"
                                ),
                            )
                        })?;
                let mut ic = Cur::new(&inner, be);
                let (ty, d) = element(&mut ic, true)
                    .map_err(|m| bad(path, "", format!("compressed variable at byte {at}: {m}")))?;
                if ty != MI_MATRIX {
                    continue;
                }
                ctx.matrix(d, 0)?
            }
            _ => continue,
        };
        vars.push(Var { name, value });
    }
    Ok(vars)
}

fn is_v73(bytes: &[u8]) -> bool {
    bytes.len() >= 128
        && bytes.starts_with(b"MATLAB 7.3 MAT-file")
        && matches!(&bytes[124..128], [0, 2, b'I', b'M'] | [2, 0, b'M', b'I'])
}

/// A v5 header whose text does not start as MATLAB's does (other writers): version
/// 0x0100 and the endian indicator.
fn is_v5_tail(bytes: &[u8]) -> bool {
    matches!(&bytes[124..128], [0, 1, b'I', b'M'] | [1, 0, b'M', b'I'])
}

impl Ctx<'_> {
    /// Parse the contents of a `miMATRIX` element: its name and value.
    fn matrix(&self, data: &[u8], depth: usize) -> Result<(String, Value)> {
        let path = self.path;
        if data.is_empty() {
            // An empty miMATRIX (scipy writes one for an empty cell's contents).
            return Ok((
                String::new(),
                Value::Numeric {
                    dims: vec![0, 0],
                    re: Vec::new(),
                },
            ));
        }
        if depth > MAX_DEPTH {
            return Err(bad(
                path,
                "",
                format!("structs or cells nested more than {MAX_DEPTH} deep"),
            ));
        }
        let mut c = Cur::new(data, self.be);
        let e = |m: String| bad(path, "", m);
        let (_, flags) = element(&mut c, true).map_err(e)?;
        let mut fc = Cur::new(flags, self.be);
        let flags = fc
            .u32()
            .ok_or_else(|| bad(path, "", "an array's flags are truncated"))?;
        let (class, complex, logical) = (flags & 0xff, flags & 0x800 != 0, flags & 0x200 != 0);
        let (_, dims_b) = element(&mut c, true).map_err(e)?;
        let mut dims = Vec::new();
        for d in dims_b.chunks_exact(4) {
            let d = Cur::new(d, self.be).u32().unwrap_or(0);
            dims.push(
                usize::try_from(d as i32)
                    .map_err(|_| e(format!("negative dimension {}", d as i32)))?,
            );
        }
        let (_, name_b) = element(&mut c, true).map_err(e)?;
        let name = String::from_utf8_lossy(name_b)
            .trim_end_matches('\0')
            .to_string();
        let place = if name.is_empty() {
            String::new()
        } else {
            format!("variable {name}")
        };
        let eplace = |m: String| bad(path, &place, m);
        let count = dims.iter().try_fold(1usize, |a, &d| a.checked_mul(d));
        let dims_text = dims
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join("x");
        let left_now = c.left();
        let too_many = |per: usize| {
            format!(
                "dimensions {dims_text} claim more elements than the {left_now} bytes left \
                 can hold ({per} bytes each at least)"
            )
        };
        let value = match class {
            1 | 2 => {
                let count = count
                    .filter(|&n| n <= c.left() / 8)
                    .ok_or_else(|| eplace(too_many(8)))?;
                let fields = if class == 2 {
                    self.field_names(&mut c, &place)?
                } else {
                    Vec::new()
                };
                let per = if class == 2 { fields.len() } else { 1 };
                if count.checked_mul(per).is_none_or(|n| n > c.left() / 8) {
                    return Err(eplace(too_many(8 * per)));
                }
                let mut elems = Vec::new();
                for _ in 0..count {
                    let mut one = Vec::new();
                    for _ in 0..per {
                        let (ty, d) = element(&mut c, true).map_err(&eplace)?;
                        if ty != MI_MATRIX {
                            return Err(eplace(format!(
                                "a field or cell of type {ty}, not an array"
                            )));
                        }
                        one.push(self.matrix(d, depth + 1)?.1);
                    }
                    elems.push(one);
                }
                if class == 2 {
                    Value::Struct {
                        dims,
                        fields,
                        elems,
                    }
                } else {
                    Value::Cell(elems.into_iter().flatten().collect())
                }
            }
            4 => {
                let (ty, d) = element(&mut c, true).map_err(&eplace)?;
                Value::Char(chars(d, ty, self.be, dims.first().copied().unwrap_or(1)))
            }
            6..=15 if complex => Value::Other("complex numeric".into()),
            6..=15 if logical => Value::Other("logical".into()),
            6..=15 => {
                let (ty, d) = element(&mut c, true).map_err(&eplace)?;
                let num = mi_num(ty).ok_or_else(|| eplace(format!("numeric data of type {ty}")))?;
                let n = count.ok_or_else(|| eplace(too_many(num.size())))?;
                if n.checked_mul(num.size()) != Some(d.len()) {
                    return Err(eplace(format!(
                        "dimensions {dims_text} claim {n} elements, the data holds {} bytes ({} each)",
                        d.len(),
                        num.size()
                    )));
                }
                Value::Numeric {
                    dims,
                    re: to_f64(d, num, self.be),
                }
            }
            3 => Value::Other("object".into()),
            5 => Value::Other("sparse".into()),
            16 => Value::Other("function handle".into()),
            17 => Value::Other("object (opaque)".into()),
            k => Value::Other(format!("array class {k}")),
        };
        Ok((name, value))
    }

    /// A struct's field names: the name length element, then the names.
    fn field_names(&self, c: &mut Cur<'_>, place: &str) -> Result<Vec<String>> {
        let e = |m: String| bad(self.path, place, m);
        let (_, l) = element(c, true).map_err(e)?;
        let len = Cur::new(l, self.be)
            .u32()
            .ok_or_else(|| e("no field name length".into()))? as usize;
        let (_, names) = element(c, true).map_err(e)?;
        if len == 0 {
            return Ok(Vec::new());
        }
        Ok(names
            .chunks(len)
            .map(|n| {
                let end = n.iter().position(|&b| b == 0).unwrap_or(n.len());
                String::from_utf8_lossy(&n[..end]).into_owned()
            })
            .collect())
    }
}

/// The rows of a char array whose data has type `ty` (column-major, `rows` rows).
fn chars(d: &[u8], ty: u32, be: bool, rows: usize) -> Vec<String> {
    let cs: Vec<char> = match ty {
        16 => String::from_utf8_lossy(d).chars().collect(),
        4 | 17 => {
            let units: Vec<u16> = d
                .chunks_exact(2)
                .map(|c| {
                    if be {
                        u16::from_be_bytes([c[0], c[1]])
                    } else {
                        u16::from_le_bytes([c[0], c[1]])
                    }
                })
                .collect();
            char::decode_utf16(units)
                .map(|r| r.unwrap_or('\u{fffd}'))
                .collect()
        }
        18 | 5 | 6 => d
            .chunks_exact(4)
            .map(|c| {
                let a = [c[0], c[1], c[2], c[3]];
                let u = if be {
                    u32::from_be_bytes(a)
                } else {
                    u32::from_le_bytes(a)
                };
                char::from_u32(u).unwrap_or('\u{fffd}')
            })
            .collect(),
        _ => d.iter().map(|&b| b as char).collect(),
    };
    let rows = rows.max(1);
    if rows == 1 || cs.is_empty() {
        return vec![cs.into_iter().collect::<String>().trim_end().to_string()];
    }
    let cols = cs.len() / rows;
    (0..rows)
        .map(|i| {
            (0..cols)
                .map(|j| cs[i + rows * j])
                .collect::<String>()
                .trim_end()
                .to_string()
        })
        .collect()
}
