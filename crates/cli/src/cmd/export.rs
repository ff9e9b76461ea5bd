//! `piezoctl export`: a controller's law at the loop rate as a C header (double and
//! Q2.29 sections, docs/controllers.md) or as a controller file with its `[discrete]`
//! sections.

use std::io::Write;
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use serde_json::json;

use crate::units;
use piezo_io::atomic::write_atomic;
use piezo_io::controller_file::{
    self, ControllerFile, ControllerLaw, GeneralFile, c_header, fixed_law, write_controller,
    write_general,
};

/// Arguments of `piezoctl export`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::EXPORT)]
pub struct ExportArgs {
    /// Controller: a file (PID or general form) or an embedded one (zn-pi, ise-pi, pi-d).
    pub controller: String,
    /// Output: `.h` (C header) or `.toml` (the controller file with its [discrete]
    /// sections at --rate).
    #[arg(short = 'o', long = "out")]
    pub out: PathBuf,
    /// Controller rate with unit (`50kHz`) or its period (`20us`).
    #[arg(long, default_value = "50kHz", value_parser = units::loop_rate_hz)]
    pub rate: f64,
    /// Print the report (sections, quantisation error) as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Run `piezoctl export`.
pub fn run(args: &ExportArgs) -> Result<()> {
    let ts_s = 1.0 / args.rate;
    let ext = args.out.extension().and_then(|e| e.to_str()).unwrap_or("");
    if !matches!(ext, "h" | "toml") {
        bail!(
            "-o {}: expected a .h (C header) or .toml (controller file) output",
            args.out.display()
        );
    }
    let src = controller_file::controller_source(&args.controller)?;
    let any = controller_file::load_any_controller(&src)?;
    any.check_rate(ts_s, "--rate")?;
    let law = any.controller().discretize(ts_s)?;
    let fixed = fixed_law(&law)?;
    let inputs: Vec<&std::path::Path> = src.path.iter().map(|p| p.as_path()).collect();
    if ext == "h" {
        let text = c_header(&any.name, &law, &fixed);
        write_atomic(&args.out, &inputs, |w: &mut dyn Write| {
            w.write_all(text.as_bytes())?;
            Ok(())
        })?;
    } else {
        match &any.law {
            ControllerLaw::Pid(p) => write_controller(
                &args.out,
                &inputs,
                &ControllerFile::new(p, &any.name, &any.source, ts_s)?,
            )?,
            ControllerLaw::General(c) => write_general(
                &args.out,
                &inputs,
                &GeneralFile::new(c, &any.name, &any.source, ts_s)?,
            )?,
        }
    }
    let q = |f: &control::controller::fixed::FixedSos, n: usize| {
        json!({
            "sections": n,
            "max_coefficient_error": f.max_coefficient_error,
            "max_pole_shift": f.max_pole_shift,
            "max_response_change": f.max_response_change,
        })
    };
    let report = json!({
        "controller": any.name,
        "controller_source": any.source_name,
        "out": args.out.display().to_string(),
        "ts_s": ts_s,
        "fixed_point": "Q2.29 sections, Q1.30 gain mantissas",
        "cr": q(&fixed.cr, law.cr.sections.len()),
        "cy": q(&fixed.cy, law.cy.sections.len()),
        "unstable_sections": any.unstable_sections,
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "piezoctl export: {} ({}) at {} Hz -> {}",
            any.name,
            any.source_name,
            args.rate,
            args.out.display()
        );
        for (k, f, n) in [
            ("Cr", &fixed.cr, law.cr.sections.len()),
            ("Cy", &fixed.cy, law.cy.sections.len()),
        ] {
            println!(
                "  {k}: {n} section(s); Q2.29: max coefficient error {:.2e}, max pole shift {:.2e}, max |H| change {:.2e}",
                f.max_coefficient_error, f.max_pole_shift, f.max_response_change
            );
        }
        for w in any.unstable_sections.iter().chain(&any.integrator_note) {
            println!("  note: {w}");
        }
    }
    Ok(())
}
