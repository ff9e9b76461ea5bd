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
    toml::from_str::<T>(text).map_err(|e| Error::Toml {
        file: name.to_string(),
        line: e.span().map(|s| line_of_offset(text, s.start)),
        message: e.message().trim().to_string(),
    })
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
