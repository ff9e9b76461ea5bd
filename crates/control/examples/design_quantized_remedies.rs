//! Issue 13's quantised step: which design settles (2 %) with the thesis rig's 16-bit
//! DAC (0.305 V at the actuator), 8 nm decoder and 16-bit ADC? Each designer with one
//! and two treated modes, judged on the quantised sampled loop (1 um step, 10 ms), with
//! the ripple after 1 ms (peak to peak around the mean) and its DAC activity.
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
    let quant = control::rig::converters();
    println!(
        "DAC LSB {:.4} V at the actuator = {:.2} nm static (|H P(0)| {:.5} um/V); modes {:?}",
        quant[0].unwrap().lsb,
        quant[0].unwrap().lsb * dc.abs() * 1e3,
        dc.abs(),
        modes
    );
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        for n in [1usize, 2] {
            if m == Method::IrcPi && n == 2 {
                continue;
            }
            let sc = plan::scales(dc, &modes, n).unwrap();
            let r = design(m, &sc, &coarse, &dense, &opts).unwrap();
            rig.converters = [None; 3];
            let (ji, _) = judge(m.name(), &r.controller, &rig, &[1.0], 1.0, 0.01, false).unwrap();
            rig.converters = quant;
            let (j, tr) = judge(m.name(), &r.controller, &rig, &[1.0], 1.0, 0.01, true).unwrap();
            let tr = tr.unwrap();
            let k0 = tr.t_s.partition_point(|t| *t < 1e-3);
            let y = &tr.position_um[k0..];
            let mean = y.iter().sum::<f64>() / y.len() as f64;
            let (lo, hi) = y
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                    (a.min(*v), b.max(*v))
                });
            let u = &tr.voltage_v[k0..];
            let toggles = u.windows(2).filter(|w| w[0] != w[1]).count();
            let mut levels: Vec<i64> = u
                .iter()
                .map(|v| (v / quant[0].unwrap().lsb).round() as i64)
                .collect();
            levels.sort();
            levels.dedup();
            let st = j.cases[0].step.step.as_ref().unwrap();
            let sti = ji.cases[0].step.step.as_ref().unwrap();
            println!(
                "{:9} modes {n}: {:?} bw {:7.1} Hz | ideal settle {:?} | quantised settle {:?}, after 1 ms y {:.4}..{:.4} um (mean {:.4}, +-{:.1} nm), DAC levels {} toggles {}",
                m.name(),
                r.status,
                r.figures[0].bandwidth_hz.unwrap_or(f64::NAN),
                sti.settling_time_s.map(|x| (x * 1e6).round() / 1e3),
                st.settling_time_s.map(|x| (x * 1e6).round() / 1e3),
                lo,
                hi,
                mean,
                (hi - lo) / 2.0 * 1e3,
                levels.len(),
                toggles
            );
        }
    }
}
