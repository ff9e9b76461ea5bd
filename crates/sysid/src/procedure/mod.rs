//! The thesis's identification procedure (chapter 3) as one call: from an estimation
//! record (and optionally an independent validation record) to a validated model.
//!
//! [`identify`] runs, for [`Structures::Auto`]:
//!
//! 1. the Welch H1 estimate and coherence ([`crate::spectra`]), with segments of
//!    [`rules::default_nperseg`] samples unless [`Options::nperseg`] is given, and its
//!    resonances and anti-resonances;
//! 2. the ARX procedure of thesis 3.2.2 ([`crate::arx::arx_procedure`]: delay scan at
//!    order 4, order scan by AIC up to 6, pole-zero cancellations), unless the delay
//!    [`Options::nk`] is given;
//! 3. the delay check: the ARX delay scan is biased by coloured noise (a multisine
//!    record can make it pick one sample too many), so the instrumental-variable
//!    estimate ([`crate::iv`], consistent under coloured noise, and cheap) is made at
//!    the scan's delay and its neighbours, and the validation fit decides
//!    ([`rules::delay_check_choice`]: the scan's delay wins ties);
//! 4. the candidates ARX [na nb nk], OE [nb nf nk] and BJ [nb nc nd nf nk] at the
//!    orders the ARX order scan chose (`na nb`, with `nf = na`) and at the thesis's
//!    ([`Options::na`], [`Options::nb`], [`Options::nf`]) when they differ, each
//!    validated by fit % (thesis Eq 3.13) on the validation record (else the
//!    estimation record); OE and BJ are minimised from several initial models (IV, ARX,
//!    the FRF's tf fit: [`starts`]) and the best validated minimum is kept, the others
//!    reported ([`Candidate::local_minima`]);
//! 5. the choice ([`rules::choose`]): the best fit, ties within
//!    [`rules::FIT_TIE_POINTS`] going to the structure with the fuller noise model;
//! 6. the chosen model's forms ([`ModelForms`]): the discrete poles and zeros with a
//!    delay beyond the first sample split off (poles at z = 0), the DC gain, and the
//!    matched continuous form (thesis Eq 3.14).
//!
//! One structure can be asked for instead ([`Structures`]); [`Structures::Tf`] fits a
//! continuous transfer function to the FRF with the zero-order hold's half-sample lag
//! taken out, and validates it behind a zero-order hold.
//!
//! A fit that stops at [`Options::max_iter`] is not an error: its candidate carries
//! the status and the best iterate is used.

use crate::arx::{ArxFit, ArxProcedureReport, arx, arx_procedure};
use crate::error::SysidError;
use crate::iddata::IoData;
use crate::model::{PolyModel, Structure};
use crate::pem::minimal::{self, CancellingPair};
use crate::pem::{FitReport, FitStatus, PemOptions, armax, bj, oe};
use crate::spectra::{Spectra, WelchOptions, welch};
use crate::tffit::{TfFit, TfFitOptions, tffit};
use crate::validate::compare_with;

mod auto;
mod delay;
mod error;
mod options;
mod pool;
mod report;
pub mod rules;
pub mod starts;
#[cfg(test)]
mod tests;

pub use error::{Error, Step};
pub use options::{Options, Structures};
pub use report::{Candidate, IdentifyReport, ModelForms, Note, Progress, Stage};
pub use starts::LocalMinimum;
/// A fitted candidate before its validation.
struct Fitted {
    name: String,
    model: PolyModel,
    sd: Option<Vec<f64>>,
    status: Option<FitStatus>,
    iterations: Option<usize>,
    start: Option<String>,
    minima: Vec<LocalMinimum>,
    /// A pole-zero pair of `B/F` that cancels: the model is not minimal.
    cancelling_pair: Option<CancellingPair>,
    /// A prediction-error fit's loss `V` at `model` on the estimation record (the
    /// mean square of its residuals, as [`crate::pem::pieces::cost_of`] takes it).
    pem_loss: Option<f64>,
}

impl Fitted {
    fn arx(name: String, f: ArxFit) -> Fitted {
        Fitted {
            name,
            model: f.model,
            sd: Some(f.sd),
            status: None,
            iterations: None,
            start: None,
            minima: Vec::new(),
            cancelling_pair: None,
            pem_loss: None,
        }
    }

    fn pem(name: String, r: FitReport) -> Fitted {
        Fitted {
            name,
            model: r.model,
            sd: r.sd,
            status: Some(r.status),
            iterations: Some(r.iterations),
            start: None,
            minima: Vec::new(),
            cancelling_pair: r.cancelling_pair,
            pem_loss: Some(r.loss),
        }
    }
}

/// The procedure's state between stages.
struct Run<'a, 'p> {
    est: &'a IoData,
    valid: &'a IoData,
    opts: &'a Options,
    progress: &'a mut (dyn FnMut(Progress) + 'p),
    candidates: Vec<Candidate>,
    fitted: Vec<(f64, Fitted)>,
    notes: Vec<Note>,
    /// IV estimates already made, by `(nf, nb, nk)`.
    ivs: Vec<((usize, usize, usize), PolyModel)>,
    /// ARX fits already made (the scan's chosen model, the IV estimates' starts), by
    /// `(na, nb, nk)`: an ARX candidate or IV start of those orders takes its fit.
    arxs: Vec<((usize, usize, usize), ArxFit)>,
}

impl Run<'_, '_> {
    /// The ARX [na nb nk] fit if a stage already made it.
    fn arx_made(&self, orders: (usize, usize, usize)) -> Option<ArxFit> {
        self.arxs
            .iter()
            .find(|(k, _)| *k == orders)
            .map(|(_, f)| f.clone())
    }

    /// Keep an ARX fit for the stages after.
    fn keep_arx(&mut self, f: ArxFit) {
        let o = f.model.orders();
        let key = (o.na, o.nb, o.nk);
        if !self.arxs.iter().any(|(k, _)| *k == key) {
            self.arxs.push((key, f));
        }
    }
}

fn sysid_at(step: Step) -> impl FnOnce(SysidError) -> Error {
    move |source| Error::Sysid { step, source }
}

fn plant_at(step: Step) -> impl FnOnce(plant::PlantError) -> Error {
    move |source| Error::Plant { step, source }
}

/// Run the identification procedure on `est`, validating on `valid` (else on `est`).
///
/// `progress` hears of each stage as it starts and ends (for a progress bar:
/// [`Options::work_units`] of the `Finished` events end a unit of work).
pub fn identify(
    est: &IoData,
    valid: Option<&IoData>,
    opts: &Options,
    progress: &mut dyn FnMut(Progress),
) -> Result<IdentifyReport, Error> {
    opts.validate().map_err(Error::Options)?;
    if let Some(v) = valid
        && !v.timebase().same_as(&est.timebase())
    {
        return Err(Error::RateMismatch {
            est_s: est.ts_s(),
            valid_s: v.ts_s(),
        });
    }
    let mut run = Run {
        est,
        valid: valid.unwrap_or(est),
        opts,
        progress,
        candidates: Vec::new(),
        fitted: Vec::new(),
        notes: Vec::new(),
        ivs: Vec::new(),
        arxs: Vec::new(),
    };
    let (nperseg, spectra) = run.spectra()?;
    let (mut nk, arx_scan) = match (opts.nk, opts.structures) {
        (Some(k), _) => (k, None),
        (None, Structures::Tf) => (1, None),
        (None, _) => {
            let rep = run.arx_scan()?;
            run.keep_arx(rep.chosen.clone());
            (rep.nk, Some(rep))
        }
    };
    let mut delay_check = Vec::new();
    let mut tf_fit = None;
    match opts.structures {
        Structures::Auto => {
            let scan = arx_scan.as_ref().map(|r| {
                let o = r.chosen.model.orders();
                (o.na, o.nb)
            });
            if opts.nk.is_none() {
                delay_check = run.delay_check(nk, scan);
                nk = rules::delay_check_choice(nk, &delay_check);
            }
            run.auto_candidates(nk, scan, &spectra)?;
        }
        Structures::Tf => tf_fit = Some(run.tf_candidate(&spectra)?),
        one => run.one_candidate(one, nk)?,
    }
    let choice = rules::choose_minimal(
        &run.fitted
            .iter()
            .map(|(f, c)| {
                let minimal = c.cancelling_pair.is_none();
                (*f, c.model.structure, c.model.orders().n_params(), minimal)
            })
            .collect::<Vec<_>>(),
    );
    if let Some(c) = choice
        && c.pick != c.best_fit
    {
        run.notes.push(Note::TieRule {
            chosen: run.fitted[c.pick].1.name.clone(),
            chosen_fit: run.fitted[c.pick].0,
            best: run.fitted[c.best_fit].1.name.clone(),
            best_fit: run.fitted[c.best_fit].0,
        });
    }
    let Run {
        mut fitted,
        candidates,
        mut notes,
        ..
    } = run;
    let (chosen, model, params_sd, pem_loss) = match choice.map(|c| fitted.swap_remove(c.pick).1) {
        Some(f) => (f.name, Some(f.model), f.sd, f.pem_loss),
        None => ("continuous tf".to_string(), None, None, None),
    };
    let forms = match (&model, &tf_fit) {
        (Some(m), _) => discrete_forms(m, &mut notes)?,
        (None, Some(t)) => ModelForms {
            zpk: t.zpk.clone(),
            dc_gain: t.zpk.dcgain(),
            extra_delay_samples: 0,
            matched_continuous: None,
        },
        (None, None) => unreachable!("every structure gives a model or a tf fit"),
    };
    // The mean square of the residuals `m.residuals(u, y)`, taken piece by piece (the
    // same numbers, without a copy of the record for each filter); a prediction-error
    // fit's loss is that number at its model already (the minimisation took it so).
    let innovation_sd = model.as_ref().map(|m| {
        pem_loss
            .unwrap_or_else(|| {
                let mut ws = crate::pem::pieces::Work::default();
                crate::pem::pieces::cost_of(m, est.u(), est.y(), &mut ws)
            })
            .sqrt()
    });
    Ok(IdentifyReport {
        nperseg,
        spectra,
        arx_scan,
        delay_check,
        candidates,
        chosen,
        model,
        params_sd,
        tf_fit,
        forms,
        innovation_sd,
        notes,
    })
}

/// The forms of a chosen discrete model: a delay beyond the first sample is poles at
/// z = 0, reported as the delay, not as poles, and kept out of the matched continuous
/// form (which cannot take it).
fn discrete_forms(m: &PolyModel, notes: &mut Vec<Note>) -> Result<ModelForms, Error> {
    let z = m.g_zpk().map_err(sysid_at(Step::Forms))?;
    let dc_gain = z.dcgain();
    let (rest, extra_delay_samples) =
        plant::discretize::split_delay(&z).map_err(plant_at(Step::Forms))?;
    let matched_continuous = m.g_continuous_delay().ok().map(|c| c.0);
    if let Some(c) = &matched_continuous {
        let dropped = rest.zeros.len().saturating_sub(c.zeros.len());
        if dropped > 0 {
            notes.push(Note::ZerosWithoutContinuousMatch(dropped));
        }
    }
    Ok(ModelForms {
        zpk: rest,
        dc_gain,
        extra_delay_samples,
        matched_continuous,
    })
}

impl Run<'_, '_> {
    /// Stage 1: the Welch estimate, with the default segment length unless given.
    fn spectra(&mut self) -> Result<(usize, Spectra), Error> {
        let n = self.est.len();
        let nperseg = match self.opts.nperseg {
            Some(k) => k,
            None => {
                let k = rules::default_nperseg(n);
                if k != rules::DEFAULT_NPERSEG {
                    self.notes.push(Note::ShorterSegments {
                        samples: n,
                        nperseg: k,
                        bin_hz: self.est.sample_rate_hz() / k as f64,
                    });
                }
                k
            }
        };
        let wopts = WelchOptions {
            nperseg,
            ..Default::default()
        };
        (self.progress)(Progress::Started(Stage::FrequencyResponse));
        let spectra =
            welch(self.est, &wopts).map_err(sysid_at(Step::FrequencyResponse { nperseg }))?;
        if spectra.segments == 1 {
            self.notes.push(Note::OneSegment);
        }
        (self.progress)(Progress::Finished(Stage::FrequencyResponse));
        Ok((nperseg, spectra))
    }

    /// Stage 2: the ARX delay and order scans.
    fn arx_scan(&mut self) -> Result<ArxProcedureReport, Error> {
        (self.progress)(Progress::Started(Stage::ArxScan));
        let rep = arx_procedure(self.est, &self.opts.arx).map_err(sysid_at(Step::ArxScan))?;
        (self.progress)(Progress::Finished(Stage::ArxScan));
        Ok(rep)
    }

    /// Validate a fitted candidate and keep it.
    fn consider(&mut self, f: Fitted) -> Result<(), Error> {
        let fit = compare_with(&f.model, self.valid, &self.opts.compare_options())
            .map_err(sysid_at(Step::Validation))?
            .fit_percent;
        self.keep(f, fit);
        Ok(())
    }

    /// Keep a validated candidate.
    fn keep(&mut self, f: Fitted, fit: f64) {
        (self.progress)(Progress::Finished(Stage::Candidate));
        self.record(f, fit);
    }

    /// Keep a validated candidate whose end was already reported.
    fn record(&mut self, f: Fitted, fit: f64) {
        self.candidates.push(Candidate {
            name: f.name.clone(),
            fit_percent: fit,
            status: f.status,
            iterations: f.iterations,
            start: f.start.clone(),
            local_minima: f.minima.clone(),
            cancelling_pair: f.cancelling_pair,
        });
        self.fitted.push((fit, f));
    }

    /// One structure asked for alone, at delay `nk`.
    fn one_candidate(&mut self, which: Structures, nk: usize) -> Result<(), Error> {
        (self.progress)(Progress::Started(Stage::Fits(which)));
        let (est, o) = (self.est, self.opts);
        let pem = PemOptions {
            max_iter: o.max_iter,
            ..Default::default()
        };
        let structure = match which {
            Structures::Arx => Structure::Arx,
            Structures::Armax => Structure::Armax,
            Structures::Oe => Structure::Oe,
            Structures::Bj => Structure::Bj,
            Structures::Auto | Structures::Tf => unreachable!("fitted by their own stages"),
        };
        let at = sysid_at(Step::Fit {
            structure,
            procedure: false,
        });
        let n = name(structure, o, nk);
        let mut fitted = match structure {
            Structure::Arx => Fitted::arx(n, arx(est, o.na, o.nb, nk).map_err(at)?),
            Structure::Armax => Fitted::pem(n, armax(est, o.na, o.nb, o.nc, nk, &pem).map_err(at)?),
            Structure::Oe => Fitted::pem(n, oe(est, o.nb, o.nf, nk, &pem).map_err(at)?),
            Structure::Bj => Fitted::pem(n, bj(est, o.nb, o.nc, o.nd, o.nf, nk, &pem).map_err(at)?),
        };
        // Asked for alone, the fit runs to its end; whether it is minimal is reported.
        fitted.cancelling_pair =
            minimal::cancelling_pair(&fitted.model, est.u(), est.y(), rules::FIT_TIE_POINTS);
        self.consider(fitted)
    }

    /// The continuous tf fit to the FRF: the zero-order hold lags half a sample, which
    /// is removed before the fit and put back by the hold the validation simulates
    /// behind (the continuous model behind a zero-order hold at the record's period).
    fn tf_candidate(&mut self, spectra: &Spectra) -> Result<TfFit, Error> {
        (self.progress)(Progress::Started(Stage::Fits(Structures::Tf)));
        let ts = self.est.ts_s();
        let nf = self.opts.nf;
        let t = tffit(
            &spectra.frf,
            &TfFitOptions {
                n_poles: nf,
                n_zeros: nf.saturating_sub(1),
                delay_s: 0.5 * ts,
                ..Default::default()
            },
        )
        .map_err(sysid_at(Step::TfFit))?;
        let m = zoh_model(&t.zpk, ts)?;
        let fit = compare_with(&m, self.valid, &self.opts.compare_options())
            .map_err(sysid_at(Step::Validation))?
            .fit_percent;
        self.candidates.push(Candidate {
            name: format!(
                "continuous tf ({} poles, {} zeros; ZOH)",
                t.zpk.poles.len(),
                t.zpk.zeros.len()
            ),
            fit_percent: fit,
            status: Some(t.status),
            iterations: Some(t.iterations),
            start: None,
            local_minima: Vec::new(),
            cancelling_pair: None,
        });
        self.notes.push(Note::HoldLagRemoved { lag_s: 0.5 * ts });
        (self.progress)(Progress::Finished(Stage::Candidate));
        Ok(t)
    }
}

/// A continuous model `z` behind a zero-order hold at period `ts_s`, as the
/// output-error model `y = B/F u + e` that a record at that period validates (how the
/// tf fit is validated, and how `compare` takes a continuous plant file).
pub fn zoh_model(z: &plant::Zpk, ts_s: f64) -> Result<PolyModel, Error> {
    let held = plant::Ss::from_zpk(z)
        .and_then(|ss| plant::discretize::c2d(&ss, ts_s, plant::discretize::Method::Zoh))
        .and_then(|d| d.to_zpk())
        .map(|z| z.to_tf())
        .map_err(plant_at(Step::Hold))?;
    PolyModel::from_discrete_tf(&held).map_err(sysid_at(Step::HeldModel))
}

/// A candidate's name with its orders, as MATLAB writes them.
fn name(s: Structure, o: &Options, nk: usize) -> String {
    match s {
        Structure::Arx => format!("ARX [{} {} {nk}]", o.na, o.nb),
        Structure::Armax => format!("ARMAX [{} {} {} {nk}]", o.na, o.nb, o.nc),
        Structure::Oe => format!("OE [{} {} {nk}]", o.nb, o.nf),
        Structure::Bj => format!("BJ [{} {} {} {} {nk}]", o.nb, o.nc, o.nd, o.nf),
    }
}
