//! `simulate --compensate-hysteresis [FILE]`: the loop run twice, without and with the
//! inverse of a hysteresis model as feedforward (`control::compensation::compare`),
//! open loop or under the controller; the report and plot compare the tracking errors.

use control::compensation::{Comparison, Compensator, LinearInverse, compare};
use piezo_io::hysteresis_file::load_model;
use piezo_io::source::Source;

use super::*;

/// Run the comparison and write its report, trace (`-o`: the compensated run) and plot.
pub(super) fn run_compensated(args: &SimulateArgs, model_file: Option<&Path>) -> Result<()> {
    if args.input.is_some() {
        bail!("--compensate-hysteresis follows a reference: it cannot drive a recorded --input");
    }
    let mut s = setup(args)?;
    let (comp, model_name) = compensator(args, &mut s, model_file)?;
    if s.plant.hysteresis.is_none() {
        eprintln!(
            "warning: {} has no [hysteresis]: the plant is linear, the compensation only distorts it",
            s.plant.source_name
        );
    }
    let score_from_s = 0.1 * s.duration_s;
    let c = compare(
        &s.cfg,
        &s.drive,
        &comp,
        &s.reference,
        s.duration_s,
        score_from_s,
    )
    .context("--compensate-hysteresis")?;
    let inputs: Vec<&Path> = s.inputs.iter().map(|p| p.as_path()).collect();
    if let Some(o) = &args.output {
        let tr = &c.with.trace;
        write_columns(
            o,
            &inputs,
            &tr.t_s,
            &trace_columns(tr),
            args.rate * args.oversample as f64,
            &args.mcap,
        )?;
    }
    if let Some(p) = &args.plot {
        draw_comparison(p, &c, &s)?;
    }
    let ratio = c.without.peak_error_um / c.with.peak_error_um;
    let drive = match &s.controller {
        Some(ctrl) => format!("{} with the inverse as feedforward", ctrl.name),
        None => "open loop, the inverse's voltage alone".to_string(),
    };
    if args.json {
        let j = json!({
            "reference": s.reference_label,
            "plant": s.plant.source_name,
            "compensator": model_name,
            "drive": drive,
            "linear_inverse": c.feedforward.linear.label(),
            "preview_samples": c.feedforward.preview_samples,
            "scored_from_s": score_from_s,
            "without": {
                "peak_error_um": c.without.peak_error_um,
                "rms_error_um": c.without.rms_error_um,
                "u_min_v": c.without.metrics.u_min_v,
                "u_max_v": c.without.metrics.u_max_v,
            },
            "with": {
                "peak_error_um": c.with.peak_error_um,
                "rms_error_um": c.with.rms_error_um,
                "u_min_v": c.with.metrics.u_min_v,
                "u_max_v": c.with.metrics.u_max_v,
            },
            "peak_error_ratio": if ratio.is_finite() { json!(ratio) } else { json!(null) },
            "feedforward_saturated_samples": c.feedforward.saturated,
        });
        println!("{}", serde_json::to_string_pretty(&j)?);
    } else {
        println!(
            "piezoctl simulate: {} for {:.1} ms, hysteresis compensation",
            s.reference_label,
            s.duration_s * 1e3
        );
        println!("  plant:        {} ({})", s.plant.name, s.plant.source_name);
        if let Some(h) = &s.cfg.hysteresis {
            println!("  hysteresis:   {}", describe(h));
        }
        println!("  compensator:  inverse of {model_name}, {drive}");
        println!(
            "  linear part:  {} ({} samples of preview)",
            c.feedforward.linear.label(),
            c.feedforward.preview_samples
        );
        println!(
            "  scored from   {:.1} ms (the first 10 % left out)",
            score_from_s * 1e3
        );
        println!();
        println!("                               without       with");
        println!(
            "  peak tracking error (um)     {:<13.4} {:.4}",
            c.without.peak_error_um, c.with.peak_error_um
        );
        println!(
            "  RMS tracking error (um)      {:<13.4} {:.4}",
            c.without.rms_error_um, c.with.rms_error_um
        );
        println!("  peak error ratio             {ratio:.2} x");
        if c.feedforward.saturated > 0 {
            println!(
                "  note: {} samples of the reference are out of reach within the limits",
                c.feedforward.saturated
            );
        }
    }
    for (what, t) in [("without", &c.without), ("with", &c.with)] {
        if let control::RunStatus::Diverged(d) = &t.metrics.status {
            return Err(crate::outcome::Failed::new(format!(
                "the run {what} compensation diverged: {d}"
            ))
            .into());
        }
    }
    Ok(())
}

/// The chain in front of the plant, as the report's `hysteresis:` line gives it.
pub(super) fn describe(h: &plant::hysteresis::Hysteresis) -> String {
    let mut parts = vec![format!("{} plays", h.pi.len())];
    if !h.poly.is_empty() {
        parts.push(format!("output polynomial of degree {}", h.poly.len()));
    }
    if let Some(c) = &h.creep {
        parts.push(format!("{} creep lags", c.len()));
    }
    format!(
        "{} between the voltage and the plant ([hysteresis])",
        parts.join(", ")
    )
}

fn draw_comparison(path: &Path, c: &Comparison, s: &Setup) -> Result<()> {
    let (t, cols) = decimate(
        &c.with.trace.t_s,
        &[
            &c.with.trace.reference_um,
            &c.without.trace.position_um,
            &c.with.trace.position_um,
            &c.without.trace.error_um,
            &c.with.trace.error_um,
        ],
        6000,
    );
    let panels = [
        Panel::new(
            format!("{}: hysteresis compensation", s.reference_label),
            "time",
            "position (um)",
        )
        .time_axis()
        .dashed("reference", &t, &cols[0], 5)
        .line("without", &t, &cols[1], 1)
        .line("with the inverse", &t, &cols[2], 0),
        Panel::new(
            format!(
                "Tracking error: peak {:.4} um without, {:.4} um with",
                c.without.peak_error_um, c.with.peak_error_um
            ),
            "time",
            "error (um)",
        )
        .time_axis()
        .line("without", &t, &cols[3], 1)
        .line("with the inverse", &t, &cols[4], 0),
    ];
    plot::draw(path, &panels)
}

/// The compensator: a file's model (a plant file's linear part is the one its
/// hysteresis was identified through, and the one inverted), or the plant's own.
fn compensator(
    args: &SimulateArgs,
    s: &mut Setup,
    model_file: Option<&Path>,
) -> Result<(Compensator, String)> {
    let (loaded, model_name) = match model_file {
        Some(p) => {
            s.inputs.push(p.to_path_buf());
            let src = Source::read(p)?;
            (load_model(&src, s.cfg.ts_s)?, src.name)
        }
        None => {
            if s.plant.hysteresis.is_none() {
                bail!(
                    "--compensate-hysteresis: {} has no [hysteresis] or [creep] table; name the model to invert (--compensate-hysteresis FILE)",
                    s.plant.source_name
                );
            }
            let src = plant_file::plant_source(args.plant.as_deref())?;
            (
                load_model(&src, s.cfg.ts_s)?,
                format!("{} (its own [hysteresis])", s.plant.source_name),
            )
        }
    };
    let linear_plant = loaded.plant.as_ref().map(|p| p.loop_ss.clone());
    let dc = linear_plant
        .as_ref()
        .unwrap_or(&s.cfg.plant)
        .dcgain()
        .unwrap_or(f64::NAN)
        * s.cfg.sensor_gain;
    let comp = Compensator {
        model: loaded.effective_v(dc, &model_name)?,
        range_v: loaded.range_v,
        linear: match args.linear_inverse.as_str() {
            "dc-gain" => LinearInverse::DcGain,
            _ => LinearInverse::Zpetc,
        },
        plant: linear_plant,
    };
    Ok((comp, model_name))
}
