//! `piezoctl hybas`: the hybrid actuation system (HYBAS) of thesis Appendix A.
//!
//! Three modes: one configuration (default), `--trade-study` (every viable pair of the
//! materials database at the paper's 100 and 650 V_RMS, ranked), and `--table2` (the
//! paper's Table 2 next to piezoctl's values). The model lives in the `hybas` crate;
//! this module reads the TOML inputs, checks flags and writes the outputs.

mod figures;
mod study;

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use clap::{Args, ValueEnum};
use hybas::{Active, Drive, Geometry, Hybas, MaterialDb, Quadrature, Settings, VoltageConvention};

use crate::units;
use piezo_io::atomic::write_atomic;
use piezo_io::hybas_file;

/// Which components are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ActiveArg {
    /// The negative strain component (ESC) only.
    Esc,
    /// The positive strain component (EAP) only.
    Eap,
    /// Both components: the full HYBAS.
    Both,
}

impl From<ActiveArg> for Active {
    fn from(a: ActiveArg) -> Active {
        match a {
            ActiveArg::Esc => Active::Esc,
            ActiveArg::Eap => Active::Eap,
            ActiveArg::Both => Active::Both,
        }
    }
}

/// What voltage the free strain d31 V / t (Eq 8) uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ConventionArg {
    /// The peak voltage sqrt(2) V_RMS (the paper's: 940 V peak = 665 V_RMS).
    Peak,
    /// The RMS voltage.
    Rms,
}

impl From<ConventionArg> for VoltageConvention {
    fn from(c: ConventionArg) -> VoltageConvention {
        match c {
            ConventionArg::Peak => VoltageConvention::Peak,
            ConventionArg::Rms => VoltageConvention::Rms,
        }
    }
}

/// Arguments of `piezoctl hybas`.
#[derive(Debug, Args)]
#[command(after_help = crate::examples::HYBAS)]
pub struct HybasArgs {
    /// Negative strain (ESC position) material: an id or full name from the materials
    /// database (`--materials`).
    #[arg(long, default_value = "pzn-pt")]
    pub negative: String,

    /// Positive strain (EAP position) material: an id or full name from the materials
    /// database.
    #[arg(long, default_value = "pvdf-uni")]
    pub positive: String,

    /// Drive amplitude in volts RMS, with a unit: `650V`, `650Vrms`, `0.65kV`. The peak
    /// field sqrt(2) V_RMS / t must stay within each material's limit.
    #[arg(long, value_parser = units::voltage_rms_v, default_value = "650V")]
    pub voltage: f64,

    /// Which components are driven.
    #[arg(long, value_enum, default_value_t = ActiveArg::Both)]
    pub active: ActiveArg,

    /// What voltage enters the free strain d31 V / t (Eq 8).
    #[arg(long, value_enum, default_value_t = ConventionArg::Peak)]
    pub convention: ConventionArg,

    /// Materials database (TOML, format in data/hybas/materials.toml) [default: the
    /// built-in Table 3].
    #[arg(long, value_name = "FILE")]
    pub materials: Option<PathBuf>,

    /// Geometry (TOML, format in data/hybas/geometry.toml) [default: the built-in
    /// Table 1].
    #[arg(long, value_name = "FILE")]
    pub geometry: Option<PathBuf>,

    /// Run every viable pair of the materials database at `--study-voltages` and rank
    /// them by centre deflection (both components active, highest voltage).
    #[arg(long, conflicts_with = "table2")]
    pub trade_study: bool,

    /// Trade-study voltages in V_RMS, comma separated, with units.
    #[arg(
        long,
        value_parser = units::voltage_rms_v,
        value_delimiter = ',',
        default_value = "100V,650V"
    )]
    pub study_voltages: Vec<f64>,

    /// Print the paper's Table 2 (c for EAP, ESC and both at 200-1600 V_RMS) next to
    /// piezoctl's values for `--negative`/`--positive`. The material limits are not
    /// enforced here, as the paper did not (1600 V_RMS is 48 kV/cm on the ESC).
    #[arg(long)]
    pub table2: bool,

    /// Draw a figure (.svg or .png): the profile; with --trade-study Figs 3-7 of the
    /// paper; with --table2 c against V_RMS.
    #[arg(long, value_name = "FILE")]
    pub plot: Option<PathBuf>,

    /// Print the result as JSON on stdout instead of the text report.
    #[arg(long)]
    pub json: bool,

    /// Write a CSV file: the profile (x_mm, w_um), the trade study, or Table 2.
    #[arg(short = 'o', long = "out", alias = "output", value_name = "FILE")]
    pub output: Option<PathBuf>,

    /// Number of profile points across the beam, printed and written (>= 2).
    #[arg(long, default_value_t = 21, value_parser = clap::value_parser!(u32).range(2..=100_000))]
    pub points: u32,

    /// Gauss-Legendre panels of the Eq 5 quadrature (the result does not depend on it).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub panels: u32,

    /// Use the paper's left Riemann sum with N subintervals instead of Gauss-Legendre
    /// (the paper used 1000).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub riemann: Option<u32>,

    /// Allow drives beyond the depoling field or dielectric strength (results are then
    /// for a material that would in fact fail).
    #[arg(long)]
    pub allow_over_limit: bool,
}

/// Everything a mode needs.
pub(crate) struct Inputs {
    pub db: MaterialDb,
    pub geometry: Geometry,
    pub settings: Settings,
    pub convention: VoltageConvention,
    pub sources: Vec<PathBuf>,
}

impl Inputs {
    pub fn hybas(&self, args: &HybasArgs) -> Result<Hybas<'_>> {
        let neg = self
            .db
            .get(&args.negative)
            .map_err(|e| anyhow!("--negative: {e}"))?;
        let pos = self
            .db
            .get(&args.positive)
            .map_err(|e| anyhow!("--positive: {e}"))?;
        Hybas::new(&self.geometry, neg, pos).map_err(|e| {
            anyhow!(
                "--negative {} --positive {}: {e}",
                args.negative,
                args.positive
            )
        })
    }

    pub fn input_paths(&self) -> Vec<&Path> {
        self.sources.iter().map(PathBuf::as_path).collect()
    }
}

/// Run `piezoctl hybas`.
pub fn run(args: &HybasArgs) -> Result<()> {
    let msrc = hybas_file::source(
        args.materials.as_deref(),
        hybas_file::DEFAULT_MATERIALS,
        "materials.toml",
    )?;
    let gsrc = hybas_file::source(
        args.geometry.as_deref(),
        hybas_file::DEFAULT_GEOMETRY,
        "geometry.toml",
    )?;
    let db = hybas_file::materials(&msrc)?;
    let geometry = hybas_file::geometry(&gsrc)?;
    let quadrature = match args.riemann {
        Some(n) => Quadrature::LeftRiemann {
            subintervals: n as usize,
        },
        None => Quadrature::GaussLegendre {
            panels: args.panels as usize,
            order: 12,
        },
    };
    let settings = Settings {
        quadrature,
        enforce_limits: !(args.allow_over_limit || args.table2),
        ..Settings::default()
    };
    let sources = [msrc.path, gsrc.path].into_iter().flatten().collect();
    let inputs = Inputs {
        db,
        geometry,
        settings,
        convention: args.convention.into(),
        sources,
    };
    if let Some(p) = &args.plot {
        let ext = p
            .extension()
            .map(|e| e.to_string_lossy().to_ascii_lowercase())
            .unwrap_or_default();
        if ext != "svg" && ext != "png" {
            bail!(
                "--plot {}: unknown extension '{ext}', expected .svg or .png",
                p.display()
            );
        }
    }
    if args.trade_study {
        study::trade(args, &inputs)
    } else if args.table2 {
        study::table2(args, &inputs)
    } else {
        single(args, &inputs)
    }
}

fn single(args: &HybasArgs, inputs: &Inputs) -> Result<()> {
    let h = inputs.hybas(args)?;
    let drive = Drive {
        v_rms: args.voltage,
        active: args.active.into(),
        convention: inputs.convention,
    };
    let sol = h.solve(&drive, &inputs.settings).map_err(|e| match e {
        hybas::HybasError::OverLimit { .. } => {
            anyhow!("--voltage: {e} (--allow-over-limit computes it anyway)")
        }
        e => anyhow!("--voltage {} V_RMS: {e}", drive.v_rms),
    })?;
    let profile = sol.profile(args.points as usize);
    if args.json {
        let v = serde_json::json!({
            "negative": h.negative,
            "positive": h.positive,
            "drive": drive,
            "solution": sol,
            "profile": profile.iter().map(|(x, w)| [x * 1e3, w * 1e6]).collect::<Vec<_>>(),
            "profile_units": ["mm", "um"],
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        let s = &sol.strains;
        let mut out = std::io::stdout().lock();
        writeln!(
            out,
            "HYBAS: {} (ESC) + {} (EAP), {} active, {} V_RMS ({:.1} V into Eq 8, {} convention)",
            h.negative.name,
            h.positive.name,
            match drive.active {
                Active::Esc => "ESC only",
                Active::Eap => "EAP only",
                Active::Both => "both",
            },
            drive.v_rms,
            s.v_applied_v,
            match inputs.convention {
                VoltageConvention::Peak => "peak",
                VoltageConvention::Rms => "RMS",
            }
        )?;
        writeln!(out, "  clamping ratio k       {:.4}", s.clamping_ratio)?;
        writeln!(out, "  ESC strain             {:.5e}", s.esc)?;
        writeln!(out, "  EAP free strain        {:.5e}", s.eap_free)?;
        writeln!(out, "  EAP effective strain   {:.5e}", s.eap_effective)?;
        writeln!(out, "  excess strain          {:.5e}", s.excess)?;
        writeln!(
            out,
            "  L0, Ld                 {:.6} mm, {:.6} mm",
            sol.l0_m * 1e3,
            sol.ld_m * 1e3
        )?;
        writeln!(out, "  c                      {:.6e} 1/m^3", sol.c_per_m3)?;
        writeln!(out, "  w_max                  {:.4} um", sol.w_max_m * 1e6)?;
        writeln!(
            out,
            "  Eq 5 residual          {:.1e} ({}, {} evaluations)",
            sol.residual,
            crate::render::words(&sol.status),
            sol.iterations
        )?;
        writeln!(out, "  profile:   x (mm)     w (um)")?;
        for (x, w) in &profile {
            writeln!(out, "          {:>8.4} {:>10.4}", x * 1e3, w * 1e6)?;
        }
    }
    if let Some(path) = &args.output {
        write_atomic(path, &inputs.input_paths(), |w| {
            let mut c = csv::Writer::from_writer(w);
            c.write_record(["x_mm", "w_um"])?;
            for (x, y) in &profile {
                c.write_record([format!("{:.9}", x * 1e3), format!("{:.9}", y * 1e6)])?;
            }
            c.flush()?;
            Ok(())
        })?;
    }
    if let Some(path) = &args.plot {
        figures::profile(path, &h, &drive, &sol)?;
    }
    Ok(())
}
