//! The HYBAS geometry (thesis Appendix A, Table 1) and the clamping ratio (Eq 7).
//!
//! The clamping ratio of the EAP component is the axial stiffness of its inactive
//! layers over that of its active layer,
//! `k = sum_i n_i (E t b)_i / (E t b)_active` (Eq 7), with `b` the effective width.

use serde::{Deserialize, Serialize};

use crate::error::{HybasError, Result, positive};

fn one() -> u32 {
    1
}

/// One layer of the actuator (a row of Table 1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layer {
    /// What the layer is, e.g. `gold electrodes on EAP`.
    #[serde(default)]
    pub name: String,
    /// How many identical layers of this kind there are (default 1).
    #[serde(default = "one")]
    pub count: u32,
    /// Effective length, mm.
    pub length_mm: f64,
    /// Thickness, um.
    pub thickness_um: f64,
    /// Total width, mm.
    pub width_total_mm: f64,
    /// Effective width (the part that carries load or is electroded), mm.
    pub width_effective_mm: f64,
    /// Young's modulus, GPa.
    pub modulus_gpa: f64,
}

impl Layer {
    /// Axial stiffness per unit strain of one such layer, `E t b` in GPa um mm (= N).
    pub fn stiffness_n(&self) -> f64 {
        self.modulus_gpa * self.thickness_um * self.width_effective_mm
    }

    /// Check the dimensions and modulus; `item` names the layer in messages.
    pub fn validate(&self, item: &str) -> Result<()> {
        positive(item, "length_mm", self.length_mm, "mm")?;
        positive(item, "thickness_um", self.thickness_um, "um")?;
        positive(item, "width_total_mm", self.width_total_mm, "mm")?;
        positive(item, "width_effective_mm", self.width_effective_mm, "mm")?;
        positive(item, "modulus_gpa", self.modulus_gpa, "GPa")?;
        if self.width_effective_mm > self.width_total_mm * (1.0 + 1e-12) {
            return Err(HybasError::Inconsistent {
                item: item.to_string(),
                key: "width_effective_mm",
                message: format!(
                    "effective width {} mm exceeds the total width {} mm",
                    self.width_effective_mm, self.width_total_mm
                ),
            });
        }
        Ok(())
    }
}

/// The actuator geometry.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Format version (currently 1).
    pub version: u32,
    /// The negative strain component (ESC); its length is the initial length `L0`.
    pub esc: Layer,
    /// The active (electroded) EAP layer; its thickness enters Eq 8.
    pub active_eap: Layer,
    /// Inactive layers that clamp the active EAP layer (Eq 7).
    #[serde(default)]
    pub inactive: Vec<Layer>,
}

impl Geometry {
    /// Check every dimension and modulus.
    pub fn validate(&self) -> Result<()> {
        if self.version != 1 {
            return Err(HybasError::BadSetting {
                name: "version",
                message: format!("only version 1 is understood, found {}", self.version),
            });
        }
        self.esc.validate("esc")?;
        self.active_eap.validate("active_eap")?;
        for (i, l) in self.inactive.iter().enumerate() {
            let item = if l.name.is_empty() {
                format!("inactive layer {}", i + 1)
            } else {
                format!("inactive layer {} ('{}')", i + 1, l.name)
            };
            l.validate(&item)?;
        }
        Ok(())
    }

    /// Initial length `L0`, m (the ESC length at zero field).
    pub fn l0_m(&self) -> f64 {
        self.esc.length_mm * 1e-3
    }

    /// Clamping ratio `k` of Eq 7.
    pub fn clamping_ratio(&self) -> f64 {
        let inactive: f64 = self
            .inactive
            .iter()
            .map(|l| f64::from(l.count) * l.stiffness_n())
            .sum();
        inactive / self.active_eap.stiffness_n()
    }

    /// Table 1 of Appendix A: ESC 5.5 mm x 470 um, active EAP 16 um, and the inactive
    /// EAP layer, epoxy, two gold electrodes and two unelectroded margins (k = 3.3).
    pub fn table1() -> Self {
        let l = |name: &str, count, t, bt, be, e| Layer {
            name: name.into(),
            count,
            length_mm: 5.5,
            thickness_um: t,
            width_total_mm: bt,
            width_effective_mm: be,
            modulus_gpa: e,
        };
        Geometry {
            version: 1,
            esc: l("ESC", 1, 470.0, 3.0, 3.0, 20.0),
            active_eap: l("active EAP layer", 1, 16.0, 4.5, 3.0, 1.0),
            inactive: vec![
                l("inactive EAP layer", 1, 15.0, 4.5, 4.5, 1.0),
                l("epoxy layer", 1, 1.0, 4.5, 4.5, 5.0),
                l("gold electrodes on EAP", 2, 0.1, 3.0, 3.0, 74.0),
                l("unelectroded margins", 2, 16.0, 0.75, 0.75, 1.0),
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table1_clamping_ratio() {
        // (67.5 + 22.5 + 2 * 22.2 + 2 * 12) / 48 = 158.4 / 48
        let g = Geometry::table1();
        g.validate().unwrap();
        assert!((g.clamping_ratio() - 3.3).abs() < 1e-12);
        assert_eq!(g.l0_m(), 5.5e-3);
    }

    #[test]
    fn negative_thickness_is_named() {
        let mut g = Geometry::table1();
        g.inactive[1].thickness_um = -1.0;
        let e = g.validate().unwrap_err().to_string();
        assert!(
            e.contains("inactive layer 2 ('epoxy layer') thickness_um must be positive"),
            "{e}"
        );
        let mut g = Geometry::table1();
        g.esc.modulus_gpa = 0.0;
        assert!(
            g.validate()
                .unwrap_err()
                .to_string()
                .contains("esc modulus_gpa")
        );
    }
}
