//! The materials trade study (Appendix A Sec 5): every viable pair of a negative and a
//! positive strain material, at each voltage, ranked by the centre deflection with both
//! components active at the highest voltage.

use serde::Serialize;

use crate::error::{HybasError, Result};
use crate::geometry::Geometry;
use crate::material::{MaterialDb, Role};
use crate::model::{Active, Drive, Hybas, Settings, Solution, VoltageConvention};

/// One voltage of one pair, with the three drive configurations.
#[derive(Debug, Clone, Serialize)]
pub struct TradePoint {
    /// Drive, V_RMS.
    pub v_rms: f64,
    /// Both components active (Figs 3, 4, 7).
    pub both: Solution,
    /// ESC only (Fig 5).
    pub esc_only: Solution,
    /// EAP only (Fig 6).
    pub eap_only: Solution,
}

/// One pair of materials.
#[derive(Debug, Clone, Serialize)]
pub struct TradeRow {
    /// 1 = largest deflection.
    pub rank: usize,
    /// Negative strain material id.
    pub negative: String,
    /// Positive strain material id.
    pub positive: String,
    /// Results at each study voltage, in the order given.
    pub points: Vec<TradePoint>,
}

/// A pair left out because a study voltage exceeds a limit.
#[derive(Debug, Clone, Serialize)]
pub struct Skipped {
    /// Negative strain material id.
    pub negative: String,
    /// Positive strain material id.
    pub positive: String,
    /// Why (the limit named).
    pub reason: String,
}

/// The ranked study.
#[derive(Debug, Clone, Serialize)]
pub struct TradeStudy {
    /// Study voltages, V_RMS.
    pub voltages_v_rms: Vec<f64>,
    /// Viable pairs, best first.
    pub rows: Vec<TradeRow>,
    /// Pairs that could not be driven at every voltage.
    pub skipped: Vec<Skipped>,
}

/// Run the study at `voltages_v_rms` (the paper: 100 and 650 V_RMS).
pub fn trade_study(
    db: &MaterialDb,
    geometry: &Geometry,
    voltages_v_rms: &[f64],
    convention: VoltageConvention,
    settings: &Settings,
) -> Result<TradeStudy> {
    db.validate()?;
    if voltages_v_rms.is_empty() {
        return Err(HybasError::BadSetting {
            name: "voltages",
            message: "at least one voltage is needed".into(),
        });
    }
    let mut rows = Vec::new();
    let mut skipped = Vec::new();
    for neg in db.with_role(Role::Negative) {
        'pos: for pos in db.with_role(Role::Positive) {
            let h = Hybas::new(geometry, neg, pos)?;
            let mut points = Vec::with_capacity(voltages_v_rms.len());
            for &v_rms in voltages_v_rms {
                let d = |active| Drive {
                    v_rms,
                    active,
                    convention,
                };
                let both = match h.solve(&d(Active::Both), settings) {
                    Ok(s) => s,
                    Err(e @ HybasError::OverLimit { .. }) => {
                        skipped.push(Skipped {
                            negative: neg.id.clone(),
                            positive: pos.id.clone(),
                            reason: e.to_string(),
                        });
                        continue 'pos;
                    }
                    Err(e) => return Err(e),
                };
                points.push(TradePoint {
                    v_rms,
                    both,
                    esc_only: h.solve(&d(Active::Esc), settings)?,
                    eap_only: h.solve(&d(Active::Eap), settings)?,
                });
            }
            rows.push(TradeRow {
                rank: 0,
                negative: neg.id.clone(),
                positive: pos.id.clone(),
                points,
            });
        }
    }
    // Rank by w_max with both components active at the highest study voltage.
    let imax = voltages_v_rms
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i);
    rows.sort_by(|a, b| {
        b.points[imax]
            .both
            .w_max_m
            .total_cmp(&a.points[imax].both.w_max_m)
    });
    for (i, r) in rows.iter_mut().enumerate() {
        r.rank = i + 1;
    }
    Ok(TradeStudy {
        voltages_v_rms: voltages_v_rms.to_vec(),
        rows,
        skipped,
    })
}
