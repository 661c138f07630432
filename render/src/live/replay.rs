//! A recorded trace (simulated or real, the `rig run` / `rig view` CSV format) in the viewer's
//! stores, with the pose and the z-plane analysis at any time of it.
//!
//! Traces of every age replay: the reader gives older column names (`e1_mm`, `compute_us`,
//! `b11`, …) under the current ones, in the current units ([`sim::trace::legacy_columns`]).
//!
//! A recording made in the viewer also has an `event` column (what the user changed, at the tick
//! it applied from): [`Replay::events`]. Traces without it (every `rig run` trace, and older
//! recordings) replay as before, with no events.
//!
//! The z-plane needs the design (ζ, ωn, d), which a trace does not hold: it is read from the
//! scenario recorded beside the trace (`<trace>.scenario.toml`, written by `rig view`, or
//! `scenario.resolved.toml`, written by `rig run`). Without one, only the estimated model's poles
//! and zeros are drawn.

use super::channels::{DEAD_ZONE_WINDOW_TICKS, RunningShare, ViewerStores};
use super::runner::scenario_beside;
use super::snapshot::ZPlaneData;
use super::source::pose_from_sample;
use crate::rig::RigPose;
use controller::arx::ArxModel;
use controller::design::DesignSpec;
use controller::io::{AXES, RATE_HZ, TICK_S};
use nalgebra::DMatrix;
use sim::scenario::LoadedScenario;
use sim::trace::{TraceError, TraceReader};
use std::path::{Path, PathBuf};

/// Errors opening a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The trace could not be read.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The trace has no rows.
    #[error("{0}: the trace has no rows")]
    Empty(String),
}

/// A trace loaded for replay.
#[derive(Debug)]
pub struct Replay {
    /// The trace file.
    pub path: PathBuf,
    /// The stores, filled with every row.
    pub stores: ViewerStores,
    /// The scenario found beside the trace, if any.
    pub scenario: Option<PathBuf>,
    /// The trace's last line was incomplete (a killed run) and was dropped.
    pub truncated: bool,
    /// First and last sample time [s].
    pub span_s: (f64, f64),
    /// The trace's events (the `event` column of a viewer recording): time [s] and text
    /// (`law=pid`, `zeta_m1=0.9`, …), in order; empty without the column.
    pub events: Vec<(f64, String)>,
    /// The trace has θ (a law with a model).
    pub has_theta: bool,
    /// The trace has estimator columns with values (prediction errors, tr P).
    pub has_estimator: bool,
    /// The trace has a pole-placement design (condition numbers).
    pub has_design: bool,
    /// The Timing panel's histograms of the trace's `law_compute_s`, `host_answer_s` and
    /// `rtt_s` (the last two in a rig's trace), with the counters of its last sample row and
    /// the rig's watchdog from the `metrics.json` beside it. `None` without `law_compute_s`.
    pub timing: Option<std::sync::Arc<super::timing::TimingView>>,
    t_s: Vec<f64>,
    theta: Vec<Vec<f64>>,
    model0: Option<ArxModel>,
    spec: Option<DesignSpec>,
    pose_cols: PoseColumns,
    cond: Vec<f64>,
    held: Vec<f64>,
    /// The trace's `supervisor_reason` codes (empty in traces from before the column).
    supervisor_reason: Vec<f64>,
    rail_v: f64,
}

#[derive(Debug, Default)]
struct PoseColumns {
    x_m: [Vec<f64>; AXES],
    wheel_rad: [Vec<f64>; AXES],
    sat: [Vec<f64>; AXES],
    stop: [Vec<f64>; AXES],
    /// The shadow twin's positions (traces from a physical rig), empty otherwise.
    twin_m: [Vec<f64>; AXES],
    pinion_radius_m: [f64; AXES],
}

/// The Timing panel's view of a trace ([`Replay::timing`]).
fn timing_of(r: &TraceReader, path: &Path) -> Option<super::timing::TimingView> {
    let compute = r.column("law_compute_s")?;
    let rtt = r.column("rtt_s");
    // The counters of the last row that has them (an end row has no sample).
    let last = |name: &str| -> u64 {
        r.column(name)
            .and_then(|c| c.iter().rev().find(|v| v.is_finite()).copied())
            .map_or(0, |v| v.max(0.0) as u64)
    };
    let counters = rtt.map(|_| super::timing::DeadlineCounters {
        host_late_ticks: last("host_late_ticks"),
        rig_missed_cmds: last("rig_missed_cmds"),
        rig_late_ticks: last("rig_late_ticks"),
    });
    // `rig run` writes the rig's watchdog into metrics.json beside the trace.
    let watchdog_us = std::fs::read_to_string(path.with_file_name("metrics.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|m| m["link"]["watchdog_ms"].as_f64())
        .filter(|w| w.is_finite() && *w > 0.0)
        .map(|w| (w * 1e3).round() as u64);
    Some(super::timing::TimingView::from_columns(
        compute,
        r.column("host_answer_s"),
        rtt,
        counters,
        watchdog_us,
    ))
}

fn col(r: &TraceReader, name: &str) -> Vec<f64> {
    r.column(name).map(<[f64]>::to_vec).unwrap_or_default()
}

fn at(v: &[f64], i: usize) -> f64 {
    v.get(i).copied().unwrap_or(f64::NAN)
}

/// The θ columns of a trace, in order, each with the model units per metre of its unit (`Some`
/// for a b coefficient named with its unit, `b11_mm_per_v` → 1000; `None` for the pure-number
/// a's and unit-less names): 2×ARX(2,2) for the paper's names, else `theta{row}_{k}` (with the
/// model beside the trace deciding na and nb).
fn theta_columns(r: &TraceReader) -> Vec<(String, Option<f64>)> {
    r.names()
        .iter()
        .filter_map(|n| {
            let (base, per_m) = if let Some(b) = n.strip_suffix("_mm_per_v") {
                (b, Some(1e3))
            } else if let Some(b) = n.strip_suffix("_m_per_v") {
                (b, Some(1.0))
            } else {
                (n.as_str(), None)
            };
            let b = base.as_bytes();
            let paper = b.len() == 3
                && (b[0] == b'a' || b[0] == b'b')
                && b[1].is_ascii_digit()
                && b[2].is_ascii_digit();
            let generic = base.strip_prefix("theta").is_some_and(|rest| {
                rest.split_once('_').is_some_and(|(i, k)| {
                    !i.is_empty()
                        && !k.is_empty()
                        && i.bytes().all(|c| c.is_ascii_digit())
                        && k.bytes().all(|c| c.is_ascii_digit())
                })
            });
            (paper || generic).then(|| (n.clone(), per_m))
        })
        .collect()
}

impl Replay {
    /// Reads a trace into fresh stores.
    pub fn open(path: &Path) -> Result<Self, ReplayError> {
        let r = TraceReader::open(path)?;
        if r.is_empty() {
            return Err(ReplayError::Empty(path.display().to_string()));
        }
        let scenario = [
            scenario_beside(path),
            path.with_file_name("scenario.resolved.toml"),
        ]
        .into_iter()
        .find(|p| p.exists());
        let loaded = scenario.as_ref().and_then(|p| LoadedScenario::load(p).ok());
        let theta_cols = theta_columns(&r);
        let model0 = loaded.as_ref().and_then(|l| l.model.clone());
        let shape = match &model0 {
            Some(m) if m.outputs() * m.n_params() == theta_cols.len() => {
                (m.outputs(), m.na(), m.nb())
            }
            _ => (2, 2, 2),
        };
        let n = r.len();
        let history_s = n as f64 / RATE_HZ + 1.0;
        let stores = ViewerStores::new(shape, history_s, history_s);
        let t_s = col(&r, "t_s");
        // θ in the units of the model it is put into (the scenario's, else the default model's mm).
        let model_per_m = model0.as_ref().map_or(1e3, |m| m.output_unit().per_metre());
        let theta: Vec<Vec<f64>> = theta_cols
            .iter()
            .map(|(c, per_m)| {
                let v = col(&r, c);
                match per_m {
                    Some(p) if *p != model_per_m => v.iter().map(|x| x * model_per_m / p).collect(),
                    _ => v,
                }
            })
            .collect();
        let cond = col(&r, "cond");
        // The supervisor's fallback shows as held, as in a live run (snapshot.rs).
        let fallback = col(&r, "supervisor_fallback");
        let held: Vec<f64> = col(&r, "held")
            .iter()
            .enumerate()
            .map(|(k, h)| fallback.get(k).map_or(*h, |f| h.max(*f)))
            .collect();
        let supervisor_reason = col(&r, "supervisor_reason");
        let rail_v = loaded
            .as_ref()
            .map_or(controller::law::DEFAULT_U_MAX_V, |l| {
                l.scenario.law.u_max_v()
            });
        let pinion_radius_m = loaded.as_ref().map_or([0.01; AXES], |l| {
            [
                l.params.motor(0).pinion_radius_m,
                l.params.motor(1).pinion_radius_m,
            ]
        });
        let mut pose_cols = PoseColumns {
            pinion_radius_m,
            ..Default::default()
        };
        {
            let (mut sig, mut dia) = stores.empty_rows();
            let (c, k) = (&stores.sig, &stores.dia);
            let per_axis = |f: &dyn Fn(usize) -> String| [col(&r, &f(1)), col(&r, &f(2))];
            let y = per_axis(&|i| format!("y{i}_m"));
            let rr = per_axis(&|i| format!("r{i}_m"));
            let u = per_axis(&|i| format!("u{i}_applied_v"));
            let e = per_axis(&|i| format!("e{i}_m"));
            let trp = per_axis(&|i| format!("trP{i}"));
            let dz = per_axis(&|i| format!("dz{i}"));
            let fd = per_axis(&|i| format!("fd{i}_n"));
            let xt = per_axis(&|i| format!("x{i}_true_m"));
            let wh = per_axis(&|i| format!("wheel{i}_rad"));
            let sat = per_axis(&|i| format!("sat{i}"));
            let stop = per_axis(&|i| format!("end_stop{i}"));
            let compute = col(&r, "law_compute_s");
            let twin = per_axis(&|i| format!("y{i}_twin_m"));
            let mut share = [
                RunningShare::new(DEAD_ZONE_WINDOW_TICKS),
                RunningShare::new(DEAD_ZONE_WINDOW_TICKS),
            ];
            let mut sw = stores.signals.write();
            let mut dw = stores.diag.write();
            let mut last_t = f64::NEG_INFINITY;
            for row in 0..n {
                let t = at(&t_s, row);
                if !(t.is_finite() && t >= last_t) {
                    // A rig reset inside an old trace: skip rows that go back in time.
                    continue;
                }
                last_t = t;
                for i in 0..AXES {
                    sig[c.y[i].0] = at(&y[i], row) * 1e3;
                    sig[c.r[i].0] = at(&rr[i], row) * 1e3;
                    sig[c.u[i].0] = at(&u[i], row);
                    sig[c.e[i].0] = at(&e[i], row) * 1e3;
                    dia[k.trace_p[i].0] = at(&trp[i], row);
                    let dzv = at(&dz[i], row);
                    dia[k.dead_zone[i].0] = if dzv.is_finite() {
                        share[i].push(dzv > 0.5)
                    } else {
                        f64::NAN
                    };
                    dia[k.force[i].0] = at(&fd[i], row);
                    let tw = at(&twin[i], row);
                    dia[k.twin[i].0] = tw * 1e3;
                    dia[k.residual[i].0] = (at(&y[i], row) - tw) * 1e3;
                }
                for (j, id) in k.theta.iter().enumerate() {
                    dia[id.0] = theta.get(j).map_or(f64::NAN, |c| at(c, row));
                }
                let cd = at(&cond, row);
                dia[k.log_cond.0] = if cd > 0.0 { cd.log10() } else { f64::NAN };
                dia[k.held.0] = at(&held, row);
                dia[k.law_us.0] = at(&compute, row) * 1e6;
                dia[k.tick_us.0] = f64::NAN;
                // Times are checked above and rows have the stores' lengths.
                let _ = sw.push(t, &sig);
                let _ = dw.push(t, &dia);
            }
            for i in 0..AXES {
                pose_cols.x_m[i] = (0..n)
                    .map(|row| {
                        let x = at(&xt[i], row);
                        if x.is_finite() { x } else { at(&y[i], row) }
                    })
                    .collect();
            }
            pose_cols.wheel_rad = wh;
            pose_cols.sat = sat;
            pose_cols.stop = stop;
            pose_cols.twin_m = twin;
        }
        let spec = loaded
            .as_ref()
            .and_then(|l| l.scenario.law.design_spec(TICK_S));
        let span_s = (
            t_s.iter().copied().find(|t| t.is_finite()).unwrap_or(0.0),
            t_s.iter()
                .rev()
                .copied()
                .find(|t| t.is_finite())
                .unwrap_or(0.0),
        );
        let events = r.text_column("event").map_or_else(Vec::new, |ev| {
            ev.iter()
                .zip(&t_s)
                .filter(|(e, t)| !e.is_empty() && t.is_finite())
                .map(|(e, t)| (*t, e.clone()))
                .collect()
        });
        let any = |c: &[f64]| c.iter().any(|v| v.is_finite());
        let has_theta = theta.iter().any(|c| any(c.as_slice()));
        let has_estimator = ["e1_m", "trP1"]
            .iter()
            .any(|n| r.column(n).is_some_and(any));
        let has_design = any(cond.as_slice());
        let timing = timing_of(&r, path).map(std::sync::Arc::new);
        Ok(Replay {
            path: path.to_path_buf(),
            stores,
            scenario,
            truncated: r.truncated(),
            span_s,
            events,
            has_theta,
            has_estimator,
            has_design,
            timing,
            t_s,
            theta,
            model0,
            spec,
            pose_cols,
            cond,
            held,
            supervisor_reason,
            rail_v,
        })
    }

    /// The row at or just before `t_s`.
    pub fn row_at(&self, t_s: f64) -> usize {
        self.t_s.partition_point(|t| *t <= t_s).saturating_sub(1)
    }

    /// The rail of the recorded law [V] (9 V when no scenario was found).
    pub fn rail_v(&self) -> f64 {
        self.rail_v
    }

    /// The pose at `t_s`.
    pub fn pose_at(&self, t_s: f64) -> RigPose {
        let row = self.row_at(t_s);
        let p = &self.pose_cols;
        let flag = |c: &[f64]| at(c, row) > 0.5;
        let twin = [at(&p.twin_m[0], row), at(&p.twin_m[1], row)];
        RigPose {
            twin_x_m: twin.iter().all(|v| v.is_finite()).then_some(twin),
            ..pose_from_sample(
                [at(&p.x_m[0], row), at(&p.x_m[1], row)],
                p.pinion_radius_m,
                [at(&p.wheel_rad[0], row), at(&p.wheel_rad[1], row)],
                [flag(&p.sat[0]), flag(&p.sat[1])],
                [flag(&p.stop[0]), flag(&p.stop[1])],
            )
        }
    }

    /// The z-plane at `t_s`: the estimate θ(t) recorded in the trace, redesigned with the
    /// recorded scenario's specification (what the self-tuning law itself does each tick; a held
    /// controller shows as held). `None` without θ columns.
    pub fn zplane_at(&self, t_s: f64) -> Option<ZPlaneData> {
        let row = self.row_at(t_s);
        let theta: Vec<f64> = self.theta.iter().map(|c| at(c, row)).collect();
        if theta.is_empty() || theta.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let mut model = match &self.model0 {
            Some(m) => m.clone(),
            None => ArxModel::from_toml_str(
                sim::scenario::PAPER_RIG_MODEL_TOML,
                sim::scenario::BUILTIN_PAPER_RIG,
            )
            .ok()?,
        };
        let m = model.outputs();
        if theta.len() != m * model.n_params() {
            return None;
        }
        model
            .set_theta(DMatrix::from_row_slice(m, model.n_params(), &theta))
            .ok()?;
        let cond = at(&self.cond, row);
        let held = at(&self.held, row) > 0.5;
        let mut z = match &self.spec {
            Some(spec) => match controller::design::design(&model, spec) {
                Ok(r) => ZPlaneData::from_report(t_s, &r, None).with_theta(theta),
                Err(e) => ZPlaneData {
                    t_s,
                    model_poles: model.poles(),
                    model_zeros: model.zeros(),
                    error: Some(e.to_string()),
                    ..Default::default()
                },
            },
            None => ZPlaneData {
                t_s,
                model_poles: model.poles(),
                model_zeros: model.zeros(),
                ..Default::default()
            },
        };
        z.condition = cond.is_finite().then_some(cond).or(z.condition);
        z.held = held;
        let code = at(&self.supervisor_reason, row);
        z.supervisor = (code.is_finite() && code >= 0.0 && code <= f64::from(u8::MAX))
            .then(|| controller::law::FallbackReason::from_code(code as u8))
            .flatten();
        Some(z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rig-replay-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// The paper's θ (Table 1) as one row's cells, 16 values.
    fn table1_cells() -> Vec<String> {
        let m = ArxModel::from_toml_str(sim::scenario::TABLE1_TOML, "t").unwrap();
        m.theta()
            .transpose()
            .iter()
            .map(|v| v.to_string())
            .collect()
    }

    fn check(replay: &Replay, what: &str) {
        let s = &replay.stores;
        let sig = s.signals.read();
        let dia = s.diag.read();
        let v = |st: &crate::store::SampleStore, id: crate::store::ChannelId| {
            st.latest(id).map(|x| x.value).unwrap_or(f64::NAN)
        };
        assert!(
            (v(&sig, s.sig.y[0]) - 1.5).abs() < 1e-12,
            "{what}: y1 in mm"
        );
        assert!(
            (v(&sig, s.sig.e[0]) - 0.25).abs() < 1e-12,
            "{what}: e1 in mm"
        );
        assert!(
            (v(&dia, s.dia.law_us) - 40.0).abs() < 1e-9,
            "{what}: law time in µs"
        );
        assert_eq!(v(&dia, s.dia.theta[0]), -1.9641, "{what}: a11");
        assert_eq!(v(&dia, s.dia.theta[15]), -0.0127, "{what}: b42");
        assert!(
            replay.zplane_at(0.0025).is_some(),
            "{what}: θ makes a z-plane"
        );
    }

    #[test]
    fn recordings_of_both_column_generations_replay() {
        let d = tmp("gens");
        let theta = table1_cells();
        let old_theta = sim::trace::theta_names(2, 2, 2).join(",");
        let new_theta =
            sim::trace::theta_column_names(2, 2, 2, controller::arx::OutputUnit::Mm).join(",");
        // Before issue 13: e in mm, compute time in µs, b's without a unit.
        let old = format!(
            "tick,t_s,y1_m,y2_m,e1_mm,e2_mm,{old_theta},trP1,trP2,compute_us,missed,fault\n\
             0,0,0.001,0,0.5,0,{th},0.001,0.001,10,0,0\n\
             1,0.0025,0.0015,0,0.25,0,{th},0.001,0.001,40,0,0\n",
            th = theta.join(",")
        );
        let now = format!(
            "tick,t_s,y1_m,y2_m,e1_m,e2_m,{new_theta},trP1,trP2,law_compute_s\n\
             0,0,0.001,0,0.0005,0,{th},0.001,0.001,0.00001\n\
             1,0.0025,0.0015,0,0.00025,0,{th},0.001,0.001,0.00004\n",
            th = theta.join(",")
        );
        for (name, text) in [("old.csv", old), ("new.csv", now)] {
            let p = d.join(name);
            std::fs::write(&p, text).unwrap();
            let r = Replay::open(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
            check(&r, name);
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_recordings_events_replay_and_traces_without_them_still_open() {
        let d = tmp("events");
        let p = d.join("rec.csv");
        std::fs::write(
            &p,
            "tick,t_s,y1_m,y2_m,event\n0,0,0,0,rec=start;law=pid\n1,0.0025,0,0,\n\
             2,0.005,0,0,zeta_m1=0.9\n",
        )
        .unwrap();
        let r = Replay::open(&p).expect("opens");
        assert_eq!(
            r.events,
            vec![
                (0.0, "rec=start;law=pid".to_string()),
                (0.005, "zeta_m1=0.9".to_string())
            ]
        );
        assert!(!r.has_theta && !r.has_estimator && !r.has_design);
        let p = d.join("old.csv");
        std::fs::write(&p, "tick,t_s,y1_m\n0,0,0\n1,0.0025,0\n").unwrap();
        let r = Replay::open(&p).expect("an old trace opens");
        assert!(r.events.is_empty());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_supervisors_fallback_replays_as_held() {
        let d = tmp("fallback");
        let with = d.join("with.csv");
        std::fs::write(
            &with,
            "tick,t_s,y1_m,y2_m,held,supervisor_fallback\n0,0,0,0,0,0\n1,0.0025,0,0,1,0\n\
             2,0.005,0,0,0,1\n3,0.0075,0,0,0,0\n",
        )
        .unwrap();
        assert_eq!(
            Replay::open(&with).expect("opens").held,
            [0.0, 1.0, 1.0, 0.0]
        );
        // A trace from before the supervisor replays its `held` as it is.
        let without = d.join("without.csv");
        std::fs::write(
            &without,
            "tick,t_s,y1_m,y2_m,held\n0,0,0,0,1\n1,0.0025,0,0,0\n",
        )
        .unwrap();
        assert_eq!(Replay::open(&without).expect("opens").held, [1.0, 0.0]);
    }

    #[test]
    fn theta_columns_are_found_under_every_name() {
        let text =
            "tick,t_s,a11,b11_mm_per_v,theta1_3,theta1_4_m_per_v,bogus_1,a1\n0,0,1,2,3,4,5,6\n";
        let r = TraceReader::parse(text, "t.csv").unwrap();
        let got = theta_columns(&r);
        assert_eq!(
            got,
            [
                ("a11".to_string(), None),
                ("b11_mm_per_v".to_string(), Some(1e3)),
                ("theta1_3".to_string(), None),
                ("theta1_4_m_per_v".to_string(), Some(1.0)),
            ]
        );
    }
}
