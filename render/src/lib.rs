//! The viewer of the rig (docs/design.md §13).
//!
//! - [`store`]: a bounded time-series store with per-channel min/max pyramids, filled by the loop
//!   thread through a non-blocking [`store::StoreWriter`], queried by the UI at pixel resolution.
//! - [`plots`]: egui_plot time plots that draw from the store through the decimation.
//! - [`rig`]: the 3D rig drawn with wgpu (an egui paint callback) and rendered headless to PNG.
//! - [`offscreen`]: any egui UI (the whole viewer) rendered to an image without a window.
//! - [`report`]: PNG plots of runs (plotters): tracking, control with rails, estimates, Fig. 2/9.
//! - [`compare`]: overlaid PNG plots of several runs (`rig compare`).
//! - [`demo`]: a demo app shell with synthetic signals (`cargo run -p render --example demo`).
//! - [`display`]: whether a window can open here.

pub mod adaptation_plot;
pub mod compare;
pub mod demo;
pub mod display;
pub mod freq_plot;
pub mod frf_plot;
pub mod live;
pub mod offscreen;
pub mod plots;
pub mod report;
pub mod resid_plot;
pub mod rig;
pub mod store;
pub mod timing_plot;
pub mod transmit_plot;
pub mod viewer;

/// The lib's own tests keep the Wayland probe quiet as `rig` does
/// ([`display::quiet_wayland_probe`]): kittest's wgpu set-up (lavapipe) would print `error:
/// XDG_RUNTIME_DIR is invalid or not set in the environment.` for every instance on a machine
/// without Wayland. The environment may only be written while one thread exists, and libtest
/// starts its threads in `main`, so the call runs from the ELF `.init_array`, before `main`.
#[cfg(all(test, target_os = "linux"))]
mod quiet_tests {
    extern "C" fn before_main() {
        // SAFETY: `.init_array` functions run before `main`, while the process has one thread.
        unsafe { crate::display::quiet_wayland_probe() }
    }

    #[used]
    #[unsafe(link_section = ".init_array")]
    static BEFORE_MAIN: extern "C" fn() = before_main;

    /// A wgpu test of this binary, run again as a child as on a machine without Wayland (no
    /// session variables), prints no `error:` line.
    #[test]
    fn the_render_tests_print_no_error_line() {
        let child = "viewer::freq_panel::tests::frequency_panel_snapshot";
        let run = std::process::Command::new(std::env::current_exe().expect("the test binary"))
            .args([child, "--exact", "--test-threads=1"])
            .env_remove("WAYLAND_DISPLAY")
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("NODEVICE_SELECT")
            .output()
            .expect("the test binary runs");
        let stdout = String::from_utf8_lossy(&run.stdout);
        let stderr = String::from_utf8_lossy(&run.stderr);
        // The premise: the child ran the wgpu test, and it passed.
        assert!(
            run.status.success() && stdout.contains("1 passed"),
            "{child} failed:\n{stdout}\n{stderr}"
        );
        let errors: Vec<&str> = stderr.lines().filter(|l| l.contains("error:")).collect();
        assert!(errors.is_empty(), "{child} printed:\n{}", errors.join("\n"));
    }
}
