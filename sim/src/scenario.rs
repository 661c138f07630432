//! Scenario files: one TOML file holds one experiment (DESIGN.md §6).
//!
//! ```toml
//! name = "paper-04-modified-ls"
//! description = "Self-tuning with the modified LS (Figs. 7-8)"
//! duration_s = 10.0
//! seed = 1                      # every random stream of the plant
//!
//! [plant]                       # sim::config::PlantConfig: rapier | linear | arx
//! kind = "rapier"
//! substeps = 10
//! [plant.nonlinearities]
//! friction = true
//! [plant.disturbance]
//! m1 = { kind = "wheel", speed_hz = 3.0 }
//!
//! [rig]                         # the rig preset and overrides of its parameters
//! preset = "paper"              # a preset name (assets/rigs/NAME.toml) or a path
//! overrides = { }               # keys of the preset file, e.g. { mass = { m1_kg = 5.5 } }
//!
//! [law]                         # none | open_loop | pid | fixed_rst | self_tuning
//! kind = "self_tuning"
//! model = "../../models/paper-rig.toml"   # θ(0): a path relative to this file, or builtin:table1
//! zeta = 0.7                    # or [0.7, 0.8] per axis
//! wn_rad_per_s = 200.0
//! d = 2
//! estimator = { kind = "constant_trace_dead_zone", c1 = 0.001, c2 = 0.0, a_bar = 1.0, delta = 0.0001, p0 = 0.1 }
//!
//! [reference]                   # metres (SI), one signal per mass
//! m1 = { kind = "sine", amplitude = 0.015, frequency_hz = 0.5 }
//! m2 = { kind = "sine", amplitude = 0.015, frequency_hz = 0.5 }
//!
//! [metrics]
//! window = { start_s = 2.0 }    # evaluation window [s]
//! suppression = false           # also run without control and report the amplitude ratio
//!
//! [identify]                    # optional: offline LS on the run's trace (identification runs)
//! na = 2
//! nb = 2
//!
//! [outputs]
//! trace = true
//! plots = true
//!
//! [serial]                      # optional: drive the physical rig or `rig emulate`
//! port = "/dev/ttyUSB0"         # [plant] above then runs as the shadow twin
//! stale_ms = 20.0               # no sample for this long stops the law, in [5, 1000]
//! baud = 1000000                # a UART's rate; ptys and USB CDC ignore it
//! ```
//!
//! Parsing is strict: unknown keys are errors, and every error names the file, the line and the
//! column, and what was expected. Values out of range are rejected with the allowed range.
//! Relative paths are relative to the scenario file.

use crate::config::PlantConfig;
use crate::params::RigParams;
use controller::arx::{ArxModel, line_col};
use controller::design::{AxisPoles, DEFAULT_CONDITION_LIMIT, DesignSpec};
use controller::estimator::EstimatorConfig;
use controller::io::AXES;
use controller::law::{
    ControlLaw, DEFAULT_U_MAX_V, FixedRst, OpenLoop, Pid, PidGains, SelfTuning, SelfTuningConfig,
};
use controller::metrics::Window;
use controller::signal::Signal;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The paper's Table 1, built in (`model = "builtin:table1"`).
pub const TABLE1_TOML: &str = include_str!("../../assets/models/table1.toml");

/// The paper preset, built in (`preset = "paper"` when no file is found).
pub const PAPER_RIG_TOML: &str = include_str!("../../assets/rigs/paper.toml");

/// Longest scenario [s]: a day.
pub const MAX_DURATION_S: f64 = 86_400.0;

/// One value for both axes, or one per axis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis {
    /// The same value on both axes.
    One(f64),
    /// `[M1, M2]`.
    Two([f64; AXES]),
}

impl PerAxis {
    /// The value of axis i.
    pub fn get(&self, i: usize) -> f64 {
        match self {
            PerAxis::One(v) => *v,
            PerAxis::Two(v) => v[i.min(AXES - 1)],
        }
    }
}

fn default_zeta() -> PerAxis {
    PerAxis::One(0.7)
}
fn default_wn() -> PerAxis {
    PerAxis::One(200.0)
}
fn default_d() -> usize {
    2
}
fn default_rail() -> f64 {
    DEFAULT_U_MAX_V
}
fn default_condition_limit() -> f64 {
    DEFAULT_CONDITION_LIMIT
}
fn default_state_limit() -> f64 {
    controller::law::DEFAULT_STATE_LIMIT
}
fn yes() -> bool {
    true
}

/// The control law and its parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LawSection {
    /// No control: 0 V on both motors (the uncontrolled baseline of Fig. 9).
    None,
    /// Open-loop voltages [V], e.g. the ±5 V PRBS of the identification.
    OpenLoop {
        /// Motor 1 voltage signal [V].
        m1: Signal,
        /// Motor 2 voltage signal [V].
        m2: Signal,
        /// Rail [V], default 9.
        #[serde(default = "default_rail")]
        u_max_v: f64,
    },
    /// One PID per axis (Fig. 4).
    Pid {
        /// Gains of axis 1.
        m1: PidGains,
        /// Gains of axis 2.
        m2: PidGains,
        /// Rail [V], default 9.
        #[serde(default = "default_rail")]
        u_max_v: f64,
    },
    /// Pole placement on a fixed model, no adaptation.
    FixedRst {
        /// The model file (relative to the scenario) or `builtin:table1`.
        model: String,
        /// Damping ratio ζ of the desired poles, default 0.7.
        #[serde(default = "default_zeta")]
        zeta: PerAxis,
        /// Natural frequency ωn [rad/s], default 200.
        #[serde(default = "default_wn")]
        wn_rad_per_s: PerAxis,
        /// Delay d [samples], default 2.
        #[serde(default = "default_d")]
        d: usize,
        /// Rail [V], default 9.
        #[serde(default = "default_rail")]
        u_max_v: f64,
        /// Anti-windup conditioning (ours), default off.
        #[serde(default)]
        conditioning: bool,
    },
    /// The paper's self-tuning controller.
    SelfTuning {
        /// θ(0): the model file (relative to the scenario) or `builtin:table1`.
        model: String,
        /// The estimator.
        estimator: EstimatorConfig,
        /// Damping ratio ζ, default 0.7.
        #[serde(default = "default_zeta")]
        zeta: PerAxis,
        /// Natural frequency ωn [rad/s], default 200.
        #[serde(default = "default_wn")]
        wn_rad_per_s: PerAxis,
        /// Delay d [samples], default 2.
        #[serde(default = "default_d")]
        d: usize,
        /// Rail [V], default 9.
        #[serde(default = "default_rail")]
        u_max_v: f64,
        /// Anti-windup conditioning (ours), default off: the paper's plain law.
        #[serde(default)]
        conditioning: bool,
        /// Bound on each element of the RST state [mm].
        #[serde(default = "default_state_limit")]
        state_limit: f64,
        /// Largest acceptable condition number of the Diophantine system.
        #[serde(default = "default_condition_limit")]
        condition_limit: f64,
    },
}

impl LawSection {
    /// The kind, as written in files.
    pub fn kind(&self) -> &'static str {
        match self {
            LawSection::None => "none",
            LawSection::OpenLoop { .. } => "open_loop",
            LawSection::Pid { .. } => "pid",
            LawSection::FixedRst { .. } => "fixed_rst",
            LawSection::SelfTuning { .. } => "self_tuning",
        }
    }

    /// The model file the law reads, if any.
    pub fn model(&self) -> Option<&str> {
        match self {
            LawSection::FixedRst { model, .. } | LawSection::SelfTuning { model, .. } => {
                Some(model)
            }
            _ => None,
        }
    }

    /// The rail [V].
    pub fn u_max_v(&self) -> f64 {
        match self {
            LawSection::None => DEFAULT_U_MAX_V,
            LawSection::OpenLoop { u_max_v, .. }
            | LawSection::Pid { u_max_v, .. }
            | LawSection::FixedRst { u_max_v, .. }
            | LawSection::SelfTuning { u_max_v, .. } => *u_max_v,
        }
    }
}

/// The rig preset and its overrides.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigSection {
    /// A preset name (`assets/rigs/NAME.toml`, `paper` is built in) or a path to a rig file.
    #[serde(default = "paper")]
    pub preset: String,
    /// Values that replace the preset's, with the preset file's keys.
    #[serde(default)]
    pub overrides: toml::Table,
}

fn paper() -> String {
    "paper".into()
}

impl Default for RigSection {
    fn default() -> Self {
        RigSection {
            preset: paper(),
            overrides: toml::Table::new(),
        }
    }
}

/// References per mass [m].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSection {
    /// Reference of M1 [m].
    #[serde(default = "zero")]
    pub m1: Signal,
    /// Reference of M2 [m].
    #[serde(default = "zero")]
    pub m2: Signal,
}

fn zero() -> Signal {
    Signal::Zero
}

impl Default for ReferenceSection {
    fn default() -> Self {
        ReferenceSection {
            m1: Signal::Zero,
            m2: Signal::Zero,
        }
    }
}

/// How to evaluate the run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MetricsSection {
    /// Evaluation window [s]; default the whole run.
    #[serde(default = "all")]
    pub window: Window,
    /// Also run the same scenario without control (law = none, same disturbance and seed) and
    /// report `suppression_ratio` per mass. Default false.
    #[serde(default)]
    pub suppression: bool,
}

fn all() -> Window {
    Window::ALL
}

impl Default for MetricsSection {
    fn default() -> Self {
        MetricsSection {
            window: Window::ALL,
            suppression: false,
        }
    }
}

/// Offline identification of the run's data (the paper's Table 1 procedure).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IdentifySection {
    /// Order of A, default 2.
    #[serde(default = "two")]
    pub na: usize,
    /// Order of B, default 2.
    #[serde(default = "two")]
    pub nb: usize,
    /// Data before this time [s] are not used, default 0.
    #[serde(default)]
    pub skip_s: f64,
    /// Also write the model here (relative to the scenario file), e.g. the θ(0) of later runs.
    #[serde(default)]
    pub write: Option<String>,
}

fn two() -> usize {
    2
}

/// What a run writes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputsSection {
    /// The CSV trace, default true.
    #[serde(default = "yes")]
    pub trace: bool,
    /// PNG plots, default true.
    #[serde(default = "yes")]
    pub plots: bool,
    /// Per-tick z-plane analysis in the trace (about 10 µs a tick), default true.
    #[serde(default = "yes")]
    pub pole_analysis: bool,
}

impl Default for OutputsSection {
    fn default() -> Self {
        OutputsSection {
            trace: true,
            plots: true,
            pole_analysis: true,
        }
    }
}

/// Drive a physical rig (or the emulator) over the serial bridge; `[plant]` is then the shadow
/// twin that runs in lockstep on the same applied commands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SerialSection {
    /// The port, e.g. `/dev/ttyUSB0` or the pty `rig emulate` prints.
    pub port: String,
    /// No sample for this long marks the link stale and stops the law [ms], in [5, 1000].
    /// Default 20 (eight ticks). A USB-serial adapter's latency timer (16 ms on FTDI chips by
    /// default) needs lowering, or a longer limit here.
    #[serde(default = "default_stale_ms")]
    pub stale_ms: f64,
    /// Baud rate of a UART, in [230400, 12000000]; ptys and USB CDC ignore it. Default 1 000 000.
    #[serde(default = "default_baud")]
    pub baud: u32,
}

fn default_stale_ms() -> f64 {
    20.0
}

fn default_baud() -> u32 {
    1_000_000
}

impl SerialSection {
    /// A section with the defaults for `port`.
    pub fn new(port: impl Into<String>) -> Self {
        Self {
            port: port.into(),
            stale_ms: default_stale_ms(),
            baud: default_baud(),
        }
    }
}

/// One experiment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used for output directories.
    pub name: String,
    /// What the experiment shows.
    #[serde(default)]
    pub description: String,
    /// Duration [s], in (0, 86400].
    pub duration_s: f64,
    /// Seed of every random stream of the plant. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// The plant (a simulated one; the shadow twin when `[serial]` is given).
    #[serde(default)]
    pub plant: PlantConfig,
    /// The rig preset and overrides.
    #[serde(default)]
    pub rig: RigSection,
    /// The law.
    pub law: LawSection,
    /// References per mass [m].
    #[serde(default)]
    pub reference: ReferenceSection,
    /// Evaluation.
    #[serde(default)]
    pub metrics: MetricsSection,
    /// Offline identification of the run's data.
    #[serde(default)]
    pub identify: Option<IdentifySection>,
    /// Outputs.
    #[serde(default)]
    pub outputs: OutputsSection,
    /// The serial rig, when driving hardware.
    #[serde(default)]
    pub serial: Option<SerialSection>,
}

/// A scenario error: the file, a position and what was expected.
#[derive(Debug, thiserror::Error, Clone, PartialEq)]
#[error("{file}:{line}:{column}: {message}")]
pub struct ScenarioError {
    /// The scenario file.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column.
    pub column: usize,
    /// What was wrong and what was expected.
    pub message: String,
}

/// A scenario read from a file, with what it refers to loaded.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The parsed scenario.
    pub scenario: Scenario,
    /// Its file.
    pub path: PathBuf,
    /// The rig parameters after the overrides.
    pub params: RigParams,
    /// The law's model (θ(0) or the fixed model), when the law has one.
    pub model: Option<ArxModel>,
    /// The ARX plant's model (plant kind = "arx").
    pub plant_model: Option<ArxModel>,
    text: String,
}

/// The span (byte range) of a dotted key path in TOML text, or of its longest existing prefix.
fn locate(text: &str, path: &[&str]) -> Option<std::ops::Range<usize>> {
    use toml::de::{DeTable, DeValue};
    let root = DeTable::parse(text).ok()?;
    let mut table = root.get_ref();
    let mut best: Option<std::ops::Range<usize>> = None;
    for seg in path {
        let found = table.iter().find(|(k, _)| k.get_ref().as_ref() == *seg);
        match found {
            Some((k, v)) => {
                best = Some(k.span());
                match v.get_ref() {
                    DeValue::Table(t) => table = t,
                    _ => {
                        best = Some(v.span());
                        break;
                    }
                }
            }
            None => break,
        }
    }
    best
}

impl LoadedScenario {
    /// Reads and checks a scenario file, loading its rig preset and models.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError {
            file: file.clone(),
            line: 1,
            column: 1,
            message: format!("cannot read the scenario: {e}"),
        })?;
        Self::from_str(&text, path)
    }

    /// Parses scenario text as if it were the file `path` (paths resolve against its directory).
    pub fn from_str(text: &str, path: &Path) -> Result<Self, ScenarioError> {
        let file = path.display().to_string();
        let scenario: Scenario = toml::from_str(text).map_err(|e| {
            let start = e
                .span()
                .map(|s| refine_unknown_field(text, s, e.message()))
                .unwrap_or(0);
            let (line, column) = line_col(text, start);
            ScenarioError {
                file: file.clone(),
                line,
                column,
                message: e.message().trim().to_string(),
            }
        })?;
        let mut loaded = LoadedScenario {
            params: RigParams::paper().map_err(|e| ScenarioError {
                file: file.clone(),
                line: 1,
                column: 1,
                message: format!("built-in paper preset: {e}"),
            })?,
            path: path.to_path_buf(),
            model: None,
            plant_model: None,
            text: text.to_string(),
            scenario,
        };
        loaded.check()?;
        Ok(loaded)
    }

    /// The scenario file's directory.
    pub fn base_dir(&self) -> PathBuf {
        self.path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."))
    }

    /// An error at a dotted key path of this scenario.
    pub fn error_at(&self, path: &[&str], message: impl Into<String>) -> ScenarioError {
        let (line, column) = locate(&self.text, path)
            .map(|r| line_col(&self.text, r.start))
            .unwrap_or((1, 1));
        ScenarioError {
            file: self.path.display().to_string(),
            line,
            column,
            message: message.into(),
        }
    }

    /// Resolves a path written in the scenario against its directory.
    pub fn resolve(&self, p: &str) -> PathBuf {
        let pb = PathBuf::from(p);
        if pb.is_absolute() {
            pb
        } else {
            self.base_dir().join(pb)
        }
    }

    fn load_model(&self, at: &[&str], name: &str) -> Result<ArxModel, ScenarioError> {
        if name == "builtin:table1" {
            return ArxModel::from_toml_str(TABLE1_TOML, "builtin:table1")
                .map_err(|e| self.error_at(at, e.to_string()));
        }
        let p = self.resolve(name);
        ArxModel::from_toml_file(&p).map_err(|e| self.error_at(at, format!("model: {e}")))
    }

    fn load_rig(&self) -> Result<RigParams, ScenarioError> {
        let preset = &self.scenario.rig.preset;
        let at = ["rig", "preset"];
        let base = if preset == "paper" {
            // The shipped preset, built in so that scenarios run from anywhere.
            RigParams::from_toml_str(PAPER_RIG_TOML, "builtin:paper")
                .map_err(|e| self.error_at(&at, e.to_string()))?
        } else {
            let direct = self.resolve(preset);
            let p = if direct.extension().is_some() {
                direct
            } else {
                // A bare name: assets/rigs/NAME.toml next to the scenarios tree.
                let mut dir = self.base_dir();
                let mut found = None;
                for _ in 0..4 {
                    let cand = dir.join("assets/rigs").join(format!("{preset}.toml"));
                    let cand2 = dir.join("rigs").join(format!("{preset}.toml"));
                    if cand.exists() {
                        found = Some(cand);
                        break;
                    }
                    if cand2.exists() {
                        found = Some(cand2);
                        break;
                    }
                    if !dir.pop() {
                        break;
                    }
                }
                found.ok_or_else(|| {
                    self.error_at(
                        &at,
                        format!(
                            "no rig preset `{preset}`: expected `paper`, a path to a rig TOML file, \
                             or a name under assets/rigs/"
                        ),
                    )
                })?
            };
            RigParams::from_toml_file(&p).map_err(|e| self.error_at(&at, e.to_string()))?
        };
        if self.scenario.rig.overrides.is_empty() {
            return Ok(base);
        }
        base.with_overrides(&self.scenario.rig.overrides)
            .map_err(|e| self.error_at(&["rig", "overrides"], format!("rig overrides: {e}")))
    }

    fn check(&mut self) -> Result<(), ScenarioError> {
        let s = self.scenario.clone();
        let dt = 1.0 / 400.0;
        if !(s.duration_s > 0.0 && s.duration_s <= MAX_DURATION_S) {
            return Err(self.error_at(
                &["duration_s"],
                format!(
                    "duration_s = {}: must be in (0, {MAX_DURATION_S}] seconds",
                    s.duration_s
                ),
            ));
        }
        if s.name.trim().is_empty()
            || s.name.contains(['/', '\\'])
            || s.name.chars().any(|c| c.is_control())
        {
            return Err(self.error_at(
                &["name"],
                "name: must be a non-empty name without slashes (it names the output directory)",
            ));
        }
        self.params = self.load_rig()?;
        let mut plant = s.plant.clone();
        plant.seed = s.seed;
        if let Some(m) = &plant.arx_model {
            let p = self.resolve(&m.display().to_string());
            let model = ArxModel::from_toml_file(&p)
                .map_err(|e| self.error_at(&["plant", "arx_model"], e.to_string()))?;
            plant.arx_model = Some(p);
            self.plant_model = Some(model);
        }
        plant.validate().map_err(|e| {
            let field = config_field(&e);
            let mut path: Vec<&str> = vec!["plant"];
            path.extend(field.split('.'));
            self.error_at(&path, e.to_string())
        })?;
        self.scenario.plant = plant;
        for (axis, sig) in [("m1", &s.reference.m1), ("m2", &s.reference.m2)] {
            sig.validate(dt).map_err(|e| {
                self.error_at(
                    &["reference", axis, e.field],
                    format!("reference.{axis}: {e}"),
                )
            })?;
        }
        let w = s.metrics.window;
        let end_ok = w.end_s.is_none_or(|e| e > w.start_s && e <= s.duration_s);
        if !(w.start_s >= 0.0 && w.start_s < s.duration_s && end_ok) {
            return Err(self.error_at(
                &["metrics", "window"],
                format!(
                    "metrics.window = {{ start_s = {}{} }}: start_s must be in [0, {}) s (the \
                     duration), and end_s after it and at most the duration",
                    w.start_s,
                    w.end_s.map_or(String::new(), |e| format!(", end_s = {e}")),
                    s.duration_s
                ),
            ));
        }
        if let Some(id) = &s.identify {
            if !(1..=8).contains(&id.na) || !(1..=8).contains(&id.nb) {
                return Err(self.error_at(
                    &["identify"],
                    format!(
                        "identify: na = {}, nb = {}: each must be in 1..=8",
                        id.na, id.nb
                    ),
                ));
            }
            if !(id.skip_s >= 0.0 && id.skip_s < s.duration_s) {
                return Err(self.error_at(
                    &["identify", "skip_s"],
                    format!(
                        "identify.skip_s = {}: must be in [0, {}) s",
                        id.skip_s, s.duration_s
                    ),
                ));
            }
        }
        if let Some(se) = &s.serial {
            if !(5.0..=1000.0).contains(&se.stale_ms) {
                return Err(self.error_at(
                    &["serial", "stale_ms"],
                    format!("serial.stale_ms = {}: must be in [5, 1000] ms", se.stale_ms),
                ));
            }
            if !(230_400..=12_000_000).contains(&se.baud) {
                return Err(self.error_at(
                    &["serial", "baud"],
                    format!(
                        "serial.baud = {}: must be in [230400, 12000000] (a SAMPLE stream at \
                         400 Hz needs 230400)",
                        se.baud
                    ),
                ));
            }
            if se.port.trim().is_empty() {
                return Err(self.error_at(&["serial", "port"], "serial.port is empty"));
            }
        }
        if let Some(name) = s.law.model() {
            self.model = Some(self.load_model(&["law", "model"], name)?);
        }
        // Build the law once to check every parameter.
        self.build_law(dt)?;
        Ok(())
    }

    /// Builds the law at tick period `dt_s`.
    pub fn build_law(&self, dt_s: f64) -> Result<Box<dyn ControlLaw>, ScenarioError> {
        let law = &self.scenario.law;
        let rail_ok = |u: f64| u > 0.0 && u.is_finite();
        if !rail_ok(law.u_max_v()) {
            return Err(self.error_at(
                &["law", "u_max_v"],
                format!(
                    "law.u_max_v = {}: must be a positive voltage",
                    law.u_max_v()
                ),
            ));
        }
        let spec = |zeta: &PerAxis, wn: &PerAxis, d: usize, limit: f64| DesignSpec {
            poles: (0..AXES)
                .map(|i| AxisPoles {
                    zeta: zeta.get(i),
                    wn_rad_per_s: wn.get(i),
                })
                .collect(),
            d,
            dt_s,
            condition_limit: limit,
        };
        let design_path = |e: &controller::design::DesignError| -> Vec<&'static str> {
            match e {
                controller::design::DesignError::Parameter { name, .. } => match *name {
                    "zeta" => vec!["law", "zeta"],
                    "wn_rad_per_s" => vec!["law", "wn_rad_per_s"],
                    "d" => vec!["law", "d"],
                    "condition_limit" => vec!["law", "condition_limit"],
                    _ => vec!["law"],
                },
                _ => vec!["law", "model"],
            }
        };
        Ok(match law {
            LawSection::None => Box::new(controller::law::ZeroLaw::default()),
            LawSection::OpenLoop { m1, m2, u_max_v } => Box::new(
                OpenLoop::new([m1.clone(), m2.clone()], dt_s)
                    .map_err(|e| {
                        let axis = if m1.validate(dt_s).is_err() {
                            "m1"
                        } else {
                            "m2"
                        };
                        self.error_at(&["law", axis, e.field], format!("law.{axis}: {e}"))
                    })?
                    .with_u_max_v(*u_max_v),
            ),
            LawSection::Pid { m1, m2, u_max_v } => Box::new(
                Pid::new([*m1, *m2], dt_s)
                    .map_err(|e| {
                        let axis = if m1.validate().is_err() { "m1" } else { "m2" };
                        self.error_at(&["law", axis], e)
                    })?
                    .with_u_max_v(*u_max_v),
            ),
            LawSection::FixedRst {
                zeta,
                wn_rad_per_s,
                d,
                u_max_v,
                conditioning,
                ..
            } => {
                let model = self
                    .model
                    .clone()
                    .ok_or_else(|| self.error_at(&["law", "model"], "law.model: not loaded"))?;
                Box::new(
                    FixedRst::new(model, spec(zeta, wn_rad_per_s, *d, DEFAULT_CONDITION_LIMIT))
                        .map_err(|e| self.error_at(&design_path(&e), format!("law: {e}")))?
                        .with_u_max_v(*u_max_v)
                        .with_conditioning(*conditioning),
                )
            }
            LawSection::SelfTuning {
                estimator,
                zeta,
                wn_rad_per_s,
                d,
                u_max_v,
                conditioning,
                state_limit,
                condition_limit,
                ..
            } => {
                let model = self
                    .model
                    .clone()
                    .ok_or_else(|| self.error_at(&["law", "model"], "law.model: not loaded"))?;
                let cfg = SelfTuningConfig {
                    estimator: estimator.clone(),
                    design: spec(zeta, wn_rad_per_s, *d, *condition_limit),
                    u_max_v: *u_max_v,
                    conditioning: *conditioning,
                    state_limit: *state_limit,
                };
                Box::new(SelfTuning::new(model, cfg).map_err(|e| {
                    use controller::law::SelfTuningError as E;
                    let path = match &e {
                        E::Estimator(controller::estimator::EstimatorError::Parameter {
                            name,
                            ..
                        }) => vec!["law", "estimator", name],
                        E::Design(de) => design_path(de),
                        E::Parameter { name, .. } => vec!["law", name],
                        _ => vec!["law"],
                    };
                    self.error_at(&path, format!("law: {e}"))
                })?)
            }
        })
    }

    /// The scenario with every default written out and every path absolute, so that a run can
    /// be repeated exactly from anywhere.
    pub fn resolved(&self) -> Scenario {
        let mut s = self.scenario.clone();
        let abs = |p: PathBuf| std::fs::canonicalize(&p).unwrap_or(p);
        if let LawSection::FixedRst { model, .. } | LawSection::SelfTuning { model, .. } =
            &mut s.law
        {
            if model != "builtin:table1" {
                *model = abs(self.resolve(model)).display().to_string();
            }
        }
        if s.rig.preset != "paper" {
            let direct = self.resolve(&s.rig.preset);
            if direct.exists() {
                s.rig.preset = abs(direct).display().to_string();
            }
        }
        if let Some(id) = &mut s.identify {
            if let Some(w) = &mut id.write {
                *w = abs(self.resolve(w)).display().to_string();
            }
        }
        s
    }
}

/// serde reports an unknown key inside an internally tagged table (`[law]`, signals, estimators)
/// at the whole table; find the key itself inside that span.
fn refine_unknown_field(text: &str, span: std::ops::Range<usize>, message: &str) -> usize {
    let key = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.split('`').next());
    let Some(key) = key else {
        return span.start;
    };
    // The span may be only the table's header: search to the next header.
    let tail = span.end.min(text.len());
    let end = text[tail..].find("\n[").map_or(text.len(), |i| tail + i);
    let region = &text[span.start.min(end)..end];
    let bytes = region.as_bytes();
    let mut from = 0;
    while let Some(i) = region[from..].find(key) {
        let at = from + i;
        let before_ok =
            at == 0 || matches!(bytes[at - 1], b' ' | b'\t' | b'\n' | b'{' | b',' | b'"');
        let after = region[at + key.len()..].trim_start_matches([' ', '\t', '"']);
        if before_ok && after.starts_with('=') {
            return span.start + at;
        }
        from = at + key.len();
    }
    span.start
}

fn config_field(e: &crate::config::ConfigError) -> String {
    match e {
        crate::config::ConfigError::Invalid { field, .. } => field.clone(),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<LoadedScenario, ScenarioError> {
        LoadedScenario::from_str(text, Path::new("/tmp/scn/test.toml"))
    }

    const BASE: &str = r#"name = "t"
duration_s = 2.0

[plant]
kind = "linear"

[law]
kind = "fixed_rst"
model = "builtin:table1"

[reference]
m1 = { kind = "sine", amplitude = 0.002, frequency_hz = 1.0 }
"#;

    #[test]
    fn a_minimal_scenario_loads() {
        let s = parse(BASE).unwrap();
        assert_eq!(s.scenario.law.kind(), "fixed_rst");
        assert!(s.model.is_some());
        assert_eq!(s.scenario.reference.m2, Signal::Zero);
    }

    #[test]
    fn unknown_keys_name_line_and_column() {
        let t = BASE.replace("kind = \"linear\"", "kind = \"linear\"\ncolour = \"red\"");
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, 6, "{e}");
        assert!(e.message.contains("colour"), "{e}");
        assert!(e.to_string().starts_with("/tmp/scn/test.toml:6:"), "{e}");
    }

    #[test]
    fn out_of_range_values_give_the_range_and_position() {
        let t = BASE.replace("duration_s = 2.0", "duration_s = -2.0");
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.message.contains("(0, 86400]"), "{e}");

        let t = BASE.replace("frequency_hz = 1.0", "frequency_hz = 900.0");
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, 12, "{e}");
        assert!(
            e.message.contains("frequency_hz") && e.message.contains("200"),
            "{e}"
        );

        let t = BASE.replace(
            "model = \"builtin:table1\"",
            "model = \"builtin:table1\"\nzeta = -0.5",
        );
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, 10, "{e}");
        assert!(e.message.contains("zeta"), "{e}");

        let t = format!("{BASE}\n[serial]\nport = \"/dev/ttyUSB0\"\nstale_ms = 2.0\n");
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, t.lines().count(), "{e}");
        assert!(
            e.message.contains("stale_ms") && e.message.contains("[5, 1000]"),
            "{e}"
        );
        let t = format!("{BASE}\n[serial]\nport = \"/dev/ttyUSB0\"\n");
        let ok = parse(&t).unwrap();
        let se = ok.scenario.serial.as_ref().unwrap();
        assert_eq!((se.stale_ms, se.baud), (20.0, 1_000_000));

        let t = BASE.replace("model = \"builtin:table1\"", "model = \"missing.toml\"");
        let e = parse(&t).unwrap_err();
        assert_eq!(e.line, 9, "{e}");
        assert!(e.message.contains("/tmp/scn/missing.toml"), "{e}");
    }

    #[test]
    fn estimator_parameters_are_located() {
        let t = r#"name = "t"
duration_s = 1.0
[law]
kind = "self_tuning"
model = "builtin:table1"
estimator = { kind = "rls_forgetting", lambda = 1.5 }
"#;
        let e = parse(t).unwrap_err();
        assert_eq!(e.line, 6, "{e}");
        assert!(
            e.message.contains("lambda") && e.message.contains("(0, 1]"),
            "{e}"
        );
        let t2 = t.replace("lambda = 1.5", "lambda = 0.995, mu = 2");
        let e = parse(&t2).unwrap_err();
        assert!(e.message.contains("mu"), "{e}");
    }
}
