//! Text files read for a model (plant, controller and HYBAS TOML): where they came from,
//! and errors that name the file, the line and the key.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// 1-based line of a byte offset.
pub(crate) fn line_of_offset(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// Line where `key` is set inside `[table]` (or at the top level for an empty table).
pub fn line_of_key(text: &str, table: &str, key: &str) -> Option<usize> {
    let mut current = String::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.starts_with('[') {
            current = l.trim_matches(|c| c == '[' || c == ']').trim().to_string();
            continue;
        }
        if current == table {
            if let Some((k, _)) = l.split_once('=') {
                if k.trim() == key {
                    return Some(i + 1);
                }
            }
        }
    }
    None
}

pub(crate) fn parse_toml<T: serde::de::DeserializeOwned>(name: &str, text: &str) -> Result<T> {
    toml::from_str::<T>(text).map_err(|e| {
        let message = e.message().trim();
        let message = match (message.strip_prefix("missing field `"), e.span()) {
            (Some(rest), Some(span)) => {
                let field = rest.trim_end_matches('`');
                // The parser gives an empty span at 0 for the top level, and the
                // table's header for a table.
                let whole = span.start == 0 && span.end == 0;
                match if whole {
                    String::new()
                } else {
                    table_at(text, span.start)
                } {
                    t if t.is_empty() => {
                        format!("missing `{field}` (a top-level key or table of the format)")
                    }
                    t => format!("[{t}] has no key `{field}`, which the format requires"),
                }
            }
            _ => message.to_string(),
        };
        Error::Toml {
            file: name.to_string(),
            line: e.span().map(|s| line_of_offset(text, s.start)),
            message,
        }
    })
}

/// The table a TOML parser's span at `offset` lies in: the last `[table]` (or
/// `[[array]]`) header at or before it, with the key of an inline table (`k = { .. }`)
/// that starts on that line appended (`pid.anti_windup`); `""` at the top level.
fn table_at(text: &str, offset: usize) -> String {
    let upto = text.get(..offset.min(text.len())).unwrap_or("");
    let line_start = upto.rfind('\n').map_or(0, |i| i + 1);
    let line = text[line_start..].lines().next().unwrap_or("");
    let mut table = String::new();
    for l in text[..line_start].lines().chain(std::iter::once(line)) {
        let l = l.trim();
        if l.starts_with('[') {
            let name = l.split(']').next().unwrap_or("");
            table = name.trim_start_matches('[').trim().to_string();
        }
    }
    if let Some((k, v)) = line.split_once('=')
        && v.trim_start().starts_with('{')
        && !line.trim_start().starts_with('[')
    {
        let k = k.trim();
        table = if table.is_empty() {
            k.to_string()
        } else {
            format!("{table}.{k}")
        };
    }
    table
}

/// Where a file was read from, for messages.
#[derive(Debug, Clone)]
pub struct Source {
    /// Display name (path or embedded name).
    pub name: String,
    /// The text.
    pub text: String,
    /// The path, when read from disk.
    pub path: Option<PathBuf>,
}

impl Source {
    /// Read a file from disk.
    pub fn read(path: &Path) -> Result<Source> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Ok(Source {
            name: path.display().to_string(),
            text,
            path: Some(path.to_path_buf()),
        })
    }

    /// An embedded default.
    pub fn embedded(name: &str, text: &str) -> Source {
        Source {
            name: name.to_string(),
            text: text.to_string(),
            path: None,
        }
    }

    /// The error for the value of `key` in `[table]` (`""` for the top level), with the
    /// line where the key is set.
    pub(crate) fn err_at(&self, table: &str, key: &str, msg: impl std::fmt::Display) -> Error {
        Error::Key {
            file: self.name.clone(),
            line: line_of_key(&self.text, table, key),
            key: format!("{table}.{key}"),
            message: msg.to_string(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Aw {
        kind: String,
    }

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct Pid {
        kp: f64,
        anti_windup: Option<Aw>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[allow(dead_code)]
    struct File {
        version: u32,
        pid: Pid,
    }

    fn err(text: &str) -> String {
        parse_toml::<File>("c.toml", text).unwrap_err().to_string()
    }

    #[test]
    fn a_missing_field_names_its_table() {
        assert_eq!(
            err("# a comment\nversion = 1\n\n[pid]\nki = 2.0\n"),
            "c.toml, line 4: [pid] has no key `kp`, which the format requires"
        );
        assert_eq!(
            err("[pid]\nkp = 1.0\n"),
            "c.toml, line 1: missing `version` (a top-level key or table of the format)"
        );
        assert_eq!(
            err("version = 1\n"),
            "c.toml, line 1: missing `pid` (a top-level key or table of the format)"
        );
        let e = err("version = 1\n[pid]\nkp = 1.0\nanti_windup = { tt_s = 1.0 }\n");
        assert!(e.contains("[pid.anti_windup] has no key `kind`"), "{e}");
    }
}
