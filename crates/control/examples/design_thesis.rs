//! The three designers on the thesis rig (Eq 3.15 x Eq 5.2, H = -1, 50 kHz), each
//! verified on the model and with the modes shifted -15 % and +15 %:
//! `cargo run --release -p control --example design_thesis`.

use control::design::responses::from_model;
use control::design::structures::Scales;
use control::design::{Bounds, DesignOptions, Method, ModeTarget, design};
use plant::{Tf, Timebase, Zpk};

fn tf(num: &[f64], den: &[f64]) -> Zpk {
    Tf::new(num.to_vec(), den.to_vec(), Timebase::Continuous)
        .unwrap()
        .to_zpk()
        .unwrap()
}

fn main() {
    let g = tf(
        &[-307.4, -5.294e7, -1.867e11, -3.105e16],
        &[1.0, 1552.0, 2.953e9, 1.487e12, 6.37e17],
    );
    let a = tf(&[1.374e9], &[1.0, 51900.0, 1.374e9]);
    let ts = 20e-6;
    let mk = |alpha: f64, b: Bounds, dense: bool| {
        from_model(&g, Some(&a), -1.0, ts, alpha, b, dense).unwrap()
    };
    let coarse = [
        mk(1.0, Bounds::NOMINAL, false),
        mk(0.85, Bounds::PERTURBED, false),
        mk(1.15, Bounds::PERTURBED, false),
    ];
    let dense = [
        mk(1.0, Bounds::NOMINAL, true),
        mk(0.85, Bounds::PERTURBED, true),
        mk(1.15, Bounds::PERTURBED, true),
    ];
    let sc = Scales {
        g0: 0.048744,
        s0: 1.0,
        modes: vec![ModeTarget {
            f_hz: 2436.4,
            damping: 0.0148,
        }],
    };
    for m in [Method::NotchPi, Method::IrcPi, Method::PpfPi] {
        let t = std::time::Instant::now();
        let r = design(m, &sc, &coarse, &dense, &DesignOptions::default()).unwrap();
        println!(
            "{} {:?} evals {} rounds {} in {:.1} ms",
            m.name(),
            r.status,
            r.evaluations,
            r.rounds,
            t.elapsed().as_secs_f64() * 1e3
        );
        for (n, v) in &r.parameters {
            println!("   {n} = {v:.5}");
        }
        let rig = control::design::judge::Rig {
            actuator: g.clone(),
            amplifier: Some(a.clone()),
            sensor_gain: -1.0,
            ts_s: ts,
            u_limits_v: (-50.0, 500.0),
            converters: if std::env::var("IDEAL").is_ok() {
                [None; 3]
            } else {
                control::rig::converters()
            },
        };
        let (j, _) = control::design::judge::judge(
            m.name(),
            &r.controller,
            &rig,
            &[1.0, 0.85, 1.15],
            1.0,
            0.01,
            false,
        )
        .unwrap();
        for c in &j.cases {
            let st = c.step.step.as_ref();
            println!(
                "   judged {:12} bw {:8.1} GM {:6.2} PM {:6.1} Ms {:.3} stable {} settle {:?} ms os {:.1} % u {:.1}..{:.1} V",
                c.name,
                c.bandwidth_hz.unwrap_or(f64::NAN),
                c.margins.gain_margin_db.unwrap_or(f64::INFINITY),
                c.margins.phase_margin_deg.unwrap_or(f64::INFINITY),
                c.margins.ms.value,
                c.margins.closed_loop.stable,
                st.and_then(|s| s.settling_time_s).map(|t| t * 1e3),
                st.map_or(f64::NAN, |s| s.overshoot_pct),
                c.step.u_min_v,
                c.step.u_max_v
            );
        }
        for f in &r.figures {
            println!(
                "   {:24} bw {:8.1} Hz  GM {:6.2} dB  PM {:6.1} deg  Ms {:.3}  Mt {:.3}  |z| {:.6} ok {}",
                f.response,
                f.bandwidth_hz.unwrap_or(f64::NAN),
                f.gm_db.unwrap_or(f64::INFINITY),
                f.pm_deg.unwrap_or(f64::INFINITY),
                f.ms,
                f.mt,
                f.max_pole_abs.unwrap_or(f64::NAN),
                f.meets_bounds
            );
        }
    }
}
