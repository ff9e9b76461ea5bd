//! Filling a [`Trace`] sample by sample.

use super::Trace;

impl Trace {
    pub(super) fn with_capacity(n: usize) -> Trace {
        Trace {
            t_s: Vec::with_capacity(n),
            reference_um: Vec::with_capacity(n),
            position_um: Vec::with_capacity(n),
            measured_um: Vec::with_capacity(n),
            voltage_v: Vec::with_capacity(n),
            command_v: Vec::with_capacity(n),
            error_um: Vec::with_capacity(n),
        }
    }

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
