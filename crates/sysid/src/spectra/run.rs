//! The Welch estimate on the threads of a [`crate::par::Team`], with results that do
//! not depend on their number.
//!
//! Segments are summed in fixed groups of [`SEGMENTS_PER_GROUP`] (the first segment's
//! bins stored, the others added in segment order); the spectra are the group sums
//! added in group order. Member 0 takes groups from the front and adds each to a
//! running total as it goes (that total is the ordered sum of a prefix of the groups);
//! the other members take groups from the back and keep each group's sums. The owner
//! of a group takes its segments from the front; once no group is left to take, a
//! member takes single segments from the back of the group with the most left, and
//! hands their bins back: the owner adds them after its own, in segment order (so the
//! sums are the same bits as if it had done them all). When the groups are done,
//! every member finishes a contiguous range of bins: the running total plus the kept
//! groups in order, the scaling, then (once the largest input density is known) H1,
//! H2, coherence and the points for the peak search, which two members then share
//! (resonances, anti-resonances).

use std::sync::{Mutex, OnceLock, PoisonError, RwLock};

use num_complex::Complex64;

use super::Peak;
use super::bins::{BinsMut, add_group, ratios};
use super::peaks::{Point, pick};
use super::segments::{Acc, SEGMENTS_PER_GROUP, SegWork, Segmenter};
use crate::par::{Barrier, Team};

/// One member's buffers: for its segments, and its group's sums (member 0).
#[derive(Default)]
struct Work {
    seg: SegWork,
    acc: Acc,
}

/// One segment done by a member other than its group's owner.
#[derive(Default)]
struct Stolen {
    seg: usize,
    z0: Complex64,
    finite: bool,
    pp: Vec<f64>,
    pc: Vec<Complex64>,
}

/// Work space kept from call to call (sized on first use).
#[derive(Default)]
pub(super) struct Pool {
    work: Vec<Mutex<Work>>,
    /// The groups taken from the back, by group index.
    kept: Vec<RwLock<Acc>>,
    /// Buffers for stolen segments, free between uses.
    spare: Mutex<Vec<Stolen>>,
    /// The running total of the front groups, in the output layout.
    total: RwLock<Total>,
}

/// What the estimate returns per bin, and the extrema.
#[derive(Debug, Default)]
pub(super) struct Bins {
    pub(super) puu: Vec<f64>,
    pub(super) pyy: Vec<f64>,
    pub(super) pyu: Vec<Complex64>,
    pub(super) h1: Vec<Complex64>,
    pub(super) h2: Vec<Complex64>,
    pub(super) coh: Vec<f64>,
    pub(super) low: Vec<bool>,
    pub(super) resonances: Vec<Peak>,
    pub(super) antiresonances: Vec<Peak>,
    /// Every segment's trend was finite.
    pub(super) finite: bool,
}

/// Scaling of the sums, the coherence threshold, what the peak search needs.
pub(super) struct Finish {
    /// `1 / (fs sum w^2 K)`.
    pub(super) scale: f64,
    pub(super) coherence_threshold: f64,
    /// Bin spacing in Hz.
    pub(super) df_hz: f64,
    pub(super) min_prominence_db: f64,
}

/// The running total: `Phi_uu`, `Phi_yy`, `Phi_yu` (unscaled) and whether every
/// trend in it was finite.
type Total = (Vec<f64>, Vec<f64>, Vec<Complex64>, bool);

/// A group whose segments are still being taken or done.
struct Open {
    g: usize,
    /// Segments not yet taken: `lo..hi`.
    lo: usize,
    hi: usize,
    /// Stolen segments still being done.
    out: usize,
    /// Stolen segments done.
    done: Vec<Stolen>,
}

/// Who does what, shared by the members.
struct Sched {
    /// Groups not yet taken: `front..back`.
    front: usize,
    back: usize,
    open: Vec<Open>,
}

impl Sched {
    /// Where open group `g` is in `open` (its owner holds it open until it is done).
    fn index_of(&self, g: usize) -> usize {
        self.open
            .iter()
            .position(|o| o.g == g)
            .expect("the group is open")
    }
}

/// What the members share in one call.
struct Shared<'a> {
    seg: &'a Segmenter<'a>,
    fin: &'a Finish,
    kept: &'a [RwLock<Acc>],
    spare: &'a Mutex<Vec<Stolen>>,
    total: &'a RwLock<Total>,
    sched: Mutex<Sched>,
    // Per member, set before a barrier and read after it (no lock to wait on):
    /// the largest input density in its bins;
    pmax: Vec<OnceLock<f64>>,
    /// the peak-search points of its bins (their `db` not yet set) and H1 there;
    points: Vec<OnceLock<(Vec<Point>, Vec<Complex64>)>>,
    /// `20 log10 |H1|` of its share of all the points.
    db: Vec<OnceLock<Vec<f64>>>,
    peaks: Mutex<(Vec<Peak>, Vec<Peak>)>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Member `t`'s slot, set once per call.
fn set<T>(slot: &OnceLock<T>, v: T) {
    assert!(slot.set(v).is_ok(), "a member's slot is set once");
}

/// A slot every member set before the last barrier.
fn get<T>(slot: &OnceLock<T>) -> &T {
    slot.get().expect("set before the barrier")
}

impl Pool {
    /// The spectra of the record `seg` describes, on the members of `team` (at most
    /// one per group and per bin take part).
    pub(super) fn run(&mut self, seg: &Segmenter<'_>, fin: &Finish, mut team: Team) -> Bins {
        let n = seg.n;
        let nf = n / 2 + 1;
        let groups = seg.segments.div_ceil(SEGMENTS_PER_GROUP);
        team.shrink(groups.min(nf));
        let members = team.members();
        let scratch_len = match seg.split {
            Some(split) => split.scratch_len(),
            None => seg.fft.get_inplace_scratch_len(),
        };
        if self.work.len() < members {
            self.work.resize_with(members, Default::default);
        }
        for w in &mut self.work {
            let w = w.get_mut().unwrap_or_else(PoisonError::into_inner);
            let buf = seg.split.map_or(n, |s| s.buf_len());
            w.seg.buf.resize(buf, Complex64::new(0.0, 0.0));
            if seg.split.is_some() {
                w.seg.rows.resize(n / 4, Complex64::new(0.0, 0.0));
            }
            w.seg.scratch.resize(scratch_len, Complex64::new(0.0, 0.0));
        }
        if self.kept.len() < groups {
            self.kept.resize_with(groups, Default::default);
        }
        let zero = Complex64::new(0.0, 0.0);
        {
            let t = self.total.get_mut().unwrap_or_else(PoisonError::into_inner);
            for v in [&mut t.0, &mut t.1] {
                v.clear();
                v.resize(nf, 0.0);
            }
            t.2.clear();
            t.2.resize(nf, zero);
            t.3 = true;
        }
        let mut out = Bins {
            puu: vec![0.0; nf],
            pyy: vec![0.0; nf],
            pyu: vec![zero; nf],
            h1: vec![zero; nf],
            h2: vec![zero; nf],
            coh: vec![0.0; nf],
            low: vec![false; nf],
            finite: true,
            ..Default::default()
        };
        let shared = Shared {
            seg,
            fin,
            kept: &self.kept[..groups],
            spare: &self.spare,
            total: &self.total,
            sched: Mutex::new(Sched {
                front: 0,
                back: groups,
                open: Vec::with_capacity(members),
            }),
            pmax: (0..members).map(|_| OnceLock::new()).collect(),
            points: (0..members).map(|_| OnceLock::new()).collect(),
            db: (0..members).map(|_| OnceLock::new()).collect(),
            peaks: Mutex::new((Vec::new(), Vec::new())),
        };
        // Bin ranges: contiguous, in member order.
        let mut ranges = Vec::with_capacity(members);
        let mut rest = BinsMut::of(&mut out);
        for t in 1..members {
            let (head, tail) = rest.split(t * nf / members);
            ranges.push(Mutex::new(Some(head)));
            rest = tail;
        }
        ranges.push(Mutex::new(Some(rest)));
        let work = &self.work[..members];
        team.run(|t, barrier| {
            let bins = lock(&ranges[t]).take().expect("one range per member");
            member(t, members, &shared, &mut lock(&work[t]), bins, barrier);
        });
        drop(ranges);
        let front = lock(&shared.sched).front;
        let total_finite = shared.total.read().is_ok_and(|t| t.3);
        out.finite = total_finite
            && shared.kept[front..]
                .iter()
                .all(|k| k.read().is_ok_and(|k| k.finite));
        (out.resonances, out.antiresonances) = std::mem::take(&mut *lock(&shared.peaks));
        out
    }
}

/// Member `t` of `members`: its share of the segments, then its range of bins, then
/// its part of the peak search.
fn member(
    t: usize,
    members: usize,
    sh: &Shared<'_>,
    work: &mut Work,
    bins: BinsMut<'_>,
    barrier: &Barrier,
) {
    let Work { seg: w, acc } = work;
    w.carry = None;
    if t == 0 {
        let mut total = sh.total.write().unwrap_or_else(PoisonError::into_inner);
        let (puu, pyy, pyu, finite) = &mut *total;
        while let Some(g) = take_group(sh, true) {
            own_group(sh, g, w, acc, barrier);
            add_group(acc, puu, pyy, pyu, 0);
            *finite &= acc.finite;
        }
    } else {
        while let Some(g) = take_group(sh, false) {
            let mut k = sh.kept[g].write().unwrap_or_else(PoisonError::into_inner);
            own_group(sh, g, w, &mut k, barrier);
        }
    }
    while steal(sh, w) {}
    barrier.wait();
    let front = lock(&sh.sched).front;
    {
        let total = sh.total.read().unwrap_or_else(PoisonError::into_inner);
        let (lo, hi) = (bins.lo, bins.lo + bins.puu.len());
        bins.puu.copy_from_slice(&total.0[lo..hi]);
        bins.pyy.copy_from_slice(&total.1[lo..hi]);
        bins.pyu.copy_from_slice(&total.2[lo..hi]);
    }
    for k in &sh.kept[front..] {
        let k = k.read().unwrap_or_else(PoisonError::into_inner);
        add_group(&k, bins.puu, bins.pyy, bins.pyu, bins.lo);
    }
    let n = sh.seg.n;
    let fin = sh.fin;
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
    set(&sh.pmax[t], pmax);
    barrier.wait();
    let pmax = sh.pmax.iter().map(get).fold(0.0f64, |a, &b| a.max(b));
    set(&sh.points[t], ratios(bins, pmax, fin.coherence_threshold));
    barrier.wait();
    // |H1| in dB at the points, shared out evenly (the points crowd into the excited
    // band, often in one member's bins).
    let points: Vec<&(Vec<Point>, Vec<Complex64>)> = sh.points.iter().map(get).collect();
    let len: usize = points.iter().map(|p| p.1.len()).sum();
    let (from, to) = (t * len / members, (t + 1) * len / members);
    let h1 = points.iter().flat_map(|p| &p.1).skip(from).take(to - from);
    set(&sh.db[t], h1.map(|h| 20.0 * h.norm().log10()).collect());
    barrier.wait();
    // Resonances on member 0, anti-resonances on member 1 (or 0 when alone).
    if t < 2 {
        let mut all: Vec<Point> = points.iter().flat_map(|p| p.0.iter().copied()).collect();
        for (p, &db) in all.iter_mut().zip(sh.db.iter().flat_map(get)) {
            p.db = db;
        }
        let f = |sign: f64| pick(&all, sign, fin.df_hz, fin.min_prominence_db);
        if t == 0 {
            let res = f(1.0);
            let anti = (members == 1).then(|| f(-1.0));
            let mut p = lock(&sh.peaks);
            p.0 = res;
            if let Some(anti) = anti {
                p.1 = anti;
            }
        } else {
            let anti = f(-1.0);
            lock(&sh.peaks).1 = anti;
        }
    }
}

/// The next group from the front (member 0) or the back (the others), opened for
/// stealing with its first segment taken by the caller.
fn take_group(sh: &Shared<'_>, front: bool) -> Option<usize> {
    let mut s = lock(&sh.sched);
    if s.front == s.back {
        return None;
    }
    let g = if front {
        s.front += 1;
        s.front - 1
    } else {
        s.back -= 1;
        s.back
    };
    let first = g * SEGMENTS_PER_GROUP;
    let last = (first + SEGMENTS_PER_GROUP).min(sh.seg.segments);
    s.open.push(Open {
        g,
        lo: first + 1,
        hi: last,
        out: 0,
        done: Vec::new(),
    });
    Some(g)
}

/// Group `g`'s sums into `acc`: its first segment and the next ones this thread takes,
/// then (once they are done) the segments others took from its back, in order.
fn own_group(sh: &Shared<'_>, g: usize, w: &mut SegWork, acc: &mut Acc, barrier: &Barrier) {
    let seg = sh.seg;
    acc.sized(seg.n, seg.order());
    // The first segment's bins are stored, the others' added: the same sums as adding
    // to zeros (the group sums are added to sums that start at +0, so a -0 here could
    // not show).
    let (mut p0u, mut p0y, mut p0c) = (0.0, 0.0, 0.0);
    let mut finite = true;
    let mut s = g * SEGMENTS_PER_GROUP;
    let mut first = true;
    let stolen = loop {
        let (z0, ok) = seg.segment(s, w, &mut acc.pp, &mut acc.pc, first);
        first = false;
        p0u += z0.re * z0.re;
        p0y += z0.im * z0.im;
        p0c += z0.re * z0.im;
        finite &= ok;
        let mut sched = lock(&sh.sched);
        let i = sched.index_of(g);
        let o = &mut sched.open[i];
        if o.lo < o.hi {
            s = o.lo;
            o.lo += 1;
            continue;
        }
        if o.out == 0 {
            break sched.open.swap_remove(i).done;
        }
        // Others are still on segments of this group: wait for them.
        drop(sched);
        let mut spins = 0u32;
        let done = loop {
            let mut sched = lock(&sh.sched);
            let i = sched.index_of(g);
            if sched.open[i].out == 0 {
                break sched.open.swap_remove(i).done;
            }
            drop(sched);
            barrier.check();
            spins += 1;
            if spins < 1 << 10 {
                std::hint::spin_loop();
            } else {
                std::thread::yield_now();
            }
        };
        break done;
    };
    let mut stolen = stolen;
    stolen.sort_unstable_by_key(|st| st.seg);
    for st in &stolen {
        p0u += st.z0.re * st.z0.re;
        p0y += st.z0.im * st.z0.im;
        p0c += st.z0.re * st.z0.im;
        finite &= st.finite;
        add_segment(acc, st);
    }
    lock(sh.spare).extend(stolen);
    acc.p0 = [p0u, p0y, p0c];
    acc.finite = finite;
}

/// Take one segment from the back of the open group with the most left, do it and
/// hand it to the group's owner; false when there is none.
fn steal(sh: &Shared<'_>, w: &mut SegWork) -> bool {
    let s = {
        let mut sched = lock(&sh.sched);
        let Some(o) = sched
            .open
            .iter_mut()
            .filter(|o| o.lo < o.hi)
            .max_by_key(|o| o.hi - o.lo)
        else {
            return false;
        };
        o.hi -= 1;
        o.out += 1;
        o.hi
    };
    let mut st = lock(sh.spare).pop().unwrap_or_default();
    let nf = sh.seg.n / 2 + 1;
    st.pp.resize(2 * nf, 0.0);
    st.pc.resize(nf, Complex64::new(0.0, 0.0));
    st.seg = s;
    (st.z0, st.finite) = sh.seg.segment(s, w, &mut st.pp, &mut st.pc, true);
    let g = s / SEGMENTS_PER_GROUP;
    let mut sched = lock(&sh.sched);
    let o = sched
        .open
        .iter_mut()
        .find(|o| o.g == g)
        .expect("a group stays open while a segment of it is out");
    o.out -= 1;
    o.done.push(st);
    true
}

/// Add one stolen segment's bins (`k = 1 ..= n/2`) to a group's sums: the same
/// additions as pairing that segment into the sums directly.
fn add_segment(acc: &mut Acc, st: &Stolen) {
    let nf = st.pc.len();
    for (a, b) in acc.pp[2..2 * nf].iter_mut().zip(&st.pp[2..2 * nf]) {
        *a += b;
    }
    for (a, b) in acc.pc[1..nf].iter_mut().zip(&st.pc[1..nf]) {
        *a += b;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signals::white_noise;
    use crate::spectra::{Detrend, Window};

    /// Group 0's sums with its last `stolen` segments taken by a thief first (on this
    /// thread, so the order is fixed; its buffers, and so the mean-detrend carry,
    /// shared with the owner): the same bits as with none stolen.
    #[test]
    fn stolen_segments_give_the_same_group_sums() {
        let n = 128;
        let len = n / 2 * 12;
        let u = white_noise(len, 1.0, 31);
        let y: Vec<f64> = white_noise(len, 0.5, 32).iter().map(|e| e + 3.0).collect();
        let fft = rustfft::FftPlanner::new().plan_fft_forward(n);
        let window = Window::Hann.coefficients(n);
        for detrend in [Detrend::Linear, Detrend::Mean] {
            let seg = Segmenter {
                fft: &*fft,
                split: None,
                window: &window,
                detrend,
                n,
                step: n / 2,
                segments: 11,
                u: &u,
                y: &y,
            };
            let fin = Finish {
                scale: 1.0,
                coherence_threshold: 0.6,
                df_hz: 1.0,
                min_prominence_db: 6.0,
            };
            let sums = |stolen: usize| {
                let (kept, spare, total) = (Vec::new(), Mutex::new(Vec::new()), RwLock::default());
                let sh = Shared {
                    seg: &seg,
                    fin: &fin,
                    kept: &kept,
                    spare: &spare,
                    total: &total,
                    sched: Mutex::new(Sched {
                        front: 0,
                        back: 2,
                        open: Vec::new(),
                    }),
                    pmax: Vec::new(),
                    points: Vec::new(),
                    db: Vec::new(),
                    peaks: Mutex::new((Vec::new(), Vec::new())),
                };
                let mut w = SegWork {
                    buf: vec![Complex64::new(0.0, 0.0); n],
                    rows: Vec::new(),
                    scratch: vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()],
                    carry: None,
                };
                assert_eq!(take_group(&sh, true), Some(0));
                for _ in 0..stolen {
                    assert!(steal(&sh, &mut w));
                }
                let mut acc = Acc::default();
                own_group(&sh, 0, &mut w, &mut acc, &Barrier::new(1));
                assert!(lock(&sh.sched).open.is_empty());
                assert_eq!(lock(&spare).len(), stolen);
                let mut bits: Vec<u64> = acc
                    .p0
                    .iter()
                    .chain(&acc.pp[2..])
                    .map(|v| v.to_bits())
                    .collect();
                bits.extend(
                    acc.pc[1..]
                        .iter()
                        .flat_map(|z| [z.re.to_bits(), z.im.to_bits()]),
                );
                (bits, acc.finite)
            };
            let none = sums(0);
            assert!(none.1);
            for stolen in 1..SEGMENTS_PER_GROUP {
                assert!(sums(stolen) == none, "{detrend:?}, {stolen} stolen");
            }
        }
    }
}
