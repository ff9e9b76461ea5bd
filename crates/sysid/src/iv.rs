//! Instrumental variables for the input-output part (a start for OE and BJ).
//!
//! ARX is biased when the noise is coloured (docs/golden.md: the ARX [4 4 1] fit is 18 %).
//! The IV estimate replaces the regressors `-y(t-i)` in the normal equations' left
//! factor by `-x(t-i)`, with `x = B0/A0 u` the noise-free output of a previous model:
//! `sum zeta(t) phi(t)^T theta = sum zeta(t) y(t)`. The instruments are uncorrelated
//! with the noise, so the estimate is consistent; two passes (ARX, then IV, then IV
//! again with its own instruments) follow the spirit of Ljung's IV4.

use nalgebra::{DMatrix, DVector};

use crate::arx::{ArxFit, arx_slices};
use crate::error::{Result, SysidError, check_lengths};
use crate::filt::{filter, reflect_unstable};
use crate::iddata::IoData;
use crate::model::{PolyModel, Structure};

/// `y = B/F u + v` estimated by instrumental variables (`nf`, `nb`, `nk`); returned in
/// OE form.
pub fn iv(data: &IoData, nf: usize, nb: usize, nk: usize) -> Result<PolyModel> {
    iv_slices(data.u(), data.y(), data.ts_s(), nf, nb, nk)
}

/// [`iv`] on bare slices (the start of OE and BJ).
pub(crate) fn iv_slices(
    u: &[f64],
    y: &[f64],
    ts_s: f64,
    nf: usize,
    nb: usize,
    nk: usize,
) -> Result<PolyModel> {
    let start = arx_slices(u, y, ts_s, nf, nb, nk)?;
    iv_from_arx(u, y, ts_s, (nf, nb, nk), &start.model)
}

/// [`iv`] with the ARX [nf nb nk] fit it starts from, taken from `arx` when given
/// (the same fit of the same record, made by another stage: the estimate is then the
/// one [`iv`] makes, bit for bit, without the ARX least squares made again).
pub(crate) fn iv_with_arx(
    data: &IoData,
    nf: usize,
    nb: usize,
    nk: usize,
    arx: Option<ArxFit>,
) -> Result<(PolyModel, ArxFit)> {
    let (u, y, ts_s) = (data.u(), data.y(), data.ts_s());
    let start = match arx {
        Some(a) => a,
        None => arx_slices(u, y, ts_s, nf, nb, nk)?,
    };
    let m = iv_from_arx(u, y, ts_s, (nf, nb, nk), &start.model)?;
    Ok((m, start))
}

/// The two IV passes from the ARX model `start`.
fn iv_from_arx(
    u: &[f64],
    y: &[f64],
    ts_s: f64,
    (nf, nb, nk): (usize, usize, usize),
    start: &PolyModel,
) -> Result<PolyModel> {
    let mut a = reflect_unstable(&start.a);
    let mut b = start.b.clone();
    // The instruments' input rows of `Z^T Phi`, `Z^T y` do not depend on the model:
    // the second pass takes the first's.
    let mut fixed = None;
    for _ in 0..2 {
        let m = PolyModel::new(Structure::Oe, &[], &b, &[], &[], &a[1..], nk, ts_s);
        let x = filter(&m.b_q(), &m.f, u);
        let (na2, b2) = iv_step(u, y, &x, (nf, nb, nk), &mut fixed)?;
        a = reflect_unstable(&na2);
        b = b2;
    }
    Ok(PolyModel::new(
        Structure::Oe,
        &[],
        &b,
        &[],
        &[],
        &a[1..],
        nk,
        ts_s,
    ))
}

/// One IV solve with the instruments of `x`; `fixed` holds (or receives) the rows of
/// `Z^T Phi` and `Z^T y` of the input lags.
fn iv_step(
    u: &[f64],
    y: &[f64],
    x: &[f64],
    (na, nb, nk): (usize, usize, usize),
    fixed: &mut Option<Fixed>,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let p = na + nb;
    let t0 = na.max(nk + nb.max(1) - 1);
    // u and y were found finite by the ARX start; x is filtered from u.
    check_lengths(u, y, t0 + p + 1, "instrumental variables")?;
    let n = y.len();
    // Columns of Phi and of the instrument matrix Z as shifted slices; Z^T Phi and
    // Z^T y are p^2 + p dot products of length N - t0 (vectorised).
    let phi: Vec<(&[f64], f64)> = (1..=na)
        .map(|i| (&y[t0 - i..n - i], -1.0))
        .chain((0..nb).map(|j| (&u[t0 - nk - j..n - nk - j], 1.0)))
        .collect();
    let zeta: Vec<(&[f64], f64)> = (1..=na)
        .map(|i| (&x[t0 - i..n - i], -1.0))
        .chain((0..nb).map(|j| (&u[t0 - nk - j..n - nk - j], 1.0)))
        .collect();
    let yt = &y[t0..n];
    let two =
        yt.len() >= 1 << 16 && std::thread::available_parallelism().is_ok_and(|c| c.get() >= 2);
    let (m, r) = correlations(&zeta, &phi, yt, na, fixed, two);
    let mm = DMatrix::from_row_slice(p, p, &m);
    let theta = mm
        .lu()
        .solve(&DVector::from_vec(r))
        .filter(|t| t.iter().all(|v| v.is_finite()))
        .ok_or_else(|| SysidError::NotExciting {
            what: format!("instrumental variables [{na} {nb} {nk}]"),
            column: "the instrument correlation matrix is singular".into(),
        })?;
    let mut a = vec![1.0];
    a.extend(theta.iter().take(na));
    Ok((a, theta.iter().skip(na).copied().collect()))
}

type Signed<'a> = [(&'a [f64], f64)];

/// The rows `na..p` of `Z^T Phi` (row-major) and of `Z^T y`: those of the input lags.
type Fixed = (Vec<f64>, Vec<f64>);

/// `Z^T Phi` (row-major) and `Z^T y` from the signed columns of `Z` and `Phi`, where
/// the columns `na..` of `Z` are those of `Phi` (the input lags).
///
/// Each entry is the sum over row blocks of 2048, in order, of its signed dot products
/// (the same sum however the entries are shared out), so the shortcuts below change no
/// bit: the rows of the input lags are taken from `fixed` when it holds them (and put
/// there when not); in their block against the input lags `Z^T Phi` is symmetric (each
/// dot product is the same either way round), so only its upper half is summed; and
/// when `split` the entries are shared between two threads.
fn correlations(
    zeta: &Signed,
    phi: &Signed,
    yt: &[f64],
    na: usize,
    fixed: &mut Option<Fixed>,
    split: bool,
) -> (Vec<f64>, Vec<f64>) {
    let p = zeta.len();
    let q = phi.len();
    let len = yt.len();
    // The entries to sum: (row of Z^T, column of Phi or q for y).
    let mut entries = Vec::with_capacity(p * (q + 1));
    for i in 0..p {
        if i >= na && fixed.is_some() {
            break;
        }
        entries.push((i, q));
        for j in 0..q {
            if i >= na && j >= na && j < i {
                continue;
            }
            entries.push((i, j));
        }
    }
    let sums = |ent: &[(usize, usize)]| -> Vec<f64> {
        let mut acc = vec![0.0; ent.len()];
        // Row blocks of CHUNK: the ~2p + 1 shifted slices of one block stay in L1, so
        // the products read each signal from memory once instead of 2 p times.
        const CHUNK: usize = 2048;
        let mut s = 0;
        while s < len {
            let e = (s + CHUNK).min(len);
            // The entries of one row of Z^T four at a time: its block of Z read once for
            // the four (each sum the one `dot_fast` gives).
            let mut k = 0;
            while k < ent.len() {
                let i = ent[k].0;
                let run = ent[k..].iter().take(4).take_while(|e| e.0 == i).count();
                let (zi, si) = zeta[i];
                let zb = &zi[s..e];
                let mut cols: [&[f64]; 4] = [zb; 4];
                let mut signs = [0.0f64; 4];
                for (m, &(_, j)) in ent[k..k + run].iter().enumerate() {
                    (cols[m], signs[m]) = if j == q {
                        (&yt[s..e], si)
                    } else {
                        let (pj, sj) = phi[j];
                        (&pj[s..e], si * sj)
                    };
                }
                let d = if run == 4 {
                    crate::lsq::dot4_fast(zb, cols)
                } else {
                    let mut d = [0.0; 4];
                    for (v, c) in d.iter_mut().zip(&cols[..run]) {
                        *v = crate::lsq::dot_fast(zb, c);
                    }
                    d
                };
                for ((a, sign), v) in acc[k..k + run].iter_mut().zip(signs).zip(d) {
                    *a += sign * v;
                }
                k += run;
            }
            s = e;
        }
        acc
    };
    let acc = if split && entries.len() >= 2 {
        let (first, second) = entries.split_at(entries.len() / 2);
        std::thread::scope(|scope| {
            let h = scope.spawn(|| sums(second));
            let mut a = sums(first);
            match h.join() {
                Ok(b) => a.extend(b),
                Err(panic) => std::panic::resume_unwind(panic),
            }
            a
        })
    } else {
        sums(&entries)
    };
    let mut m = vec![0.0; p * q];
    let mut r = vec![0.0; p];
    for (&(i, j), v) in entries.iter().zip(acc) {
        if j == q {
            r[i] = v;
        } else {
            m[i * q + j] = v;
        }
    }
    match fixed {
        Some((fm, fr)) => {
            m[na * q..].copy_from_slice(fm);
            r[na..].copy_from_slice(fr);
        }
        None => {
            for i in na..p {
                for j in na..i.min(q) {
                    m[i * q + j] = m[j * q + i];
                }
            }
            *fixed = Some((m[na * q..].to_vec(), r[na..].to_vec()));
        }
    }
    (m, r)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every entry summed the plain way (one thread, all `p^2 + p` of them).
    fn plain(zeta: &Signed, phi: &Signed, yt: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (p, q) = (zeta.len(), phi.len());
        let mut m = vec![0.0; p * q];
        let mut r = vec![0.0; p];
        let mut s = 0;
        while s < yt.len() {
            let e = (s + 2048).min(yt.len());
            for (i, (zi, si)) in zeta.iter().enumerate() {
                let zb = &zi[s..e];
                r[i] += si * crate::lsq::dot_fast(zb, &yt[s..e]);
                for (j, (pj, sj)) in phi.iter().enumerate() {
                    m[i * q + j] += si * sj * crate::lsq::dot_fast(zb, &pj[s..e]);
                }
            }
            s = e;
        }
        (m, r)
    }

    #[test]
    fn correlations_with_shortcuts_are_the_plain_sums_bit_for_bit() {
        let mut g = plant::signal::Rng::new(21);
        let n = 10_000;
        let sig: Vec<Vec<f64>> = (0..4)
            .map(|_| (0..n).map(|_| g.normal()).collect())
            .collect();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for (na, nb) in [(0, 1), (1, 0), (1, 1), (2, 3), (4, 4), (6, 6)] {
            // y lags in Phi, x lags in Z, shared input lags (as iv_step builds them).
            fn col(s: &[f64], k: usize, sign: f64) -> (&[f64], f64) {
                (&s[7 - k..s.len() - k], sign)
            }
            fn lags<'a>(s: &'a [f64], u: &'a [f64], na: usize, nb: usize) -> Vec<(&'a [f64], f64)> {
                (1..=na)
                    .map(|i| col(s, i, -1.0))
                    .chain((0..nb).map(|j| col(u, j, 1.0)))
                    .collect()
            }
            let (phi, zeta) = (
                lags(&sig[0], &sig[2], na, nb),
                lags(&sig[1], &sig[2], na, nb),
            );
            let yt = &sig[0][7..n];
            let want = plain(&zeta, &phi, yt);
            for split in [false, true] {
                let mut fixed = None;
                let first = correlations(&zeta, &phi, yt, na, &mut fixed, split);
                assert_eq!(bits(&first.0), bits(&want.0), "[{na} {nb}] split {split}");
                assert_eq!(bits(&first.1), bits(&want.1), "[{na} {nb}] split {split}");
                // A second pass with other instruments takes the input rows.
                let zeta2 = lags(&sig[3], &sig[2], na, nb);
                let want2 = plain(&zeta2, &phi, yt);
                let second = correlations(&zeta2, &phi, yt, na, &mut fixed, split);
                assert_eq!(bits(&second.0), bits(&want2.0), "[{na} {nb}] second");
                assert_eq!(bits(&second.1), bits(&want2.1), "[{na} {nb}] second");
            }
        }
    }
}
