//! `simulate --input FILE` on a plant file whose actuator is a Box-Jenkins model: the
//! recorded voltage drives the discrete model directly, with its noise model, and the
//! output is what the sensor would have recorded.

use super::*;

/// The recorded voltage of `--input`, chosen as identify chooses its input
/// ([`piezo_io::record::input`]: `--input-channel`, else `/u`, `u`, `voltage_v`, ...).
pub(super) fn read_input_voltage(args: &SimulateArgs, path: &Path) -> Result<csv_in::Column> {
    let sig = piezo_io::record::input::read_input(
        path,
        args.input_channel.as_deref(),
        args.field.as_deref(),
        args.sample_rate,
    )?;
    Ok(sig.column)
}

/// Whether `--input` drives the plant file's discrete Box-Jenkins actuator directly.
pub(super) fn direct_bj(plant: &PlantSpec, args: &SimulateArgs) -> Option<BjActuator> {
    let bj = plant.actuator_bj.as_ref()?;
    let ts = 1.0 / args.rate;
    // A chain of [hysteresis]/[creep] runs in the sampled loop, not in the BJ model.
    (args.input.is_some()
        && plant.amplifier.is_none()
        && plant.hysteresis.is_none()
        && (bj.ts_s - ts).abs() <= 1e-9 * ts)
        .then(|| bj.clone())
}

/// A run of the discrete Box-Jenkins model on a recorded input.
pub(super) struct BjRun {
    u_v: Vec<f64>,
    y_um: Vec<f64>,
    noise_sd_um: f64,
    fit_zero_pct: Option<f64>,
    fit_estimate_pct: Option<f64>,
}

/// `y = B/F u + C/D e` on the recorded input (limits, then DAC, applied to u; decoder
/// and ADC to y), with the fit % (Eq 3.13) of the noise-free model on the result.
pub(super) fn run_bj(bj: &BjActuator, plant: &PlantSpec, args: &SimulateArgs) -> Result<BjRun> {
    let path = args.input.as_deref().expect("direct_bj checked --input");
    if args.oversample != 1 {
        bail!("--oversample: the discrete Box-Jenkins actuator has no state between samples");
    }
    let ts = 1.0 / args.rate;
    let col = read_input_voltage(args, path)?;
    // Checked against the limit before anything of that size is allocated.
    let n = match args.duration {
        Some(d) => held_samples(d - ts, ts, "--duration")?,
        None => csv_in::held_samples(path, &col, ts)?,
    };
    if n < 2 {
        bail!("{}: the input is too short to simulate", path.display());
    }
    if args.quantization && !has_converters(plant) {
        eprintln!("warning: {}", no_converters(plant));
    }
    let dac = plant.dac.filter(|_| args.quantization);
    // With a DAC the limits are its levels inside them, so that they hold after it.
    let limits = u_limits(args, plant)?.map(|(lo, hi)| match dac {
        Some(q) => q.levels_within(lo, hi),
        None => (lo, hi),
    });
    let mut u = csv_in::hold_resample(&col, ts, n)?;
    for v in &mut u {
        if let Some(q) = dac {
            *v = q.apply(*v);
        }
        if let Some((lo, hi)) = limits {
            *v = v.clamp(lo, hi);
        }
    }
    let nk = bj.b.iter().take_while(|x| **x == 0.0).count();
    if nk == bj.b.len() {
        bail!("{}: the actuator's B(q) is zero", plant.source_name);
    }
    let model = PolyModel::new(
        Structure::Bj,
        &[],
        &bj.b[nk..],
        &bj.c[1..],
        &bj.d[1..],
        &bj.f[1..],
        nk,
        bj.ts_s,
    );
    let sd = if args.noise {
        bj.noise_sd_um.with_context(|| {
            format!(
                "{}: --noise with a Box-Jenkins actuator needs `noise_sd_um` in [actuator]",
                plant.source_name
            )
        })?
    } else {
        0.0
    };
    let e = if sd > 0.0 {
        sysid::signals::white_noise(n, sd, args.seed)
    } else {
        vec![0.0; n]
    };
    let mut y = model.simulate_with_noise(&u, &e);
    if args.quantization {
        for v in &mut y {
            if let Some(q) = plant.decoder {
                *v = q.apply(*v);
            }
            if let Some(q) = plant.adc {
                *v = q.apply(*v);
            }
        }
    }
    let data = sysid::IoData::new(u.clone(), y.clone(), model.timebase()).ok();
    let fit = |init| {
        sysid::validate::compare(&model, data.as_ref()?, init)
            .ok()
            .map(|c| c.fit_percent)
    };
    Ok(BjRun {
        fit_zero_pct: fit(InitialState::Zero),
        fit_estimate_pct: fit(InitialState::Estimate),
        u_v: u,
        y_um: y,
        noise_sd_um: sd,
    })
}

pub(super) fn run_direct(args: &SimulateArgs, plant: &PlantSpec, bj: &BjActuator) -> Result<()> {
    let r = run_bj(bj, plant, args)?;
    let input = args.input.as_deref().expect("direct_bj checked --input");
    let mut inputs = vec![input];
    if let Some(p) = args.plant.as_deref().filter(|p| p.exists()) {
        inputs.push(p);
    }
    let n = r.u_v.len();
    let ts = 1.0 / args.rate;
    if let Some(o) = &args.output {
        let t: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
        let columns = [
            Column::new("voltage_v", "/u", "V", "actuator voltage (input)", &r.u_v),
            Column::new(
                "output_um",
                "/y",
                "um",
                "recorded displacement (Box-Jenkins output)",
                &r.y_um,
            ),
        ];
        write_columns(o, &inputs, &t, &columns, args.rate, &args.mcap)?;
    }
    if let Some(p) = &args.plot {
        ext_of(p, &["svg", "png"], "--plot")?;
        let t_s: Vec<f64> = (0..n).map(|k| k as f64 * ts).collect();
        let (t, cols) = decimate(&t_s, &[&r.y_um, &r.u_v], 6000);
        let panels = [
            Panel::new(
                format!("{} on {}", plant.name, input.display()),
                "time",
                "output (um)",
            )
            .time_axis()
            .line("y", &t, &cols[0], 2),
            Panel::new("Input voltage", "time", "voltage (V)")
                .time_axis()
                .line("u", &t, &cols[1], 3),
        ];
        plot::draw(p, &panels)?;
    }
    let rms = |x: &[f64]| (x.iter().map(|v| v * v).sum::<f64>() / x.len() as f64).sqrt();
    if args.json {
        let v = json!({
            "mode": "discrete box-jenkins",
            "plant": plant.name,
            "plant_source": plant.source_name,
            "input": input.display().to_string(),
            "samples": n,
            "rate_hz": args.rate,
            "duration_s": n as f64 * ts,
            "noise": args.noise,
            "noise_sd_um": r.noise_sd_um,
            "seed": args.seed,
            "quantization": args.quantization,
            "u_rms_v": rms(&r.u_v),
            "y_rms_um": rms(&r.y_um),
            "true_fit_zero_pct": r.fit_zero_pct,
            "true_fit_estimate_pct": r.fit_estimate_pct,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "piezoctl simulate: {} driving the discrete Box-Jenkins actuator, {n} samples at {} kHz ({:.4} s)",
            input.display(),
            args.rate / 1e3,
            n as f64 * ts
        );
        println!("  plant:  {} ({})", plant.name, plant.source_name);
        println!(
            "  noise:  {}",
            if args.noise {
                format!(
                    "C/D e, innovation sd {} um (seed {})",
                    r.noise_sd_um, args.seed
                )
            } else {
                "off".into()
            }
        );
        println!("  rms:    u {:.4} V, y {:.4} um", rms(&r.u_v), rms(&r.y_um));
        let f = |x: Option<f64>| x.map_or("undefined".into(), |v| format!("{v:.2} %"));
        println!(
            "  true model's fit (Eq 3.13) on this output: {} (zero initial state), {} (estimated)",
            f(r.fit_zero_pct),
            f(r.fit_estimate_pct)
        );
    }
    Ok(())
}
