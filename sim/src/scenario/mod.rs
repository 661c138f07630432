//! Scenario files: one TOML file holds one experiment (docs/design.md §10).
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
//! stale_ms = 20.0               # no sample for this long stops the law, in [5, 500] ms
//! baud = 1000000                # a UART's rate; ptys and USB CDC ignore it
//! ```
//!
//! Parsing is strict: unknown keys are errors, and every error names the file, the line and the
//! column, and what was expected. Values out of range are rejected with the allowed range.
//! Relative paths are relative to the scenario file.
//!
//! The module is split by concept: [`schema`] (the sections and their defaults), [`load`]
//! ([`LoadedScenario`]: parsing, checks, the rig preset and models, errors with positions),
//! [`files`] (the one route from a name in a scenario to a model or rig file: built-ins, paths
//! relative to the scenario, the assets directory) and
//! [`law`] (how the `[law]` section becomes a law, and the catalogue of laws), with [`ranges`]
//! (the range of every key, docs/scenario-ranges.md) and [`diag`] (messages that name the key and
//! point at it).

pub mod diag;
pub mod files;
pub mod law;
pub mod load;
pub mod ranges;
pub mod schema;

pub use diag::ScenarioError;
pub use files::{
    BUILTIN_PAPER, BUILTIN_PAPER_RIG, BUILTIN_TABLE1, Named, PAPER_RIG_MODEL_TOML, PAPER_RIG_TOML,
    TABLE1_TOML,
};
pub use law::{DEFAULT_MODEL, LawError, LawKind, default_pid, load_model};
pub use load::LoadedScenario;
pub use schema::{
    IdentifySection, LawSection, MAX_DURATION_S, MetricsSection, MissPolicySetting, OutputsSection,
    PerAxis, ReferenceSection, RigSection, STALE_MS_MAX, STALE_MS_MIN, Scenario, SerialSection,
};
