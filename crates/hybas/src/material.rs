//! Active materials (thesis Appendix A, Table 3) and the database that holds them.
//!
//! The model is piezoelectric (Appendix A, Sec 4): the free strain of a component of
//! thickness `t` under voltage `V` is `s = d31 V / t` (Eq 8). A material's field limit
//! (positive depoling field for the ceramics and crystals, dielectric strength for the
//! polymers) bounds the voltage it may carry.

use serde::{Deserialize, Serialize};

use crate::error::{HybasError, Result, positive};

/// Where a material can sit in the HYBAS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    /// Contracts under field (d31 < 0): the stiff ESC component that sets the length.
    Negative,
    /// Elongates under field (d31 > 0): the EAP component that buckles.
    Positive,
}

impl Role {
    /// Human name of the position.
    pub fn position(self) -> &'static str {
        match self {
            Role::Negative => "negative strain (ESC)",
            Role::Positive => "positive strain (EAP)",
        }
    }
}

/// Which kind of field limit a material has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LimitKind {
    /// Positive depoling field: beyond it the material loses its polarisation.
    DepolingField,
    /// Dielectric strength: beyond it the material breaks down electrically.
    DielectricStrength,
}

impl std::fmt::Display for LimitKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LimitKind::DepolingField => "positive depoling field",
            LimitKind::DielectricStrength => "dielectric strength",
        })
    }
}

/// One active material.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Short identifier used on the command line, e.g. `pzn-pt`.
    pub id: String,
    /// Full name, e.g. `PZN-4.5%PT single crystal`.
    pub name: String,
    /// Position the material can take.
    pub role: Role,
    /// Transverse piezoelectric constant d31, pC/N (= pm/V). Negative for contraction.
    pub d31_pc_per_n: f64,
    /// Field limit, kV/cm (peak field must stay at or below it).
    pub max_field_kv_cm: f64,
    /// What the limit is.
    pub limit: LimitKind,
    /// Young's modulus, GPa (reported; the clamping ratio uses the geometry's moduli,
    /// as the paper holds all design parameters but the material constants fixed).
    pub modulus_gpa: f64,
    /// Where the numbers come from.
    #[serde(default)]
    pub source: String,
}

impl Material {
    /// d31 in m/V.
    pub fn d31_m_per_v(&self) -> f64 {
        self.d31_pc_per_n * 1e-12
    }

    /// Field limit in V/m.
    pub fn max_field_v_per_m(&self) -> f64 {
        self.max_field_kv_cm * 1e5
    }

    /// Check that every number is usable and the sign of d31 matches the role.
    pub fn validate(&self) -> Result<()> {
        let id = &self.id;
        let item = format!("material '{id}'");
        if !self.d31_pc_per_n.is_finite() {
            return Err(HybasError::NonFinite {
                item,
                key: "d31_pc_per_n",
                value: self.d31_pc_per_n,
            });
        }
        positive(&item, "max_field_kv_cm", self.max_field_kv_cm, "kV/cm")?;
        positive(&item, "modulus_gpa", self.modulus_gpa, "GPa")?;
        let ok = match self.role {
            Role::Negative => self.d31_pc_per_n < 0.0,
            Role::Positive => self.d31_pc_per_n > 0.0,
        };
        if !ok {
            return Err(HybasError::WrongRole {
                material: id.clone(),
                position: self.role.position(),
                d31_pc_per_n: self.d31_pc_per_n,
                expected: match self.role {
                    Role::Negative => "< 0",
                    Role::Positive => "> 0",
                },
            });
        }
        Ok(())
    }
}

/// A set of materials with a format version.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDb {
    /// Format version of the database (currently 1).
    pub version: u32,
    /// The materials, in the order they are listed.
    #[serde(rename = "material")]
    pub materials: Vec<Material>,
}

impl MaterialDb {
    /// Validate every material and reject duplicate ids.
    pub fn validate(&self) -> Result<()> {
        if self.version != 1 {
            return Err(HybasError::BadSetting {
                name: "version",
                message: format!("only version 1 is understood, found {}", self.version),
            });
        }
        for (i, m) in self.materials.iter().enumerate() {
            m.validate()?;
            if self.materials[..i]
                .iter()
                .any(|o| o.id.eq_ignore_ascii_case(&m.id))
            {
                return Err(HybasError::Inconsistent {
                    item: format!("material {}", i + 1),
                    key: "id",
                    message: format!("material id '{}' appears twice", m.id),
                });
            }
        }
        Ok(())
    }

    /// The material with id (or full name) `name`, case-insensitively.
    pub fn get(&self, name: &str) -> Result<&Material> {
        self.materials
            .iter()
            .find(|m| m.id.eq_ignore_ascii_case(name) || m.name.eq_ignore_ascii_case(name))
            .ok_or_else(|| HybasError::UnknownMaterial {
                name: name.to_string(),
                known: self.materials.iter().map(|m| m.id.clone()).collect(),
            })
    }

    /// Materials that can take `role`.
    pub fn with_role(&self, role: Role) -> impl Iterator<Item = &Material> {
        self.materials.iter().filter(move |m| m.role == role)
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Table 3 of Appendix A (thesis), the field limit at the lower end of 20-50 kV/cm.
    pub fn table3() -> MaterialDb {
        let m = |id: &str, name: &str, role, d31, field, limit, e| Material {
            id: id.into(),
            name: name.into(),
            role,
            d31_pc_per_n: d31,
            max_field_kv_cm: field,
            limit,
            modulus_gpa: e,
            source: "thesis Appendix A Table 3".into(),
        };
        use LimitKind::*;
        use Role::*;
        MaterialDb {
            version: 1,
            materials: vec![
                m(
                    "hard-pzt",
                    "Hard PZT (TRS100HD)",
                    Negative,
                    -150.0,
                    20.0,
                    DepolingField,
                    79.0,
                ),
                m(
                    "soft-pzt",
                    "Soft PZT (TRSHK1HD)",
                    Negative,
                    -360.0,
                    20.0,
                    DepolingField,
                    67.0,
                ),
                m(
                    "pzn-pt",
                    "PZN-4.5%PT single crystal",
                    Negative,
                    -970.0,
                    20.0,
                    DepolingField,
                    12.0,
                ),
                m(
                    "pvdf-uni",
                    "Uni-axial PVDF",
                    Positive,
                    20.0,
                    1600.0,
                    DielectricStrength,
                    2.0,
                ),
                m(
                    "pvdf-bi",
                    "Bi-axial PVDF",
                    Positive,
                    8.0,
                    1600.0,
                    DielectricStrength,
                    2.0,
                ),
            ],
        }
    }

    #[test]
    fn lookup_and_unknown_lists_known() {
        let db = table3();
        db.validate().unwrap();
        assert_eq!(db.get("PZN-PT").unwrap().d31_pc_per_n, -970.0);
        assert_eq!(db.get("uni-axial pvdf").unwrap().id, "pvdf-uni");
        let e = db.get("quartz").unwrap_err().to_string();
        assert!(e.contains("unknown material 'quartz'"), "{e}");
        assert!(
            e.contains("hard-pzt, soft-pzt, pzn-pt, pvdf-uni, pvdf-bi"),
            "{e}"
        );
    }

    #[test]
    fn rejects_bad_numbers_and_signs() {
        let mut db = table3();
        db.materials[0].modulus_gpa = -1.0;
        let e = db.validate().unwrap_err().to_string();
        assert!(e.contains("'hard-pzt' modulus_gpa must be positive"), "{e}");
        let mut db = table3();
        db.materials[3].d31_pc_per_n = -20.0;
        let e = db.validate().unwrap_err().to_string();
        assert!(e.contains("needs d31 > 0"), "{e}");
        let mut db = table3();
        db.materials[1].id = "HARD-PZT".into();
        assert!(db.validate().unwrap_err().to_string().contains("twice"));
    }
}
