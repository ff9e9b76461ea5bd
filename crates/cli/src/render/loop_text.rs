//! The loop report as text: controller forms, margins, step metrics.

use control::Pid;
use control::margins::Margins;
use control::report::{LoopReport, StepReport};
use control::sampled::margins::{SampledMargins, fmt_abs};
use control::stepinfo::StepInfo;
use plant::Mode;

pub(super) fn opt_s(v: Option<f64>, scale: f64, unit: &str) -> String {
    v.map_or("-".into(), |x| format!("{:.4} {unit}", x * scale))
}

/// The controller in both forms, one line each.
pub fn controller_lines(pid: &Pid) -> String {
    let mut s = format!(
        "  parallel: C(s) = {:.6} + {:.6}/s{}  (kp V/um, ki V/(um s), kd V s/um)\n",
        pid.kp,
        pid.ki,
        if pid.kd != 0.0 {
            format!(
                " + {:.6e} s/({:.3e} s + 1) on the {}",
                pid.kd,
                pid.tf_s,
                match pid.derivative_on {
                    control::DerivativeOn::Error => "error",
                    control::DerivativeOn::Measurement => "measurement",
                }
            )
        } else {
            String::new()
        }
    );
    match pid.standard() {
        Some(st) => s.push_str(&format!(
            "  standard: C(s) = {:.6} (1 + 1/({} s) + {:.4e} s)\n",
            st.k,
            st.ti_s.map_or("inf".into(), |t| format!("{t:.4e}")),
            st.td_s
        )),
        None => s.push_str("  standard: none (kp = 0: pure integral/derivative action)\n"),
    }
    s
}

/// The text report a person reads.
pub fn print_report(r: &LoopReport) -> String {
    let mut s = String::new();
    let p = &r.plant;
    s.push_str(&format!("plant: {} ({})\n", p.name, p.source));
    s.push_str(&format!(
        "  {} poles, {} zeros, sensor gain H = {}{}{}\n",
        p.poles.len(),
        p.zeros.len(),
        p.sensor_gain,
        if p.amplifier {
            ", amplifier x actuator"
        } else {
            ", actuator alone"
        },
        if p.stable { "" } else { ", UNSTABLE" }
    ));
    s.push_str("  poles and zeros (thesis Table 4.2):\n");
    s.push_str("    kind   location (rad/s)                 f (Hz)      damping\n");
    for (kind, list) in [("pole", &p.poles), ("zero", &p.zeros)] {
        for m in list.iter().filter(|m| m.im >= 0.0) {
            let loc = if m.im != 0.0 {
                format!("{:.1} +- {:.1}i", m.re, m.im)
            } else {
                format!("{:.1}", m.re)
            };
            s.push_str(&format!(
                "    {kind}   {loc:<32} {:<11.1} {:.4}\n",
                m.f_hz, m.damping
            ));
        }
    }
    if let Some(w) = r.unstable_plant_warning() {
        s.push_str(&format!("  warning: {w}\n"));
    }
    if let (Some(g), Some(db)) = (p.dc_gain_um_per_v, p.dc_gain_db) {
        s.push_str(&format!("  DC gain: H P(0) = {g:.5} um/V ({db:.2} dB)\n"));
    }
    match &r.controller {
        Some(c) => {
            s.push_str(&format!("controller: {}\n", c.name));
            s.push_str(&controller_lines(&c.pid));
        }
        None => s.push_str("controller: unit proportional gain (K = 1)\n"),
    }
    s.push_str(&format!(
        "loop: {}{}\n",
        r.cut_description,
        if r.from_measured_frf {
            " (measured frequency response)"
        } else {
            ""
        }
    ));
    let m = &r.margins;
    s.push_str(&margins_text(m));
    if !r.root_locus.is_empty() {
        s.push_str("root locus 1 + K L = 0, imaginary-axis crossings:\n");
        for c in &r.root_locus {
            s.push_str(&format!(
                "    K = {:<12.5} at {:>10.2} Hz{}\n",
                c.gain,
                c.f_hz,
                c.period_s
                    .map_or(" (real pole through the origin)".into(), |p| format!(
                        "  (period {:.4} ms)",
                        p * 1e3
                    ))
            ));
        }
    }
    if let Some(sm) = &r.sampled {
        s.push_str(&sampled_text(sm));
    }
    if let Some(st) = &r.step {
        s.push_str(&step_text(st));
    }
    if let Some(why) = r.instability() {
        s.push_str(&format!("verdict: UNSTABLE LOOP: {why}\n"));
    } else if r.sampled.is_some() {
        s.push_str("verdict: the sampled loop is stable\n");
    }
    s
}

/// The sampled loop's z-domain figures as text.
pub fn sampled_text(m: &SampledMargins) -> String {
    let mut s = format!(
        "sampled loop as it runs (ZOH plant, discrete law, Ts = {} us; z domain up to Nyquist {:.0} Hz):\n",
        m.ts_s * 1e6,
        m.nyquist_hz
    );
    if m.gain_crossovers.is_empty() {
        s.push_str("  gain crossovers (|L| = 1): none (phase margin infinite)\n");
    } else {
        s.push_str("  gain crossovers (|L| = 1):\n");
        for g in &m.gain_crossovers {
            let c = &g.crossover;
            s.push_str(&format!(
                "    {:>12.3} Hz  phase margin {:>8.2} deg  delay margin {:.4e} s ({:.3} samples)\n",
                c.f_hz, c.phase_margin_deg, c.delay_margin_s, g.delay_margin_samples
            ));
        }
    }
    if m.phase_crossovers.is_empty() {
        s.push_str("  phase crossovers (L real < 0): none (gain margin infinite)\n");
    } else {
        s.push_str("  phase crossovers (L real < 0):\n");
        for g in &m.phase_crossovers {
            s.push_str(&format!(
                "    {:>12.3} Hz  gain margin {:>8.3} dB ({:.4})\n",
                g.f_hz, g.gain_margin_db, g.gain_margin
            ));
        }
    }
    s.push_str(&format!(
        "  margins: GM {}, PM {}, delay margin {}\n",
        m.gain_margin_db
            .zip(m.gain_margin_f_hz)
            .map_or("inf".into(), |(g, f)| format!("{g:.3} dB at {f:.2} Hz")),
        m.phase_margin_deg
            .zip(m.phase_margin_f_hz)
            .map_or("inf".into(), |(p, f)| format!("{p:.2} deg at {f:.3} Hz")),
        m.delay_margin_s.zip(m.delay_margin_samples).map_or(
            "- (closed loop unstable or no crossover)".into(),
            |(d, n)| format!("{d:.4e} s ({n:.3} samples)")
        )
    ));
    s.push_str(&format!(
        "  Ms = {:.4} ({:.2} dB) at {:.2} Hz; Mt = {:.4} ({:.2} dB) at {:.2} Hz\n",
        m.ms.value, m.ms.db, m.ms.f_hz, m.mt.value, m.mt.db, m.mt.f_hz
    ));
    match &m.critical {
        Some(c) => s.push_str(&format!(
            "  digital critical point of P control on H P_d: Kcr = {:.6} at {:.2} Hz\n",
            c.gain, c.f_hz
        )),
        None => s.push_str("  digital critical point of P control on H P_d: none\n"),
    }
    if !m.root_locus.is_empty() {
        s.push_str("  root locus 1 + K L(z) = 0, unit-circle crossings:\n");
        for c in &m.root_locus {
            s.push_str(&format!(
                "    K = {:<12.6} at {:>10.2} Hz\n",
                c.gain, c.f_hz
            ));
        }
    }
    let cl = &m.closed_loop;
    s.push_str(&format!(
        "  closed loop: {} (largest |z| = {})\n  poles |z| (f Hz):",
        if cl.stable { "stable" } else { "UNSTABLE" },
        fmt_abs(cl.max_abs)
    ));
    for p in cl.poles.iter().filter(|p| p.im >= 0.0) {
        s.push_str(&format!(" {} ({:.1});", fmt_abs(p.abs), p.f_hz));
    }
    s.push('\n');
    s
}

/// Margins as text.
pub fn margins_text(m: &Margins) -> String {
    let mut s = String::new();
    if m.gain_crossovers.is_empty() {
        s.push_str("gain crossovers (|L| = 1): none (phase margin infinite)\n");
    } else {
        s.push_str("gain crossovers (|L| = 1):\n");
        for g in &m.gain_crossovers {
            s.push_str(&format!(
                "    {:>12.3} Hz  phase margin {:>8.2} deg  delay margin {:.4e} s\n",
                g.f_hz, g.phase_margin_deg, g.delay_margin_s
            ));
        }
    }
    if m.phase_crossovers.is_empty() {
        s.push_str("phase crossovers (L real < 0): none (gain margin infinite)\n");
    } else {
        s.push_str("phase crossovers (L real < 0):\n");
        for g in &m.phase_crossovers {
            s.push_str(&format!(
                "    {:>12.3} Hz  gain margin {:>8.3} dB ({:.4})\n",
                g.f_hz, g.gain_margin_db, g.gain_margin
            ));
        }
    }
    s.push_str(&format!(
        "margins: GM {}, PM {}, delay margin {}\n",
        m.gain.map_or("inf".into(), |g| format!(
            "{:.3} dB at {:.2} Hz",
            g.gain_margin_db, g.f_hz
        )),
        m.phase.map_or("inf".into(), |g| format!(
            "{:.2} deg at {:.3} Hz",
            g.phase_margin_deg, g.f_hz
        )),
        m.delay_margin_s
            .map_or("-".into(), |d| format!("{d:.4e} s"))
    ));
    s.push_str(&format!(
        "  Ms = {:.4} ({:.2} dB) at {:.2} Hz (min |1 + L| = {:.4}); Mt = {:.4} ({:.2} dB) at {:.2} Hz\n",
        m.ms.value, m.ms.db, m.ms.f_hz, m.stability_margin.value, m.mt.value, m.mt.db, m.mt.f_hz
    ));
    match &m.closed_loop {
        Some(cl) => {
            s.push_str(&format!(
                "closed loop: {}; bandwidth {}; resonant peak {:.2} dB at {:.2} Hz\n",
                if cl.stable { "stable" } else { "UNSTABLE" },
                opt_s(m.bandwidth_hz, 1.0, "Hz"),
                m.mt.db,
                m.mt.f_hz
            ));
            let mut poles: Vec<&Mode> = cl.poles.iter().filter(|p| p.s.im >= 0.0).collect();
            poles.sort_by(|a, b| a.f_hz.total_cmp(&b.f_hz));
            s.push_str("  poles:");
            for p in poles {
                s.push_str(&format!(
                    " {:.4e}{}",
                    p.s.re,
                    if p.s.im != 0.0 {
                        format!(" +- {:.4e}i", p.s.im)
                    } else {
                        String::new()
                    }
                ));
                s.push(';');
            }
            s.push('\n');
        }
        None => s.push_str(&format!(
            "closed loop (from data): bandwidth {}; resonant peak {:.2} dB at {:.2} Hz\n",
            opt_s(m.bandwidth_hz, 1.0, "Hz"),
            m.mt.db,
            m.mt.f_hz
        )),
    }
    for w in &m.warnings {
        s.push_str(&format!("warning: {w}\n"));
    }
    s
}

/// Step metrics as text.
/// Overshoot, rise times and settling of a step, in the report's words.
fn step_figures(i: &StepInfo) -> String {
    format!(
        "overshoot {:.3} %, rise {} (10-90 %) / {} (0-90 %), settling {} ({} %), against \
         the final value {:.4} um",
        i.overshoot_pct,
        opt_s(i.rise_time_s, 1e3, "ms"),
        opt_s(i.rise_time_0_s, 1e3, "ms"),
        i.settling_time_s
            .map_or("does not settle within the run".into(), |x| {
                format!("{:.4} ms", x * 1e3)
            }),
        i.settling_pct,
        i.final_value,
    )
}

/// The converters the sampled step modelled, in words.
fn converters_text(st: &StepReport) -> String {
    let mut parts = Vec::new();
    if let Some(q) = st.dac {
        parts.push(format!("DAC step {:.3} V", q.lsb));
    }
    if let Some(q) = st.decoder {
        parts.push(format!("decoder step {:.1} nm", q.lsb * 1e3));
    }
    if let Some(q) = st.adc {
        parts.push(format!("ADC step {:.2} nm", q.lsb * 1e3));
    }
    if parts.is_empty() {
        "ideal converters".into()
    } else {
        parts.join(", ")
    }
}

pub fn step_text(st: &StepReport) -> String {
    let mut s = format!(
        "step of {} um, sampled-data loop (Ts {} us, limits {}..{} V, {}), {:.1} ms simulated:\n",
        st.step_um,
        st.ts_s * 1e6,
        st.u_limits_v.0,
        st.u_limits_v.1,
        converters_text(st),
        st.duration_s * 1e3
    );
    let m = &st.metrics;
    match &m.step {
        Some(i) => s.push_str(&format!("  {}\n", step_figures(i))),
        None => s.push_str("  no step metrics (the response does not move)\n"),
    }
    s.push_str(&format!(
        "  tracking error against the reference: steady-state error {:.3e} um, u in [{:.2}, {:.2}] V, saturated {:.1} % of samples\n",
        m.steady_state_error_um,
        m.u_min_v,
        m.u_max_v,
        100.0 * m.saturation_fraction
    ));
    match &st.continuous {
        Some(i) => s.push_str(&format!(
            "  continuous loop (no limits, no converters): {}\n",
            step_figures(i)
        )),
        None => s.push_str("  continuous loop: unstable or not computable, no step metrics\n"),
    }
    s
}
