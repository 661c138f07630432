//! One module per subcommand.

pub mod bench;
pub mod design;
pub mod emulate;
pub mod identify;
pub mod paper;
pub mod regress;
pub mod run;
pub mod sweep;
pub mod view;

/// The bridge's settings from a scenario's `[serial]` section (the other settings keep the
/// bridge's defaults).
pub fn serial_config(s: &sim::scenario::SerialSection) -> controller::bridge::SerialConfig {
    controller::bridge::SerialConfig {
        baud: s.baud,
        stale_after_s: s.stale_ms * 1e-3,
        ..controller::bridge::SerialConfig::default()
    }
}
