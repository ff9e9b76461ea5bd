//! `piezoctl export`'s C header: the sections of `Cr` and `Cy` in double and in Q2.29
//! ([`control::controller::fixed`]), with a step function in direct form II transposed
//! (scipy's `sosfilt`), and the quantisation error stated in a comment.

use control::controller::fixed::{FixedSos, GAIN_FRAC_BITS, Q_FRAC_BITS};
use control::controller::{DiscreteController, Section, Sos};

/// Both cascades in fixed point.
#[derive(Debug, Clone)]
pub struct FixedLaw {
    /// `Cr`.
    pub cr: FixedSos,
    /// `Cy`.
    pub cy: FixedSos,
}

/// A cascade with at least one section (a pure gain gets an identity section, so that
/// no C array is empty).
fn padded(s: &Sos) -> Sos {
    let mut s = s.clone();
    if s.sections.is_empty() {
        s.sections.push(Section {
            b: [1.0, 0.0, 0.0],
            a: [1.0, 0.0, 0.0],
        });
    }
    s
}

/// The law's fixed-point form (refused when a coefficient is outside Q2.29).
pub fn fixed_law(d: &DiscreteController) -> control::Result<FixedLaw> {
    Ok(FixedLaw {
        cr: FixedSos::of(&padded(&d.cr))?,
        cy: FixedSos::of(&padded(&d.cy))?,
    })
}

fn rows_f64(s: &Sos) -> String {
    s.sections
        .iter()
        .map(|x| {
            format!(
                "    {{{:.17e}, {:.17e}, {:.17e}, {:.17e}, {:.17e}}}",
                x.b[0], x.b[1], x.b[2], x.a[1], x.a[2]
            )
        })
        .collect::<Vec<_>>()
        .join(",\n")
}

fn rows_q(f: &FixedSos) -> String {
    f.sections
        .iter()
        .map(|r| format!("    {{{}, {}, {}, {}, {}}}", r[0], r[1], r[2], r[3], r[4]))
        .collect::<Vec<_>>()
        .join(",\n")
}

/// The header's text for the law `d` of controller `name`.
pub fn c_header(name: &str, d: &DiscreteController, f: &FixedLaw) -> String {
    let (cr, cy) = (padded(&d.cr), padded(&d.cy));
    let clean: String = name
        .chars()
        .map(|c| if c == '*' || c == '/' { ' ' } else { c })
        .collect();
    let mut s = String::new();
    s += &format!(
        "/* piezoctl export: {clean}\n * u_k = Cr(z) r_k - Cy(z) y_k at Ts = {:e} s ({:.3} Hz): r the reference, y the\n * measurement (um, sensor frame), u the command (V) before the loop's limits.\n",
        d.ts_s,
        1.0 / d.ts_s
    );
    s += " * Sections: rows {b0, b1, b2, a1, a2} (a0 = 1), direct form II transposed (scipy's\n * sosfilt), the gain on the input.\n";
    s += &format!(
        " * Fixed point: coefficients in Q2.{Q_FRAC_BITS} (int32, value = q / 2^{Q_FRAC_BITS}, range [-4, 4));\n * each gain as a Q1.{GAIN_FRAC_BITS} mantissa times 2^exp. Quantisation error:\n"
    );
    for (k, x) in [("Cr", &f.cr), ("Cy", &f.cy)] {
        s += &format!(
            " *   {k}: max coefficient error {:.3e}, max pole shift {:.3e}, max |H| change {:.3e}\n",
            x.max_coefficient_error, x.max_pole_shift, x.max_response_change
        );
    }
    s += " */\n#ifndef PIEZOCTL_CONTROLLER_H\n#define PIEZOCTL_CONTROLLER_H\n\n#include <stdint.h>\n\n";
    s += &format!("#define PZ_TS_S {:.17e}\n", d.ts_s);
    s += &format!(
        "#define PZ_CR_N {}\n#define PZ_CY_N {}\n",
        cr.sections.len(),
        cy.sections.len()
    );
    s += &format!(
        "#define PZ_Q_FRAC_BITS {Q_FRAC_BITS}\n#define PZ_GAIN_FRAC_BITS {GAIN_FRAC_BITS}\n\n"
    );
    s += &format!("static const double pz_cr_gain = {:.17e};\n", cr.gain);
    s += &format!(
        "static const double pz_cr_sos[PZ_CR_N][5] = {{\n{}\n}};\n",
        rows_f64(&cr)
    );
    s += &format!("static const double pz_cy_gain = {:.17e};\n", cy.gain);
    s += &format!(
        "static const double pz_cy_sos[PZ_CY_N][5] = {{\n{}\n}};\n\n",
        rows_f64(&cy)
    );
    for (k, x) in [("cr", &f.cr), ("cy", &f.cy)] {
        let n = if k == "cr" { "PZ_CR_N" } else { "PZ_CY_N" };
        s += &format!(
            "static const int32_t pz_{k}_gain_q = {};\nstatic const int pz_{k}_gain_exp = {};\n",
            x.gain_mantissa, x.gain_exp
        );
        s += &format!(
            "static const int32_t pz_{k}_sos_q[{n}][5] = {{\n{}\n}};\n",
            rows_q(x)
        );
    }
    s += r#"
/* One sample of a cascade: state z[n][2] zero at rest. */
static inline double pz_sos_step(const double sos[][5], int n, double gain,
                                 double z[][2], double x) {
    double w = gain * x;
    for (int i = 0; i < n; i++) {
        double y = sos[i][0] * w + z[i][0];
        z[i][0] = sos[i][1] * w - sos[i][3] * y + z[i][1];
        z[i][1] = sos[i][2] * w - sos[i][4] * y;
        w = y;
    }
    return w;
}

/* The law's state, zero at rest. */
typedef struct {
    double zr[PZ_CR_N][2];
    double zy[PZ_CY_N][2];
} pz_state;

/* One controller sample: the command from the reference r and the measurement y. */
static inline double pz_step(pz_state *s, double r, double y) {
    return pz_sos_step(pz_cr_sos, PZ_CR_N, pz_cr_gain, s->zr, r)
         - pz_sos_step(pz_cy_sos, PZ_CY_N, pz_cy_gain, s->zy, y);
}

#endif /* PIEZOCTL_CONTROLLER_H */
"#;
    s
}
