//! Errors of the HYBAS model: input that cannot be used.
//!
//! A solve that ran but stopped early is not an error: it returns a
//! [`Solution`](crate::Solution) with a [`SolveStatus`](crate::SolveStatus).

/// What makes a HYBAS computation impossible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum HybasError {
    /// A material name that is not in the database.
    #[error("unknown material '{name}'; known materials: {}", known.join(", "))]
    UnknownMaterial {
        /// The name asked for.
        name: String,
        /// Every id in the database, in database order.
        known: Vec<String>,
    },
    /// A quantity that must be strictly positive and finite is not.
    #[error("{item} {key} must be positive and finite, got {value} {unit}")]
    NotPositive {
        /// Which table the value belongs to (e.g. `material 'pzn-pt'`, `esc`,
        /// `inactive layer 2 ('epoxy layer')`).
        item: String,
        /// The field name (e.g. `modulus_gpa`).
        key: &'static str,
        /// The value found.
        value: f64,
        /// Its unit.
        unit: &'static str,
    },
    /// A quantity that must be finite (and may be zero or negative) is not.
    #[error("{item} {key} must be a finite number, got {value}")]
    NonFinite {
        /// Which table the value belongs to.
        item: String,
        /// The field name.
        key: &'static str,
        /// The value found.
        value: f64,
    },
    /// Values that are each valid but contradict each other.
    #[error("{item} {key}: {message}")]
    Inconsistent {
        /// Which table the value belongs to.
        item: String,
        /// The field name.
        key: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A material placed where its strain has the wrong sign (the negative strain
    /// component must contract, d31 < 0; the positive one must elongate, d31 > 0).
    #[error(
        "material '{material}' cannot be the {position} component: its d31 is {d31_pc_per_n} pC/N, \
         the {position} component needs d31 {expected}"
    )]
    WrongRole {
        /// Material id.
        material: String,
        /// "negative strain (ESC)" or "positive strain (EAP)".
        position: &'static str,
        /// The d31 found, pC/N.
        d31_pc_per_n: f64,
        /// "< 0" or "> 0".
        expected: &'static str,
    },
    /// The drive field exceeds a material's depoling field or dielectric strength.
    #[error(
        "{v_rms} V_RMS ({v_peak:.1} V peak) across the {thickness_um} um {position} component \
         gives {field_kv_cm:.2} kV/cm peak, beyond the {limit} of {material} ({limit_kv_cm} kV/cm); \
         the most it allows is {max_v_rms:.1} V_RMS"
    )]
    OverLimit {
        /// Material id.
        material: String,
        /// Which component.
        position: &'static str,
        /// "positive depoling field" or "dielectric strength".
        limit: String,
        /// The limit, kV/cm.
        limit_kv_cm: f64,
        /// The peak field that would be applied, kV/cm.
        field_kv_cm: f64,
        /// The drive asked for, V_RMS.
        v_rms: f64,
        /// Peak voltage, `sqrt(2) V_RMS`, V.
        v_peak: f64,
        /// Component thickness, um.
        thickness_um: f64,
        /// Highest drive the limit allows, V_RMS.
        max_v_rms: f64,
    },
    /// The strains make the model meaningless (e.g. the ESC would shrink to nothing).
    #[error("unphysical strain: {0}")]
    Unphysical(String),
    /// A negative drive voltage (the paper's DC bias keeps the field non-negative).
    #[error("drive voltage must be zero or positive V_RMS, got {0} V_RMS")]
    NegativeVoltage(f64),
    /// The active EAP layer would not be longer than the ESC: nothing buckles.
    #[error(
        "the EAP ({eap_strain:e} strain) is not longer than the ESC ({esc_strain:e} strain): \
         no buckled profile exists"
    )]
    NoBuckling {
        /// Effective EAP strain.
        eap_strain: f64,
        /// ESC strain.
        esc_strain: f64,
    },
    /// A settings value out of range.
    #[error("setting {name}: {message}")]
    BadSetting {
        /// Setting name.
        name: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// Result with a [`HybasError`].
pub type Result<T> = std::result::Result<T, HybasError>;

/// `Ok(())` if `value` is positive and finite.
pub(crate) fn positive(
    item: &str,
    key: &'static str,
    value: f64,
    unit: &'static str,
) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(HybasError::NotPositive {
            item: item.to_string(),
            key,
            value,
            unit,
        })
    }
}
