//! The bench's three designs once each (for a profiler): figures and evaluations.
use control::design::judge::Rig;
use control::design::{DesignOptions, Method, design, plan};

fn main() {
    let rig = Rig {
        actuator: plant::thesis::actuator_eq_3_15().to_zpk().unwrap(),
        amplifier: Some(plant::thesis::amplifier_eq_5_2().to_zpk().unwrap()),
        sensor_gain: -1.0,
        ts_s: 20e-6,
        u_limits_v: (-50.0, 500.0),
        converters: [None; 3],
    };
    let mut opts = DesignOptions::default();
    if let Ok(v) = std::env::var("EVALS") {
        opts.max_evaluations = v.parse().unwrap();
    }
    let (coarse, dense) = plan::model_responses(&rig, &opts).unwrap();
    let modes = plan::model_modes(&rig.actuator);
    let dc = rig.plant(1.0).unwrap().dcgain().unwrap() * rig.sensor_gain;
    let sc = plan::scales(dc, &modes, 1).unwrap();
    let only = std::env::var("ONLY").ok();
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        if only.as_deref().is_some_and(|o| o != m.name()) {
            continue;
        }
        let t = std::time::Instant::now();
        let r = design(m, &sc, &coarse, &dense, &opts).unwrap();
        let ms = t.elapsed().as_secs_f64() * 1e3;
        println!(
            "{} {:?} evals {} rounds {} {:.1} ms",
            m.name(),
            r.status,
            r.evaluations,
            r.rounds,
            ms
        );
        for f in &r.figures {
            println!(
                "  {:20} bw {:7.1} GM {:6.2} PM {:6.1} Ms {:.3} |z| {:.6} ok {}",
                f.response,
                f.bandwidth_hz.unwrap_or(f64::NAN),
                f.gm_db.unwrap_or(f64::INFINITY),
                f.pm_deg.unwrap_or(f64::INFINITY),
                f.ms,
                f.max_pole_abs.unwrap_or(f64::NAN),
                f.meets_bounds
            );
        }
    }
}
