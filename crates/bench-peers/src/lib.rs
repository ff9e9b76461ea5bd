//! Benchmarks of piezoctl's stages against the peer dsmc on the same data in the same
//! run (issue 18.1): `cargo bench -p bench-peers`. Nothing in the product depends on
//! this crate; dsmc is a dev-dependency of it alone.

use plant::Timebase;
use sysid::IoData;
use sysid::model::PolyModel;
use sysid::signals::{Sweep, chirp, white_noise};

/// The record of crates/sysid/benches: `n` samples of a linear chirp 100 Hz..10 kHz
/// (6 V) at Ts = 20 us through the thesis's Box-Jenkins model (Eq 3.12), noise SD 0.098.
pub fn record(n: usize) -> IoData {
    let truth = PolyModel::thesis_eq_3_12();
    let u = chirp(n, 20e-6, 100.0, 10e3, 6.0, Sweep::Linear).expect("valid chirp");
    let y = truth.simulate_with_noise(&u, &white_noise(n, 0.098, 11));
    IoData::new(u, y, Timebase::discrete(20e-6).expect("valid Ts")).expect("valid record")
}
