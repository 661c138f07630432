//! The rig simulation (issue 3): rig parameters, the rapier scene, the linear and ARX reference
//! plants.
pub mod params;
