//! Issue 16: the budget against 10 seeded runs of the sampled loop per converter
//! configuration (the thesis rig's DAC, decoder, ADC alone and together), under the
//! ZN-PI, the Ms PI and the notch-PI: the white quantisation model, and where it flags
//! the DAC, the hunting prediction (quasi-static limit cycle,
//! `control::budget::limit_cycle`). `DUR=6 cargo run --release -p control --example
//! noise_converters`; `DACBITS=17,18,19,20` for a DAC sweep, `ONLY=ZN-PI` for one loop,
//! `WINDOW=0.2` and `LEVELS=21` for the table.

#[path = "../tests/noise_runs/mod.rs"]
mod noise_runs;

use control::budget::limit_cycle::HuntingOptions;
use control::sampled::Quantizer;
use noise_runs::hunting::*;
use noise_runs::*;

fn env(name: &str, default: f64) -> f64 {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let dur = env("DUR", 2.0);
    let opts = HuntingOptions {
        window_s: env("WINDOW", 0.2),
        levels: env("LEVELS", 21.0) as usize,
        ..HuntingOptions::default()
    };
    let [dac, dec, adc] = thesis_converters();
    let mut configs: Vec<(String, [Option<Quantizer>; 3])> = vec![
        ("none".into(), [None; 3]),
        ("thesis (DAC+decoder+ADC)".into(), [dac, dec, adc]),
        ("ADC only".into(), [None, None, adc]),
        ("decoder only".into(), [None, dec, None]),
        ("DAC only".into(), [dac, None, None]),
        ("decoder+ADC".into(), [None, dec, adc]),
    ];
    if let Ok(bits) = std::env::var("DACBITS") {
        configs = bits
            .split(',')
            .map(|b| {
                let n: u32 = b.parse().unwrap();
                let q = Quantizer::bits(n, -10_000.0, 10_000.0).unwrap();
                (format!("DAC {n} bit only"), [Some(q), None, None])
            })
            .collect();
    }
    let only: Option<String> = std::env::var("ONLY").ok();
    for (name, law) in [
        ("ZN-PI", Law::Pid(zn_pi())),
        ("Ms PI", Law::Pid(ms_pi())),
        ("notch-PI", Law::General(notch_pi())),
        // `tune --objective noise --min-bandwidth 30Hz --quantization`'s design (its
        // optimiser on the white model; the hunting prediction re-scores it).
        ("noise PI", Law::Pid(control::Pid::pi(-1.640004, 3484.589))),
    ] {
        if only.as_ref().is_some_and(|o| o != name) {
            continue;
        }
        for (cn, conv) in &configs {
            let c = compare(&law, *conv, dur);
            let lp = budget_loop(&law);
            let (b, _) = conditional_budget(&lp, *conv, 1);
            println!(
                "{name:9} {cn:26} white {:8.3} nm  runs {:8.3} nm  ratio {:6.3}  se {:.2} %  flagged {:?}",
                c.predicted_nm,
                c.measured_nm,
                c.measured_nm / c.predicted_nm,
                100.0 * c.standard_error,
                b.doubtful
                    .iter()
                    .map(|(n, s)| format!("{} {:.3}", n.split(' ').next().unwrap(), s))
                    .collect::<Vec<_>>()
            );
            if conv[0].is_some() && b.doubtful.iter().any(|(n, _)| n.starts_with("DAC")) {
                let h = table(&law, *conv, &opts);
                let hc = compare_hunting(&law, *conv, &h, dur);
                let d = disturbance();

                println!(
                    "{:36} hunting {:8.3} nm  runs {:8.3} nm  ratio {:6.3}  se {:.2} %  level {:.1} steps/s  crossings/build-up {:.3}  table error {:.2} %  build-up {:.1} ms  {}",
                    "",
                    hc.predicted_nm,
                    hc.measured_nm,
                    hc.measured_nm / hc.predicted_nm,
                    100.0 * hc.standard_error,
                    h.level_speed(&d),
                    h.crossings_per_build_up(&d),
                    100.0 * h.table_error,
                    1e3 * h.build_up_s,
                    match h.quasi_static(&d) {
                        Ok(()) => "prediction".to_string(),
                        Err(e) => format!("FLAGGED: {e}"),
                    }
                );
            }
        }
    }
}
