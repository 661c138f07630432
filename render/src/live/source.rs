//! Where the loop thread's samples come from. Everything the loop needs from "the rig" goes through
//! [`Source`], so the serial rig plugs in here without touching the loop, the stores or the UI.

use super::snapshot::LinkStatus;
use super::timing::DeadlineCounters;
use crate::rig::RigPose;
use controller::io::{
    AXES, Axes, Command, LinkInfo, LinkState, RigIo, RigIoError, Sample, TrueState,
};
use sim::config::{ConfigError, Disturbance};
use sim::mirror::MirroredRig;
use sim::plant::{EndStopContact, SimPlant};
use sim::scenario::LoadedScenario;

/// Why the source could not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// The simulated plant could not be rebuilt.
    #[error("plant: {0}")]
    Plant(#[from] ConfigError),
    /// The physical rig could not be re-armed.
    #[error("re-arming the rig: {0}")]
    Rearm(RigIoError),
    /// A physical rig cannot be moved back to rest by the host.
    #[error("a physical rig cannot be put back at rest from the host; the shadow twin was reset")]
    NoRestOnRig,
}

/// A connected physical rig (or the emulator) for the loop thread: the port it was opened on
/// and the rig itself (`controller::bridge::SerialRig` from `rig view --port`).
pub struct SerialConnection {
    /// The port, for the status line.
    pub port: String,
    /// The rig, connected (and armed, or armed by the loop's first exchange:
    /// `SerialRig::arm_at_next_exchange`).
    pub rig: Box<dyn RigIo + Send>,
}

impl std::fmt::Debug for SerialConnection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SerialConnection")
            .field("port", &self.port)
            .finish_non_exhaustive()
    }
}

/// The physical rig with its shadow twin, and what the viewer draws of it.
pub struct SerialSource {
    port: String,
    mirror: MirroredRig<Box<dyn RigIo + Send>>,
    last: Option<Sample>,
    pinion_radius_m: [f64; AXES],
}

/// The rig the loop thread drives.
pub enum Source {
    /// A simulated plant (rapier, linear or ARX).
    Sim(Box<dyn SimPlant>),
    /// A physical rig over the serial bridge, with the scenario's plant as its shadow twin run in
    /// lockstep on the voltages the rig reports as applied.
    Serial(Box<SerialSource>),
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Sim(p) => f
                .debug_tuple("Source::Sim")
                .field(&p.kind().name())
                .finish(),
            Source::Serial(s) => f.debug_tuple("Source::Serial").field(&s.port).finish(),
        }
    }
}

impl RigIo for Source {
    fn dt_s(&self) -> f64 {
        match self {
            Source::Sim(p) => p.dt_s(),
            Source::Serial(s) => s.mirror.dt_s(),
        }
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        match self {
            Source::Sim(p) => p.exchange(command),
            Source::Serial(s) => {
                let sample = s.mirror.exchange(command)?;
                s.last = Some(sample);
                Ok(sample)
            }
        }
    }

    fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
        match self {
            Source::Sim(p) => p.submit(command),
            Source::Serial(s) => s.mirror.submit(command),
        }
    }

    fn true_state(&self) -> Option<TrueState> {
        match self {
            Source::Sim(p) => p.true_state(),
            // A physical rig has no truth to show.
            Source::Serial(_) => None,
        }
    }

    fn link(&self) -> Option<LinkInfo> {
        match self {
            Source::Sim(_) => None,
            Source::Serial(s) => s.mirror.link(),
        }
    }

    fn shadow_m(&self) -> Option<Axes> {
        match self {
            Source::Sim(_) => None,
            Source::Serial(s) => s.mirror.shadow_m(),
        }
    }

    fn idle(&mut self, wait: std::time::Duration) -> Result<(), RigIoError> {
        match self {
            Source::Sim(p) => p.idle(wait),
            // The rig itself: the twin has not started and does not step while nothing ticks.
            Source::Serial(s) => s.mirror.rig_mut().idle(wait),
        }
    }
}

impl Source {
    /// True for a physical rig: its timer paces the loop, so the loop thread must not.
    pub fn is_physical(&self) -> bool {
        matches!(self, Source::Serial(_))
    }

    /// A physical rig with `twin` (the scenario's plant) as its shadow twin. The twin runs without
    /// disturbances: it cannot know the rig's wheel phase or shaker noise, so the residual shows
    /// what the model does not explain.
    pub fn serial(conn: SerialConnection, twin: Box<dyn SimPlant>) -> Self {
        let pinion_radius_m = [
            twin.params().motor(0).pinion_radius_m,
            twin.params().motor(1).pinion_radius_m,
        ];
        let mut twin = twin;
        for axis in 0..AXES {
            // Off is always valid.
            let _ = twin.set_disturbance(axis, Disturbance::Off);
        }
        Source::Serial(Box::new(SerialSource {
            port: conn.port,
            mirror: MirroredRig::new(conn.rig, twin),
            last: None,
            pinion_radius_m,
        }))
    }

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
                    twin_x_m: None,
                }
            }
            Source::Serial(s) => {
                // The measured positions; the wheels are the rig's own, not measured: drawn still.
                let y = s.last.map_or([0.0; AXES], |x| x.y_m);
                let stop = s.last.map_or([false; AXES], |x| x.status.end_stop);
                RigPose {
                    twin_x_m: s.mirror.shadow_m(),
                    ..pose_from_sample(y, s.pinion_radius_m, [0.0; AXES], saturated, stop)
                }
            }
        }
    }

    /// Puts the masses back at rest in the static equilibrium (the next sample is the rest
    /// sample again; the disturbance settings are kept).
    pub fn reset_rig(&mut self) -> Result<(), SourceError> {
        match self {
            Source::Sim(p) => {
                p.reset_to_rest();
                Ok(())
            }
            Source::Serial(s) => {
                s.mirror.reset_twin();
                Err(SourceError::NoRestOnRig)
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
    ) -> Result<(), SourceError> {
        match self {
            Source::Sim(p) => {
                let mut cfg = loaded.scenario.plant.clone();
                cfg.disturbance.m1 = disturbance[0];
                cfg.disturbance.m2 = disturbance[1];
                *p = cfg.build_with_model(&loaded.params, loaded.plant_model.clone())?;
                Ok(())
            }
            Source::Serial(s) => {
                // The rig keeps running (re-armed if it had stopped); the twin starts over.
                s.mirror.reset_twin();
                s.last = None;
                s.mirror.recover().map_err(SourceError::Rearm)
            }
        }
    }

    /// Changes the disturbance on one axis from the next tick on.
    pub fn set_disturbance(&mut self, axis: usize, d: Disturbance) -> Result<(), ConfigError> {
        match self {
            Source::Sim(p) => p.set_disturbance(axis, d),
            Source::Serial(_) => Err(ConfigError::Inconsistent(
                "the rig's wheel drives are not commanded over the bridge; switch them on the rig"
                    .into(),
            )),
        }
    }

    /// The deadline counters now (a physical rig: the host's `host_late_ticks`, the rig's
    /// `rig_missed_cmds` and `rig_late_ticks` of its last sample; zero for a simulated plant).
    pub fn deadline_counters(&self) -> DeadlineCounters {
        match self {
            Source::Sim(_) => DeadlineCounters::default(),
            Source::Serial(s) => {
                let status = s.last.map(|x| x.status).unwrap_or_default();
                DeadlineCounters {
                    host_late_ticks: s.mirror.link().map_or(0, |l| l.host_late_ticks),
                    rig_missed_cmds: u64::from(status.missed_cmds),
                    rig_late_ticks: u64::from(status.late_ticks),
                }
            }
        }
    }

    /// The link's state for the status line.
    pub fn link(&self) -> LinkStatus {
        match self {
            Source::Sim(_) => LinkStatus::Simulated,
            Source::Serial(s) => {
                let info = s.mirror.link().unwrap_or_default();
                let status = s.last.map(|x| x.status).unwrap_or_default();
                LinkStatus::Serial {
                    port: s.port.clone(),
                    ok: info.health == LinkState::Up,
                    rig_missed_cmds: status.missed_cmds,
                    detail: Some(link_detail(&info, status.missed_cmds, status.late_ticks)),
                }
            }
        }
    }
}

/// The link tooltip's figures, in docs/design.md §11's names: state, round trip, the rig's
/// watchdog and the host's stale time, then the rig's own counters (since it booted) and the
/// host's (this session).
pub fn link_detail(info: &LinkInfo, rig_missed_cmds: u32, rig_late_ticks: u32) -> String {
    let ms = |us: u64| {
        if us.is_multiple_of(1000) {
            format!("{} ms", us / 1000)
        } else {
            format!("{:.1} ms", us as f64 * 1e-3)
        }
    };
    let watchdog = if info.watchdog_us == 0 {
        "-".to_string()
    } else {
        ms(info.watchdog_us)
    };
    format!(
        "{} · rtt {} · watchdog {} · stale {}\n\
         rig (since it booted): rig_missed_cmds {rig_missed_cmds} · rig_late_ticks \
         {rig_late_ticks}\n\
         host (this session): host_late_ticks {} · link_lost_samples {} · frame_errors {} · \
         reconnects {}",
        info.health.text(),
        info.rtt_us.map_or("-".into(), |v| format!("{v} µs")),
        watchdog,
        ms(info.stale_us),
        info.host_late_ticks,
        info.link_lost_samples,
        info.frame_errors,
        info.reconnects
    )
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
        twin_x_m: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_link_tooltip_names_the_watchdog_the_stale_time_and_every_counter() {
        let info = LinkInfo {
            health: LinkState::Up,
            rtt_us: Some(85),
            host_late_ticks: 2,
            link_lost_samples: 3,
            frame_errors: 4,
            reconnects: 1,
            watchdog_us: 10_000,
            stale_us: 20_000,
            ..LinkInfo::default()
        };
        let status = LinkStatus::Serial {
            port: "/tmp/rig".into(),
            ok: true,
            rig_missed_cmds: 5,
            detail: Some(link_detail(&info, 5, 6)),
        };
        let text = status.detail();
        for part in [
            "link /tmp/rig: ok · rig_missed_cmds 5",
            "rtt 85 µs",
            "watchdog 10 ms · stale 20 ms",
            "rig_missed_cmds 5 · rig_late_ticks 6",
            "host_late_ticks 2 · link_lost_samples 3 · frame_errors 4 · reconnects 1",
        ] {
            assert!(text.contains(part), "{part:?} not in {text:?}");
        }
        let odd = LinkInfo {
            watchdog_us: 7_500,
            stale_us: 12_500,
            ..LinkInfo::default()
        };
        assert!(link_detail(&odd, 0, 0).contains("watchdog 7.5 ms · stale 12.5 ms"));
        assert!(link_detail(&LinkInfo::default(), 0, 0).contains("watchdog - ·"));
    }
}
