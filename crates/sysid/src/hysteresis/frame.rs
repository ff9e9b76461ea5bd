//! Which frame a record's output is in, relative to a linear model: the model's own
//! (actuator) frame, or reversed by the sensor (thesis 2.6.1: H = -1).

use crate::iddata::IoData;
use crate::model::PolyModel;

/// The linear model as the record sees it: `linear` itself when the record's output
/// rises with its input as the model's DC gain says, else `sensor_gain * linear`
/// (`sensor_gain` negative, a reversed frame), and whether it was reversed. The
/// hysteresis weights are non-negative, so the sign of the chain's slope is the linear
/// part's: a record in the other frame could not be fitted at all.
pub fn orient(linear: &PolyModel, data: &IoData, sensor_gain: f64) -> (PolyModel, bool) {
    let dc =
        linear.b.iter().sum::<f64>() / linear.f.iter().sum::<f64>() / linear.a.iter().sum::<f64>();
    let (u, y) = (data.u(), data.y());
    let n = u.len() as f64;
    let (mu, my) = (u.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let slope: f64 = u.iter().zip(y).map(|(a, b)| (a - mu) * (b - my)).sum();
    if slope * dc >= 0.0 || !(sensor_gain < 0.0) {
        return (linear.clone(), false);
    }
    let mut m = linear.clone();
    for b in &mut m.b {
        *b *= sensor_gain;
    }
    (m, true)
}
