//! The four designs of `piezoctl tune`: each returns the controller, its name and
//! source note, the text printed before the report and the method's own report.

use anyhow::{Result, bail};
use control::report::LoopAnalysis;
use control::rootlocus::NoCriticalPoint;
use control::tuning::ise::{IseOptions, IseReport, IseStructure, VoltageCheck};
use control::tuning::ms::{MsOptions, MsReport, MsStatus, MsStructure};
use control::tuning::{ise, ms, zn};
use control::{AntiWindup, ControlError, DerivativeOn, Pid};
use plant::Frf;

use super::text::{ise_text, zn_text};
use super::{DerivArg, Method, Structure, TuneArgs, dc_sign, structure_name, tf_for, with_aw};
use crate::args::loops::{self, LoopPlant};
use piezo_io::controller_file;

/// A design and what it found.
pub(super) struct Design {
    pub pid: Pid,
    pub name: String,
    pub source: String,
    /// Printed before the report.
    pub text: String,
    pub zn: Option<zn::ZnReport>,
    /// The thesis's printed ZN-PI analysed beside the design (zn).
    pub zn_thesis: Option<LoopAnalysis>,
    /// Unconstrained and constrained optima (ise).
    pub ise: Option<(IseReport, IseReport)>,
    pub ms: Option<MsReport>,
}

impl Design {
    fn new(pid: Pid, name: String, source: String, text: String) -> Design {
        Design {
            pid,
            name,
            source,
            text,
            zn: None,
            zn_thesis: None,
            ise: None,
            ms: None,
        }
    }
}

/// Design the controller by `args.method` (`frf`: the measured response, for ms).
pub(super) fn design(args: &TuneArgs, lp: &LoopPlant, frf: Option<&Frf>) -> Result<Design> {
    let mut text = String::new();
    Ok(match args.method {
        Method::Zn => run_zn(args, lp)?,
        Method::Ise => {
            let (p, free, cons) = run_ise(args, lp, &mut text)?;
            let mut d = Design::new(
                p,
                format!(
                    "ISE-optimal {}{}",
                    structure_name(args.structure),
                    if args.unconstrained {
                        " (unconstrained)"
                    } else {
                        " (right-signed, within the voltage limits)"
                    }
                ),
                format!(
                    "piezoctl tune --method ise on {}: exact ISE of a {} um step via the Lyapunov equation",
                    lp.spec.source_name, args.common.step
                ),
                text,
            );
            d.ise = Some((free, cons));
            d
        }
        Method::Ms => {
            let (p, r) = run_ms(args, lp, frf, &mut text)?;
            let mut d = Design::new(
                p,
                format!(
                    "Ms/Mt-constrained {} (Ms {}, Mt {})",
                    structure_name(args.structure),
                    args.ms,
                    args.mt
                ),
                format!(
                    "piezoctl tune --method ms on {}: max ki s.t. |S| <= {}, |T| <= {} \
                     (Hast, Astrom, Bernhardsson, Boyd, ECC 2013)",
                    args.frf
                        .first()
                        .map_or(lp.spec.source_name.clone(), |p| p.display().to_string()),
                    args.ms,
                    args.mt
                ),
                text,
            );
            d.ms = Some(r);
            d
        }
        Method::Manual => Design::new(
            run_manual(args)?,
            "manual".to_string(),
            "piezoctl tune --method manual".to_string(),
            text,
        ),
        Method::NotchPi | Method::IrcPi | Method::PpfPi => {
            bail!(
                "--method {:?}: a damping design, run by tune's damping module",
                args.method
            )
        }
    })
}

fn run_zn(args: &TuneArgs, lp: &LoopPlant) -> Result<Design> {
    let hp = lp.rig.hp();
    let z =
        zn::zn(&hp, tf_for(args, false)).map_err(|e| anyhow::anyhow!(zn_not_applicable(lp, &e)))?;
    let text = zn_text(&z);
    let rule = match args.structure {
        Structure::P => z.p,
        Structure::Pi => z.pi,
        Structure::Pid => z.pid,
        Structure::PiD => bail!("Table 5.2 has P, PI and PID rules, not PI-D"),
    };
    let thesis = with_aw(z.thesis_printed);
    let zn_thesis = loops::analyze(
        lp,
        Some(("ZN-PI, thesis Eq 5.6 as printed", thesis)),
        None,
        &args.common,
    )?;
    let mut d = if args.thesis_variant {
        Design::new(
            thesis,
            "ZN-PI, thesis Eq 5.6 as printed".to_string(),
            "thesis Eq 5.6: C(s) = 0.864 + 2894/s".to_string(),
            text,
        )
    } else {
        Design::new(
            with_aw(rule),
            format!("ZN-{} (thesis Table 5.2)", structure_name(args.structure)),
            format!(
                "piezoctl tune --method zn on {}: Kcr and Pcr from the first root-locus crossing",
                lp.spec.source_name
            ),
            text,
        )
    };
    d.zn = Some(z);
    d.zn_thesis = Some(zn_thesis);
    Ok(d)
}

/// What to say when Ziegler-Nichols does not apply to `lp`: the library's reason, with
/// the plant file's name and what to do about it.
fn zn_not_applicable(lp: &LoopPlant, e: &ControlError) -> String {
    let alone = if lp.rig.amplifier {
        ""
    } else {
        " (the actuator alone)"
    };
    let ControlError::NoCriticalPoint(why @ NoCriticalPoint::NoPositiveCrossing { dc_gain, .. }) =
        e
    else {
        return format!(
            "Ziegler-Nichols does not apply to {}{alone}: {e}",
            lp.spec.source_name
        );
    };
    // The loop H P is stable but no positive gain puts poles on the imaginary axis above
    // 0 Hz. The actuator alone (thesis G H) has an infinite gain margin for K > 0; the
    // critical point of the thesis's Table 5.2 comes from the amplifier's poles (A G H,
    // Eq 5.3). The sensor's sign is named only when the DC loop gain is negative.
    let mut s = format!(
        "Ziegler-Nichols does not apply to {}{alone}: no positive gain K puts closed-loop poles \
         of 1 + K H P on the imaginary axis at a frequency above 0, so there is no critical \
         gain and period",
        lp.spec.source_name,
    );
    match dc_gain.filter(|g| *g < 0.0) {
        Some(dc) => {
            s.push_str(&format!(
                "; the DC loop gain H P(0) = {dc:.4} is negative (positive feedback at DC: a \
                 real closed-loop pole enters the right half plane at K = {:.4}): check the \
                 sign of the sensor gain (H = {})",
                -1.0 / dc,
                lp.spec.sensor_gain
            ));
            if let Some(c) = why.reversed_crossing() {
                s.push_str(&format!(
                    "; with the sign reversed the locus would cross at K = {:.4}, {:.1} Hz",
                    -c.gain, c.f_hz
                ));
            }
        }
        None if !lp.rig.amplifier => {
            s.push_str(
                ": the gain margin is infinite for K > 0, as it is for the actuator alone \
                 (G H; thesis: P control K = 1 on G H, GM inf), and the critical point of \
                 Table 5.2 comes from the amplifier's poles (A G H, Eq 5.3)",
            );
            if lp.spec.amplifier.is_some() {
                s.push_str("; drop --no-amplifier to include the file's [amplifier]");
            } else {
                s.push_str(
                    "; add the amplifier to the plant file as an [amplifier] table (format in \
                     data/plant/thesis.toml), or tune the actuator alone with another method, \
                     e.g. --method ms",
                );
            }
        }
        None => s.push_str(
            " (the gain margin is infinite for K > 0); use another method, e.g. --method ms",
        ),
    }
    s
}

fn run_ise(
    args: &TuneArgs,
    lp: &LoopPlant,
    text: &mut String,
) -> Result<(Pid, IseReport, IseReport)> {
    let h = lp.spec.sensor_gain;
    let structure = match args.structure {
        Structure::Pi => IseStructure::Pi,
        Structure::Pid => IseStructure::Pid {
            tf_s: tf_for(args, false),
        },
        Structure::PiD => IseStructure::PiD {
            tf_s: tf_for(args, true),
        },
        Structure::P => bail!(
            "--method ise needs integral action: use --structure pi, pid or pi-d (a P \
             controller leaves a steady-state error and an infinite ISE)"
        ),
    };
    // Start from the ZN-PI where ZN applies (a stabilising, right-signed start).
    let start = zn::zn(&lp.rig.hp(), 0.0).ok().map(|z| z.pi);
    let base = IseOptions {
        structure,
        start,
        ..Default::default()
    };
    let free = ise::ise(&lp.rig.p_ss, h, &base)?;
    let cfg = lp.rig.loop_config(args.common.ts_s());
    let cons = ise::ise(
        &lp.rig.p_ss,
        h,
        &IseOptions {
            sign_constraint: true,
            voltage: Some(VoltageCheck {
                cfg,
                step_um: args.common.step,
                duration_s: args.common.duration.unwrap_or(0.05),
            }),
            ..base
        },
    )?;
    text.push_str(&ise_text("unconstrained ISE optimum", &free));
    text.push_str(&ise_text(
        &format!(
            "constrained ISE optimum (right-signed gains, limits {}..{} V for a {} um step)",
            lp.spec.operating_v.0, lp.spec.operating_v.1, args.common.step
        ),
        &cons,
    ));
    let chosen = if args.unconstrained { &free } else { &cons };
    Ok((with_aw(chosen.pid), free, cons))
}

fn run_ms(
    args: &TuneArgs,
    lp: &LoopPlant,
    frf: Option<&Frf>,
    text: &mut String,
) -> Result<(Pid, MsReport)> {
    let structure = match args.structure {
        Structure::Pi => MsStructure::Pi,
        Structure::Pid => MsStructure::Pid {
            tf_s: tf_for(args, false),
        },
        other => bail!(
            "--method ms designs pi or pid, not {}",
            structure_name(other).to_lowercase()
        ),
    };
    let opts = MsOptions {
        ms: args.ms,
        mt: args.mt,
        structure,
        sign_constraint: args.sign_constraint,
        ..Default::default()
    };
    let hp = lp.rig.p.scaled(lp.spec.sensor_gain);
    let r = match frf {
        Some(f) => ms::ms_design_frf(f, &opts)?,
        None => ms::ms_design(&hp, &opts)?,
    };
    if let MsStatus::Infeasible(why) = &r.status {
        bail!(
            "the bounds Ms <= {} and Mt <= {} cannot be met by a {} controller with \
             integral action on this plant: {why}",
            args.ms,
            args.mt,
            structure_name(args.structure)
        );
    }
    text.push_str(&format!(
        "Ms/Mt design ({}): Ms <= {}, Mt <= {}; {} after {} linear programs on {} frequencies; \
         achieved Ms {:.4}, Mt {:.4}{}\n",
        if !args.frf.is_empty() {
            "from the measured frequency response"
        } else {
            "from the model"
        },
        args.ms,
        args.mt,
        crate::render::words(&r.status),
        r.iterations,
        r.grid_points,
        r.ms_achieved,
        r.mt_achieved,
        // Against the model's H P, the loop that the report analyses (the design from
        // --frf signs its gains by the data's DC sign, which may differ).
        match dc_sign(&hp).map(|sg| ms::wrong_sign(&r.pid, sg)) {
            Some(w) if !w.is_empty() => format!(
                "; wrong-signed gains (against the sign of the model's H P(0)): {}",
                w.join(", ")
            ),
            Some(_) => String::new(),
            None if !r.wrong_sign.is_empty() => {
                format!("; wrong-signed gains: {}", r.wrong_sign.join(", "))
            }
            None => String::new(),
        }
    ));
    Ok((with_aw(r.pid), r))
}

fn run_manual(args: &TuneArgs) -> Result<Pid> {
    if let Some(c) = &args.controller {
        let src = controller_file::controller_source(c)?;
        let spec = controller_file::load_controller(&src)?;
        spec.check_rate(args.common.ts_s(), "--rate")?;
        return Ok(spec.pid);
    }
    if args.kp.is_none() && args.ki.is_none() && args.kd.is_none() {
        bail!("--method manual needs gains (--kp, --ki, --kd) or --controller FILE");
    }
    let on_meas = args.derivative_on == DerivArg::Measurement;
    let p = Pid {
        kp: args.kp.unwrap_or(0.0),
        ki: args.ki.unwrap_or(0.0),
        kd: args.kd.unwrap_or(0.0),
        tf_s: if args.kd.unwrap_or(0.0) != 0.0 {
            tf_for(args, on_meas)
        } else {
            0.0
        },
        derivative_on: if on_meas {
            DerivativeOn::Measurement
        } else {
            DerivativeOn::Error
        },
        anti_windup: AntiWindup::Clamping,
    };
    p.validate()?;
    Ok(p)
}
