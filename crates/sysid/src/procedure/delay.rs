//! Stage 3 of the automatic procedure: the delay check (the IV estimates' validation
//! fits at the ARX scan's delay and its neighbours), with the scan's order set's IV
//! start made beside it.

use super::{Progress, Run, Stage, pool};
use crate::arx::ArxFit;
use crate::model::PolyModel;
use crate::validate::compare_with;

impl Run<'_, '_> {
    /// Stage 3: the IV estimates' validation fits at `nk - 1 ..= nk + 1` (on threads
    /// of their own; a delay whose estimate or simulation fails is left out). The
    /// estimates made are kept for the starts of OE and BJ ([`Run::ivs`]).
    ///
    /// `scan`, the ARX scan's orders `(na, nb)`, when they are not the options': the IV
    /// estimate [na nb nk] of the scan's order set, the start its OE and BJ fits will
    /// need at the scan's delay, is made as a fourth job after the check's three (on
    /// the three threads, so that no more records' worth of buffers are held at once:
    /// it takes the first free one, where after the check it would have the cores to
    /// itself and leave one idle in its serial parts). Should the check choose another
    /// delay, it is not used.
    pub(super) fn delay_check(
        &mut self,
        nk: usize,
        scan: Option<(usize, usize)>,
    ) -> Vec<(usize, f64)> {
        (self.progress)(Progress::Started(Stage::DelayCheck));
        let (est, valid, o) = (self.est, self.valid, self.opts);
        let ks: Vec<usize> = (nk.saturating_sub(1)..=nk + 1).collect();
        type Made = (Option<(PolyModel, ArxFit)>, Option<f64>);
        let mut jobs: Vec<pool::Job<'_, Made>> = Vec::new();
        for &k in &ks {
            let arx = self.arx_made((o.nf, o.nb, k));
            jobs.push(Box::new(move || {
                let m = crate::iv::iv_with_arx(est, o.nf, o.nb, k, arx).ok();
                let fit = m.as_ref().and_then(|(m, _)| {
                    compare_with(m, valid, &o.compare_options())
                        .ok()
                        .map(|c| c.fit_percent)
                });
                (m, fit)
            }));
        }
        let also = scan
            .filter(|&(na, nb)| (na, nb) != (o.nf, o.nb))
            .map(|(na, nb)| (na, nb, nk));
        if let Some((nf, nb, k)) = also {
            let arx = self.arx_made((nf, nb, k));
            jobs.push(Box::new(move || {
                (crate::iv::iv_with_arx(est, nf, nb, k, arx).ok(), None)
            }));
        }
        let mut results = pool::run_on(jobs, ks.len(), &mut |_| {}).into_iter();
        let done: Vec<(usize, Made)> = ks
            .iter()
            .zip(results.by_ref())
            .filter_map(|(&k, r)| r.map(|made| (k, made)))
            .collect();
        if let (Some(key), Some((Some((m, arx)), _))) = (also, results.next().flatten()) {
            self.ivs.push((key, m));
            self.keep_arx(arx);
        }
        let mut fits = Vec::new();
        for (k, (m, f)) in done {
            if let Some((m, arx)) = m {
                self.ivs.push(((o.nf, o.nb, k), m));
                self.keep_arx(arx);
            }
            if let Some(f) = f {
                fits.push((k, f));
            }
        }
        (self.progress)(Progress::Finished(Stage::DelayCheck));
        fits
    }
}
