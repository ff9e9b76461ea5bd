//! Filling a [`Trace`] sample by sample, in columns reused from run to run.

use super::{Drive, LoopConfig, RunMetrics, Trace, run};
use crate::error::Result;
use crate::reference::Reference;
use crate::stepinfo::StepInfoOptions;

/// Where a run keeps its trace: the columns of an earlier trace (their memory reused),
/// all of them or, `lean`, only those a scan reads (reference, position, measurement;
/// the blocked loop leaves the others empty, `general_loop` fills them all).
#[derive(Debug, Default)]
pub(crate) struct Kept {
    pub(crate) trace: Trace,
    pub(crate) lean: bool,
}

impl Kept {
    /// The columns emptied, with room for `n` samples (a run that reuses the last run's
    /// trace neither allocates nor touches new pages).
    pub(super) fn reuse(mut self, n: usize) -> Kept {
        let t = &mut self.trace;
        for c in [
            &mut t.t_s,
            &mut t.reference_um,
            &mut t.position_um,
            &mut t.measured_um,
            &mut t.voltage_v,
            &mut t.command_v,
            &mut t.error_um,
        ] {
            c.clear();
            c.reserve(n);
        }
        self
    }
}

impl Trace {
    #[inline(always)]
    pub(super) fn push(&mut self, t: f64, r: f64, pos: f64, meas: f64, u: f64, command: f64) {
        self.t_s.push(t);
        self.reference_um.push(r);
        self.position_um.push(pos);
        self.measured_um.push(meas);
        self.voltage_v.push(u);
        self.command_v.push(command);
        self.error_um.push(r - pos);
    }
}

/// [`super::simulate_with`] into `kept.trace`, in the memory its columns had (for
/// repeated runs, as a learning run's iterations are); left empty on an error.
pub(crate) fn simulate_into(
    cfg: &LoopConfig,
    drive: &Drive,
    reference: &Reference,
    duration_s: f64,
    opts: &StepInfoOptions,
    kept: &mut Kept,
) -> Result<RunMetrics> {
    let buf = Kept {
        trace: std::mem::take(&mut kept.trace),
        lean: kept.lean,
    };
    let (tr, m) = run(cfg, drive, reference, duration_s, opts, true, true, buf)?;
    kept.trace = tr.unwrap_or_default();
    Ok(m)
}
