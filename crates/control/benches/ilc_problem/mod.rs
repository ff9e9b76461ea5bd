//! The problem of one ILC iteration, shared by the `scan` bench and
//! `examples/ilc_iteration.rs`: a period of `n` samples of a 1 um triangle (10 %
//! rounding) on the thesis rig (Eq 5.3, H = -1, 50 kHz) under the ZN-PI of Eq 5.6, with
//! the 16-bit converters, the 8 nm decoder, the floor disturbance and the sensor noise on
//! and the limits -50..500 V, and the ILC design learnt on the model.

use control::scan::ilc::{self, IlcDesign};
use control::scan::{self, LearningSource, LoopModel, ScanPlan};
use control::{LoopConfig, Pid, Reference};

/// The controller period (s).
pub const TS: f64 = 20e-6;

/// The scan plan of one period of `n` samples and its ILC design.
pub fn problem(n: usize) -> (ScanPlan, IlcDesign) {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let pid = Pid::pi(0.864, 2894.0);
    let mut cfg = LoopConfig::ideal(p.clone(), -1.0, TS, Some((-50.0, 500.0)));
    cfg.dac = Some(control::rig::dac());
    cfg.adc = Some(control::rig::adc());
    cfg.decoder = Some(control::rig::decoder());
    cfg.disturbance = Some(control::rig::disturbance());
    cfg.noise = Some(control::rig::sensor_noise());
    let r = Reference::ScanTriangle {
        amplitude_um: 1.0,
        period_s: n as f64 * TS,
        rounding: 0.1,
    };
    let (period_um, lines) = scan::period_of(&r, TS).unwrap();
    let plan = ScanPlan {
        cfg,
        pid,
        period_um,
        lines,
        warmup_periods: 0,
        periods: 1,
        central: 0.8,
    };
    let model = LoopModel::new(&p, -1.0, &pid, TS).unwrap();
    let d = ilc::design(&model, &LearningSource::Model, n, &Default::default()).unwrap();
    (plan, d)
}
