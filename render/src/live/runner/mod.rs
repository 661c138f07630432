//! The loop thread: it owns the rig source, the law, the references and the recorder, paces
//! virtual time against the wall clock, applies [`LoopCommand`](super::LoopCommand)s between
//! ticks, fills the stores and publishes a [`LiveSnapshot`](super::LiveSnapshot).
//!
//! One iteration: drain the commands; if running, wait for the tick's due time (waking for any
//! command that arrives meanwhile); tick ([`controller::ControlLoop::step`] with a recorder that
//! fills the store rows and, when recording, the trace file); publish the pose and status about
//! 60 times a second and the z-plane analysis about 20 times a second (never every tick).
//!
//! One concept per module:
//!
//! | module | what |
//! |---|---|
//! | `gate` | the hold of the first exchange (arming a serial rig) until the window has started |
//! | `handle` | [`LoopHandle`], the UI's side: start, commands, events, snapshot |
//! | `thread` | the loop thread's state, its loop, one tick, the commands it takes |
//! | `pacing` | virtual time against the wall clock, and the timing statistics |
//! | `recorder` | the live recorder: store rows and the trace file |
//! | `retune` | parameters, laws, references, disturbances and resets |
//! | `save` | recordings and saved scenarios |
//! | `error` | [`LiveError`], why the loop refused a command |

mod error;
mod gate;
mod handle;
mod pacing;
mod recorder;
mod retune;
mod save;
mod thread;

pub use error::LiveError;
pub use handle::{LoopConfig, LoopHandle, StartError, StepError, WINDOW_START_TIMEOUT};
pub use save::{scenario_beside, unix_now_s, utc_file_stamp, utc_readable};

#[cfg(test)]
mod tests;
