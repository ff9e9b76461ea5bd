//! CSV output of time series: a header of names with units, one row per sample.

use std::io::Write;

use crate::error::Result;

/// Write columns (name with unit, values) as CSV; all columns have the same length.
pub fn write(out: &mut dyn Write, columns: &[(&str, &[f64])]) -> Result<()> {
    let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
    writeln!(out, "{}", names.join(","))?;
    let n = columns.iter().map(|c| c.1.len()).min().unwrap_or(0);
    let mut line = String::with_capacity(16 * columns.len());
    for k in 0..n {
        line.clear();
        for (i, (_, v)) in columns.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            line.push_str(&format!("{}", v[k]));
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}
