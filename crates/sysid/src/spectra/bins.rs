//! The bin phase of the Welch estimate: one member's range of bins, the group sums
//! added into it, and H1, H2, coherence and the peak-search points there.

use num_complex::Complex64;

use super::peaks::Point;
use super::run::Bins;
use super::segments::Acc;

/// One member's range of bins in every output (disjoint slices).
pub(super) struct BinsMut<'a> {
    pub(super) lo: usize,
    pub(super) puu: &'a mut [f64],
    pub(super) pyy: &'a mut [f64],
    pub(super) pyu: &'a mut [Complex64],
    pub(super) h1: &'a mut [Complex64],
    pub(super) h2: &'a mut [Complex64],
    pub(super) coh: &'a mut [f64],
    pub(super) low: &'a mut [bool],
}

impl<'a> BinsMut<'a> {
    pub(super) fn of(b: &'a mut Bins) -> BinsMut<'a> {
        BinsMut {
            lo: 0,
            puu: &mut b.puu,
            pyy: &mut b.pyy,
            pyu: &mut b.pyu,
            h1: &mut b.h1,
            h2: &mut b.h2,
            coh: &mut b.coh,
            low: &mut b.low,
        }
    }

    /// Split at bin `at` (absolute).
    pub(super) fn split(self, at: usize) -> (BinsMut<'a>, BinsMut<'a>) {
        let i = at - self.lo;
        let (puu, puu2) = self.puu.split_at_mut(i);
        let (pyy, pyy2) = self.pyy.split_at_mut(i);
        let (pyu, pyu2) = self.pyu.split_at_mut(i);
        let (h1, h12) = self.h1.split_at_mut(i);
        let (h2, h22) = self.h2.split_at_mut(i);
        let (coh, coh2) = self.coh.split_at_mut(i);
        let (low, low2) = self.low.split_at_mut(i);
        let head = BinsMut {
            lo: self.lo,
            puu,
            pyy,
            pyu,
            h1,
            h2,
            coh,
            low,
        };
        let tail = BinsMut {
            lo: at,
            puu: puu2,
            pyy: pyy2,
            pyu: pyu2,
            h1: h12,
            h2: h22,
            coh: coh2,
            low: low2,
        };
        (head, tail)
    }
}

/// Add one group's sums (bins `lo ..`) to the densities `puu`, `pyy`, `pyu`.
pub(super) fn add_group(
    acc: &Acc,
    puu: &mut [f64],
    pyy: &mut [f64],
    pyu: &mut [Complex64],
    lo: usize,
) {
    let order = acc.order;
    for (i, ((puu, pyy), pyu)) in puu.iter_mut().zip(pyy).zip(pyu).enumerate() {
        let k = lo + i;
        if k == 0 {
            *puu += acc.p0[0];
            *pyy += acc.p0[1];
            *pyu += Complex64::new(acc.p0[2], 0.0);
        } else {
            let p = order.pos(k);
            *puu += 0.25 * acc.pp[2 * p];
            *pyy += 0.25 * acc.pp[2 * p + 1];
            *pyu += 0.25 * acc.pc[p];
        }
    }
}

/// `|z| > 0` (as `z.norm() > 0.0`, without the square root).
fn nonzero(z: Complex64) -> bool {
    z.re.is_infinite() || z.im.is_infinite() || (!z.is_nan() && (z.re != 0.0 || z.im != 0.0))
}

/// H1, H2, coherence and the low-coherence marks on one range of bins; returns the
/// points of the peak search there (bins past 0 where the input has power within
/// 30 dB of its peak and `|H1| > 0`: outside a chirp's band H1 is noise over noise),
/// their `db` left for later, and H1 at them.
pub(super) fn ratios(b: BinsMut<'_>, pmax: f64, threshold: f64) -> (Vec<Point>, Vec<Complex64>) {
    let (mut points, mut h1) = (Vec::new(), Vec::new());
    for i in 0..b.puu.len() {
        let (puu, pyy, pyu) = (b.puu[i], b.pyy[i], b.pyu[i]);
        if puu > 1e-14 * pmax && pyy > 0.0 {
            b.h1[i] = pyu / puu;
            b.h2[i] = if nonzero(pyu) {
                pyy / pyu.conj()
            } else {
                Complex64::new(0.0, 0.0)
            };
            let g = (pyu.norm_sqr() / (puu * pyy)).clamp(0.0, 1.0);
            b.coh[i] = g;
            b.low[i] = g < threshold;
        } else {
            b.low[i] = true;
        }
        if b.lo + i > 0 && puu >= 1e-3 * pmax && nonzero(b.h1[i]) {
            points.push(Point {
                bin: b.lo + i,
                db: 0.0,
                coherence: b.coh[i],
                low: b.low[i],
            });
            h1.push(b.h1[i]);
        }
    }
    (points, h1)
}
