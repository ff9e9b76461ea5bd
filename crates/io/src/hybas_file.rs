//! HYBAS input files (thesis Appendix A): the materials database (Table 3) and the
//! geometry (Table 1), the embedded defaults or user TOML files, with errors that name
//! the file, the line, the column and the key.

use std::path::Path;

use hybas::{Geometry, HybasError, MaterialDb};
use serde::de::DeserializeOwned;

use crate::error::{Error, Result};
use crate::source::{Source, line_of_offset};

/// The shipped Table 3 materials (data/hybas/materials.toml).
pub const DEFAULT_MATERIALS: &str = include_str!("../../../data/hybas/materials.toml");
/// The shipped Table 1 geometry (data/hybas/geometry.toml).
pub const DEFAULT_GEOMETRY: &str = include_str!("../../../data/hybas/geometry.toml");

/// Read `path`, or fall back to the embedded `default`, named `<built-in {what}>`
/// (`what` is e.g. `materials.toml`).
pub fn source(path: Option<&Path>, default: &str, what: &str) -> Result<Source> {
    match path {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|source| Error::ReadInput {
                what: what.to_string(),
                path: p.to_path_buf(),
                source,
            })?;
            Ok(Source {
                name: p.display().to_string(),
                text,
                path: Some(p.to_path_buf()),
            })
        }
        None => Ok(Source {
            name: format!("<built-in {what}>"),
            text: default.to_string(),
            path: None,
        }),
    }
}

/// The key set on 1-based `line`, if any.
fn key_on_line(text: &str, line: usize) -> Option<String> {
    let l = text.lines().nth(line - 1)?;
    let (k, _) = l.split_once('=')?;
    let k = k.trim();
    (!k.is_empty() && !k.starts_with('#') && !k.starts_with('[')).then(|| k.to_string())
}

/// The table header in force at `line`, e.g. `[[material]] #3`.
fn table_before(text: &str, line: usize) -> Option<String> {
    let mut current = None;
    let mut counts: Vec<(String, usize)> = Vec::new();
    for l in text.lines().take(line) {
        let t = l.trim();
        if let Some(name) = t.strip_prefix("[[").and_then(|r| r.strip_suffix("]]")) {
            let name = name.trim().to_string();
            let n = match counts.iter_mut().find(|(k, _)| *k == name) {
                Some((_, n)) => {
                    *n += 1;
                    *n
                }
                None => {
                    counts.push((name.clone(), 1));
                    1
                }
            };
            current = Some(format!("[[{name}]] #{n}"));
        } else if let Some(name) = t.strip_prefix('[').and_then(|r| r.strip_suffix(']')) {
            current = Some(format!("[{}]", name.trim()));
        }
    }
    current
}

/// Deserialize the whole document; errors give line, column, key and table.
fn parse<T: DeserializeOwned>(src: &Source) -> Result<T> {
    toml::from_str::<T>(&src.text).map_err(|e| {
        let message = e.message().trim().to_string();
        match e.span() {
            Some(span) => {
                let text = &src.text;
                let before = &text[..span.start.min(text.len())];
                let line = line_of_offset(text, span.start);
                let column = before
                    .rfind('\n')
                    .map_or(before.len(), |i| before.len() - i - 1)
                    + 1;
                Error::TomlAt {
                    file: src.name.clone(),
                    line,
                    column,
                    key: key_on_line(text, line),
                    table: table_before(text, line),
                    message,
                }
            }
            None => Error::Toml {
                file: src.name.clone(),
                line: None,
                message,
            },
        }
    })
}

/// Line of `key` inside table `table` (`material` array entry `index`, 0-based, or a
/// plain table when `array` is false); `table = ""` is the top level.
pub fn locate(text: &str, table: &str, array: bool, index: usize, key: &str) -> Option<usize> {
    let mut inside = table.is_empty();
    let mut seen = 0usize;
    for (i, l) in text.lines().enumerate() {
        let t = l.trim();
        if t.starts_with('[') {
            let name = t.trim_matches(|c| c == '[' || c == ']').trim();
            let is_array = t.starts_with("[[");
            inside = false;
            if name == table && is_array == array {
                if !array || seen == index {
                    inside = true;
                }
                if array {
                    seen += 1;
                }
            }
            continue;
        }
        if inside && t.split_once('=').is_some_and(|(k, _)| k.trim() == key) {
            return Some(i + 1);
        }
    }
    None
}

/// The error for a failed check at (`table`, `index`, `key`).
fn at(src: &Source, place: (&str, bool, usize), key: &str, error: HybasError) -> Error {
    let (table, array, index) = place;
    Error::Hybas {
        file: src.name.clone(),
        line: locate(&src.text, table, array, index, key),
        key: key.to_string(),
        error: Box::new(error),
    }
}

fn error_key(e: &HybasError) -> Option<&'static str> {
    match e {
        HybasError::NotPositive { key, .. }
        | HybasError::NonFinite { key, .. }
        | HybasError::Inconsistent { key, .. } => Some(key),
        HybasError::WrongRole { .. } => Some("d31_pc_per_n"),
        HybasError::BadSetting {
            name: "version", ..
        } => Some("version"),
        _ => None,
    }
}

/// Load and validate the materials database.
pub fn materials(src: &Source) -> Result<MaterialDb> {
    let db: MaterialDb = parse(src)?;
    if let Err(e) = db.validate() {
        let key = error_key(&e).unwrap_or("material");
        if key == "version" {
            return Err(at(src, ("", false, 0), "version", e));
        }
        // Find the offending entry: the first that fails on its own, else a duplicate id.
        let idx = db
            .materials
            .iter()
            .position(|m| m.validate().is_err())
            .or_else(|| {
                db.materials.iter().enumerate().skip(1).find_map(|(i, m)| {
                    db.materials[..i]
                        .iter()
                        .any(|o| o.id.eq_ignore_ascii_case(&m.id))
                        .then_some(i)
                })
            })
            .unwrap_or(0);
        return Err(at(src, ("material", true, idx), key, e));
    }
    if db.materials.is_empty() {
        return Err(Error::Model {
            file: src.name.clone(),
            message: "no [[material]] entries".into(),
        });
    }
    Ok(db)
}

/// Load and validate the geometry.
pub fn geometry(src: &Source) -> Result<Geometry> {
    let g: Geometry = parse(src)?;
    if let Err(e) = g.validate() {
        let key = error_key(&e).unwrap_or("version");
        let item = match &e {
            HybasError::NotPositive { item, .. }
            | HybasError::NonFinite { item, .. }
            | HybasError::Inconsistent { item, .. } => item.clone(),
            _ => String::new(),
        };
        let place = if item == "esc" || item == "active_eap" {
            (item.as_str(), false, 0)
        } else if let Some(rest) = item.strip_prefix("inactive layer ") {
            let n: usize = rest
                .split_whitespace()
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(1);
            ("inactive", true, n.saturating_sub(1))
        } else {
            ("", false, 0)
        };
        return Err(at(src, place, key, e));
    }
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(text: &str) -> Source {
        Source::embedded("m.toml", text)
    }

    #[test]
    fn defaults_parse() {
        let db = materials(&src(DEFAULT_MATERIALS)).unwrap();
        assert_eq!(db.materials.len(), 5);
        let g = geometry(&src(DEFAULT_GEOMETRY)).unwrap();
        assert!((g.clamping_ratio() - 3.3).abs() < 1e-12);
        assert_eq!(g, Geometry::table1());
    }

    #[test]
    fn syntax_and_type_errors_name_line_and_key() {
        let text = DEFAULT_MATERIALS.replacen("d31_pc_per_n = -150.0", "d31_pc_per_n = \"big\"", 1);
        let line = text.lines().position(|l| l.contains("\"big\"")).unwrap() + 1;
        let e = materials(&src(&text)).unwrap_err().to_string();
        assert!(e.starts_with(&format!("m.toml line {line}, column")), "{e}");
        assert!(e.contains("key `d31_pc_per_n` in [[material]] #1"), "{e}");
    }

    #[test]
    fn validation_errors_name_line_and_key() {
        let text = DEFAULT_GEOMETRY.replacen("thickness_um = 1.0", "thickness_um = -1.0", 1);
        let line = text.lines().position(|l| l.contains("-1.0")).unwrap() + 1;
        let e = geometry(&src(&text)).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("m.toml line {line} (key `thickness_um`)")),
            "{e}"
        );
        assert!(e.contains("'epoxy layer'"), "{e}");
        let text = DEFAULT_MATERIALS.replacen("modulus_gpa = 2.0", "modulus_gpa = -2.0", 1);
        let line = text.lines().position(|l| l.contains("-2.0")).unwrap() + 1;
        let e = materials(&src(&text)).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("m.toml line {line} (key `modulus_gpa`)")),
            "{e}"
        );
        let e = materials(&src("version = 1\nmaterial = []\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.toml: no [[material]] entries"), "{e}");
    }
}
