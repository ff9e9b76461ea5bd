//! ARX models by least squares (QR), and the thesis's order procedure (3.2.2).
//!
//! `A(q) y(t) = B(q) u(t) + e(t)` is the linear regression `y(t) = phi(t)^T theta + e`,
//! `phi(t) = [-y(t-1) .. -y(t-na), u(t-nk) .. u(t-nk-nb+1)]` (thesis Eqs 3.5-3.7),
//! solved by the block Householder QR of [`crate::lsq`] over the rows `t >= max(na,
//! nk+nb-1)`. Criteria for `d = na + nb` parameters and `N` rows, loss `V = RSS / N`:
//! `AIC = N ln V + 2 d`, `BIC = N ln V + d ln N`, `FPE = V (1 + d/N) / (1 - d/N)`.

use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::{Result, SysidError, check_io};
use crate::iddata::IoData;
use crate::lsq::qr_columns;
use crate::model::{PolyModel, Structure};

/// An ARX estimate with its loss and information criteria.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArxFit {
    /// The estimated model.
    pub model: PolyModel,
    /// Loss `V = RSS / N`.
    pub loss: f64,
    /// Rows used.
    pub n_rows: usize,
    /// Standard deviations of `[a, b]`.
    pub sd: Vec<f64>,
    /// Akaike's information criterion `N ln V + 2 d`.
    pub aic: f64,
    /// Akaike's final prediction error `V (1 + d/N) / (1 - d/N)`.
    pub fpe: f64,
    /// Bayesian information criterion `N ln V + d ln N`.
    pub bic: f64,
}

/// Estimate `A y = B u + e` with `na`, `nb`, `nk` (MATLAB `arx(data, [na nb nk])`).
pub fn arx(data: &IoData, na: usize, nb: usize, nk: usize) -> Result<ArxFit> {
    arx_slices(data.u(), data.y(), data.ts_s(), na, nb, nk)
}

/// [`arx`] on bare slices (for the estimators that build on it).
pub(crate) fn arx_slices(
    u: &[f64],
    y: &[f64],
    ts_s: f64,
    na: usize,
    nb: usize,
    nk: usize,
) -> Result<ArxFit> {
    let p = na + nb;
    if p == 0 {
        return Err(SysidError::BadOption {
            name: "orders",
            reason: "na + nb must be at least 1".into(),
        });
    }
    let t0 = na.max(if nb > 0 { nk + nb - 1 } else { 0 });
    check_io(u, y, t0 + p + 1, "ARX")?;
    let n = y.len();
    let mut cols: Vec<&[f64]> = Vec::with_capacity(p + 1);
    for i in 1..=na {
        cols.push(&y[t0 - i..n - i]);
    }
    for j in 0..nb {
        let lag = nk + j;
        cols.push(&u[t0 - lag..n - lag]);
    }
    cols.push(&y[t0..n]);
    let rows = n - t0;
    let tri = qr_columns(&cols);
    let sol = tri
        .solve_last()
        .map_err(|col| not_exciting(na, nb, nk, col))?;
    let mut theta = sol.theta.clone();
    for v in theta[..na].iter_mut() {
        *v = -*v; // regressors were +y(t-i)
    }
    let loss = sol.rss / rows as f64;
    let sd = sol
        .inv_diag
        .iter()
        .map(|d| (d * sol.rss / (rows - p).max(1) as f64).sqrt())
        .collect();
    let model = PolyModel::new(
        Structure::Arx,
        &theta[..na],
        &theta[na..],
        &[],
        &[],
        &[],
        nk,
        ts_s,
    );
    Ok(ArxFit {
        model,
        loss,
        n_rows: rows,
        sd,
        aic: criteria(loss, rows, p).0,
        fpe: criteria(loss, rows, p).1,
        bic: criteria(loss, rows, p).2,
    })
}

/// The error for a regressor column `col` of ARX [na nb nk] that depends on the others.
fn not_exciting(na: usize, nb: usize, nk: usize, col: usize) -> SysidError {
    SysidError::NotExciting {
        what: format!("ARX [{na} {nb} {nk}]"),
        column: if col < na {
            format!("y(t-{})", col + 1)
        } else {
            format!("u(t-{})", nk + col - na)
        },
    }
}

fn criteria(loss: f64, n: usize, d: usize) -> (f64, f64, f64) {
    let (nf, df) = (n as f64, d as f64);
    let lv = loss.max(f64::MIN_POSITIVE).ln();
    (
        nf * lv + 2.0 * df,
        loss * (1.0 + df / nf) / (1.0 - df / nf),
        nf * lv + df * nf.ln(),
    )
}

/// Which information criterion picks the order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Akaike's information criterion.
    #[default]
    Aic,
    /// Akaike's final prediction error.
    Fpe,
    /// Bayesian (Schwarz) information criterion.
    Bic,
}

/// Options of the thesis's procedure (3.2.2, after Ljung).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ArxProcedure {
    /// Order of A and B for the delay scan (the thesis: 4).
    pub order: usize,
    /// Delays scanned, inclusive.
    pub nk_min: usize,
    /// Largest delay scanned.
    pub nk_max: usize,
    /// Largest `na` and `nb` in the order scan (all pairs from 1).
    pub max_order: usize,
    /// Criterion for the order scan.
    pub criterion: Criterion,
    /// A pole and a zero closer than this in the z-plane count as cancelling.
    pub cancel_tol_z: f64,
}

impl Default for ArxProcedure {
    fn default() -> Self {
        ArxProcedure {
            order: 4,
            nk_min: 0,
            nk_max: 5,
            max_order: 8,
            criterion: Criterion::Aic,
            cancel_tol_z: 0.01,
        }
    }
}

impl ArxProcedure {
    /// Check the options.
    pub fn validate(&self) -> Result<()> {
        if self.order == 0 || self.max_order == 0 || self.nk_max < self.nk_min {
            return Err(SysidError::BadOption {
                name: "arx procedure",
                reason: format!("need order >= 1, max_order >= 1, nk_min <= nk_max; got {self:?}"),
            });
        }
        Ok(())
    }
}

/// One model of an order or delay scan.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScanEntry {
    /// Order of A.
    pub na: usize,
    /// Coefficients of B.
    pub nb: usize,
    /// Delay.
    pub nk: usize,
    /// Loss V.
    pub loss: f64,
    /// AIC.
    pub aic: f64,
    /// FPE.
    pub fpe: f64,
    /// BIC.
    pub bic: f64,
}

impl From<&ArxFit> for ScanEntry {
    fn from(f: &ArxFit) -> Self {
        let o = f.model.orders();
        ScanEntry {
            na: o.na,
            nb: o.nb,
            nk: o.nk,
            loss: f.loss,
            aic: f.aic,
            fpe: f.fpe,
            bic: f.bic,
        }
    }
}

/// A pole and a zero that (nearly) cancel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cancellation {
    /// The pole (z-plane).
    pub pole: Complex64,
    /// The zero (z-plane).
    pub zero: Complex64,
    /// Their distance.
    pub distance: f64,
}

/// Outcome of the procedure: scans, the chosen model and its cancellations.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArxProcedureReport {
    /// Step 1: ARX [order order nk] for each delay.
    pub delay_scan: Vec<ScanEntry>,
    /// The delay with the smallest loss.
    pub nk: usize,
    /// Step 2: all `na, nb` in `1..=max_order` at that delay.
    pub order_scan: Vec<ScanEntry>,
    /// The model the criterion chose.
    pub chosen: ArxFit,
    /// Step 3: pole-zero pairs of the chosen model that cancel.
    pub cancellations: Vec<Cancellation>,
    /// Poles that survive the cancellations: the suggested order of `F` for OE/BJ.
    pub suggested_order: usize,
}

/// Run the thesis's procedure 3.2.2 (steps 1-3).
///
/// All scan entries come from one QR of the widest regressor and share its rows
/// (`t >= max(order, max_order, nk_max + max(order, max_order) - 1)`), so their losses
/// and criteria compare like with like; [`ArxProcedureReport::chosen`] is re-estimated
/// on its own rows and equals [`arx`] with the chosen orders.
pub fn arx_procedure(data: &IoData, opts: &ArxProcedure) -> Result<ArxProcedureReport> {
    opts.validate()?;
    let (u, y, ts_s) = (data.u(), data.y(), data.ts_s());
    // One QR of the widest regressor [y(t-1) .. y(t-la), u(t-lmin) .. u(t-lmax), y(t)]
    // serves every model of both scans (Triangular::select_columns), all on the
    // common rows t >= max(la, lmax); the chosen model is then re-estimated by `arx`
    // on its own rows, so it is exactly what `arx` with its orders returns.
    let la = opts.order.max(opts.max_order);
    let (lmin, lmax) = (opts.nk_min, opts.nk_max + la - 1);
    let t0 = la.max(lmax);
    let nu = lmax - lmin + 1;
    let p = la + nu;
    check_io(u, y, t0 + p + 1, "the ARX order procedure")?;
    let n = y.len();
    let mut cols: Vec<&[f64]> = Vec::with_capacity(p + 1);
    for i in 1..=la {
        cols.push(&y[t0 - i..n - i]);
    }
    for lag in lmin..=lmax {
        cols.push(&u[t0 - lag..n - lag]);
    }
    cols.push(&y[t0..n]);
    let wide = qr_columns(&cols);
    let rows = n - t0;
    let entry = |na: usize, nb: usize, nk: usize| -> Result<ScanEntry> {
        let mut sel: Vec<usize> = (0..na).collect();
        sel.extend((0..nb).map(|j| la + nk + j - lmin));
        sel.push(p);
        let sol = wide
            .select_columns(&sel)
            .solve_last()
            .map_err(|col| not_exciting(na, nb, nk, col))?;
        let loss = sol.rss / rows as f64;
        let (aic, fpe, bic) = criteria(loss, rows, na + nb);
        Ok(ScanEntry {
            na,
            nb,
            nk,
            loss,
            aic,
            fpe,
            bic,
        })
    };
    let mut delay_scan = Vec::new();
    let mut best: Option<(f64, usize)> = None;
    // An order above the system's own makes the regressors dependent on noise-free
    // data: such entries are left out of a scan (the scan says what fits), and only a
    // scan with no estimable entry at all is an error.
    let mut first_err = None;
    for nk in opts.nk_min..=opts.nk_max {
        let e = match entry(opts.order, opts.order, nk) {
            Ok(e) => e,
            Err(err) => {
                first_err.get_or_insert(err);
                continue;
            }
        };
        if best.is_none_or(|(l, _)| e.loss < l) {
            best = Some((e.loss, nk));
        }
        delay_scan.push(e);
    }
    let Some((_, nk)) = best else {
        return Err(first_err.expect("an empty delay scan has an error"));
    };
    let score = |e: &ScanEntry| match opts.criterion {
        Criterion::Aic => e.aic,
        Criterion::Fpe => e.fpe,
        Criterion::Bic => e.bic,
    };
    let mut order_scan: Vec<ScanEntry> = Vec::new();
    let mut pick: Option<(f64, usize, usize)> = None;
    for na in 1..=opts.max_order {
        for nb in 1..=opts.max_order {
            let e = match entry(na, nb, nk) {
                Ok(e) => e,
                Err(err) => {
                    first_err.get_or_insert(err);
                    continue;
                }
            };
            if pick.is_none_or(|(s, _, _)| score(&e) < s) {
                pick = Some((score(&e), na, nb));
            }
            order_scan.push(e);
        }
    }
    let Some((_, na, nb)) = pick else {
        return Err(first_err.expect("an empty order scan has an error"));
    };
    let chosen = arx_slices(u, y, ts_s, na, nb, nk)?;
    let cancellations = cancellations(&chosen.model, opts.cancel_tol_z)?;
    let suggested_order = chosen.model.orders().na - cancellations.len();
    Ok(ArxProcedureReport {
        delay_scan,
        nk,
        order_scan,
        chosen,
        cancellations,
        suggested_order,
    })
}

/// Pole-zero pairs of `B / (A F)` closer than `tol_z` in the z-plane (greedy, nearest
/// first; each root used once).
pub fn cancellations(m: &PolyModel, tol_z: f64) -> Result<Vec<Cancellation>> {
    let poles = plant::poly::roots(&m.af())?;
    let zeros = if m.b.len() > 1 {
        plant::poly::roots(&m.b)?
    } else {
        Vec::new()
    };
    let mut pairs = Vec::new();
    for (i, p) in poles.iter().enumerate() {
        for (j, z) in zeros.iter().enumerate() {
            let d = (p - z).norm();
            if d < tol_z {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (mut up, mut uz) = (vec![false; poles.len()], vec![false; zeros.len()]);
    let mut out = Vec::new();
    for (d, i, j) in pairs {
        if !up[i] && !uz[j] {
            up[i] = true;
            uz[j] = true;
            out.push(Cancellation {
                pole: poles[i],
                zero: zeros[j],
                distance: d,
            });
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::iddata::io;
    use crate::signals::white_noise;

    #[test]
    fn noise_free_arx_is_recovered() {
        let truth = PolyModel::new(
            Structure::Arx,
            &[-1.5, 0.7],
            &[1.0, 0.5],
            &[],
            &[],
            &[],
            1,
            1.0,
        );
        let u = white_noise(2000, 1.0, 3);
        let y = truth.simulate(&u);
        let fit = arx(&io(&u, &y, 1.0), 2, 2, 1).unwrap();
        for (a, b) in fit.model.params().iter().zip(truth.params()) {
            assert!((a - b).abs() <= 1e-9 * b.abs(), "{a} vs {b}");
        }
    }

    #[test]
    fn scan_entries_from_one_qr_equal_direct_fits_on_the_common_rows() {
        // A 3rd-order system with delay 2 and noise, so losses differ across orders.
        let truth = PolyModel::new(
            Structure::Arx,
            &[-1.2, 0.5, -0.1],
            &[0.8, -0.3],
            &[],
            &[],
            &[],
            2,
            1.0,
        );
        let n = 5000;
        let u = white_noise(n, 1.0, 21);
        let y = truth.simulate_with_noise(&u, &white_noise(n, 0.2, 22));
        let opts = ArxProcedure {
            order: 2,
            max_order: 4,
            nk_max: 3,
            ..Default::default()
        };
        let rep = arx_procedure(&io(&u, &y, 1.0), &opts).unwrap();
        assert_eq!(rep.nk, 2);
        // Common first row: max(la, lmax), la = max(order, max_order) = 4,
        // lmax = nk_max + la - 1 = 6.
        let t0 = 6;
        for e in rep.delay_scan.iter().chain(&rep.order_scan) {
            let own = (e.na).max(e.nk + e.nb - 1);
            let s = t0 - own;
            let direct = arx(&io(&u[s..], &y[s..], 1.0), e.na, e.nb, e.nk).unwrap();
            assert!(
                (e.loss - direct.loss).abs() <= 1e-10 * direct.loss,
                "[{} {} {}]: {} vs {}",
                e.na,
                e.nb,
                e.nk,
                e.loss,
                direct.loss
            );
            assert!((e.aic - direct.aic).abs() <= 1e-8 * direct.aic.abs());
        }
        let o = rep.chosen.model.orders();
        let direct = arx(&io(&u, &y, 1.0), o.na, o.nb, o.nk).unwrap();
        assert_eq!(rep.chosen, direct);
    }

    #[test]
    fn constant_input_is_not_exciting() {
        let u = vec![1.0; 500];
        let y: Vec<f64> = (0..500).map(|i| (i as f64 * 0.1).sin()).collect();
        let err = arx(&io(&u, &y, 1.0), 2, 2, 1).unwrap_err();
        assert!(matches!(err, SysidError::NotExciting { .. }), "{err}");
    }
}
