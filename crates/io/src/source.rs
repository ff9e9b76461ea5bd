//! Text files read for a model (plant and controller TOML): where they came from, and
//! errors that name the file, the line and the key.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};

/// 1-based line of a byte offset.
fn line_of_offset(text: &str, offset: usize) -> usize {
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
        let line = e.span().map(|s| line_of_offset(text, s.start));
        let msg = e.message().trim().to_string();
        match line {
            Some(l) => anyhow!("{name}, line {l}: {msg}"),
            None => anyhow!("{name}: {msg}"),
        }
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
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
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

    pub(crate) fn err_at(
        &self,
        table: &str,
        key: &str,
        msg: impl std::fmt::Display,
    ) -> anyhow::Error {
        match line_of_key(&self.text, table, key) {
            Some(l) => anyhow!("{}, line {l}, key {table}.{key}: {msg}", self.name),
            None => anyhow!("{}, key {table}.{key}: {msg}", self.name),
        }
    }
}
