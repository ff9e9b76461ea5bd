//! The Welch estimate on up to as many threads as the machine offers, with results
//! that do not depend on their number.
//!
//! Segments are summed in fixed groups of [`SEGMENTS_PER_GROUP`]; the spectra are the
//! group sums added in group order. The calling thread takes groups from the front and
//! adds each to a running total as it goes (that total is the ordered sum of a prefix
//! of the groups); the other threads take groups from the back and keep each group's
//! sums. When the groups are done, every thread finishes a contiguous range of bins:
//! the running total plus the kept groups in order, the scaling, then (once the largest
//! input density is known) H1, H2, coherence and |H1| in dB for the peak search.

use std::sync::{Barrier, Mutex, RwLock};

use num_complex::Complex64;

use super::segments::{Acc, SEGMENTS_PER_GROUP, Segmenter};

/// Work space kept from call to call (sized on first use).
#[derive(Default)]
pub(super) struct Pool {
    /// Per thread: the segment buffer, the FFT scratch, one group's sums.
    work: Vec<(Vec<Complex64>, Vec<Complex64>, Acc)>,
    /// The groups taken from the back, by group index.
    kept: Vec<RwLock<Acc>>,
}

/// What the estimate returns per bin (before the peak search).
#[derive(Debug, Default)]
pub(super) struct Bins {
    pub(super) puu: Vec<f64>,
    pub(super) pyy: Vec<f64>,
    pub(super) pyu: Vec<Complex64>,
    pub(super) h1: Vec<Complex64>,
    pub(super) h2: Vec<Complex64>,
    pub(super) coh: Vec<f64>,
    pub(super) low: Vec<bool>,
    /// `puu >= 1e-3 max(puu)` and `|H1| > 0`: where extrema are searched.
    pub(super) searched: Vec<bool>,
    /// `20 log10 |H1|` (where searched).
    pub(super) db: Vec<f64>,
    /// Every segment's trend was finite.
    pub(super) finite: bool,
}

/// One thread's range of bins in every output (disjoint slices).
struct BinsMut<'a> {
    lo: usize,
    puu: &'a mut [f64],
    pyy: &'a mut [f64],
    pyu: &'a mut [Complex64],
    h1: &'a mut [Complex64],
    h2: &'a mut [Complex64],
    coh: &'a mut [f64],
    low: &'a mut [bool],
    searched: &'a mut [bool],
    db: &'a mut [f64],
}

impl<'a> BinsMut<'a> {
    fn of(b: &'a mut Bins) -> BinsMut<'a> {
        BinsMut {
            lo: 0,
            puu: &mut b.puu,
            pyy: &mut b.pyy,
            pyu: &mut b.pyu,
            h1: &mut b.h1,
            h2: &mut b.h2,
            coh: &mut b.coh,
            low: &mut b.low,
            searched: &mut b.searched,
            db: &mut b.db,
        }
    }

    /// Split at bin `at` (absolute).
    fn split(self, at: usize) -> (BinsMut<'a>, BinsMut<'a>) {
        let i = at - self.lo;
        let (puu, puu2) = self.puu.split_at_mut(i);
        let (pyy, pyy2) = self.pyy.split_at_mut(i);
        let (pyu, pyu2) = self.pyu.split_at_mut(i);
        let (h1, h12) = self.h1.split_at_mut(i);
        let (h2, h22) = self.h2.split_at_mut(i);
        let (coh, coh2) = self.coh.split_at_mut(i);
        let (low, low2) = self.low.split_at_mut(i);
        let (searched, searched2) = self.searched.split_at_mut(i);
        let (db, db2) = self.db.split_at_mut(i);
        (
            BinsMut {
                lo: self.lo,
                puu,
                pyy,
                pyu,
                h1,
                h2,
                coh,
                low,
                searched,
                db,
            },
            BinsMut {
                lo: at,
                puu: puu2,
                pyy: pyy2,
                pyu: pyu2,
                h1: h12,
                h2: h22,
                coh: coh2,
                low: low2,
                searched: searched2,
                db: db2,
            },
        )
    }
}

/// Scaling of the sums and the coherence threshold.
pub(super) struct Finish {
    /// `1 / (fs sum w^2 K)`.
    pub(super) scale: f64,
    pub(super) coherence_threshold: f64,
}

/// The running total: `Phi_uu`, `Phi_yy`, `Phi_yu` (unscaled) and whether every
/// trend in it was finite.
type Total = (Vec<f64>, Vec<f64>, Vec<Complex64>, bool);

/// Which groups went where, shared by the threads.
struct Shared {
    /// `(next from the front, end of what is left)`.
    queue: Mutex<(usize, usize)>,
    barrier: Barrier,
    /// The running total of the front groups, in the output layout.
    total: RwLock<Total>,
    /// Per thread: the largest input density in its bins.
    pmax: Mutex<Vec<f64>>,
}

impl Pool {
    /// The spectra of the record `seg` describes, on up to `threads` threads.
    pub(super) fn run(&mut self, seg: &Segmenter<'_>, fin: &Finish, threads: usize) -> Bins {
        let n = seg.n;
        let nf = n / 2 + 1;
        let groups = seg.segments.div_ceil(SEGMENTS_PER_GROUP);
        let threads = threads.clamp(1, groups.max(1)).min(nf);
        let scratch_len = seg.fft.get_inplace_scratch_len();
        self.work.resize_with(threads, Default::default);
        for (buf, scratch, _) in &mut self.work {
            buf.resize(n, Complex64::new(0.0, 0.0));
            scratch.resize(scratch_len, Complex64::new(0.0, 0.0));
        }
        if self.kept.len() < groups {
            self.kept.resize_with(groups, Default::default);
        }
        let zero = Complex64::new(0.0, 0.0);
        let mut out = Bins {
            puu: vec![0.0; nf],
            pyy: vec![0.0; nf],
            pyu: vec![zero; nf],
            h1: vec![zero; nf],
            h2: vec![zero; nf],
            coh: vec![0.0; nf],
            low: vec![false; nf],
            searched: vec![false; nf],
            db: vec![0.0; nf],
            finite: true,
        };
        let shared = Shared {
            queue: Mutex::new((0, groups)),
            barrier: Barrier::new(threads),
            total: RwLock::new((vec![0.0; nf], vec![0.0; nf], vec![zero; nf], true)),
            pmax: Mutex::new(vec![0.0; threads]),
        };
        let kept = &self.kept[..groups];
        // Bin ranges: contiguous, in thread order.
        let mut ranges = Vec::with_capacity(threads);
        let mut rest = BinsMut::of(&mut out);
        for t in 1..threads {
            let (head, tail) = rest.split(t * nf / threads);
            ranges.push(head);
            rest = tail;
        }
        ranges.push(rest);
        let mut jobs = self.work.iter_mut().zip(ranges).enumerate();
        let (_, (first_work, first_bins)) = jobs.next().expect("at least one thread");
        std::thread::scope(|scope| {
            for (t, (work, bins)) in jobs {
                let shared = &shared;
                scope.spawn(move || worker(t, seg, fin, kept, shared, work, bins));
            }
            worker(0, seg, fin, kept, &shared, first_work, first_bins);
        });
        let front = shared.queue.lock().map_or(groups, |q| q.0);
        let total_finite = shared.total.read().is_ok_and(|t| t.3);
        out.finite = total_finite
            && kept[front..]
                .iter()
                .all(|k| k.read().is_ok_and(|k| k.finite));
        out
    }
}

/// Thread `t`: its share of the groups, then its range of bins.
fn worker(
    t: usize,
    seg: &Segmenter<'_>,
    fin: &Finish,
    kept: &[RwLock<Acc>],
    shared: &Shared,
    (buf, scratch, acc): &mut (Vec<Complex64>, Vec<Complex64>, Acc),
    bins: BinsMut<'_>,
) {
    let take = |front: bool| {
        let mut q = shared.queue.lock().unwrap_or_else(|e| e.into_inner());
        (q.0 < q.1).then(|| {
            if front {
                q.0 += 1;
                q.0 - 1
            } else {
                q.1 -= 1;
                q.1
            }
        })
    };
    if t == 0 {
        let mut total = shared.total.write().unwrap_or_else(|e| e.into_inner());
        let (puu, pyy, pyu, finite) = &mut *total;
        while let Some(g) = take(true) {
            seg.group(g, buf, scratch, acc);
            add_group(acc, puu, pyy, pyu, 0);
            *finite &= acc.finite;
        }
    } else {
        while let Some(g) = take(false) {
            let mut k = kept[g].write().unwrap_or_else(|e| e.into_inner());
            seg.group(g, buf, scratch, &mut k);
        }
    }
    shared.barrier.wait();
    let front = shared.queue.lock().map_or(0, |q| q.0);
    {
        let total = shared.total.read().unwrap_or_else(|e| e.into_inner());
        let (lo, hi) = (bins.lo, bins.lo + bins.puu.len());
        bins.puu.copy_from_slice(&total.0[lo..hi]);
        bins.pyy.copy_from_slice(&total.1[lo..hi]);
        bins.pyu.copy_from_slice(&total.2[lo..hi]);
    }
    for k in &kept[front..] {
        let k = k.read().unwrap_or_else(|e| e.into_inner());
        add_group(&k, bins.puu, bins.pyy, bins.pyu, bins.lo);
    }
    let n = seg.n;
    let mut pmax = 0.0f64;
    for (i, ((puu, pyy), pyu)) in bins
        .puu
        .iter_mut()
        .zip(bins.pyy.iter_mut())
        .zip(bins.pyu.iter_mut())
        .enumerate()
    {
        let k = bins.lo + i;
        let one_sided = if k == 0 || (n % 2 == 0 && k == n / 2) {
            1.0
        } else {
            2.0
        };
        *puu *= fin.scale * one_sided;
        *pyy *= fin.scale * one_sided;
        *pyu *= fin.scale * one_sided;
        pmax = pmax.max(*puu);
    }
    shared.pmax.lock().unwrap_or_else(|e| e.into_inner())[t] = pmax;
    shared.barrier.wait();
    let pmax = shared
        .pmax
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .iter()
        .fold(0.0f64, |a, &b| a.max(b));
    ratios(bins, pmax, fin.coherence_threshold);
}

/// Add one group's sums (bins `lo ..`) to the densities `puu`, `pyy`, `pyu`.
fn add_group(acc: &Acc, puu: &mut [f64], pyy: &mut [f64], pyu: &mut [Complex64], lo: usize) {
    for (i, ((puu, pyy), pyu)) in puu.iter_mut().zip(pyy).zip(pyu).enumerate() {
        let k = lo + i;
        if k == 0 {
            *puu += acc.p0[0];
            *pyy += acc.p0[1];
            *pyu += Complex64::new(acc.p0[2], 0.0);
        } else {
            *puu += 0.25 * acc.pp[2 * k];
            *pyy += 0.25 * acc.pp[2 * k + 1];
            *pyu += 0.25 * acc.pc[k];
        }
    }
}

/// `|z| > 0` (as `z.norm() > 0.0`, without the square root).
fn nonzero(z: Complex64) -> bool {
    z.re.is_infinite() || z.im.is_infinite() || (!z.is_nan() && (z.re != 0.0 || z.im != 0.0))
}

/// H1, H2, coherence, the low-coherence marks and |H1| in dB on one range of bins.
fn ratios(b: BinsMut<'_>, pmax: f64, threshold: f64) {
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
        // Extrema only where the input has power (within 30 dB of its peak): outside a
        // chirp's band H1 is noise over noise.
        if b.lo + i > 0 && puu >= 1e-3 * pmax {
            let m = b.h1[i].norm();
            b.searched[i] = m > 0.0;
            b.db[i] = 20.0 * m.log10();
        }
    }
}
