//! The hybrid actuation system (HYBAS) of thesis Appendix A: an electroactive polymer
//! (EAP) bonded over an electrostrictive single crystal (ESC), and the materials trade
//! study built on its model.
//!
//! Principal types:
//! - [`Material`] and [`MaterialDb`] (Table 3): d31, field limit, modulus, role.
//! - [`Geometry`] (Table 1) and its clamping ratio `k` (Eq 7).
//! - [`Hybas`]: geometry plus two materials; [`Hybas::solve`] takes a [`Drive`]
//!   (V_RMS, [`Active`] components, [`VoltageConvention`]) and returns a [`Solution`]
//!   with the shape constant `c`, `w_max` and the profile (Eqs 1-8), and a
//!   [`SolveStatus`].
//! - [`trade_study`]: every viable pair ranked by `w_max` ([`TradeStudy`]).
//! - [`paper`]: the published Table 2, for comparison.
//!
//! The library knows nothing of files: callers deserialize [`MaterialDb`] and
//! [`Geometry`] (serde) and pass them in.
//!
//! ```
//! use hybas::{Active, Drive, Geometry, Hybas, LimitKind, Material, Role, Settings, VoltageConvention};
//! let pzn = Material {
//!     id: "pzn-pt".into(), name: "PZN-4.5%PT".into(), role: Role::Negative,
//!     d31_pc_per_n: -970.0, max_field_kv_cm: 20.0, limit: LimitKind::DepolingField,
//!     modulus_gpa: 12.0, source: String::new(),
//! };
//! let pvdf = Material {
//!     id: "pvdf-uni".into(), name: "Uni-axial PVDF".into(), role: Role::Positive,
//!     d31_pc_per_n: 20.0, max_field_kv_cm: 1600.0, limit: LimitKind::DielectricStrength,
//!     modulus_gpa: 2.0, source: String::new(),
//! };
//! let geometry = Geometry::table1();
//! let h = Hybas::new(&geometry, &pzn, &pvdf).unwrap();
//! let drive = Drive { v_rms: 200.0, active: Active::Eap, convention: VoltageConvention::Peak };
//! let s = h.solve(&drive, &Settings::default()).unwrap();
//! // Table 2, computational model, EAP only at 200 V_RMS: c = 0.5591e6 / m^3.
//! assert!((s.c_per_m3 / 0.5591e6 - 1.0).abs() < 0.01);
//! ```

pub mod error;
pub mod geometry;
pub mod material;
pub mod model;
pub mod paper;
pub mod quadrature;
pub mod root;
pub mod trade;

pub use error::{HybasError, Result};
pub use geometry::{Geometry, Layer};
pub use material::{LimitKind, Material, MaterialDb, Role};
pub use model::{
    Active, Drive, Hybas, Settings, Solution, Strains, VoltageConvention, percent_error,
    small_deflection_c, solve_excess, stopping_band,
};
pub use quadrature::Quadrature;
pub use root::SolveStatus;
pub use trade::{Skipped, TradePoint, TradeRow, TradeStudy, trade_study};
