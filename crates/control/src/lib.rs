//! Control design for piezoctl: controllers, step metrics and the sampled-data loop.
//!
//! Principal types:
//! - [`Pid`]: the PID family with derivative on error or measurement (thesis PI-D) and
//!   anti-windup; parallel and standard forms.
//! - [`stepinfo::step_info`] -> [`StepInfo`]: rise, settling, overshoot, peak, as
//!   python-control's `step_info` / MATLAB's `stepinfo`.
//! - [`sampled`]: the sampled-data loop as the thesis ran it on dSPACE (ZOH plant,
//!   discrete PID, saturation, DAC/ADC quantisation, disturbance and noise).
//! - [`loops`]: where a loop is cut ([`Cut`]: at the error or at the plant input, which
//!   matters for the PI-D) -> [`OpenLoop`]; the closed loop in state space.
//! - [`margins::margins`] -> [`Margins`]: every gain and phase crossover with its margin,
//!   delay margin, Ms, Mt, bandwidth, closed-loop poles; [`margins::margins_frf`] on
//!   measured data. [`rootlocus`]: imaginary-axis crossings of `1 + K L` for both signs
//!   of `K`, and the Ziegler-Nichols critical gain.
//! - [`report::LoopReport::of`]: the loop report of `analyze` and `tune` (margins, root
//!   locus, closed loop, continuous and sampled step) on a model or measured data.
//! - [`discrete::DiscretePid`]: the one discrete law of the PID family, run by the
//!   sampled loop and recorded in controller files.
//! - [`lyap::step_ise`]: the exact ISE of a step; [`tuning`]: Ziegler-Nichols (thesis
//!   Table 5.2), ISE-optimal PI/PID/PI-D, and the Ms/Mt-constrained PID solved as a
//!   sequence of linear programs with clarabel.
//! - [`scan`]: scan references and metrics, ZPETC inverse feedforward and iterative
//!   learning control with its convergence check, run through the sampled loop.
//!
//! ```
//! use control::{Pid, stepinfo::{step_info, StepInfoOptions}};
//! let c = Pid::pi(0.864, 2894.0); // thesis Eq 5.6 as printed
//! assert!((c.standard().unwrap().ti_s.unwrap() - 2.9855e-4).abs() < 1e-7);
//! let t = [0.0, 1.0, 2.0, 3.0];
//! let y = [0.0, 0.5, 0.9, 1.0];
//! let info = step_info(&t, &y, 0.0, 0.0, &StepInfoOptions::default()).unwrap();
//! assert!(info.overshoot_pct == 0.0);
//!
//! // python-control's golden case 1 / (s^3 + 2 s^2 + 3 s + 4): gm 2, no gain crossover.
//! let l = plant::Tf::new(vec![1.0], vec![1.0, 2.0, 3.0, 4.0], plant::Timebase::Continuous)
//!     .unwrap()
//!     .to_zpk()
//!     .unwrap();
//! let m = control::margins(&l).unwrap();
//! assert!((m.gain.unwrap().gain_margin - 2.0).abs() < 1e-9);
//! assert!(m.phase.is_none());
//! ```

pub mod budget;
pub mod compensation;
pub mod controller;
pub mod design;
pub mod discrete;
pub mod error;
pub mod freqgrid;
pub mod loops;
pub mod lyap;
pub mod margins;
pub mod pid;
pub mod reference;
pub mod report;
pub mod rig;
pub mod rootlocus;
pub mod sampled;
pub mod scan;
pub mod stepinfo;
pub mod tuning;

pub use discrete::DiscretePid;
pub use error::{ControlError, Result};
pub use loops::{Cut, OpenLoop, closed_loop_ss, open_loop};
pub use margins::{GainCrossover, Margins, PhaseCrossover, margins, margins_frf};
pub use pid::{AntiWindup, DerivativeOn, Pid, StandardForm};
pub use reference::Reference;
pub use report::{LoopAnalysis, LoopPlant, LoopReport, ReportOptions};
pub use rootlocus::{AxisCrossing, axis_crossings, critical_gain};
pub use sampled::{Divergence, Drive, LoopConfig, Quantizer, RunMetrics, RunStatus, Trace};
pub use stepinfo::{StepInfo, StepInfoOptions};
