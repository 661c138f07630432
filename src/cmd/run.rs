//! `rig run` and `rig check`: scenarios headless, with traces, metrics, plots and a summary.

use anyhow::{Context, Result, bail};
use clap::Args;
use controller::io::{Axes, Command, LinkInfo, LinkSummary, RigIo, RigIoError, Sample, TrueState};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use sim::experiment::{self, Metrics, RunOptions, RunOutput};
use sim::scenario::LoadedScenario;
use sim::trace::TraceReader;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

/// Arguments of `rig run`.
#[derive(Args, Debug)]
pub struct RunArgs {
    /// Scenario files (TOML).
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
    /// Output directory; each run writes DIR/<scenario name>/.
    #[arg(long, default_value = "out")]
    pub out: PathBuf,
    /// Skip the PNG plots (the trace and metrics are still written).
    #[arg(long)]
    pub no_plots: bool,
    /// No progress bar and no summary table.
    #[arg(long)]
    pub quiet: bool,
    /// With `[serial]`: clear a latched rig fault (watchdog, soft limit, e-stop) before arming.
    #[arg(long)]
    pub clear_fault: bool,
}

/// A rig whose next exchange fails with [`RigIoError::Interrupted`] once Ctrl-C or SIGTERM came
/// (`interrupt`); everything else goes to the rig.
struct Interruptible<R>(R);

impl<R: RigIo> RigIo for Interruptible<R> {
    fn dt_s(&self) -> f64 {
        self.0.dt_s()
    }
    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        if super::interrupt::interrupted() {
            return Err(RigIoError::Interrupted("Ctrl-C or SIGTERM".into()));
        }
        self.0.exchange(command)
    }
    fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
        self.0.submit(command)
    }
    fn true_state(&self) -> Option<TrueState> {
        self.0.true_state()
    }
    fn link(&self) -> Option<LinkInfo> {
        self.0.link()
    }
    fn link_summary(&self) -> Option<LinkSummary> {
        self.0.link_summary()
    }
    fn shadow_m(&self) -> Option<Axes> {
        self.0.shadow_m()
    }
    fn recover(&mut self) -> Result<(), RigIoError> {
        self.0.recover()
    }
    fn is_clock_master(&self) -> bool {
        self.0.is_clock_master()
    }
}

/// Arguments of `rig check`.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Scenario files to validate without running.
    #[arg(required = true)]
    pub scenarios: Vec<PathBuf>,
}

/// A progress bar on a terminal, nothing in CI or when output is piped.
pub fn progress_bar(total: u64, label: &str, quiet: bool) -> ProgressBar {
    let on = !quiet && std::io::stderr().is_terminal() && std::env::var_os("CI").is_none();
    let pb = ProgressBar::with_draw_target(
        Some(total),
        if on {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    if let Ok(style) =
        ProgressStyle::with_template("{prefix:>28} [{bar:32}] {pos}/{len} ticks {elapsed_precise}")
    {
        pb.set_style(style.progress_chars("=> "));
    }
    pb.set_prefix(label.to_string());
    pb
}

/// Runs one loaded scenario into `dir`, with plots unless `no_plots`; `clear_fault` clears a
/// latched fault of a serial rig before arming it.
pub fn run_one(
    loaded: &LoadedScenario,
    dir: &Path,
    no_plots: bool,
    quiet: bool,
    clear_fault: bool,
) -> Result<RunOutput> {
    let sc = &loaded.scenario;
    let total = (sc.duration_s / sim::TICK_S).round() as u64 + 1;
    let pb = progress_bar(total, &sc.name, quiet);
    let mut report = |done: u64, _total: u64| pb.set_position(done);
    let opts = RunOptions {
        out_dir: Some(dir.to_path_buf()),
        progress: Some(&mut report),
    };
    let out = match &sc.serial {
        None => experiment::run(loaded, opts),
        Some(serial) => {
            // The loop keeps the rig's deadline: SCHED_FIFO for this thread while it runs.
            let rt = controller::realtime::RealtimeScope::enter(
                "the loop thread",
                controller::realtime::DEFAULT_PRIORITY,
            );
            let mut rig = super::connect_rig(serial, clear_fault)?;
            // From here on Ctrl-C or SIGTERM ends the run in order: the loop stops at the next
            // tick, the trace gets its end row (code 258, interrupted), the rig is disarmed.
            super::interrupt::install()?;
            let out = experiment::run_with_rig(loaded, &mut Interruptible(&mut rig), opts);
            drop(rt);
            // Leave the rig disarmed at 0 V whatever happened.
            let _ = rig.disarm();
            if !quiet {
                eprintln!("link: {}", rig.link_stats());
            }
            out
        }
    }
    .with_context(|| format!("running {}", loaded.path.display()))?;
    pb.finish_and_clear();
    if sc.outputs.plots && !no_plots {
        plots(loaded, &out, dir)?;
    }
    Ok(out)
}

/// Draws the run's PNG plots into `dir`.
pub fn plots(loaded: &LoadedScenario, out: &RunOutput, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    if let Some(t) = &out.trace {
        let trace = TraceReader::open(t)?;
        let title = loaded.scenario.name.clone();
        files.extend(render::report::run_plots(
            &trace,
            dir,
            &title,
            loaded.scenario.law.u_max_v(),
        )?);
        if let Some(id) = &out.identified {
            let y_hat = sim::identify::simulate_on_trace(&id.model, &trace)?;
            let p = dir.join("identification.png");
            render::report::identification_plot(
                &trace,
                &y_hat,
                id.fit_percent,
                &p,
                &format!("{title}: rig (solid) and identified model (dashed)"),
            )?;
            files.push(p);
        }
        // A serial run: the loop's timing as histograms (timing.png).
        if let Some(link) = &out.link {
            let data = render::timing_plot::TimingData::from_trace(&trace)?;
            let p = dir.join("timing.png");
            let watchdog_s = if link.watchdog_ms > 0.0 {
                link.watchdog_ms * 1e-3
            } else {
                4.0 * sim::TICK_S
            };
            render::timing_plot::timing_plot(
                &data,
                sim::TICK_S,
                watchdog_s,
                &format!("{title}: the loop's timing against the rig"),
                &p,
            )?;
            files.push(p);
        }
        if let Some(b) = &out.baseline_trace {
            let base = TraceReader::open(b)?;
            let p = dir.join("suppression.png");
            render::report::comparison_plot(
                &base,
                &trace,
                &p,
                &format!(
                    "{}: without control (solid) and with control (dashed)",
                    title
                ),
            )?;
            files.push(p);
        }
    }
    Ok(files)
}

/// Formats a metric value for tables.
pub fn fmt_metric(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 1e4 || v.abs() < 1e-2 {
        format!("{v:.4e}")
    } else {
        format!("{v:.4}")
    }
}

/// Prints a run's metrics as a table: one row per metric, one column per mass.
pub fn print_summary(out: &RunOutput, dir: &Path) {
    println!(
        "\n{}: {} ticks ({:.2} s {}) in {:.2} s wall -> {}",
        out.name,
        out.ticks,
        out.last_t_s,
        if out.link.is_some() {
            "of rig time"
        } else {
            "simulated"
        },
        out.wall_s,
        dir.display()
    );
    if let Some(s) = &out.stopped {
        println!("  STOPPED EARLY: {s}");
    }
    print_metrics_table(&out.metrics);
}

/// Why a run ended early, for stderr (printed also with `--quiet`): the tick and the rig time,
/// the end code and its word, what the rig reported (its fault, its missed commands and late
/// ticks; the host's late answers and lost samples) and what to try next.
pub fn explain_stop(out: &RunOutput, stop: &sim::experiment::RunStop) -> String {
    let mut text = format!(
        "error: {} stopped at tick {} ({:.3} s of {} time): {}\n  end code {} ({})",
        out.name,
        stop.tick,
        out.last_t_s,
        if out.link.is_some() {
            "rig"
        } else {
            "simulated"
        },
        stop.message,
        stop.end_code,
        stop.end_name,
    );
    if let Some(l) = &out.link {
        text.push_str(&format!(
            "\n  the rig reported: rig_missed_cmds {}, rig_late_ticks {} (since it booted); the \
             host saw: {} samples, host_late_ticks {}, link_lost_samples {}, frame_errors {}, \
             stale_events {}, disconnects {}; round trip median {} µs, p99 {} µs, max {} µs \
             (watchdog {:.1} ms)",
            l.rig_missed_cmds,
            l.rig_late_ticks,
            l.samples,
            l.host_late_ticks,
            l.link_lost_samples,
            l.frame_errors,
            l.stale_events,
            l.disconnects,
            l.rtt_median_us,
            l.rtt_p99_us,
            l.rtt_max_us,
            l.watchdog_ms,
        ));
    }
    text.push_str(&format!("\n  try: {}", stop.advice));
    text
}

/// The metrics table body.
pub fn print_metrics_table(metrics: &Metrics) {
    let mut names: Vec<&str> = metrics
        .keys()
        .filter_map(|k| k.split_once('.').map(|(_, n)| n))
        .collect();
    names.sort();
    names.dedup();
    println!("  {:<28} {:>14} {:>14}", "metric", "M1 / y1", "M2 / y2");
    for n in names {
        let get = |a: &str, b: &str| {
            metrics
                .get(&format!("{a}.{n}"))
                .or_else(|| metrics.get(&format!("{b}.{n}")))
                .map_or("-".to_string(), |v| {
                    // Counts (`step_count`, `settled_step_count`) are whole numbers.
                    if n.ends_with("_count") && v.fract() == 0.0 {
                        format!("{v:.0}")
                    } else {
                        fmt_metric(*v)
                    }
                })
        };
        println!(
            "  {:<28} {:>14} {:>14}",
            n,
            get("m1", "y1"),
            get("m2", "y2")
        );
    }
}

/// Runs `rig run`.
pub fn run(args: &RunArgs) -> Result<()> {
    let mut failures = 0;
    for path in &args.scenarios {
        let loaded = match LoadedScenario::load(path) {
            Ok(l) => l,
            Err(e) => {
                eprintln!("error: {e}");
                failures += 1;
                continue;
            }
        };
        for w in &loaded.warnings {
            eprintln!("warning: {w}");
        }
        if loaded.scenario.serial.is_some() && super::interrupt::interrupted() {
            eprintln!("interrupted: {} not run", path.display());
            failures += 1;
            continue;
        }
        let dir = args.out.join(&loaded.scenario.name);
        match run_one(&loaded, &dir, args.no_plots, args.quiet, args.clear_fault) {
            Ok(out) => {
                if !args.quiet {
                    print_summary(&out, &dir);
                }
                if let Some(stop) = &out.stop {
                    eprintln!("{}", explain_stop(&out, stop));
                    failures += 1;
                }
            }
            Err(e) => {
                eprintln!("error: {}", crate::error_text::error_text(&e));
                failures += 1;
            }
        }
    }
    if failures > 0 {
        bail!("{failures} of {} scenario(s) failed", args.scenarios.len());
    }
    Ok(())
}

/// Runs `rig check`.
pub fn check(args: &CheckArgs) -> Result<()> {
    let mut failures = 0;
    for path in &args.scenarios {
        match LoadedScenario::load(path) {
            Ok(l) => {
                let n = l.warnings.len();
                println!(
                    "ok    {}  ({}, law {}, plant {}, {} s{})",
                    path.display(),
                    l.scenario.name,
                    l.scenario.law.kind(),
                    l.scenario.plant.kind.name(),
                    l.scenario.duration_s,
                    match n {
                        0 => String::new(),
                        1 => ", 1 warning".to_string(),
                        _ => format!(", {n} warnings"),
                    }
                );
                for w in &l.warnings {
                    println!("warning {w}");
                }
            }
            Err(e) => {
                println!("error {e}");
                failures += 1;
            }
        }
    }
    if failures > 0 {
        bail!(
            "{failures} of {} scenario(s) are invalid",
            args.scenarios.len()
        );
    }
    Ok(())
}
