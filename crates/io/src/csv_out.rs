//! CSV output of time series: a header of names with units, one row per sample.

use std::io::Write;

use crate::error::Result;

/// Write columns (name with unit, values) as CSV; all columns have the same length.
/// Values in Rust's shortest round-trip form; a `time_s` column without the rounding
/// noise of `k * Ts` ([`crate::numfmt::tidy`]: `0.00006`, not `0.00006000000000000001`).
pub fn write(out: &mut dyn Write, columns: &[(&str, &[f64])]) -> Result<()> {
    let names: Vec<&str> = columns.iter().map(|c| c.0).collect();
    let time: Vec<bool> = names.iter().map(|n| *n == "time_s").collect();
    writeln!(out, "{}", names.join(","))?;
    let n = columns.iter().map(|c| c.1.len()).min().unwrap_or(0);
    let mut line = String::with_capacity(16 * columns.len());
    for k in 0..n {
        line.clear();
        for (i, (_, v)) in columns.iter().enumerate() {
            if i > 0 {
                line.push(',');
            }
            if time[i] {
                line.push_str(&crate::numfmt::tidy_display(v[k]));
            } else if v[k] == 0.0 {
                // -0 reads as a sign error in a table.
                line.push('0');
            } else {
                line.push_str(&format!("{}", v[k]));
            }
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}
