//! Where the loop thread's samples come from. Everything the loop needs from "the rig" goes through
//! [`Source`], so the serial rig plugs in here without touching the loop, the stores or the UI.

use super::snapshot::LinkStatus;
use crate::rig::RigPose;
use controller::io::{AXES, Command, RigIo, RigIoError, Sample, TrueState};
use sim::config::{ConfigError, Disturbance};
use sim::plant::{EndStopContact, SimPlant};
use sim::scenario::LoadedScenario;

/// The rig the loop thread drives.
pub enum Source {
    /// A simulated plant (rapier, linear or ARX).
    Sim(Box<dyn SimPlant>),
    // LEAD(serial): the physical rig goes here, with a simulated shadow twin run in lockstep on
    // the voltages the rig reports as applied (`sample.applied_v`):
    //
    //     Serial { rig: Box<dyn RigIo>, twin: Box<dyn SimPlant> },
    //
    // and in the match arms below (each marked `LEAD(serial)`):
    // - `exchange`: `let s = rig.exchange(c)?;` then feed the twin with `Command { volts:
    //   s.applied_v }` (keep its sample for the "measured vs simulated" plots: the loop's
    //   `LiveRecorder` has a place for it);
    // - `true_state`: `None` (the rig has no truth; the twin's could be drawn as a ghost);
    // - `pose`: from the measured positions (`pose_from_sample`), the twin's wheels;
    // - `reset_rig`: the twin only (the physical masses cannot be teleported) and say so;
    // - `set_disturbance`: the twin (the rig's wheel drive is not commanded from here yet);
    // - `link`: `LinkStatus::Serial { .. }` from the bridge's link state (port, stale, missed).
    // The scenario's `[serial] port` says which one to build (see `LoopConfig`).
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Sim(p) => f
                .debug_tuple("Source::Sim")
                .field(&p.kind().name())
                .finish(),
        }
    }
}

impl RigIo for Source {
    fn dt_s(&self) -> f64 {
        match self {
            Source::Sim(p) => p.dt_s(),
        }
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        match self {
            Source::Sim(p) => p.exchange(command),
            // LEAD(serial): the rig's exchange, then the twin's on the applied voltages.
        }
    }

    fn true_state(&self) -> Option<TrueState> {
        match self {
            Source::Sim(p) => p.true_state(),
        }
    }
}

impl Source {
    /// The pose to draw after the last exchange. `saturated` comes from the law.
    pub fn pose(&self, saturated: [bool; AXES]) -> RigPose {
        match self {
            Source::Sim(p) => {
                let q = p.pose();
                RigPose {
                    x_m: q.x_m,
                    pinion_angle_rad: q.pinion_angle_rad,
                    wheel_angle_rad: q.wheel_angle_rad,
                    saturated,
                    end_stop: q.end_stop.map(|c| c != EndStopContact::None),
                }
            }
        }
    }

    /// Puts the masses back at rest in the static equilibrium (the next sample is the rest
    /// sample again; the disturbance settings are kept).
    pub fn reset_rig(&mut self) -> Result<(), String> {
        match self {
            Source::Sim(p) => {
                p.reset_to_rest();
                Ok(())
            }
        }
    }

    /// Starts over at tick 0 exactly as a fresh run of `loaded` with these disturbances would
    /// (the simulated plant is rebuilt, so a viewer run from a reset and `rig run` of the saved
    /// scenario agree sample for sample).
    pub fn restart(
        &mut self,
        loaded: &LoadedScenario,
        disturbance: [Disturbance; AXES],
    ) -> Result<(), String> {
        match self {
            Source::Sim(p) => {
                let mut cfg = loaded.scenario.plant.clone();
                cfg.disturbance.m1 = disturbance[0];
                cfg.disturbance.m2 = disturbance[1];
                *p = cfg
                    .build_with_model(&loaded.params, loaded.plant_model.clone())
                    .map_err(|e| format!("plant: {e}"))?;
                Ok(())
            } // LEAD(serial): rebuild the twin; the rig itself keeps running (reset its link
              // counters, and re-arm it if the bridge requires).
        }
    }

    /// Changes the disturbance on one axis from the next tick on.
    pub fn set_disturbance(&mut self, axis: usize, d: Disturbance) -> Result<(), ConfigError> {
        match self {
            Source::Sim(p) => p.set_disturbance(axis, d),
        }
    }

    /// The link's state for the status line.
    pub fn link(&self) -> LinkStatus {
        match self {
            Source::Sim(_) => LinkStatus::Simulated,
        }
    }
}

/// A pose from a measured sample only (a real rig, or a replayed trace without true positions):
/// the measured positions, pinions from them, wheels at `wheel_angle_rad`.
pub fn pose_from_sample(
    y_m: [f64; AXES],
    pinion_radius_m: [f64; AXES],
    wheel_angle_rad: [f64; AXES],
    saturated: [bool; AXES],
    end_stop: [bool; AXES],
) -> RigPose {
    let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
    let x = [finite(y_m[0]), finite(y_m[1])];
    RigPose {
        x_m: x,
        pinion_angle_rad: [x[0] / pinion_radius_m[0], x[1] / pinion_radius_m[1]],
        wheel_angle_rad: [finite(wheel_angle_rad[0]), finite(wheel_angle_rad[1])],
        saturated,
        end_stop,
    }
}
