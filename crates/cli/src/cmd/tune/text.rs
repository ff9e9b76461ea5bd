//! `piezoctl tune`'s text: the method's findings before the report.

use control::tuning::ise::{IseReport, IseStatus};
use control::tuning::zn;

pub(super) fn ise_text(label: &str, r: &IseReport) -> String {
    let mut s = format!(
        "{label}: kp {:.6}, ki {:.6}, kd {:.6e}; exact ISE {:.5e} um^2 s ({}, {} iterations)\n",
        r.pid.kp,
        r.pid.ki,
        r.pid.kd,
        r.ise_um2_s,
        crate::render::words(&r.status),
        r.iterations
    );
    if !r.wrong_sign.is_empty() {
        s.push_str(&format!(
            "  gains of the wrong sign: {}{}\n",
            r.wrong_sign.join(", "),
            if r.wrong_sign.iter().any(|g| g == "kp") && r.pid.kp != 0.0 {
                format!(
                    " (controller zero at s = {:.1} rad/s, in the right half plane)",
                    -r.pid.ki / r.pid.kp
                )
            } else {
                String::new()
            }
        ));
    }
    if r.status == IseStatus::Unbounded {
        s.push_str(
            "  the ISE keeps falling as the gains grow: the optimum is unbounded \
             (it lies at the search bound)\n",
        );
    }
    if let Some((lo, hi)) = r.voltage_range_v {
        s.push_str(&format!(
            "  admissible: sampled loop within the limits, u in [{lo:.2}, {hi:.2}] V\n"
        ));
    }
    s
}

pub(super) fn zn_text(z: &zn::ZnReport) -> String {
    let c = &z.critical;
    let mut s = format!(
        "Ziegler-Nichols critical point (first root-locus crossing for K > 0): Kcr = {:.5} at {:.2} Hz, Pcr = {:.5} ms\n",
        c.gain,
        c.f_hz,
        c.period_s.unwrap_or(f64::NAN) * 1e3
    );
    s.push_str("  every imaginary-axis crossing of 1 + K H P = 0:\n");
    for x in &z.crossings {
        s.push_str(&format!(
            "    K = {:<12.5} at {:>10.2} Hz\n",
            x.gain, x.f_hz
        ));
    }
    s.push_str("  thesis Table 5.2 on this critical point:\n");
    for (name, p) in [("P  ", &z.p), ("PI ", &z.pi), ("PID", &z.pid)] {
        let st = p.standard();
        s.push_str(&format!(
            "    {name}: K {:.5}, Ti {}, Td {}  (kp {:.5}, ki {:.2}, kd {:.4e})\n",
            p.kp,
            st.and_then(|x| x.ti_s)
                .map_or("inf".into(), |t| format!("{t:.4e} s")),
            st.map_or("0".into(), |x| format!("{:.4e} s", x.td_s)),
            p.kp,
            p.ki,
            p.kd
        ));
    }
    s.push_str(&format!("  note: {}\n", zn::THESIS_FORMS_NOTE));
    s
}
