//! Control design for piezoctl: controllers, step metrics and the sampled-data loop.
//!
//! Principal types:
//! - [`Pid`]: the PID family with derivative on error or measurement (thesis PI-D) and
//!   anti-windup; parallel and standard forms.
//! - [`stepinfo::step_info`] -> [`StepInfo`]: rise, settling, overshoot, peak, as
//!   python-control's `step_info` / MATLAB's `stepinfo`.
//! - [`sampled`]: the sampled-data loop as the thesis ran it on dSPACE (ZOH plant,
//!   discrete PID, saturation, DAC/ADC quantisation, disturbance and noise).
//!
//! ```
//! use control::{Pid, stepinfo::{step_info, StepInfoOptions}};
//! let c = Pid::pi(0.864, 2894.0); // thesis Eq 5.6 as printed
//! assert!((c.standard().unwrap().ti_s.unwrap() - 2.9855e-4).abs() < 1e-7);
//! let t = [0.0, 1.0, 2.0, 3.0];
//! let y = [0.0, 0.5, 0.9, 1.0];
//! let info = step_info(&t, &y, 0.0, 0.0, &StepInfoOptions::default()).unwrap();
//! assert!(info.overshoot_pct == 0.0);
//! ```

pub mod error;
pub mod pid;
pub mod reference;
pub mod rng;
pub mod sampled;
pub mod stepinfo;

pub use error::{ControlError, Result};
pub use pid::{AntiWindup, DerivativeOn, Pid, StandardForm};
pub use reference::Reference;
pub use sampled::{Drive, LoopConfig, Quantizer, RunMetrics, Trace};
pub use stepinfo::{StepInfo, StepInfoOptions};
