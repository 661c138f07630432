//! The experiment side of the viewer, without egui: the loop thread that runs a scenario live, the
//! commands it takes, what it publishes, and replays of recorded traces.
//!
//! ```text
//!  UI thread                         loop thread ("rig loop")
//!  ─────────                         ────────────────────────
//!  panels ── Commands (mpsc) ──────▶ Runner: Source (plant) · law · references · recorder
//!         ◀── LoopEvent (mpsc) ─────        │  ControlLoop::step once per tick, paced at
//!         ◀── LiveSnapshot (Mutex) ─        │  0.1× / 1× / max against the wall clock
//!  plots  ◀── ViewerStores (RwLock) ◀───────┘  StoreWriter::push (never blocks)
//! ```
//!
//! The UI never steps physics: it only sends [`command::LoopCommand`]s and reads.

pub mod channels;
pub mod command;
pub mod rejection;
pub mod replay;
pub mod runner;
pub mod snapshot;
pub mod source;
pub mod timing;
pub mod tuning;

pub use channels::ViewerStores;
pub use command::{Commands, LoopCommand, LoopEvent, Speed};
pub use replay::Replay;
pub use runner::{LiveError, LoopConfig, LoopHandle, StartError, StepError, WINDOW_START_TIMEOUT};
pub use snapshot::{
    ArmWait, LinkStatus, LiveSnapshot, LoopTiming, RttQuantiles, StopCounts, ZPlaneData,
};
pub use source::{SerialConnection, Source, SourceError};
pub use tuning::Tuning;
