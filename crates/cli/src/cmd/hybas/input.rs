//! Reading the materials database and the geometry: the embedded defaults or user TOML
//! files, with errors that name the file, line and key.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use hybas::{Geometry, HybasError, MaterialDb};
use serde::de::DeserializeOwned;

/// The shipped Table 3 materials (data/hybas/materials.toml).
pub const DEFAULT_MATERIALS: &str = include_str!("../../../../../data/hybas/materials.toml");
/// The shipped Table 1 geometry (data/hybas/geometry.toml).
pub const DEFAULT_GEOMETRY: &str = include_str!("../../../../../data/hybas/geometry.toml");

/// A TOML document and the name to quote in messages.
pub struct Source {
    /// File name, or `<built-in materials.toml>`.
    pub label: String,
    /// The path read, if any (outputs must not overwrite it).
    pub path: Option<PathBuf>,
    /// The text.
    pub text: String,
}

impl Source {
    /// Read `path`, or fall back to the embedded `default` named `name`.
    pub fn read(path: Option<&Path>, default: &str, name: &str) -> Result<Source> {
        match path {
            Some(p) => {
                let text = std::fs::read_to_string(p)
                    .with_context(|| format!("cannot read {name} file {}", p.display()))?;
                Ok(Source {
                    label: p.display().to_string(),
                    path: Some(p.to_path_buf()),
                    text,
                })
            }
            None => Ok(Source {
                label: format!("<built-in {name}>"),
                path: None,
                text: default.to_string(),
            }),
        }
    }

    /// 1-based line and column of byte `offset`.
    fn line_col(&self, offset: usize) -> (usize, usize) {
        let before = &self.text[..offset.min(self.text.len())];
        let line = before.matches('\n').count() + 1;
        let col = before
            .rfind('\n')
            .map_or(before.len(), |i| before.len() - i - 1)
            + 1;
        (line, col)
    }

    /// Deserialize the whole document.
    pub fn parse<T: DeserializeOwned>(&self) -> Result<T> {
        toml::from_str::<T>(&self.text).map_err(|e| {
            let msg = e.message().trim().to_string();
            match e.span() {
                Some(span) => {
                    let (line, col) = self.line_col(span.start);
                    let key = self.key_on_line(line);
                    let table = self.table_before(line);
                    let mut place = format!("{} line {line}, column {col}", self.label);
                    match (key, table) {
                        (Some(k), Some(t)) => place += &format!(" (key `{k}` in {t})"),
                        (Some(k), None) => place += &format!(" (key `{k}`)"),
                        (None, Some(t)) => place += &format!(" (in {t})"),
                        (None, None) => {}
                    }
                    anyhow!("{place}: {msg}")
                }
                None => anyhow!("{}: {msg}", self.label),
            }
        })
    }

    fn key_on_line(&self, line: usize) -> Option<String> {
        let l = self.text.lines().nth(line - 1)?;
        let (k, _) = l.split_once('=')?;
        let k = k.trim();
        (!k.is_empty() && !k.starts_with('#') && !k.starts_with('[')).then(|| k.to_string())
    }

    /// The table header in force at `line`, e.g. `[[material]] #3`.
    fn table_before(&self, line: usize) -> Option<String> {
        let mut current = None;
        let mut counts: Vec<(String, usize)> = Vec::new();
        for l in self.text.lines().take(line) {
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

    /// Line of `key` inside table `table` (`material` array entry `index`, 0-based, or a
    /// plain table when `array` is false); `table = ""` is the top level.
    pub fn locate(&self, table: &str, array: bool, index: usize, key: &str) -> Option<usize> {
        let mut inside = table.is_empty();
        let mut seen = 0usize;
        for (i, l) in self.text.lines().enumerate() {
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

    /// Prefix for a validation error at (`table`, `index`, `key`).
    fn at(&self, table: &str, array: bool, index: usize, key: &str) -> String {
        match self.locate(table, array, index, key) {
            Some(line) => format!("{} line {line} (key `{key}`)", self.label),
            None => format!("{} (key `{key}`)", self.label),
        }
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
    let db: MaterialDb = src.parse()?;
    if let Err(e) = db.validate() {
        let key = error_key(&e).unwrap_or("material");
        if key == "version" {
            return Err(anyhow!("{}: {e}", src.at("", false, 0, "version")));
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
        return Err(anyhow!("{}: {e}", src.at("material", true, idx, key)));
    }
    if db.materials.is_empty() {
        return Err(anyhow!("{}: no [[material]] entries", src.label));
    }
    Ok(db)
}

/// Load and validate the geometry.
pub fn geometry(src: &Source) -> Result<Geometry> {
    let g: Geometry = src.parse()?;
    if let Err(e) = g.validate() {
        let key = error_key(&e).unwrap_or("version");
        let item = match &e {
            HybasError::NotPositive { item, .. }
            | HybasError::NonFinite { item, .. }
            | HybasError::Inconsistent { item, .. } => item.as_str(),
            _ => "",
        };
        let at = if item == "esc" || item == "active_eap" {
            src.at(item, false, 0, key)
        } else if let Some(rest) = item.strip_prefix("inactive layer ") {
            let n: usize = rest
                .split_whitespace()
                .next()
                .and_then(|s| s.parse().ok())
                .unwrap_or(1);
            src.at("inactive", true, n.saturating_sub(1), key)
        } else {
            src.at("", false, 0, key)
        };
        return Err(anyhow!("{at}: {e}"));
    }
    Ok(g)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn src(text: &str) -> Source {
        Source {
            label: "m.toml".into(),
            path: None,
            text: text.into(),
        }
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
    }
}
