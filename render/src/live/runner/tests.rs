//! The loop thread end to end through its handle: saved scenarios replay in `rig run`, live
//! tuning keeps the law's state, resets, pacing.

use super::*;
use crate::live::{LoopCommand, LoopEvent, Speed};
use controller::law::{ParamKey, ParamValue};
use controller::signal::Signal;
use sim::config::Disturbance;
use sim::experiment::{self, RunOptions};
use sim::scenario::{LawSection, LoadedScenario, PerAxis, default_pid};
use sim::trace::TraceReader;
use std::path::PathBuf;
use std::time::Duration;

const WAIT: Duration = Duration::from_secs(120);

fn paper() -> LoadedScenario {
    let p = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../assets/scenarios/paper/05-vibration-suppression.toml"
    );
    LoadedScenario::load(&std::fs::canonicalize(p).expect("exists")).expect("loads")
}

fn paused(loaded: LoadedScenario) -> LoopHandle {
    let mut cfg = LoopConfig::new(loaded);
    cfg.start_paused = true;
    cfg.speed = Speed::Max;
    LoopHandle::spawn(cfg).expect("starts")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rig-live-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("tmp dir");
    d
}

/// Events until one matches (or the wait runs out).
fn wait_for(h: &LoopHandle, f: impl Fn(&LoopEvent) -> bool) -> Vec<LoopEvent> {
    let mut seen = Vec::new();
    while let Some(e) = h.wait_event(WAIT) {
        let done = f(&e);
        seen.push(e);
        if done {
            break;
        }
    }
    seen
}

#[test]
fn a_saved_scenario_runs_in_rig_run_exactly_as_the_viewer_ran_it() {
    let dir = tmp("save");
    let h = paused(paper());
    let c = h.commands();
    // New settings: a PID, a reference on M1, the wheel on M2 slower.
    c.send(LoopCommand::SetLaw(LawSection::Pid {
        m1: default_pid(0),
        m2: default_pid(1),
        u_max_v: 9.0,
    }));
    c.send(LoopCommand::SetReference {
        axis: 0,
        signal: Signal::Sine {
            amplitude: 0.002,
            frequency_hz: 1.0,
            phase_rad: 0.0,
            offset: 0.0,
        },
    });
    c.send(LoopCommand::SetDisturbance {
        axis: 1,
        disturbance: Disturbance::Wheel { speed_hz: 4.0 },
    });
    h.step_blocking(100, WAIT).expect("ticks");
    // From t = 0 with these settings, recorded.
    c.send(LoopCommand::Reset);
    let live = dir.join("live.csv");
    c.send(LoopCommand::StartRecording(live.clone()));
    h.step_blocking(400, WAIT).expect("ticks");
    c.send(LoopCommand::StopRecording);
    let saved = dir.join("tuned.toml");
    c.send(LoopCommand::SaveScenario(saved.clone()));
    let ev = wait_for(&h, |e| {
        matches!(e, LoopEvent::Saved(_) | LoopEvent::Rejected(_))
    });
    assert!(ev.contains(&LoopEvent::Saved(saved.clone())), "{ev:?}");
    drop(h);

    let loaded = LoadedScenario::load(&saved).expect("the saved scenario loads");
    assert_eq!(loaded.scenario.law.kind(), "pid");
    assert_eq!(
        loaded.scenario.plant.disturbance.m2,
        Disturbance::Wheel { speed_hz: 4.0 }
    );
    let out = dir.join("run");
    experiment::run(
        &loaded,
        RunOptions {
            out_dir: Some(out.clone()),
            progress: None,
        },
    )
    .expect("rig run runs it");
    let a = TraceReader::open(&live).expect("live trace");
    let b = TraceReader::open(&out.join("trace.csv")).expect("rig run trace");
    assert_eq!(a.len(), 400);
    for col in [
        "t_s",
        "y1_m",
        "y2_m",
        "r1_m",
        "u1_applied_v",
        "u2_applied_v",
        "fd2_n",
    ] {
        let (x, y) = (a.require(col).expect(col), b.require(col).expect(col));
        assert_eq!(
            x,
            &y[..400],
            "{col}: the viewer and rig run agree sample for sample"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn parameters_apply_in_place_and_bad_ones_are_rejected() {
    let h = paused(paper());
    let c = h.commands();
    h.step_blocking(200, WAIT).expect("ticks");
    let theta_before = h.snapshot().zplane.expect("a design").model_poles.clone();
    let set = |key, value| LoopCommand::SetParam {
        key,
        value: ParamValue::Real(value),
    };
    c.send(set(ParamKey::axis("wn_rad_per_s", 1), 150.0));
    c.send(set(ParamKey::law("estimator.lambda"), 0.99));
    c.send(set(ParamKey::axis("zeta", 0), -1.0));
    let (_, ev) = h.step_blocking(1, WAIT).expect("a tick");
    let rejected: Vec<&String> = ev
        .iter()
        .filter_map(|e| match e {
            LoopEvent::Rejected(s) => Some(s),
            _ => None,
        })
        .collect();
    assert_eq!(rejected.len(), 2, "{ev:?}");
    assert!(rejected[0].contains("lambda"), "{}", rejected[0]);
    assert!(rejected[1].contains("zeta"), "{}", rejected[1]);
    let snap = h.snapshot();
    let t = snap.tuning.expect("tuning");
    match &t.law {
        LawSection::SelfTuning {
            wn_rad_per_s, zeta, ..
        } => {
            assert_eq!(*wn_rad_per_s, PerAxis::Two([200.0, 150.0]));
            assert_eq!(*zeta, PerAxis::One(0.7), "the bad ζ was not kept");
        }
        other => panic!("{other:?}"),
    }
    let z = snap.zplane.expect("a design");
    let want = (-0.7f64 * 150.0 * 0.0025).exp();
    assert!(z.desired.iter().any(|p| (p.norm() - want).abs() < 1e-9));
    // The estimate kept moving from where it was (the law was not rebuilt): not θ(0).
    let theta0 = paper().model.expect("θ(0)").poles();
    assert_ne!(z.model_poles, theta0);
    assert_eq!(z.model_poles.len(), theta_before.len());
    // Reset estimator brings θ(0) back.
    c.send(LoopCommand::ResetEstimator);
    h.step_blocking(1, WAIT).expect("a tick");
    let mut after: Vec<_> = h.snapshot().zplane.expect("design").model_poles.clone();
    let mut want0 = theta0.clone();
    let key = |z: &nalgebra::Complex<f64>| (z.re, z.im);
    after.sort_by(|a, b| {
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    want0.sort_by(|a, b| {
        key(a)
            .partial_cmp(&key(b))
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    for (a, b) in after.iter().zip(&want0) {
        assert!((a - b).norm() < 1e-3, "{a} vs {b}");
    }
}

#[test]
fn reset_starts_over_and_reset_rig_keeps_the_clock() {
    let h = paused(paper());
    let c = h.commands();
    let (t, _) = h.step_blocking(300, WAIT).expect("ticks");
    assert_eq!(t, 300);
    c.send(LoopCommand::ResetRig);
    let (t, _) = h.step_blocking(10, WAIT).expect("ticks");
    assert_eq!(t, 310, "time runs on across a rig reset");
    assert_eq!(h.stores().signals.read().len(), 310);
    c.send(LoopCommand::Reset);
    let (t, _) = h.step_blocking(5, WAIT).expect("ticks");
    assert_eq!(t, 5);
    assert_eq!(h.stores().signals.read().len(), 5, "the plots start over");
}

#[test]
fn paces_virtual_time_against_the_wall_clock() {
    let mut cfg = LoopConfig::new(paper());
    cfg.speed = Speed::Tenth;
    let h = LoopHandle::spawn(cfg).expect("starts");
    std::thread::sleep(Duration::from_millis(1000));
    let slow = h.snapshot().tick;
    h.commands().send(LoopCommand::SetSpeed(Speed::RealTime));
    let t0 = h.snapshot().tick;
    std::thread::sleep(Duration::from_millis(1000));
    let real = h.snapshot().tick - t0;
    h.commands().send(LoopCommand::Pause(true));
    // 40 and 400 ticks per second; generous bounds for a loaded test machine.
    assert!((15..=60).contains(&slow), "0.1×: {slow} ticks in 1 s");
    assert!((200..=460).contains(&real), "1×: {real} ticks in 1 s");
    let snap = h.snapshot();
    assert!(snap.timing.tick_us > 0.0);
}

#[test]
fn a_recording_notes_what_changed_and_its_sidecar_gives_its_start_and_length() {
    let dir = tmp("events");
    let h = paused(paper());
    let c = h.commands();
    h.step_blocking(40, WAIT).expect("ticks");
    let trace = dir.join("rec.csv");
    c.send(LoopCommand::StartRecording(trace.clone()));
    h.step_blocking(10, WAIT).expect("ticks");
    c.send(LoopCommand::SetParam {
        key: ParamKey::axis("zeta", 0),
        value: ParamValue::Real(0.9),
    });
    h.step_blocking(10, WAIT).expect("ticks");
    c.send(LoopCommand::EStop(true));
    h.step_blocking(5, WAIT).expect("ticks");
    c.send(LoopCommand::EStop(false));
    c.send(LoopCommand::SetLaw(LawSection::Pid {
        m1: default_pid(0),
        m2: default_pid(1),
        u_max_v: 9.0,
    }));
    c.send(LoopCommand::ResetRig);
    h.step_blocking(5, WAIT).expect("ticks");
    c.send(LoopCommand::StopRecording);
    let ev = wait_for(&h, |e| matches!(e, LoopEvent::RecordingStopped { .. }));
    assert!(
        ev.iter()
            .all(|e| !matches!(e, LoopEvent::Rejected(_) | LoopEvent::Stopped(_))),
        "{ev:?}"
    );
    drop(h);

    let r = TraceReader::open(&trace).expect("the recording reads");
    assert_eq!(r.len(), 30);
    assert!(
        (r.require("t_s").expect("t")[0] - 0.1).abs() < 1e-12,
        "the session time"
    );
    let events = r.text_column("event").expect("an event column");
    let noted: Vec<(usize, &str)> = events
        .iter()
        .enumerate()
        .filter(|(_, e)| !e.is_empty())
        .map(|(k, e)| (k, e.as_str()))
        .collect();
    assert_eq!(
        noted,
        [
            (0, "rec=start;law=self_tuning_modified"),
            (10, "zeta_m1=0.9"),
            (20, "estop=on"),
            (25, "estop=off;law=pid;reset=rig"),
        ]
    );

    // The sidecar: the settings at the start, the recording's start and length.
    let side = scenario_beside(&trace);
    let text = std::fs::read_to_string(&side).expect("the sidecar");
    assert!(text.contains("session t = 0.100 s"), "{text}");
    assert!(text.contains("# Recording: 30 rows, 0.075 s"), "{text}");
    assert!(!text.contains("still running"), "{text}");
    let model_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("model"))
        .expect("a model line");
    assert!(
        model_line.contains("\"../") && !model_line.contains("\"/"),
        "the model relative to the sidecar: {model_line}"
    );
    let loaded = LoadedScenario::load(&side).expect("the sidecar loads");
    assert!((loaded.scenario.duration_s - 0.075).abs() < 1e-12);
    assert!(loaded.model.is_some(), "its relative model loads");
    assert!(
        loaded
            .scenario
            .description
            .starts_with("Self-tuning, modified LS law"),
        "{}",
        loaded.scenario.description
    );
    match &loaded.scenario.law {
        LawSection::SelfTuning { zeta, .. } => {
            assert_eq!(*zeta, PerAxis::One(0.7), "the settings at the start")
        }
        other => panic!("{other:?}"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_saved_scenario_names_its_model_relative_to_itself_and_the_law_it_holds() {
    let dir = tmp("relative");
    let h = paused(paper());
    let c = h.commands();
    c.send(LoopCommand::SetLaw(LawSection::Pid {
        m1: default_pid(0),
        m2: default_pid(1),
        u_max_v: 9.0,
    }));
    c.send(LoopCommand::SetLaw(
        sim::scenario::LawKind::FixedRst.section(&paper().scenario.law, ""),
    ));
    let saved = dir.join("deep/er/fixed.toml");
    c.send(LoopCommand::SaveScenario(saved.clone()));
    let ev = wait_for(&h, |e| {
        matches!(e, LoopEvent::Saved(_) | LoopEvent::Rejected(_))
    });
    assert!(ev.contains(&LoopEvent::Saved(saved.clone())), "{ev:?}");
    drop(h);
    let text = std::fs::read_to_string(&saved).expect("saved");
    let model_line = text
        .lines()
        .find(|l| l.trim_start().starts_with("model"))
        .expect("a model line");
    assert!(model_line.contains("\"../"), "{model_line}");
    // Moved together with the assets, it still loads: here, it loads from where it is.
    let loaded = LoadedScenario::load(&saved).expect("loads");
    assert!(loaded.model.is_some());
    assert!(
        loaded.scenario.description.starts_with("Fixed RST law"),
        "{}",
        loaded.scenario.description
    );
    let _ = std::fs::remove_dir_all(&dir);
}
