//! The rig simulation (issue 3 fills it): rapier scene, reference plants, emulator.
