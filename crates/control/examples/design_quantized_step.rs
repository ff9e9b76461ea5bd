//! Why the quantised step settles late: the notch-PI design's 1 um step on the thesis
//! rig with the 16-bit DAC (0.305 V) and the 8 nm decoder, its last milliseconds.
use control::design::judge::{Rig, judge};
use control::design::{DesignOptions, Method, design, plan};

fn main() {
    let mut rig = Rig {
        actuator: plant::thesis::actuator_eq_3_15().to_zpk().unwrap(),
        amplifier: Some(plant::thesis::amplifier_eq_5_2().to_zpk().unwrap()),
        sensor_gain: -1.0,
        ts_s: 20e-6,
        u_limits_v: (-50.0, 500.0),
        converters: [None; 3],
    };
    let opts = DesignOptions::default();
    let (coarse, dense) = plan::model_responses(&rig, &opts).unwrap();
    let modes = plan::model_modes(&rig.actuator);
    let dc = rig.plant(1.0).unwrap().dcgain().unwrap() * rig.sensor_gain;
    let sc = plan::scales(dc, &modes, 1).unwrap();
    let r = design(Method::NotchPi, &sc, &coarse, &dense, &opts).unwrap();
    rig.converters = control::rig::converters();
    let dur = std::env::var("DUR").map_or(0.01, |v| v.parse().unwrap());
    let (j, tr) = judge("notch-PI", &r.controller, &rig, &[1.0], 1.0, dur, true).unwrap();
    let s = j.cases[0].step.step.as_ref().unwrap();
    println!(
        "settle {:?} final {:?}",
        s.settling_time_s, j.cases[0].step.final_position_um
    );
    let tr = tr.unwrap();
    let n = tr.t_s.len();
    let every = std::env::var("EVERY").map_or(25, |v| v.parse().unwrap());
    for k in (0..n).step_by(every) {
        println!(
            "{:8.3} ms  y {:.5}  ym {:.5}  u {:.4}",
            tr.t_s[k] * 1e3,
            tr.position_um[k],
            tr.measured_um[k],
            tr.voltage_v[k]
        );
    }
}
