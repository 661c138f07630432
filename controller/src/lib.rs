//! # controller
//!
//! Everything the 400 Hz loop of the two-mass rig needs, with no physics and no GUI: the MIMO ARX
//! model (Huang & Shu eqs. 3–4), its estimators (eqs. 5–10 and the baselines), MIMO pole placement
//! (eqs. 11–27), the control laws, the signals, the [`io::RigIo`] capability and the loop.
//!
//! Units are SI (metres, seconds, volts) at every interface. The one exception is inside the ARX
//! models and estimators, which work in millimetres as the paper's Table 1 does
//! (docs/design.md §9); laws convert at the boundary.

#![warn(missing_docs)]

pub mod arx;
mod blas;
pub mod bridge;
pub mod control_loop;
pub mod design;
#[cfg(all(feature = "serial", unix))]
pub mod doctor;
pub mod estimator;
pub mod file_error;
pub mod freq;
pub mod io;
pub mod law;
pub mod metrics;
pub mod multisine;
pub mod poly;
#[cfg(feature = "realtime")]
pub mod realtime;
pub mod rejection;
pub mod signal;
pub mod step_metrics;
pub mod toml_pos;

pub use control_loop::{ControlLoop, References, run_loop};
pub use file_error::{FileError, FileOp};
pub use io::{AXES, Axes, Command, RATE_HZ, RigIo, RigIoError, Sample, TICK_S};
