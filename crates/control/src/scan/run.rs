//! Scan runs through the sampled loop: a warm-up, then the measured periods, with a
//! periodic feedforward; and the learning over such runs.

use serde::{Deserialize, Serialize};

use super::ilc::{IlcDesign, Learner};
use super::metrics::{ScanMetrics, scan_metrics};
use super::profile::Lines;
use crate::error::{ControlError, Result};
use crate::pid::Pid;
use crate::reference::Reference;
use crate::sampled::{Drive, Kept, LoopConfig, RunStatus, Trace, simulate_into};
use crate::stepinfo::StepInfoOptions;

/// A scan to run: the loop, its controller, one period of the reference and its lines.
#[derive(Debug, Clone)]
pub struct ScanPlan {
    /// The loop (limits, converters, noise); its `feedforward_v` is set by each run.
    pub cfg: LoopConfig,
    /// The feedback controller.
    pub pid: Pid,
    /// One period of the reference (um), one sample per controller period.
    pub period_um: Vec<f64>,
    /// The lines of a period.
    pub lines: Lines,
    /// Periods run before the measured ones, for the loop to reach its periodic steady
    /// state (and the disturbance's initial offset to be rejected).
    pub warmup_periods: usize,
    /// Periods measured.
    pub periods: usize,
    /// The fraction of each line the metrics count (0.8).
    pub central: f64,
}

/// One run of a scan.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Scan metrics of the true position over the measured periods.
    pub metrics: ScanMetrics,
    /// Fraction of controller samples at a voltage limit (whole run).
    pub saturation_fraction: f64,
    /// Smallest and largest applied voltage (V).
    pub u_range_v: (f64, f64),
    /// How the run ended.
    pub status: RunStatus,
    /// The measured error `r - y_measured`, averaged over the measured periods: what
    /// the learning sees (one period).
    pub measured_error_um: Vec<f64>,
    /// The trace, when kept.
    pub trace: Option<Trace>,
}

/// Periods from this many samples have their scan metrics computed on a second thread
/// while the learning law steps ([`ScanPlan::iterate`]); a shorter one is not worth a
/// thread.
const BESIDE: usize = 1 << 14;

/// Whether the machine has a second core.
fn two_cores() -> bool {
    std::thread::available_parallelism().is_ok_and(|p| p.get() > 1)
}

/// The memory of one run that the next can reuse (the trace's columns, the tiled
/// feedforward, the reference's period): the iterations of a learning run allocate no
/// trace after the first ([`ScanPlan::trial_with`]).
#[derive(Debug, Default)]
pub struct TrialBuffers {
    trace: Kept,
    ff: Vec<f64>,
    period: Vec<f64>,
}

impl ScanPlan {
    /// Samples per period.
    pub fn n(&self) -> usize {
        self.period_um.len()
    }

    /// Samples of a run.
    pub fn total(&self) -> usize {
        self.n() * (self.warmup_periods + self.periods)
    }

    /// Run the scan once with the periodic feedforward `ff` (one period of volts) and
    /// the noise seed moved by `seed_offset` (each period of a real rig sees new noise).
    pub fn trial(&self, ff: Option<&[f64]>, seed_offset: u64, keep: bool) -> Result<Trial> {
        self.trial_with(ff, seed_offset, keep, &mut TrialBuffers::default())
    }

    /// [`Self::trial`] in the memory of `buf` (the last run's); a kept trace is moved
    /// out of it into the result.
    pub fn trial_with(
        &self,
        ff: Option<&[f64]>,
        seed_offset: u64,
        keep: bool,
        buf: &mut TrialBuffers,
    ) -> Result<Trial> {
        self.run_and_learn(ff, seed_offset, keep, buf, None)
    }

    /// One iteration of the learning: [`Self::trial_with`], then the law's step
    /// ([`Learner::learn`]) on the run's measured error unless the run diverged. The
    /// run's scan metrics are computed beside the step, on a second thread for a long
    /// period when the machine has two cores.
    pub fn iterate(
        &self,
        ff: &[f64],
        seed_offset: u64,
        keep: bool,
        buf: &mut TrialBuffers,
        learner: &mut Learner<'_>,
    ) -> Result<Trial> {
        self.run_and_learn(Some(ff), seed_offset, keep, buf, Some(learner))
    }

    fn run_and_learn(
        &self,
        ff: Option<&[f64]>,
        seed_offset: u64,
        keep: bool,
        buf: &mut TrialBuffers,
        learner: Option<&mut Learner<'_>>,
    ) -> Result<Trial> {
        let n = self.n();
        if self.periods == 0 || n < 2 {
            return Err(ControlError::InvalidParameter {
                name: "periods",
                reason: "a scan needs at least one measured period of two samples".into(),
            });
        }
        if let Some(f) = ff {
            if f.len() != n {
                return Err(ControlError::BadSignal(format!(
                    "the feedforward has {} samples, a period {n}",
                    f.len()
                )));
            }
        }
        let total = self.total();
        let mut cfg = self.cfg.clone();
        cfg.seed = cfg.seed.wrapping_add(seed_offset);
        cfg.oversample = 1;
        cfg.feedforward_v = ff.map(|f| {
            let mut v = std::mem::take(&mut buf.ff);
            v.clear();
            for _ in 0..total / n {
                v.extend_from_slice(f);
            }
            v
        });
        let mut values_um = std::mem::take(&mut buf.period);
        values_um.clear();
        values_um.extend_from_slice(&self.period_um);
        let reference = Reference::Periodic { values_um };
        // Only the reference, position and measurement unless the trace is kept.
        buf.trace.lean = !keep;
        let run = simulate_into(
            &cfg,
            &Drive::Closed(self.pid),
            &reference,
            total as f64 * cfg.ts_s,
            &StepInfoOptions::default(),
            &mut buf.trace,
        );
        if let Some(v) = cfg.feedforward_v.take() {
            buf.ff = v;
        }
        if let Reference::Periodic { values_um } = reference {
            buf.period = values_um;
        }
        let m = run?;
        let tr = &buf.trace.trace;
        let skip = n * self.warmup_periods;
        let mut measured_error_um = vec![0.0; n];
        for p in 0..self.periods {
            let k = skip + p * n;
            let (r, y) = (&tr.reference_um[k..k + n], &tr.measured_um[k..k + n]);
            for ((e, r), y) in measured_error_um.iter_mut().zip(r).zip(y) {
                *e += r - y;
            }
        }
        let w = 1.0 / self.periods as f64;
        measured_error_um.iter_mut().for_each(|e| *e *= w);
        let finished = m.status.is_finished();
        let metrics_of = || {
            if finished {
                scan_metrics(
                    &tr.reference_um,
                    &tr.position_um,
                    skip,
                    &self.lines,
                    self.central,
                )
            } else {
                Ok(ScanMetrics::diverged(self.central))
            }
        };
        let metrics = match learner {
            Some(l) if finished && n >= BESIDE && two_cores() => {
                let (metrics, learnt) = std::thread::scope(|s| {
                    let h = s.spawn(metrics_of);
                    let learnt = l.learn(&measured_error_um);
                    let metrics = h.join().unwrap_or_else(|p| std::panic::resume_unwind(p));
                    (metrics, learnt)
                });
                learnt?;
                metrics?
            }
            Some(l) if finished => {
                l.learn(&measured_error_um)?;
                metrics_of()?
            }
            _ => metrics_of()?,
        };
        Ok(Trial {
            metrics,
            saturation_fraction: m.saturation_fraction,
            u_range_v: (m.u_min_v, m.u_max_v),
            status: m.status,
            measured_error_um,
            trace: keep.then(|| std::mem::take(&mut buf.trace.trace)),
        })
    }
}

/// One iteration's figures, as printed and drawn.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct IterationFigures {
    /// 0: the run before any learning.
    pub iteration: usize,
    /// RMS error over the central parts (um).
    pub rms_error_um: f64,
    /// In % of the range.
    pub rms_error_pct_of_range: f64,
    /// Peak error over the central parts (um).
    pub peak_error_um: f64,
    /// Linearity error (% of range).
    pub linearity_pct: f64,
    /// Fraction of samples at a voltage limit.
    pub saturation_fraction: f64,
    /// Largest |feedforward| applied (V).
    pub feedforward_peak_v: f64,
}

/// How the learning ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum LearningStatus {
    /// Every iteration ran and the error did not grow.
    Finished,
    /// The error of the last iteration is more than 1.5 times that of the first (and
    /// above 0.1 % of the range).
    ErrorGrew {
        /// RMS error before learning (um).
        first_um: f64,
        /// RMS error of the last iteration (um).
        last_um: f64,
    },
    /// A run diverged (non-finite position).
    Diverged {
        /// The iteration.
        iteration: usize,
    },
}

/// The result of learning.
#[derive(Debug, Clone)]
pub struct Learning {
    /// Iterations 0 ..= n.
    pub iterations: Vec<IterationFigures>,
    /// The feedforward of the last iteration run (one period, V).
    pub feedforward_v: Vec<f64>,
    /// The last iteration's run.
    pub last: Trial,
    /// How it ended.
    pub status: LearningStatus,
    /// Each iteration's trace, when kept.
    pub traces: Vec<Trace>,
}

impl IterationFigures {
    fn of(iteration: usize, t: &Trial, ff: &[f64]) -> IterationFigures {
        IterationFigures {
            iteration,
            rms_error_um: t.metrics.all.rms_error_um,
            rms_error_pct_of_range: t.metrics.rms_error_pct_of_range,
            peak_error_um: t.metrics.all.peak_error_um,
            linearity_pct: t.metrics.all.linearity_pct,
            saturation_fraction: t.saturation_fraction,
            feedforward_peak_v: ff.iter().fold(0.0, |a, v| a.max(v.abs())),
        }
    }
}

/// Whether the error grew over the learning: by more than half its first value, and to
/// more than 0.1 % of the range (learning from an inverse already at the converters'
/// floor moves the error about that floor without failing).
fn grew(first: f64, last: f64, range: f64) -> bool {
    !(last <= 1.5 * first || last <= 1e-3 * range)
}

/// Learn over `iterations` runs from the feedforward `u0` (zeros, or a model inverse):
/// run, learn, run ... ; the law acts on the correction, `u_k = u0 + d_k`,
/// `d_{k+1} = Q (d_k + L e_k)`, `d_0 = 0`. `progress` sees each iteration as it ends.
pub fn learn(
    plan: &ScanPlan,
    design: &IlcDesign,
    iterations: usize,
    u0: Vec<f64>,
    keep_traces: bool,
    progress: &mut dyn FnMut(&IterationFigures),
) -> Result<Learning> {
    let n = plan.n();
    if design.n != n || u0.len() != n {
        return Err(ControlError::BadSignal(format!(
            "the learning filters are for {} samples, the period has {n}",
            design.n
        )));
    }
    // The learning acts on the correction to the starting feedforward, so that `Q` does
    // not filter a model inverse's own high frequencies away.
    let base = u0;
    let mut delta = Learner::new(design);
    let mut u = base.clone();
    let mut figs = Vec::with_capacity(iterations + 1);
    let mut traces = Vec::new();
    let mut buf = TrialBuffers::default();
    let mut k = 0;
    loop {
        let t = if k < iterations {
            plan.iterate(&u, k as u64, keep_traces, &mut buf, &mut delta)?
        } else {
            plan.trial_with(Some(&u), k as u64, keep_traces, &mut buf)?
        };
        let f = IterationFigures::of(k, &t, &u);
        progress(&f);
        figs.push(f);
        let diverged = !t.status.is_finished();
        let mut t = t;
        if let Some(tr) = t.trace.take() {
            traces.push(tr);
        }
        if diverged || k == iterations {
            let status = if diverged {
                LearningStatus::Diverged { iteration: k }
            } else if grew(figs[0].rms_error_um, f.rms_error_um, t.metrics.range_um) {
                LearningStatus::ErrorGrew {
                    first_um: figs[0].rms_error_um,
                    last_um: f.rms_error_um,
                }
            } else {
                LearningStatus::Finished
            };
            return Ok(Learning {
                iterations: figs,
                feedforward_v: u,
                last: t,
                status,
                traces,
            });
        }
        for ((u, b), d) in u.iter_mut().zip(&base).zip(delta.output()) {
            *u = b + d;
        }
        k += 1;
    }
}
