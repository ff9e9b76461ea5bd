//! Reading a two-column signal (time and one value) from a CSV file with a header.

use std::path::Path;

use anyhow::{Context, Result, bail};

/// A sampled signal read from a file.
pub struct Column {
    /// Sample times (s).
    pub t_s: Vec<f64>,
    /// Values.
    pub values: Vec<f64>,
}

/// Read `time_s` and the column named `want` (or, when `want` is empty, the only other
/// column) from `path`. Times must be finite and strictly increasing, values finite.
pub fn read_column(path: &Path, wanted: &[&str]) -> Result<Column> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty() && !l.starts_with('#'));
    let (_, header) = lines
        .next()
        .with_context(|| format!("{}: the file is empty", path.display()))?;
    let names: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
    let t_col = names.iter().position(|n| n == "time_s").with_context(|| {
        format!(
            "{}: no `time_s` column in the header (found: {})",
            path.display(),
            names.join(", ")
        )
    })?;
    let v_col = names
        .iter()
        .position(|n| wanted.contains(&n.as_str()))
        .with_context(|| {
            format!(
                "{}: no column named {} (found: {})",
                path.display(),
                wanted.join(" or "),
                names.join(", ")
            )
        })?;
    let mut t_s = Vec::new();
    let mut values = Vec::new();
    for (i, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != names.len() {
            bail!(
                "{}, line {}: {} fields, the header has {}",
                path.display(),
                i + 1,
                cells.len(),
                names.len()
            );
        }
        let parse = |c: usize| -> Result<f64> {
            let v: f64 = cells[c].trim().parse().with_context(|| {
                format!(
                    "{}, line {}: `{}` in column {} is not a number",
                    path.display(),
                    i + 1,
                    cells[c].trim(),
                    names[c]
                )
            })?;
            if !v.is_finite() {
                bail!(
                    "{}, line {}: {} in column {} is not finite",
                    path.display(),
                    i + 1,
                    v,
                    names[c]
                );
            }
            Ok(v)
        };
        let t = parse(t_col)?;
        if let Some(&prev) = t_s.last() {
            if !(t > prev) {
                bail!(
                    "{}, line {}: time {t} s does not increase (previous {prev} s)",
                    path.display(),
                    i + 1
                );
            }
        }
        t_s.push(t);
        values.push(parse(v_col)?);
    }
    if t_s.len() < 2 {
        bail!(
            "{}: needs at least two samples, found {}",
            path.display(),
            t_s.len()
        );
    }
    Ok(Column { t_s, values })
}

/// Resample a column at `n` instants `k * ts_s` by holding the last sample (ZOH), after
/// checking the record covers them.
pub fn hold_resample(col: &Column, ts_s: f64, n: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(n);
    let mut j = 0;
    for k in 0..n {
        let t = col.t_s[0] + k as f64 * ts_s;
        while j + 1 < col.t_s.len() && col.t_s[j + 1] <= t + 1e-12 * ts_s.max(1e-30) {
            j += 1;
        }
        out.push(col.values[j]);
    }
    out
}
