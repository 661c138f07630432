//! Writing what the loop runs: a recording (the `rig run` trace format, plus an `event` column of
//! what the user changed while it recorded) and the current settings as a scenario file that
//! `rig run` runs from t = 0.
//!
//! Saved scenarios name their model (and rig preset) relative to the saved file, so that a folder
//! of recordings can be moved with the assets beside it; their description names the law they
//! hold. Beside a recording, `<trace>.scenario.toml` holds the settings when it started, its
//! header the recording's session start time and, once stopped, its length (also its
//! `duration_s`).

use super::error::LiveError;
use super::thread::Runner;
use crate::live::command::LoopEvent;
use controller::FileOp;
use controller::law::{ParamKey, ParamValue};
use sim::config::Disturbance;
use sim::scenario::{LawKind, LawSection, LoadedScenario, Scenario};
use sim::trace::{TraceLayout, TraceWriter};
use std::path::{Component, Path, PathBuf};

/// The scenario file written beside a recorded trace: `run.csv` → `run.scenario.toml`.
pub fn scenario_beside(trace: &Path) -> PathBuf {
    trace.with_extension("scenario.toml")
}

/// The sidecar's header line while the recording runs (replaced when it stops).
const STILL_RECORDING: &str =
    "# Recording: still running (this line gives its length once it stops).";

/// Creates the folder `path` is in, if it names one.
fn create_parent(path: &Path) -> Result<(), LiveError> {
    match path.parent().filter(|d| !d.as_os_str().is_empty()) {
        Some(dir) => std::fs::create_dir_all(dir).map_err(LiveError::io(dir, FileOp::CreateDir)),
        None => Ok(()),
    }
}

/// A scenario name from a file name: its stem (without `.scenario`), with anything but letters,
/// digits, `-` and `_` replaced by `-`; `viewer` when nothing is left.
fn name_from_file(path: &Path) -> String {
    let stem = path
        .file_stem()
        .and_then(|s| s.to_str())
        .map(|s| s.trim_end_matches(".scenario"))
        .filter(|s| !s.is_empty())
        .unwrap_or("viewer");
    stem.chars()
        .map(|c| {
            if c.is_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '-'
            }
        })
        .collect()
}

/// Seconds since the Unix epoch, now (0 if the clock is before it).
pub fn unix_now_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

/// The UTC calendar date and time of `unix_s`: (year, month, day, hour, minute, second).
fn utc_parts(unix_s: u64) -> (i64, u32, u32, u32, u32, u32) {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    // Howard Hinnant's civil_from_days.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = (if mp < 10 { mp + 3 } else { mp - 9 }) as u32;
    let y = yoe + era * 400 + i64::from(m <= 2);
    (
        y,
        m,
        d,
        (secs / 3600) as u32,
        (secs % 3600 / 60) as u32,
        (secs % 60) as u32,
    )
}

/// `unix_s` as a UTC stamp for file names: `20261215-123456`.
pub fn utc_file_stamp(unix_s: u64) -> String {
    let (y, mo, d, h, mi, s) = utc_parts(unix_s);
    format!("{y:04}{mo:02}{d:02}-{h:02}{mi:02}{s:02}")
}

/// `unix_s` as readable UTC: `2026-12-15 12:34:56 UTC`.
pub fn utc_readable(unix_s: u64) -> String {
    let (y, mo, d, h, mi, s) = utc_parts(unix_s);
    format!("{y:04}-{mo:02}-{d:02} {h:02}:{mi:02}:{s:02} UTC")
}

/// `target` relative to the folder `dir`, both absolute and without `..` (canonical):
/// `/a/models/m.toml` from `/a/runs/x` is `../../models/m.toml`. `None` when they share no root
/// (another drive), or either is relative.
pub fn relative_path(dir: &Path, target: &Path) -> Option<PathBuf> {
    if !dir.is_absolute() || !target.is_absolute() {
        return None;
    }
    let a: Vec<Component> = dir.components().collect();
    let b: Vec<Component> = target.components().collect();
    if a.first() != b.first() {
        return None;
    }
    let common = a.iter().zip(&b).take_while(|(x, y)| x == y).count();
    let mut out = PathBuf::new();
    for _ in common..a.len() {
        out.push("..");
    }
    for c in &b[common..] {
        out.push(c.as_os_str());
    }
    Some(out)
}

/// `p` (a path a scenario names) relative to `dir` when it is an absolute path to a file that
/// exists; else as it is.
fn relative_if_file(dir: &Path, p: &str) -> String {
    let path = Path::new(p);
    if !path.is_absolute() || !path.is_file() {
        return p.to_string();
    }
    let target = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    relative_path(dir, &target).map_or_else(|| p.to_string(), |r| r.display().to_string())
}

/// A law kind as an event word: `pid`, `self_tuning_ls`, `self_tuning_modified`, `fixed_rst`,
/// `open_loop`, `none`.
pub fn law_event(law: &LawSection) -> &'static str {
    match LawKind::of(law) {
        LawKind::Pid => "pid",
        LawKind::SelfTuningLs => "self_tuning_ls",
        LawKind::SelfTuningModified => "self_tuning_modified",
        LawKind::FixedRst => "fixed_rst",
        LawKind::OpenLoop => "open_loop",
        LawKind::None => "none",
    }
}

/// A parameter change as an event: `zeta_m1=0.9`, `estimator.delta=0.001`, `d=3`,
/// `conditioning=1`, `u_m1=sine` (values in the parameter's own unit, as in the scenario file).
pub fn param_event(key: ParamKey, value: &ParamValue) -> String {
    let name = match key.axis {
        Some(a) => format!("{}_m{}", key.name, a + 1),
        None => key.name.to_string(),
    };
    let v = match value {
        ParamValue::Real(x) => format!("{x}"),
        ParamValue::Count(n) => n.to_string(),
        ParamValue::Flag(b) => u8::from(*b).to_string(),
        ParamValue::Signal(s) => s.kind().to_string(),
    };
    format!("{name}={v}")
}

/// A disturbance as an event value: `off`, `wheel:6`, `random_wheel:6`, `random_force:1`,
/// `wheel_step:6>9@10`, `wheel_chirp:3>12/60`, `wheel_and_force:6+2`.
pub fn disturbance_event(d: &Disturbance) -> String {
    match *d {
        Disturbance::Off => "off".into(),
        Disturbance::Wheel { speed_hz } => format!("wheel:{speed_hz}"),
        Disturbance::WheelStep {
            speed_hz,
            to_hz,
            at_s,
        } => format!("wheel_step:{speed_hz}>{to_hz}@{at_s}"),
        Disturbance::WheelChirp {
            from_hz,
            to_hz,
            over_s,
        } => format!("wheel_chirp:{from_hz}>{to_hz}/{over_s}"),
        Disturbance::WheelAndForce {
            speed_hz,
            std_dev_n,
            ..
        } => format!("wheel_and_force:{speed_hz}+{std_dev_n}"),
        Disturbance::RandomWheel { mean_hz, .. } => format!("random_wheel:{mean_hz}"),
        Disturbance::RandomForce { std_dev_n, .. } => format!("random_force:{std_dev_n}"),
    }
}

/// `s` with its metrics window and identification skip fitted into a run of `duration_s`.
fn fit_duration(s: &mut Scenario, duration_s: f64) {
    s.duration_s = duration_s;
    let w = s.metrics.window;
    if !(w.start_s < duration_s && w.end_s.is_none_or(|e| e <= duration_s)) {
        s.metrics.window = controller::metrics::Window::ALL;
    }
    if let Some(id) = s.identify.as_mut()
        && id.skip_s >= duration_s
    {
        id.skip_s = 0.0;
    }
}

impl Runner {
    /// Notes `event` in the recording's next row (the `event` column); nothing when not
    /// recording.
    pub(super) fn note(&mut self, event: &str) {
        if let Some(w) = self.recording.as_mut() {
            w.note_event(event);
        }
    }

    /// Starts recording a trace to `path`, with the current settings beside it.
    pub(super) fn start_recording(&mut self, path: &Path) -> Result<(), LiveError> {
        self.stop_recording();
        create_parent(path)?;
        let (m, na, nb) = self.stores.arx_shape;
        // Every law column (the law can be switched while recording), the law's compute time,
        // which the viewer measures on the wall clock, and the user's changes.
        let unit = self
            .loaded
            .model
            .as_ref()
            .map_or(controller::arx::OutputUnit::Mm, |m| m.output_unit());
        let mut layout = TraceLayout::for_arx(m, na, nb, self.dt_s)
            .with_output_unit(unit)
            .with_pole_analysis(self.loaded.scenario.outputs.pole_analysis)
            .with_compute_time()
            .with_events();
        if self.source.is_physical() {
            layout = layout.with_rig_columns();
        }
        let mut w = TraceWriter::create(path, layout)?;
        // The first row is the next tick's.
        let t0 = self.tick as f64 * self.dt_s;
        let header = format!(
            "# Written by `rig view` beside the recording {}: the settings when it started, at \
             session t = {t0:.3} s ({}).\n{STILL_RECORDING}\n# Changes during the recording \
             (law, parameters, e-stop) are in the trace's `event` column.\n",
            path.display(),
            utc_readable(unix_now_s()),
        );
        let sc = self.scenario_now(&name_from_file(path));
        self.write_scenario(&scenario_beside(path), &sc, &header)?;
        w.note_event(&format!("rec=start;law={}", law_event(&self.tuning.law)));
        if self.estop {
            w.note_event("estop=on");
        }
        self.recording = Some(w);
        Ok(())
    }

    /// Closes a recording and reports it; the scenario beside it gets the recording's length.
    pub(super) fn stop_recording(&mut self) {
        if let Some(mut w) = self.recording.take() {
            let r = w.flush();
            let path = w.path().to_path_buf();
            let rows = w.rows();
            drop(w);
            if let Err(e) = self.finish_sidecar(&path, rows) {
                self.send(LoopEvent::Rejected(format!(
                    "the scenario beside the recording: {e}"
                )));
            }
            match r {
                Ok(()) => self.send(LoopEvent::RecordingStopped { path, rows }),
                Err(e) => self.send(LoopEvent::Rejected(format!("recording: {e}"))),
            }
        }
    }

    /// Writes the recording's start, length and rows into the scenario beside `trace`, and its
    /// length as the scenario's `duration_s` (at least one tick).
    fn finish_sidecar(&self, trace: &Path, rows: u64) -> Result<(), LiveError> {
        let side = scenario_beside(trace);
        let text = std::fs::read_to_string(&side).map_err(LiveError::io(&side, FileOp::Read))?;
        let loaded = LoadedScenario::load(&side).map_err(LiveError::SavedScenario)?;
        let mut sc = loaded.scenario;
        let duration_s = rows as f64 * self.dt_s;
        let t0 = self.tick.saturating_sub(rows) as f64 * self.dt_s;
        fit_duration(&mut sc, duration_s.max(self.dt_s));
        let stopped = format!(
            "# Recording: {rows} rows, {duration_s:.3} s, session t = {t0:.3} … {:.3} s \
             (stopped {}); duration_s is its length.",
            t0 + duration_s,
            utc_readable(unix_now_s())
        );
        let header: String = text
            .lines()
            .take_while(|l| l.starts_with('#'))
            .map(|l| {
                if l == STILL_RECORDING {
                    format!("{stopped}\n")
                } else {
                    format!("{l}\n")
                }
            })
            .collect();
        self.write_scenario(&side, &sc, &header)
    }

    /// The current settings as a scenario that `rig run` runs from t = 0: paths absolute (see
    /// [`Runner::write_scenario`] for the relative ones written), the shipped θ(0) never
    /// overwritten, the description naming the law in use.
    fn scenario_now(&self, name: &str) -> Scenario {
        let mut s = self.loaded.scenario.clone();
        self.tuning.write_into(&mut s);
        let mut s = self.loaded.resolve_paths(s);
        if let Some(id) = s.identify.as_mut() {
            id.write = None;
        }
        s.name = name.to_string();
        s.description = format!(
            "{} law, as tuned in `rig view` at t = {:.3} s over the scenario `{}`.",
            LawKind::of(&self.tuning.law).label(),
            self.tick as f64 * self.dt_s,
            self.loaded.scenario.name,
        );
        s
    }

    /// Writes `sc` to `path` after `header` (comment lines), the model and rig preset named
    /// relative to `path`'s folder, and checks that it loads back.
    fn write_scenario(&self, path: &Path, sc: &Scenario, header: &str) -> Result<(), LiveError> {
        create_parent(path)?;
        let dir = match path.parent().filter(|d| !d.as_os_str().is_empty()) {
            Some(d) => d.to_path_buf(),
            None => PathBuf::from("."),
        };
        let dir = std::fs::canonicalize(&dir).map_err(LiveError::io(&dir, FileOp::Resolve))?;
        let mut sc = sc.clone();
        if let Some(model) = sc.law.model_mut() {
            *model = relative_if_file(&dir, model);
        }
        sc.rig.preset = relative_if_file(&dir, &sc.rig.preset);
        let text = toml::to_string(&sc).map_err(|source| LiveError::Toml {
            path: path.display().to_string(),
            source,
        })?;
        std::fs::write(path, header.to_string() + &text)
            .map_err(LiveError::io(path, FileOp::Write))?;
        // It must read back as a valid scenario.
        LoadedScenario::load(path).map_err(LiveError::SavedScenario)?;
        Ok(())
    }

    /// Writes the current settings to `path` as a scenario, and checks that it loads.
    pub(super) fn save_scenario(&self, path: &Path) -> Result<(), LiveError> {
        let sc = self.scenario_now(&name_from_file(path));
        let header = format!(
            "# Written by `rig view` from {} at t = {:.3} s ({}): the viewer's settings then.\n\
             # `rig run {}` runs them from t = 0. Paths are relative to this file.\n",
            self.loaded.path.display(),
            self.tick as f64 * self.dt_s,
            utc_readable(unix_now_s()),
            path.display()
        );
        self.write_scenario(path, &sc, &header)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_stamps() {
        assert_eq!(utc_file_stamp(0), "19700101-000000");
        // 2026-12-15 12:34:56 UTC.
        assert_eq!(utc_readable(1_797_338_096), "2026-12-15 12:34:56 UTC");
        assert_eq!(utc_file_stamp(951_782_400), "20000229-000000");
    }

    #[test]
    fn relative_paths() {
        let r = |a: &str, b: &str| relative_path(Path::new(a), Path::new(b));
        assert_eq!(
            r("/w/recordings", "/w/assets/models/m.toml"),
            Some(PathBuf::from("../assets/models/m.toml"))
        );
        assert_eq!(r("/w/a/b", "/w/a/b/m.toml"), Some(PathBuf::from("m.toml")));
        assert_eq!(r("/w", "/x/m.toml"), Some(PathBuf::from("../x/m.toml")));
        assert_eq!(r("w", "/x/m.toml"), None);
    }

    #[test]
    fn events_name_their_parameter_and_axis() {
        assert_eq!(
            param_event(ParamKey::axis("zeta", 0), &ParamValue::Real(0.9)),
            "zeta_m1=0.9"
        );
        assert_eq!(
            param_event(ParamKey::law("estimator.delta"), &ParamValue::Real(0.001)),
            "estimator.delta=0.001"
        );
        assert_eq!(
            param_event(ParamKey::law("conditioning"), &ParamValue::Flag(true)),
            "conditioning=1"
        );
        assert_eq!(
            disturbance_event(&Disturbance::Wheel { speed_hz: 8.0 }),
            "wheel:8"
        );
    }
}
