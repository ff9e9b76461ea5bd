//! Instrumental variables for the input-output part (a start for OE and BJ).
//!
//! ARX is biased when the noise is coloured (docs/golden.md: the ARX [4 4 1] fit is 18 %).
//! The IV estimate replaces the regressors `-y(t-i)` in the normal equations' left
//! factor by `-x(t-i)`, with `x = B0/A0 u` the noise-free output of a previous model:
//! `sum zeta(t) phi(t)^T theta = sum zeta(t) y(t)`. The instruments are uncorrelated
//! with the noise, so the estimate is consistent; two passes (ARX, then IV, then IV
//! again with its own instruments) follow the spirit of Ljung's IV4.

use nalgebra::{DMatrix, DVector};

use crate::arx::arx_slices;
use crate::error::{Result, SysidError, check_io};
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
    let start = arx_slices(u, y, ts_s, nf, nb, nk)?.model;
    let mut a = reflect_unstable(&start.a);
    let mut b = start.b.clone();
    for _ in 0..2 {
        let m = PolyModel::new(Structure::Oe, &[], &b, &[], &[], &a[1..], nk, ts_s);
        let x = filter(&m.b_q(), &m.f, u);
        let (na2, b2) = iv_step(u, y, &x, nf, nb, nk)?;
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

fn iv_step(
    u: &[f64],
    y: &[f64],
    x: &[f64],
    na: usize,
    nb: usize,
    nk: usize,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let p = na + nb;
    let t0 = na.max(nk + nb.max(1) - 1);
    check_io(u, y, t0 + p + 1, "instrumental variables")?;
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
    let (m, r) = correlations(&zeta, &phi, yt, two);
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

/// `Z^T Phi` (row-major) and `Z^T y` from the signed columns of `Z` and `Phi`; on two
/// threads when `split` (each takes half of the rows of `Z^T`: every entry is the
/// same sum over the row blocks in the same order, so the result is the same, bit for
/// bit).
fn correlations(zeta: &Signed, phi: &Signed, yt: &[f64], split: bool) -> (Vec<f64>, Vec<f64>) {
    let p = zeta.len();
    let len = yt.len();
    let rows = |lo: usize, hi: usize| -> (Vec<f64>, Vec<f64>) {
        let mut m = vec![0.0; (hi - lo) * phi.len()];
        let mut r = vec![0.0; hi - lo];
        // Row blocks of CHUNK: the ~2p + 1 shifted slices of one block stay in L1, so
        // the p^2 + p products read each signal from memory once instead of 2 p times.
        const CHUNK: usize = 2048;
        let mut s = 0;
        while s < len {
            let e = (s + CHUNK).min(len);
            for (i, (zi, si)) in zeta.iter().enumerate().take(hi).skip(lo) {
                let zb = &zi[s..e];
                r[i - lo] += si * crate::lsq::dot_fast(zb, &yt[s..e]);
                for (j, (pj, sj)) in phi.iter().enumerate() {
                    m[(i - lo) * phi.len() + j] += si * sj * crate::lsq::dot_fast(zb, &pj[s..e]);
                }
            }
            s = e;
        }
        (m, r)
    };
    if !split || p < 2 {
        return rows(0, p);
    }
    let half = p / 2;
    let (top, bottom) = std::thread::scope(|scope| {
        let h = scope.spawn(|| rows(half, p));
        let top = rows(0, half);
        match h.join() {
            Ok(b) => (top, b),
            Err(panic) => std::panic::resume_unwind(panic),
        }
    });
    ([top.0, bottom.0].concat(), [top.1, bottom.1].concat())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlations_on_two_threads_are_those_of_one_bit_for_bit() {
        let mut g = plant::signal::Rng::new(21);
        let n = 10_000;
        let sig: Vec<Vec<f64>> = (0..4)
            .map(|_| (0..n).map(|_| g.normal()).collect())
            .collect();
        for p in [1, 2, 3, 5] {
            let cols: Vec<(&[f64], f64)> = (0..p)
                .map(|k| {
                    (
                        &sig[k % 3][k..n - 5 + k],
                        if k % 2 == 0 { -1.0 } else { 1.0 },
                    )
                })
                .collect();
            let yt = &sig[3][5..n];
            let (one, two) = (
                correlations(&cols, &cols, yt, false),
                correlations(&cols, &cols, yt, true),
            );
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&one.0), bits(&two.0), "{p} columns");
            assert_eq!(bits(&one.1), bits(&two.1), "{p} columns");
            assert_eq!(one.0.len(), p * p);
        }
    }
}
