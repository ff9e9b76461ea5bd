//! The problem of one ILC iteration, shared by the `scan` bench and
//! `examples/ilc_iteration.rs`: a period of `n` samples of a 1 um triangle (10 %
//! rounding) on the thesis rig (Eq 5.3, H = -1, 50 kHz) under the ZN-PI of Eq 5.6, with
//! the 16-bit converters, the 8 nm decoder, the floor disturbance and the sensor noise on
//! and the limits -50..500 V, and the ILC design learnt on the model.

use control::sampled::{Disturbance, SensorNoise};
use control::scan::ilc::{self, IlcDesign};
use control::scan::{self, LearningSource, LoopModel, ScanPlan};
use control::{LoopConfig, Pid, Quantizer, Reference};

/// The controller period (s).
pub const TS: f64 = 20e-6;

/// The scan plan of one period of `n` samples and its ILC design.
pub fn problem(n: usize) -> (ScanPlan, IlcDesign) {
    let p = plant::thesis::plant_eq_5_3().to_ss().unwrap();
    let pid = Pid::pi(0.864, 2894.0);
    let mut cfg = LoopConfig::ideal(p.clone(), -1.0, TS, Some((-50.0, 500.0)));
    cfg.dac = Some(Quantizer::bits(16, -10_000.0, 10_000.0).unwrap());
    cfg.adc = Some(Quantizer::bits(16, -20.0, 20.0).unwrap());
    cfg.decoder = Some(Quantizer {
        lsb: 0.008,
        min: -16.0,
        max: 16.0,
    });
    cfg.disturbance = Some(Disturbance {
        freq_hz: (0.1, 0.5),
        amplitude_mean_um: 0.0348,
        amplitude_sd_um: 0.0185,
    });
    cfg.noise = Some(SensorNoise {
        sd_um: 0.002,
        c: vec![1.0, 0.5793],
        d: vec![1.0, -0.4078],
    });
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
