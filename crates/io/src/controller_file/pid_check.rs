//! A PID file's `[discrete]` table against its `[pid]`: the difference equations and the
//! `Cr`/`Cy` sections must be the law of the gains at the table's `ts_s` (the loop runs
//! the gains; a table that says otherwise is a hand edit or a stale file, and any other
//! tool reading the table would run another controller).

use num_complex::Complex64;

use super::{DiscreteTable, SosTable};
use crate::error::Result;
use crate::source::Source;
use control::Pid;

fn close(got: &[f64], want: &[f64]) -> bool {
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(a, b)| (a - b).abs() <= 1e-9 * scale)
}

fn list(v: Option<&Vec<f64>>) -> String {
    v.map_or("none".into(), |v| format!("{v:?}"))
}

/// Refuse `d` unless it is the law of `pid` at `d.ts_s`.
pub(super) fn check(src: &Source, pid: &Pid, d: &DiscreteTable) -> Result<()> {
    let want = DiscreteTable::of(pid, d.ts_s)?;
    let hint = format!(
        "[discrete] is not the law of [pid] at ts_s = {} s (rewrite the file with `piezoctl tune -o`, or drop [discrete])",
        d.ts_s
    );
    let polys = [
        ("num_z", Some(&d.num_z), Some(&want.num_z)),
        ("den_z", Some(&d.den_z), Some(&want.den_z)),
        (
            "measurement_num_z",
            d.measurement_num_z.as_ref(),
            want.measurement_num_z.as_ref(),
        ),
        (
            "measurement_den_z",
            d.measurement_den_z.as_ref(),
            want.measurement_den_z.as_ref(),
        ),
    ];
    for (key, got, w) in polys {
        let same = match (got, w) {
            (None, None) => true,
            (Some(g), Some(w)) => close(g, w),
            _ => false,
        };
        if !same {
            return Err(src.err_at(
                "discrete",
                key,
                format!("{} where [pid] gives {}: {hint}", list(got), list(w)),
            ));
        }
    }
    for (key, got, w) in [("cr", &d.cr, &want.cr), ("cy", &d.cy, &want.cy)] {
        let (Some(got), Some(w)) = (got, w) else {
            continue;
        };
        if let Some(f_hz) = response_differs(got, w, d.ts_s) {
            return Err(src.err_at(
                "discrete",
                key,
                format!("the sections differ from the law of [pid] at {f_hz:.1} Hz: {hint}"),
            ));
        }
    }
    Ok(())
}

/// The first frequency (Hz, on a grid up to Nyquist) where the two cascades' responses
/// differ by more than 1e-6 relative.
fn response_differs(got: &SosTable, want: &SosTable, ts_s: f64) -> Option<f64> {
    let (a, b) = (got.to_sos(ts_s), want.to_sos(ts_s));
    let wn = std::f64::consts::PI / ts_s;
    (1..=400).find_map(|k| {
        let w = wn * (k as f64 / 400.0).powi(3) * (1.0 - 1e-9);
        let z = Complex64::from_polar(1.0, w * ts_s);
        let (x, y) = (a.eval(z), b.eval(z));
        ((x - y).norm() > 1e-6 * y.norm().max(1e-12)).then_some(w / std::f64::consts::TAU)
    })
}
