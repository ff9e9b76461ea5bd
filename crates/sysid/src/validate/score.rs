//! Fit % (thesis Eq 3.13) and the RMS error of one simulation in two passes over the
//! record, for [`super::compare_slices`].
//!
//! [`super::fit_percent`] and [`super::rms_error`] each take the scaled norm of
//! `y - yhat` (a pass for its largest magnitude, a pass for the sum of squares), and
//! fit % that of `y - mean` too: seven passes with the output's mean. Here both
//! largest magnitudes come from one pass (a maximum does not depend on the order it is
//! taken in, so eight lanes give the serial fold's value) and both sums of squares from
//! another, each sum still added in sample order: the same numbers, bit for bit, as the
//! two public functions give (tested below).

/// What [`score`] gives: fit % (`None` where [`super::fit_percent`] gives none) and
/// the RMS error.
pub(super) struct Score {
    pub(super) fit_percent: Option<f64>,
    pub(super) rms_error: f64,
}

/// The largest `|y - yhat|` and `|y - mean|` (NaNs left out, as `f64::max` does).
fn maxima(y: &[f64], yhat: &[f64], mean: f64) -> (f64, f64) {
    const L: usize = 8;
    let (mut mn, mut md) = ([0.0f64; L], [0.0f64; L]);
    let cy = y.chunks_exact(L);
    let ch = yhat.chunks_exact(L);
    let (ry, rh) = (cy.remainder(), ch.remainder());
    for (a, b) in cy.zip(ch) {
        for l in 0..L {
            mn[l] = mn[l].max((a[l] - b[l]).abs());
            md[l] = md[l].max((a[l] - mean).abs());
        }
    }
    let mut n = mn.iter().fold(0.0f64, |m, v| m.max(*v));
    let mut d = md.iter().fold(0.0f64, |m, v| m.max(*v));
    for (a, b) in ry.iter().zip(rh) {
        n = n.max((a - b).abs());
        d = d.max((a - mean).abs());
    }
    (n, d)
}

/// Fit % and RMS error of `yhat` against `y` (same length, at least one sample), whose
/// mean `mean` the caller has taken as `sum / len`.
pub(super) fn score(y: &[f64], yhat: &[f64], mean: f64) -> Score {
    let (sn, sd) = maxima(y, yhat, mean);
    // Both sums in one loop, each in sample order (`Sum` for f64 starts at -0.0).
    let (mut an, mut ad) = (-0.0f64, -0.0f64);
    for (a, b) in y.iter().zip(yhat) {
        an += ((a - b) / sn).powi(2);
        ad += ((a - mean) / sd).powi(2);
    }
    // `scaled_norm`'s cases: zero, non-finite, ordinary.
    let norm = |s: f64, sum: f64| -> (f64, f64) {
        if s == 0.0 || !s.is_finite() {
            (s, if s == 0.0 { 0.0 } else { 1.0 })
        } else {
            (s, sum.sqrt())
        }
    };
    let (num_scale, num) = norm(sn, an);
    let (den_scale, den) = norm(sd, ad);
    let fit_percent = if den_scale > 0.0 && den > 0.0 {
        let ratio = (num_scale / den_scale) * (num / den);
        let fit = 100.0 * (1.0 - ratio);
        fit.is_finite().then_some(fit)
    } else {
        None
    };
    Score {
        fit_percent,
        rms_error: num_scale * (num / (y.len() as f64).sqrt()),
    }
}

#[cfg(test)]
mod tests {
    use super::super::{fit_percent, rms_error};
    use super::*;

    #[test]
    fn two_passes_give_fit_percent_and_rms_error_bit_for_bit() {
        let mut g = plant::signal::Rng::new(5);
        for n in [1, 2, 7, 8, 9, 100, 1003] {
            let y: Vec<f64> = (0..n).map(|_| 3.0 + g.normal()).collect();
            let close: Vec<f64> = y.iter().map(|v| v + 1e-3 * g.normal()).collect();
            let mut cases = vec![close.clone(), y.clone(), vec![0.0; n]];
            let mut bad = close.clone();
            bad[n / 2] = f64::NAN;
            cases.push(bad.clone());
            bad[n - 1] = f64::INFINITY;
            cases.push(bad);
            cases.push(close.iter().map(|v| v * 1e300).collect());
            for (k, yhat) in cases.iter().enumerate() {
                for y in [&y, &vec![2.0; n], &y.iter().map(|v| v * 1e-310).collect()] {
                    let mean = y.iter().sum::<f64>() / y.len() as f64;
                    let s = score(y, yhat, mean);
                    let want = fit_percent(y, yhat);
                    assert_eq!(
                        s.fit_percent.map(f64::to_bits),
                        want.map(f64::to_bits),
                        "{n} {k}"
                    );
                    let rms = rms_error(y, yhat);
                    assert!(
                        s.rms_error.to_bits() == rms.to_bits()
                            || (rms.is_nan() && s.rms_error.is_nan()),
                        "{n} {k}: {} vs {rms}",
                        s.rms_error
                    );
                }
            }
        }
    }
}
