//! Stage 4 of the automatic procedure: ARX, OE and BJ at the chosen delay, at the
//! scan's orders and at the options' when they differ, OE and BJ from each start.
//!
//! Every candidate of every order set is independent once the delay is chosen, so they
//! run as lists of jobs on the machine's cores ([`super::pool`]): first each set's
//! OE/BJ starts (the IV estimate the delay check made is taken, not made again), then
//! every OE and BJ minimisation with its validation, the largest first, and after them
//! each set's ARX candidate (fitted and validated: short jobs that keep both cores busy
//! to the end instead of running before the minimisations, where the one that ends
//! first would wait for the other). The results are then taken in the order the
//! procedure has always taken them (set by set: ARX, OE, BJ), errors included, so the
//! report is the one a run set by set gives.

use super::pool::{self, Job};
use super::{Error, Fitted, Run, Stage, Step, Structures, rules, starts, sysid_at, zoh_model};
use crate::arx::{ArxFit, arx};
use crate::error::Result as SysidResult;
use crate::iddata::IoData;
use crate::model::{PolyModel, Structure};
use crate::pem::{FitReport, PemOptions};
use crate::spectra::Spectra;
use crate::tffit::{TfFitOptions, tffit};
use crate::validate::{CompareOptions, compare_with};

use super::Progress;

/// What a job of the second round gives.
enum Done {
    /// A minimisation and its validation fit %.
    Fit(Box<SysidResult<(FitReport, f64)>>),
    /// An order set's ARX candidate and its validation fit %.
    Arx(Box<(SysidResult<ArxFit>, Option<SysidResult<f64>>)>),
}

/// The ARX candidate [na nb nk] (`made` when a stage already made it) and its
/// validation fit %.
fn arx_candidate(
    est: &IoData,
    valid: &IoData,
    (na, nb, nk): (usize, usize, usize),
    made: Option<ArxFit>,
    cmp: &CompareOptions,
) -> Done {
    let m = made.map_or_else(|| arx(est, na, nb, nk), Ok);
    let fit = m
        .as_ref()
        .ok()
        .map(|m| compare_with(&m.model, valid, cmp).map(|c| c.fit_percent));
    Done::Arx(Box::new((m, fit)))
}

/// The order sets `(na, nb, nf)`: the scan's `scan = (na, nb)` with `nf = na`, then
/// the options' when they differ.
fn order_sets(scan: Option<(usize, usize)>, o: &super::Options) -> Vec<(usize, usize, usize)> {
    let mut sets = Vec::new();
    if let Some((na, nb)) = scan {
        sets.push((na, nb, na));
    }
    if !sets.contains(&(o.na, o.nb, o.nf)) {
        sets.push((o.na, o.nb, o.nf));
    }
    sets
}

impl Run<'_, '_> {
    /// ARX, OE and BJ at delay `nk`, at the scan's orders `scan = (na, nb)` and at the
    /// options' orders when they differ; OE and BJ from each of their starts.
    pub(super) fn auto_candidates(
        &mut self,
        nk: usize,
        scan: Option<(usize, usize)>,
        spectra: &Spectra,
    ) -> Result<(), Error> {
        (self.progress)(Progress::Started(Stage::Fits(Structures::Auto)));
        let (est, valid, o) = (self.est, self.valid, self.opts);
        let sets = order_sets(scan, o);
        let set_starts = self.set_starts(&sets, nk, spectra)?;
        let cmp = o.compare_options();
        let cmp = &cmp;
        // Round 2: every minimisation with its validation, the most parameters first,
        // then each set's ARX candidate (short jobs: they fill the cores at the end,
        // where the last minimisations would leave one idle).
        // A fit whose extra pole-zero pair cancels stops there: it is not minimal, and
        // more iterations would only crawl along the pair's flat valley.
        let pem_opts = PemOptions {
            max_iter: o.max_iter,
            stop_if_not_minimal: Some(rules::FIT_TIE_POINTS),
            ..Default::default()
        };
        let pem_opts = &pem_opts;
        let mut fits: Vec<(usize, Structure, usize, usize)> = Vec::new();
        for (i, &(_, nb, nf)) in sets.iter().enumerate() {
            for (s, _) in set_starts[i].iter().enumerate() {
                fits.push((i, Structure::Oe, s, nb + nf));
                fits.push((i, Structure::Bj, s, nb + nf + o.nc + o.nd));
            }
        }
        let mut order: Vec<usize> = (0..fits.len()).collect();
        order.sort_by_key(|&j| std::cmp::Reverse(fits[j].3));
        let mut left: Vec<[usize; 2]> = set_starts.iter().map(|s| [s.len(); 2]).collect();
        let mut jobs: Vec<Job<'_, Done>> = order
            .iter()
            .map(|&j| {
                let (i, structure, s, _) = fits[j];
                let bf = &set_starts[i][s].1;
                let noise = if structure == Structure::Bj {
                    (o.nc, o.nd)
                } else {
                    (0, 0)
                };
                Box::new(move || {
                    Done::Fit(Box::new(starts::fit_one(
                        est, valid, structure, noise, bf, pem_opts, cmp,
                    )))
                }) as Job<'_, _>
            })
            .collect();
        for &(na, nb, _) in &sets {
            let made = self.arx_made((na, nb, nk));
            jobs.push(Box::new(move || {
                arx_candidate(est, valid, (na, nb, nk), made, cmp)
            }));
        }
        let mut results: Vec<Option<SysidResult<(FitReport, f64)>>> =
            (0..fits.len()).map(|_| None).collect();
        let progress = &mut *self.progress;
        let done = pool::run(jobs, &mut |k| {
            if k >= fits.len() {
                progress(Progress::Finished(Stage::Candidate));
                return;
            }
            let (i, structure, _, _) = fits[order[k]];
            let g = &mut left[i][usize::from(structure == Structure::Bj)];
            *g -= 1;
            if *g == 0 {
                progress(Progress::Finished(Stage::Candidate));
            }
        });
        let mut arxs = Vec::new();
        for (k, r) in done.into_iter().enumerate() {
            match r {
                _ if k >= fits.len() => arxs.push(match r {
                    Some(Done::Arx(b)) => *b,
                    _ => return Err(Error::Panicked(Structure::Arx)),
                }),
                Some(Done::Fit(f)) => results[order[k]] = Some(*f),
                // A minimisation that panicked: its start's result is `None`.
                _ => {}
            }
        }
        // The results, set by set, as the procedure takes them.
        let mut results = results.into_iter();
        for (i, (&(na, nb, nf), (m, arx_fit))) in sets.iter().zip(arxs).enumerate() {
            let at = |structure| {
                sysid_at(Step::Fit {
                    structure,
                    procedure: true,
                })
            };
            let m = m.map_err(at(Structure::Arx))?;
            if set_starts[i].is_empty() {
                // No start could be made: the IV estimate's error says why.
                crate::iv::iv(est, nf, nb, nk).map_err(at(Structure::Oe))?;
            }
            let mut oe = Vec::new();
            let mut bj = Vec::new();
            for (name, _) in &set_starts[i] {
                oe.push((*name, results.next().flatten()));
                bj.push((*name, results.next().flatten()));
            }
            let oe_fit = starts::best_of(oe).map_err(at(Structure::Oe))?;
            let bj_fit = starts::best_of(bj).map_err(at(Structure::Bj))?;
            let arx_fit = arx_fit
                .unwrap_or_else(|| unreachable!("a fitted ARX model is validated"))
                .map_err(sysid_at(Step::Validation))?;
            self.record(Fitted::arx(format!("ARX [{na} {nb} {nk}]"), m), arx_fit);
            for (name, ms) in [
                (format!("OE [{nb} {nf} {nk}]"), oe_fit),
                (format!("BJ [{nb} {} {} {nf} {nk}]", o.nc, o.nd), bj_fit),
            ] {
                let mut f = Fitted::pem(name, ms.best);
                f.start = Some(ms.start.to_string());
                f.minima = ms.minima;
                self.record(f, ms.fit_percent);
            }
        }
        Ok(())
    }

    /// Round 1 of [`Self::auto_candidates`]: each order set's starts (the IV estimate
    /// and ARX fit the earlier stages made are taken, so with one start per set this
    /// round costs nothing); the ARX fits it makes are kept.
    fn set_starts(
        &mut self,
        sets: &[(usize, usize, usize)],
        nk: usize,
        spectra: &Spectra,
    ) -> Result<Vec<Vec<(&'static str, PolyModel)>>, Error> {
        let (est, o) = (self.est, self.opts);
        let multi = rules::multi_start(o.multi_start, est.len());
        let mut held_tfs: Vec<(usize, Option<PolyModel>)> = Vec::new();
        for &(_, _, nf) in sets {
            if !held_tfs.iter().any(|(n, _)| *n == nf) {
                held_tfs.push((nf, self.held_tf_start(spectra, nf)));
            }
        }
        let held = |nf: usize| {
            held_tfs
                .iter()
                .find(|(n, _)| *n == nf)
                .and_then(|h| h.1.as_ref())
        };
        type Starts = (Vec<(&'static str, PolyModel)>, Option<ArxFit>);
        let mut jobs: Vec<Job<'_, Starts>> = Vec::new();
        for &(_, nb, nf) in sets {
            let iv = self
                .ivs
                .iter()
                .find(|(key, _)| *key == (nf, nb, nk))
                .map(|(_, m)| m.clone());
            let made = self.arx_made((nf, nb, nk));
            let held = held(nf);
            jobs.push(Box::new(move || {
                starts::bf_starts(est, (nb, nf, nk), held, !multi, (iv, made))
            }));
        }
        let mut set_starts = Vec::new();
        for s in pool::run(jobs, &mut |_| {}) {
            let (starts, made) = s.ok_or(Error::Panicked(Structure::Oe))?;
            set_starts.push(starts);
            if let Some(a) = made {
                self.keep_arx(a);
            }
        }
        Ok(set_starts)
    }

    /// The tf fit with `nf` poles to the FRF behind a zero-order hold, as a start for
    /// OE/BJ (`None` when the fit or the hold fails: that start is then left out).
    fn held_tf_start(&self, spectra: &Spectra, nf: usize) -> Option<PolyModel> {
        if !rules::multi_start(self.opts.multi_start, self.est.len()) {
            return None;
        }
        let ts = self.est.ts_s();
        let t = tffit(
            &spectra.frf,
            &TfFitOptions {
                n_poles: nf,
                n_zeros: nf.saturating_sub(1),
                delay_s: 0.5 * ts,
                ..Default::default()
            },
        )
        .ok()?;
        zoh_model(&t.zpk, ts).ok()
    }
}
