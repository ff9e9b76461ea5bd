//! The HYBAS model of Appendix A: strains (Eqs 1, 6-8), the arc-length condition
//! (Eqs 4-5) solved for the shape constant `c`, and the profile (Eqs 2-3).
//!
//! ```text
//! Ld = L0 (1 + s_ESC)                           (Eq 1)  s_ESC = d31_ESC V / t_ESC  (Eq 8)
//! w(x) = c ((Ld/2)^2 - x^2)^2,  w_max = c Ld^4 / 16                     (Eqs 2, 3)
//! int sqrt(1 + w'^2) dx over [-Ld/2, Ld/2] = L0 (1 + s_EAP)             (Eq 5)
//! s_EAP = s0 / (1 + k),  s0 = d31_EAP V / t_EAP                         (Eqs 6, 8)
//! ```
//!
//! Eq 5 is posed on the *excess* length, `F(a) = (L0 (1 + s_EAP) - Ld) / Ld` with
//! `a = c Ld^3 / 2` (see [`crate::quadrature`]), and solved with a bracketing root finder,
//! so that excess strains of 1e-4 are resolved to ~14 digits. For small strains
//! `c^2 = 105 e / Ld^6` with `e` the excess strain.

use serde::{Deserialize, Serialize};

use crate::error::{HybasError, Result};
use crate::geometry::Geometry;
use crate::material::{Material, Role};
use crate::quadrature::{Quadrature, Rule, excess_strain};
use crate::root::{SolveStatus, brent};

/// What voltage Eq 8 uses for a drive given in V_RMS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VoltageConvention {
    /// The peak, `sqrt(2) V_RMS`: the displacement at the crest of the sine (the
    /// paper's convention, "940 V peak mandates 665 V_RMS").
    #[default]
    Peak,
    /// The RMS value itself.
    Rms,
}

impl VoltageConvention {
    /// Voltage that enters Eq 8, V.
    pub fn applied_v(self, v_rms: f64) -> f64 {
        match self {
            VoltageConvention::Peak => std::f64::consts::SQRT_2 * v_rms,
            VoltageConvention::Rms => v_rms,
        }
    }
}

/// Which components are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Active {
    /// The negative strain component (ESC) only.
    Esc,
    /// The positive strain component (EAP) only.
    Eap,
    /// Both: the full HYBAS.
    Both,
}

impl Active {
    /// All three, in the order of Table 2.
    pub const ALL: [Active; 3] = [Active::Eap, Active::Esc, Active::Both];

    fn esc(self) -> bool {
        matches!(self, Active::Esc | Active::Both)
    }
    fn eap(self) -> bool {
        matches!(self, Active::Eap | Active::Both)
    }

    /// Label as in Table 2.
    pub fn label(self) -> &'static str {
        match self {
            Active::Esc => "ESC",
            Active::Eap => "EAP",
            Active::Both => "HYBAS",
        }
    }
}

/// The electrical drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Drive {
    /// Drive amplitude, V_RMS (>= 0; the paper's DC bias keeps the field positive).
    pub v_rms: f64,
    /// Which components are driven.
    pub active: Active,
    /// What voltage Eq 8 uses.
    pub convention: VoltageConvention,
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Quadrature of Eq 5.
    pub quadrature: Quadrature,
    /// Relative tolerance on the shape parameter (default 1e-14).
    pub rel_tol: f64,
    /// Function evaluations allowed to the root finder (default 200).
    pub max_iterations: usize,
    /// Refuse fields beyond a material's limit (default true).
    pub enforce_limits: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            quadrature: Quadrature::default(),
            rel_tol: 1e-14,
            max_iterations: 200,
            enforce_limits: true,
        }
    }
}

impl Settings {
    /// Check the values.
    pub fn validate(&self) -> Result<()> {
        if !(self.rel_tol.is_finite() && self.rel_tol > 0.0 && self.rel_tol < 0.1) {
            return Err(HybasError::BadSetting {
                name: "rel_tol",
                message: format!("must be in (0, 0.1), got {}", self.rel_tol),
            });
        }
        if self.max_iterations == 0 {
            return Err(HybasError::BadSetting {
                name: "max_iterations",
                message: "must be at least 1".into(),
            });
        }
        Rule::new(self.quadrature).map(|_| ())
    }
}

/// Strains of one drive.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Strains {
    /// Voltage entering Eq 8, V.
    pub v_applied_v: f64,
    /// ESC strain `s_ESC` (negative: contraction), Eq 8.
    pub esc: f64,
    /// Free EAP strain `s0`, Eq 8.
    pub eap_free: f64,
    /// Clamping ratio `k`, Eq 7.
    pub clamping_ratio: f64,
    /// Effective EAP strain `s0 / (1 + k)`, Eq 6.
    pub eap_effective: f64,
    /// Excess strain `e = L0 (1 + s_EAP) / Ld - 1 = (s_EAP - s_ESC) / (1 + s_ESC)`.
    pub excess: f64,
}

/// The solved shape.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Solution {
    /// Shape constant `c` of Eq 2, 1/m^3.
    pub c_per_m3: f64,
    /// Centre deflection `w_max = c Ld^4 / 16` (Eq 3), m.
    pub w_max_m: f64,
    /// Initial length `L0`, m.
    pub l0_m: f64,
    /// Dynamic length `Ld` (Eq 1), m.
    pub ld_m: f64,
    /// Length of the EAP, `L0 (1 + s_EAP)`, m (right side of Eq 5).
    pub eap_length_m: f64,
    /// The strains.
    pub strains: Strains,
    /// Relative residual of Eq 5, `(LHS - RHS) / RHS`.
    pub residual: f64,
    /// Function evaluations of the root finder.
    pub iterations: usize,
    /// Why the solve ended.
    pub status: SolveStatus,
}

impl Solution {
    /// Deflection `w(x)` (Eq 2), m, for `x` in m from the centre; 0 outside the beam.
    pub fn deflection_m(&self, x_m: f64) -> f64 {
        let h = 0.5 * self.ld_m;
        if x_m.abs() > h {
            return 0.0;
        }
        let q = h * h - x_m * x_m;
        self.c_per_m3 * q * q
    }

    /// `n >= 2` equally spaced points `(x_m, w_m)` across `[-Ld/2, Ld/2]`.
    pub fn profile(&self, n: usize) -> Vec<(f64, f64)> {
        let n = n.max(2);
        (0..n)
            .map(|i| {
                let x = -0.5 * self.ld_m + self.ld_m * i as f64 / (n - 1) as f64;
                (x, self.deflection_m(x))
            })
            .collect()
    }
}

/// The small-deflection closed form `c = sqrt(105 e / Ld^6)`, 1/m^3.
pub fn small_deflection_c(excess: f64, ld_m: f64) -> f64 {
    (105.0 * excess.max(0.0)).sqrt() / ld_m.powi(3)
}

/// The shape constant `c` (1/m^3) whose arc excess per unit length over `Ld` is
/// `excess` (Eq 5), with the root finder's report.
pub fn solve_excess(
    excess: f64,
    ld_m: f64,
    settings: &Settings,
) -> Result<(f64, usize, SolveStatus)> {
    settings.validate()?;
    if !(excess.is_finite() && excess >= 0.0) {
        return Err(HybasError::Unphysical(format!(
            "excess strain must be finite and >= 0, got {excess}"
        )));
    }
    if !(ld_m.is_finite() && ld_m > 0.0) {
        return Err(HybasError::Unphysical(format!(
            "dynamic length must be positive, got {ld_m} m"
        )));
    }
    if excess == 0.0 {
        return Ok((0.0, 0, SolveStatus::Converged));
    }
    let rule = Rule::new(settings.quadrature)?;
    let r = |a: f64| excess_strain(a, &rule) - excess;
    // g(u) <= u^2/2 makes F(a) <= 4 a^2 / 105: the small-deflection a is a lower bound.
    let lo = (105.0 * excess / 4.0).sqrt();
    let flo = r(lo);
    let mut hi = 1.25 * lo;
    let mut fhi = r(hi);
    let mut evals = 2;
    while fhi < 0.0 {
        hi *= 2.0;
        fhi = r(hi);
        evals += 1;
        if !hi.is_finite() || evals > 2000 {
            return Err(HybasError::Unphysical(format!(
                "no shape reaches the excess strain {excess}"
            )));
        }
    }
    let root = if flo >= 0.0 {
        crate::root::Root {
            x: lo,
            fx: flo,
            iterations: 0,
            status: SolveStatus::Converged,
        }
    } else {
        brent(
            r,
            lo,
            hi,
            flo,
            fhi,
            settings.rel_tol * lo,
            settings.max_iterations,
        )
    };
    Ok((
        2.0 * root.x / ld_m.powi(3),
        evals + root.iterations,
        root.status,
    ))
}

/// A HYBAS: geometry plus the two active materials.
#[derive(Debug, Clone, Copy)]
pub struct Hybas<'a> {
    /// Geometry (Table 1).
    pub geometry: &'a Geometry,
    /// The negative strain component material (in the ESC position).
    pub negative: &'a Material,
    /// The positive strain component material (in the EAP position).
    pub positive: &'a Material,
}

impl<'a> Hybas<'a> {
    /// Validate the geometry and materials and that each sits in a position it can take.
    pub fn new(
        geometry: &'a Geometry,
        negative: &'a Material,
        positive: &'a Material,
    ) -> Result<Self> {
        geometry.validate()?;
        for (m, role) in [(negative, Role::Negative), (positive, Role::Positive)] {
            m.validate()?;
            if m.role != role {
                return Err(HybasError::WrongRole {
                    material: m.id.clone(),
                    position: role.position(),
                    d31_pc_per_n: m.d31_pc_per_n,
                    expected: if role == Role::Negative { "< 0" } else { "> 0" },
                });
            }
        }
        Ok(Hybas {
            geometry,
            negative,
            positive,
        })
    }

    /// Check the peak field `sqrt(2) V_RMS / t` of each driven component against its
    /// material limit.
    pub fn check_limits(&self, drive: &Drive) -> Result<()> {
        let v_peak = std::f64::consts::SQRT_2 * drive.v_rms;
        let parts = [
            (drive.active.esc(), self.negative, &self.geometry.esc),
            (drive.active.eap(), self.positive, &self.geometry.active_eap),
        ];
        for (driven, m, layer) in parts {
            if !driven {
                continue;
            }
            let t_m = layer.thickness_um * 1e-6;
            let field = v_peak / t_m;
            if field > m.max_field_v_per_m() {
                return Err(HybasError::OverLimit {
                    material: m.name.clone(),
                    position: m.role.position(),
                    limit: m.limit.to_string(),
                    limit_kv_cm: m.max_field_kv_cm,
                    field_kv_cm: field * 1e-5,
                    v_rms: drive.v_rms,
                    v_peak,
                    thickness_um: layer.thickness_um,
                    max_v_rms: m.max_field_v_per_m() * t_m / std::f64::consts::SQRT_2,
                });
            }
        }
        Ok(())
    }

    /// Highest drive, V_RMS, that keeps both components within their limits.
    pub fn max_v_rms(&self) -> f64 {
        let g = self.geometry;
        let esc = self.negative.max_field_v_per_m() * g.esc.thickness_um * 1e-6;
        let eap = self.positive.max_field_v_per_m() * g.active_eap.thickness_um * 1e-6;
        esc.min(eap) / std::f64::consts::SQRT_2
    }

    /// Strains of `drive` (Eqs 1, 6-8); does not check limits.
    pub fn strains(&self, drive: &Drive) -> Result<Strains> {
        if !drive.v_rms.is_finite() || drive.v_rms < 0.0 {
            return Err(HybasError::NegativeVoltage(drive.v_rms));
        }
        let g = self.geometry;
        let v = drive.convention.applied_v(drive.v_rms);
        let esc = if drive.active.esc() {
            self.negative.d31_m_per_v() * v / (g.esc.thickness_um * 1e-6)
        } else {
            0.0
        };
        let eap_free = if drive.active.eap() {
            self.positive.d31_m_per_v() * v / (g.active_eap.thickness_um * 1e-6)
        } else {
            0.0
        };
        let k = g.clamping_ratio();
        let eap_effective = eap_free / (1.0 + k);
        if esc <= -1.0 {
            return Err(HybasError::Unphysical(format!(
                "ESC strain {esc} would shrink the actuator to nothing"
            )));
        }
        let excess = (eap_effective - esc) / (1.0 + esc);
        if excess < 0.0 {
            return Err(HybasError::NoBuckling {
                eap_strain: eap_effective,
                esc_strain: esc,
            });
        }
        Ok(Strains {
            v_applied_v: v,
            esc,
            eap_free,
            clamping_ratio: k,
            eap_effective,
            excess,
        })
    }

    /// Solve Eq 5 for `drive`.
    pub fn solve(&self, drive: &Drive, settings: &Settings) -> Result<Solution> {
        settings.validate()?;
        if settings.enforce_limits {
            self.check_limits(drive)?;
        }
        let strains = self.strains(drive)?;
        let l0 = self.geometry.l0_m();
        let ld = l0 * (1.0 + strains.esc);
        let (c, iterations, status) = solve_excess(strains.excess, ld, settings)?;
        let rule = Rule::new(settings.quadrature)?;
        let f = excess_strain(0.5 * c * ld.powi(3), &rule);
        // (Ld (1 + F) - Ld (1 + e)) / (Ld (1 + e))
        let residual = (f - strains.excess) / (1.0 + strains.excess);
        Ok(Solution {
            c_per_m3: c,
            w_max_m: c * ld.powi(4) / 16.0,
            l0_m: l0,
            ld_m: ld,
            eap_length_m: l0 * (1.0 + strains.eap_effective),
            strains,
            residual,
            iterations,
            status,
        })
    }
}

/// The paper's accuracy measure for a given `c` (1/m^3): `|LHS - RHS| / RHS` of Eq 5
/// in percent, with this solution's lengths.
pub fn percent_error(solution: &Solution, c_per_m3: f64, quadrature: Quadrature) -> Result<f64> {
    let rule = Rule::new(quadrature)?;
    let ld = solution.ld_m;
    let lhs_over_ld = 1.0 + excess_strain(0.5 * c_per_m3 * ld.powi(3), &rule);
    let rhs_over_ld = 1.0 + solution.strains.excess;
    Ok(100.0 * ((lhs_over_ld - rhs_over_ld) / rhs_over_ld).abs())
}

/// The interval of `c` (1/m^3) that a stopping rule `|LHS - RHS| / RHS < tol_pct %`
/// accepts around this solution: any search that stops by that rule ends inside it.
pub fn stopping_band(solution: &Solution, tol_pct: f64, settings: &Settings) -> Result<(f64, f64)> {
    let e = solution.strains.excess;
    let tol = tol_pct / 100.0;
    let lo = e - tol * (1.0 + e);
    let hi = e + tol * (1.0 + e);
    let c_lo = if lo > 0.0 {
        solve_excess(lo, solution.ld_m, settings)?.0
    } else {
        0.0
    };
    let c_hi = solve_excess(hi, solution.ld_m, settings)?.0;
    Ok((c_lo, c_hi))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::tests::table3;
    use crate::paper::TABLE2;

    fn solve(
        neg: &str,
        pos: &str,
        v_rms: f64,
        active: Active,
        conv: VoltageConvention,
    ) -> Solution {
        let db = table3();
        let g = Geometry::table1();
        let h = Hybas::new(&g, db.get(neg).unwrap(), db.get(pos).unwrap()).unwrap();
        let s = Settings {
            enforce_limits: false,
            ..Settings::default()
        };
        let d = Drive {
            v_rms,
            active,
            convention: conv,
        };
        h.solve(&d, &s).unwrap()
    }

    #[test]
    fn eap_only_200_vrms_follows_from_tables_1_and_3() {
        // Thesis Appendix A Table 2, computational model: c = 0.5591e6 / m^3.
        // s0 = 20 pC/N * sqrt(2) * 200 V / 16 um = 3.5355e-4, k = 3.3 (Table 1),
        // s_EAP = 8.2222e-5, c = 0.55847e6 / m^3 (scipy quad + brentq: 0.558470e6).
        let s = solve(
            "pzn-pt",
            "pvdf-uni",
            200.0,
            Active::Eap,
            VoltageConvention::Peak,
        );
        assert!((s.strains.eap_free - 3.535_533_9e-4).abs() < 1e-10);
        assert!((s.strains.eap_effective - 8.222_172e-5).abs() < 1e-10);
        assert!((s.c_per_m3 / (TABLE2[0].c_computational_1e6_per_m3 * 1e6) - 1.0).abs() < 0.01);
        assert_eq!(s.status, SolveStatus::Converged);
        assert!(s.residual.abs() < 1e-15);
        assert!((s.w_max_m - s.c_per_m3 * 5.5e-3f64.powi(4) / 16.0).abs() < 1e-18);
    }

    #[test]
    fn closed_form_agrees_at_small_strain() {
        for e in [1e-8, 1e-6, 1e-4] {
            let (c, _, st) = solve_excess(e, 5.5e-3, &Settings::default()).unwrap();
            assert_eq!(st, SolveStatus::Converged);
            let c0 = small_deflection_c(e, 5.5e-3);
            // The next term is O(e): c = c0 (1 + (some constant) e).
            assert!((c / c0 - 1.0).abs() < 2.0 * e, "e={e}: {c} vs {c0}");
            assert!(c > c0);
        }
    }

    #[test]
    fn peak_limit_is_665_vrms_and_is_named() {
        let db = table3();
        let g = Geometry::table1();
        let h = Hybas::new(&g, db.get("pzn-pt").unwrap(), db.get("pvdf-uni").unwrap()).unwrap();
        // 20 kV/cm * 470 um = 940 V peak = 664.68 V_RMS (Appendix A Sec 5).
        assert!((h.max_v_rms() - 940.0 / 2f64.sqrt()).abs() < 1e-9);
        let d = |v| Drive {
            v_rms: v,
            active: Active::Both,
            convention: VoltageConvention::Peak,
        };
        assert!(h.solve(&d(650.0), &Settings::default()).is_ok());
        let e = h
            .solve(&d(700.0), &Settings::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("positive depoling field of PZN-4.5%PT single crystal (20 kV/cm)"),
            "{e}"
        );
        assert!(e.contains("664.7 V_RMS"), "{e}");
        // EAP only: the polymer's dielectric strength governs (2560 V peak).
        let eap = Drive {
            active: Active::Eap,
            ..d(2000.0)
        };
        let e = h.solve(&eap, &Settings::default()).unwrap_err().to_string();
        assert!(e.contains("dielectric strength of Uni-axial PVDF"), "{e}");
    }

    #[test]
    fn zero_voltage_is_flat_and_negative_is_refused() {
        let s = solve(
            "hard-pzt",
            "pvdf-bi",
            0.0,
            Active::Both,
            VoltageConvention::Peak,
        );
        assert_eq!(s.c_per_m3, 0.0);
        assert_eq!(s.w_max_m, 0.0);
        let db = table3();
        let g = Geometry::table1();
        let h = Hybas::new(&g, db.get("hard-pzt").unwrap(), db.get("pvdf-bi").unwrap()).unwrap();
        let d = Drive {
            v_rms: -1.0,
            active: Active::Both,
            convention: VoltageConvention::Peak,
        };
        assert!(matches!(
            h.solve(&d, &Settings::default()),
            Err(HybasError::NegativeVoltage(_))
        ));
    }

    #[test]
    fn materials_in_the_wrong_position_are_refused() {
        let db = table3();
        let g = Geometry::table1();
        let e =
            Hybas::new(&g, db.get("pvdf-uni").unwrap(), db.get("pvdf-bi").unwrap()).unwrap_err();
        assert!(
            e.to_string()
                .contains("cannot be the negative strain (ESC) component"),
            "{e}"
        );
    }

    #[test]
    fn profile_is_symmetric_and_peaks_at_centre() {
        let s = solve(
            "pzn-pt",
            "pvdf-uni",
            650.0,
            Active::Both,
            VoltageConvention::Peak,
        );
        let p = s.profile(101);
        assert_eq!(p.len(), 101);
        assert!(p[0].1.abs() < 1e-20 && p[100].1.abs() < 1e-20);
        assert!((p[50].1 - s.w_max_m).abs() < 1e-15 * s.w_max_m);
        for i in 0..50 {
            assert!((p[i].1 - p[100 - i].1).abs() <= 1e-12 * s.w_max_m);
        }
    }

    #[test]
    fn paper_stopping_band_is_wide() {
        // At 200 V_RMS EAP only, 0.001 % of the length is 12 % of the excess strain.
        let s = solve(
            "pzn-pt",
            "pvdf-uni",
            200.0,
            Active::Eap,
            VoltageConvention::Peak,
        );
        let (lo, hi) = stopping_band(&s, 0.001, &Settings::default()).unwrap();
        assert!(lo < s.c_per_m3 && s.c_per_m3 < hi);
        assert!(hi / lo > 1.1);
        let p = percent_error(&s, lo, Quadrature::default()).unwrap();
        assert!((p - 0.001).abs() < 1e-9, "{p}");
    }
}
