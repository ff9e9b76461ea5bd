//! Frequency-response CSV files: a header `f_hz,re,im` (optionally `,coherence`), one
//! row per frequency, `#` comments allowed. `piezoctl identify --frf-out` writes them
//! and `piezoctl analyze --frf` / `tune --method ms --frf` read them.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use num_complex::Complex64;
use plant::Frf;

use crate::atomic::write_atomic;

/// Read a frequency response CSV (`f_hz,re,im[,coherence]`, columns in any order).
pub fn read_frf(path: &Path) -> Result<Frf> {
    let mut rdr = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_path(path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    let headers = rdr
        .headers()
        .with_context(|| format!("{}: no header line", path.display()))?
        .clone();
    let col = |name: &str| headers.iter().position(|h| h == name);
    let (Some(cf), Some(cr), Some(ci)) = (col("f_hz"), col("re"), col("im")) else {
        bail!(
            "{}: expected a header with columns f_hz, re, im (and optionally coherence), found {:?}",
            path.display(),
            headers.iter().collect::<Vec<_>>()
        );
    };
    let cc = col("coherence");
    let (mut f, mut h, mut coh) = (Vec::new(), Vec::new(), Vec::new());
    for (i, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}, line {}", path.display(), i + 2))?;
        let num = |c: usize, what: &str| -> Result<f64> {
            let t = rec.get(c).unwrap_or("");
            t.parse::<f64>().map_err(|_| {
                anyhow!(
                    "{}, line {}, column {what}: expected a number, found '{t}'",
                    path.display(),
                    i + 2
                )
            })
        };
        f.push(num(cf, "f_hz")?);
        h.push(Complex64::new(num(cr, "re")?, num(ci, "im")?));
        if let Some(c) = cc {
            coh.push(num(c, "coherence")?);
        }
    }
    if f.is_empty() {
        bail!("{}: no data rows", path.display());
    }
    Frf::new(f, h, cc.map(|_| coh)).map_err(|e| anyhow!("{}: {e}", path.display()))
}

/// Write `frf` as CSV to `w` (numbers in Rust's shortest round-trip form).
pub fn write_frf_to(w: &mut dyn Write, frf: &Frf) -> std::io::Result<()> {
    let coh = frf.coherence.as_deref();
    writeln!(
        w,
        "f_hz,re,im{}",
        if coh.is_some() { ",coherence" } else { "" }
    )?;
    for (i, (f, h)) in frf.f_hz.iter().zip(&frf.h).enumerate() {
        match coh {
            Some(c) => writeln!(w, "{f},{},{},{}", h.re, h.im, c[i])?,
            None => writeln!(w, "{f},{},{}", h.re, h.im)?,
        }
    }
    Ok(())
}

/// Write `frf` to `path` atomically, refusing to overwrite any of `inputs`.
pub fn write_frf(path: &Path, inputs: &[&Path], frf: &Frf) -> Result<()> {
    write_atomic(path, inputs, |w| Ok(write_frf_to(w, frf)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_frf_reads_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frf.csv");
        let frf = Frf::new(
            vec![10.0, 20.5, 1e4 / 3.0],
            vec![
                Complex64::new(-0.1, 0.2),
                Complex64::new(1e-9, -3.0),
                Complex64::new(0.1 + 0.2, -1.0 / 7.0),
            ],
            Some(vec![0.9, 0.99, 1.0 / 3.0]),
        )
        .unwrap();
        write_frf(&p, &[], &frf).unwrap();
        assert_eq!(read_frf(&p).unwrap(), frf);
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.starts_with("f_hz,re,im,coherence\n10,-0.1,0.2,0.9\n"),
            "{text}"
        );
    }

    #[test]
    fn a_missing_column_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("frf.csv");
        std::fs::write(&p, "f_hz,re\n1,2\n").unwrap();
        let e = read_frf(&p).unwrap_err().to_string();
        assert!(
            e.contains("expected a header with columns f_hz, re, im"),
            "{e}"
        );
    }
}
