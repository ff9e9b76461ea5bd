#[path = "../tests/noise_runs/mod.rs"]
mod noise_runs;

use control::sampled::{simulate, LoopConfig, Drive, draw_disturbance};
use control::Reference;
use noise_runs::*;
use plant::thesis;
use plant::signal::Rng;

fn drive(l: &Law) -> Drive { match l { Law::Pid(p) => Drive::Closed(*p), Law::General(c) => Drive::General(Box::new(c.clone())) } }

fn env(n: &str, d: f64) -> f64 { std::env::var(n).ok().and_then(|s| s.parse().ok()).unwrap_or(d) }

fn main() {
    let [dac, _, _] = thesis_converters();
    let q = dac.unwrap();
    let g0 = plant().dcgain().unwrap() * thesis::SENSOR_GAIN;
    let step_um = g0 * q.lsb;
    let withnoise = env("NOISE", 0.0) > 0.0;
    let settle = env("SETTLE", 0.1);
    let win = env("WIN", 0.1);
    let ng = env("NG", 40.0) as usize;
    let dur = env("DUR", 6.0);
    let conv = [dac, None, None];
    for (name, law) in [("ZN-PI", Law::Pid(zn_pi())), ("Ms PI", Law::Pid(ms_pi())), ("notch-PI", Law::General(notch_pi()))] {
        // a2 on grid d_i = i/ng, i = 0..=ng
        let mut a2 = vec![0.0; ng + 1];
        for i in 0..=ng {
            let d = i as f64 / ng as f64;
            let mut cfg = LoopConfig { dac: Some(q), ..LoopConfig::ideal(plant(), thesis::SENSOR_GAIN, TS, Some((-50.0, 500.0))) };
            if withnoise { cfg.noise = Some(noise()); cfg.seed = 7 + i as u64; }
            let r = Reference::Step { amplitude_um: (40.0 + d) * step_um, t0_s: 0.0 };
            let (tr, _) = simulate(&cfg, &drive(&law), &r, settle + win).unwrap();
            let k0 = (settle / TS) as usize;
            let p = &tr.position_um[k0..];
            let m = p.iter().sum::<f64>() / p.len() as f64;
            a2[i] = p.iter().map(|x| (x - m).powi(2)).sum::<f64>() / p.len() as f64;
        }
        let interp = |d: f64| { let x = d * ng as f64; let i = (x.floor() as usize).min(ng - 1); let t = x - i as f64; a2[i] * (1.0 - t) + a2[i + 1] * t };
        let lp = budget_loop(&law);
        let (mut sp, mut sm) = (0.0, 0.0);
        let mut rat = vec![];
        for seed in 1..=10u64 {
            let cfg = config(seed, conv);
            let (w, amp, ph) = draw_disturbance(&cfg, &mut Rng::new(seed)).unwrap();
            let (b, f) = conditional_budget(&lp, [None; 3], seed);
            let white = b.total_rms_um.powi(2);
            // window as run_mean_square
            let half = 0.5 / f;
            let window = ((dur - SETTLE_S) / half).floor() * half;
            let (k0, n) = ((SETTLE_S / TS) as usize, (window / TS).round() as usize);
            let mut acc = 0.0;
            let stride = 10;
            let mut cnt = 0;
            for k in (k0..k0 + n).step_by(stride) {
                let t = k as f64 * TS;
                let dist = amp * (w * t + ph).sin();
                // required position of actuator: -dist (actuator frame); level = -dist*H... in steps of sensor-frame step: |g0| lsb
                let lev = -dist * thesis::SENSOR_GAIN / step_um;
                let fr = lev - lev.floor();
                acc += interp(fr); cnt += 1;
            }
            let pred = acc / cnt as f64 + white;
            let meas = run_mean_square(&law, conv, seed, f, dur);
            rat.push(meas / pred);
            sp += pred; sm += meas;
            println!("  seed {seed} f {f:.3} amp {:.1} nm ({:.2} steps) pred {:.2} meas {:.2} ratio {:.3}", amp*1e3, amp/step_um, pred.sqrt()*1e3, meas.sqrt()*1e3, (meas/pred).sqrt());
        }
        let m = rat.iter().sum::<f64>() / 10.0;
        let sd = (rat.iter().map(|r| (r - m).powi(2)).sum::<f64>() / 9.0).sqrt();
        println!("{name}: pred {:.2} runs {:.2} ratio {:.4} se {:.2} %", (sp/10.0).sqrt()*1e3, (sm/10.0).sqrt()*1e3, (sm/sp).sqrt(), 50.0*sd/m/10f64.sqrt());
    }
}
