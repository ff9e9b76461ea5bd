//! Issue 16 (B): the budget's white quantisation model against 10 seeded runs of the
//! sampled loop per converter configuration (the thesis rig's DAC, decoder, ADC alone
//! and together), under the ZN-PI, the Ms PI and the notch-PI. `DUR=2 cargo run
//! --release -p control --example noise_converters`.

#[path = "../tests/noise_runs/mod.rs"]
mod noise_runs;

use control::sampled::Quantizer;
use noise_runs::*;

fn main() {
    let dur: f64 = std::env::var("DUR")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2.0);
    let [dac, dec, adc] = thesis_converters();
    let configs: Vec<(&str, [Option<Quantizer>; 3])> = vec![
        ("none", [None; 3]),
        ("thesis (DAC+decoder+ADC)", [dac, dec, adc]),
        ("ADC only", [None, None, adc]),
        ("decoder only", [None, dec, None]),
        ("DAC only", [dac, None, None]),
        ("decoder+ADC", [None, dec, adc]),
    ];
    let mut configs = configs;
    if let Ok(bits) = std::env::var("DACBITS") {
        configs = bits
            .split(',')
            .map(|b| {
                let n: u32 = b.parse().unwrap();
                let name: &'static str = Box::leak(format!("DAC {n} bit only").into_boxed_str());
                (
                    name,
                    [
                        Some(Quantizer::bits(n, -10_000.0, 10_000.0).unwrap()),
                        None,
                        None,
                    ],
                )
            })
            .collect();
    }
    let only: Option<String> = std::env::var("ONLY").ok();
    for (name, law) in [
        ("ZN-PI", Law::Pid(zn_pi())),
        ("Ms PI", Law::Pid(ms_pi())),
        ("notch-PI", Law::General(notch_pi())),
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
        }
    }
}
