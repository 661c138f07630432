//! # sim
//!
//! The two-mass rig simulated: the rapier3d scene, the linear and ARX reference plants (issue 3),
//! and the experiment machinery around them: traces.

pub mod trace;
