//! A plant file's actuator as a discrete polynomial model at a record's rate, as
//! `compare` simulates it and `hysteresis` identifies through it.

use sysid::model::{PolyModel, Structure};

use super::PlantSpec;
use crate::error::{Error, Result};

/// The actuator of a plant file as a polynomial model: the Box-Jenkins model itself
/// (`form = "bj"`), `B/F` with no noise model (discrete `tf`/`zpk`), or a continuous
/// actuator behind a zero-order hold at `record_ts_s`, with a note saying so (and at
/// which rate, `record_rate_hz` as the record states it).
pub fn actuator_model(
    spec: &PlantSpec,
    record_ts_s: f64,
    record_rate_hz: f64,
) -> Result<(PolyModel, Option<String>)> {
    if let Some(bj) = &spec.actuator_bj {
        let nk = bj.b.iter().take_while(|v| **v == 0.0).count();
        return Ok((
            PolyModel::new(
                Structure::Bj,
                &[],
                &bj.b[nk.min(bj.b.len())..],
                &bj.c[1..],
                &bj.d[1..],
                &bj.f[1..],
                nk,
                bj.ts_s,
            ),
            None,
        ));
    }
    let Some(tf) = spec.actuator_discrete.as_ref() else {
        let m =
            sysid::procedure::zoh_model(&spec.actuator, record_ts_s).map_err(|e| Error::Model {
                file: spec.source_name.clone(),
                message: format!("the continuous actuator behind a zero-order hold: {e}"),
            })?;
        let note = format!(
            "the actuator is continuous: simulated behind a zero-order hold at the record's {record_rate_hz} Hz"
        );
        return Ok((m, Some(note)));
    };
    let ts = match tf.timebase {
        plant::Timebase::Discrete { ts_s } => ts_s,
        plant::Timebase::Continuous => unreachable!("actuator_discrete is discrete"),
    };
    // z-domain coefficients (descending powers) to q^-1: divide by z^deg(den).
    let (m, n) = tf.degrees();
    let d0 = tf.den[0];
    let mut bq = vec![0.0; n - m];
    bq.extend(tf.num.iter().map(|v| v / d0));
    let nk = bq.iter().take_while(|v| **v == 0.0).count();
    let f: Vec<f64> = tf.den[1..].iter().map(|v| v / d0).collect();
    Ok((
        PolyModel::new(
            Structure::Oe,
            &[],
            &bq[nk.min(bq.len())..],
            &[],
            &[],
            &f,
            nk,
            ts,
        ),
        None,
    ))
}
