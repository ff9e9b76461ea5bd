//! OE and BJ fitted from more than one initial model (stage 4 of the automatic
//! procedure): the prediction-error cost of a lightly damped model has local minima,
//! and the instrumental-variable start alone can land in one. Each start is
//! minimised, each result validated, and the best validated one kept; the others are
//! reported as the local minima found ([`LocalMinimum`]).
//!
//! The starts for `B/F` of orders `[nb nf nk]`:
//! - `IV`: the instrumental-variable estimate ([`crate::iv`]), as `oe`/`bj` start;
//! - `ARX`: the least-squares ARX [nf nb nk] model's `B/A`;
//! - `tf fit`: the continuous fit to the FRF ([`crate::tffit`], `nf` poles) behind a
//!   zero-order hold, when its held form has the orders (`nk = 1`, `nb >= nf`).
//!
//! BJ's `C/D` start is the Hannan-Rissanen ARMA model of the start's output error, as
//! in [`crate::pem::bj`].

use serde::{Deserialize, Serialize};

use crate::arx::{ArxFit, arx as arx_fit};
use crate::error::{Result, SysidError};
use crate::iddata::IoData;
use crate::model::{PolyModel, Structure};
use crate::pem::{FitReport, FitStatus, PemOptions, arma_start, pem};
use crate::validate::{CompareOptions, compare_with};

/// One start's minimum: where it came from and how it validated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalMinimum {
    /// The initial model (`IV`, `ARX`, `tf fit`).
    pub start: String,
    /// Fit % (thesis Eq 3.13) of the minimised model on the validation record.
    pub fit_percent: f64,
    /// Its prediction-error loss `V = (1/N) sum e^2` on the estimation record.
    pub loss: f64,
    /// How its minimisation ended.
    pub status: FitStatus,
    /// Its accepted iterations.
    pub iterations: usize,
}

/// The initial `B/F` models of OE/BJ `[nb nf nk]` (those that can be made); with
/// `first_only`, only the first of them (the others are not made). `iv` is the IV
/// estimate `[nf nb nk]` and `arx` the ARX [nf nb nk] fit when already at hand (the
/// delay check and the ARX scan made them). With the starts, the ARX fit when one was
/// made or taken (for the ARX candidate of the same orders).
pub(super) fn bf_starts(
    est: &IoData,
    (nb, nf, nk): (usize, usize, usize),
    held_tf: Option<&PolyModel>,
    first_only: bool,
    (iv, arx): (Option<PolyModel>, Option<ArxFit>),
) -> (Vec<(&'static str, PolyModel)>, Option<ArxFit>) {
    let ts = est.ts_s();
    let mut made = arx;
    let mut v = Vec::new();
    let iv = iv.or_else(|| {
        let (m, a) = crate::iv::iv_with_arx(est, nf, nb, nk, made.clone()).ok()?;
        made = Some(a);
        Some(m)
    });
    if let Some(m) = iv {
        v.push(("IV", m));
    }
    if first_only && !v.is_empty() {
        return (v, made);
    }
    if made.is_none() {
        made = arx_fit(est, nf, nb, nk).ok();
    }
    if let Some(a) = &made {
        let m = &a.model;
        v.push((
            "ARX",
            PolyModel::new(Structure::Oe, &[], &m.b, &[], &[], &m.a[1..], nk, ts),
        ));
    }
    if first_only && !v.is_empty() {
        return (v, made);
    }
    if let Some(h) = held_tf
        && h.nk == nk
        && h.f.len() == nf + 1
        && h.b.len() <= nb
    {
        let mut b = h.b.clone();
        b.resize(nb, 0.0);
        v.push((
            "tf fit",
            PolyModel::new(Structure::Oe, &[], &b, &[], &[], &h.f[1..], nk, ts),
        ));
    }
    v.truncate(if first_only { 1 } else { v.len() });
    (v, made)
}

/// The BJ start `[nb nc nd nf nk]` from a `B/F` start: its `C/D` from the output error.
fn bj_start(
    est: &IoData,
    bf: &PolyModel,
    nc: usize,
    nd: usize,
    pem_opts: &PemOptions,
) -> Result<PolyModel> {
    // The noise is stationary: the output error of a prefix is enough (simulated from
    // rest, the prefix's samples are those of the whole record's simulation).
    let k = est.len().min(1 << 16);
    let (u, y) = (&est.u()[..k], &est.y()[..k]);
    let yw = bf.simulate(u);
    let head: Vec<f64> = y.iter().zip(&yw).map(|(a, b)| a - b).collect();
    let (c, d) = arma_start(&head, est.ts_s(), nd, nc, pem_opts.long_order)?;
    Ok(PolyModel::new(
        Structure::Bj,
        &[],
        &bf.b,
        &c[1..],
        &d[1..],
        &bf.f[1..],
        bf.nk,
        est.ts_s(),
    ))
}

/// What [`fit_from_starts`] found: the best validated fit, its fit %, and every
/// start's minimum (the best one included, first).
pub(super) struct MultiStart {
    pub(super) best: FitReport,
    pub(super) fit_percent: f64,
    pub(super) start: &'static str,
    pub(super) minima: Vec<LocalMinimum>,
}

/// `structure` (OE or BJ with `nc`, `nd`) minimised from the start `bf` and validated
/// on `valid`: the fit and its fit %.
pub(super) fn fit_one(
    est: &IoData,
    valid: &IoData,
    structure: Structure,
    (nc, nd): (usize, usize),
    bf: &PolyModel,
    pem_opts: &PemOptions,
    cmp: &CompareOptions,
) -> Result<(FitReport, f64)> {
    let init = match structure {
        Structure::Bj => bj_start(est, bf, nc, nd, pem_opts)?,
        _ => bf.clone(),
    };
    let r = pem(est, &init, pem_opts)?;
    let fit = compare_with(&r.model, valid, cmp)?.fit_percent;
    Ok((r, fit))
}

/// A minimisation's fit and its validation fit %.
pub(super) type FitResult = Result<(FitReport, f64)>;

/// The best validated of the fits from each start (`None`: the fit panicked). Err
/// when no start gave a validated fit (the first error).
pub(super) fn best_of(results: Vec<(&'static str, Option<FitResult>)>) -> Result<MultiStart> {
    let mut first_err = None;
    let mut ok: Vec<(&'static str, FitReport, f64)> = Vec::new();
    for (name, r) in results {
        let r = r.unwrap_or_else(|| {
            Err(SysidError::BadOption {
                name: "initial model",
                reason: format!("the fit from the {name} start panicked"),
            })
        });
        match r {
            Ok((rep, fit)) => ok.push((name, rep, fit)),
            Err(e) => {
                first_err.get_or_insert(e);
            }
        }
    }
    // Best validated first; equal fits keep the order of the starts (IV first).
    ok.sort_by(|a, b| b.2.total_cmp(&a.2));
    let minima = ok
        .iter()
        .map(|(name, r, fit)| LocalMinimum {
            start: (*name).to_string(),
            fit_percent: *fit,
            loss: r.loss,
            status: r.status,
            iterations: r.iterations,
        })
        .collect();
    match ok.into_iter().next() {
        Some((start, best, fit_percent)) => Ok(MultiStart {
            best,
            fit_percent,
            start,
            minima,
        }),
        None => Err(first_err.unwrap_or(SysidError::BadOption {
            name: "initial model",
            reason: "no initial model could be made".into(),
        })),
    }
}
