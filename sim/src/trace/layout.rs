//! The trace layout: which columns a run writes, in order, with unit, meaning and timing.
//! The one definition the writer, the reader's checks, the dictionary and the exporters ask.

use super::column::{Cell, ColumnInfo, Get, GetEnd, Group, empty_at_end};
use super::{UNIT_SUFFIXES, timing};
use controller::arx::OutputUnit;
use controller::io::AXES;
use serde::Serialize;
use std::sync::LazyLock;

/// The θ shape of a law with an ARX model.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ArxShape {
    /// Outputs m.
    pub m: usize,
    /// Orders na, nb.
    pub na: usize,
    /// Order nb.
    pub nb: usize,
    /// The model's output unit (the b coefficients are in it per volt; the prediction errors are
    /// converted from it to metres).
    pub unit: OutputUnit,
}

/// What the columns depend on: the θ shape of the law and which groups of columns the run can
/// fill. Build it with [`TraceLayout::without_model`] or [`TraceLayout::for_arx`] and the
/// `with_*` methods.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceLayout {
    /// The law's ARX shape (θ and model-pole columns); `None` for laws without a model.
    pub arx: Option<ArxShape>,
    /// Tick period [s], to turn z-plane poles into hertz.
    pub dt_s: f64,
    /// The simulated plant's true state (`x_true`, `v_true`, `wheel`, `fd`). Default on; off in
    /// rig traces.
    pub truth: bool,
    /// Estimator columns (`trP`, `e`, `dz`): self-tuning laws.
    pub estimator: bool,
    /// Design columns (`cond`, `held`, `supervisor_fallback`, `supervisor_reason`,
    /// `state_limited`, `conditioned`):
    /// pole-placement laws.
    pub design: bool,
    /// The per-tick z-plane analysis (`cl_pole_max_abs`, `ctrl_pole_max_abs`, `model_f…`; about
    /// 10 µs a tick for the paper's law): pole-placement laws, unless the scenario turns it off.
    pub pole_analysis: bool,
    /// The law's measured compute time (`law_compute_s`): runs that measure it on a wall clock.
    pub compute_time: bool,
    /// Link columns (a physical rig over the serial bridge).
    pub link: bool,
    /// Shadow-twin columns (a simulator run in lockstep beside a physical rig).
    pub twin: bool,
    /// The `event` text column, last (viewer recordings: law and parameter changes, e-stops,
    /// resets). Default off.
    pub events: bool,
    /// The tones' internal model (`tone{i}_hz`, `im{i}_gain`, `tone{i}_strength`, `w{i}_m`,
    /// `u{i}_q_v`): laws with `[law.rejection]`. Default off.
    pub rejection: bool,
}

impl TraceLayout {
    /// The layout for a law with no model: signals, the plant's true state, end stops.
    pub fn without_model(dt_s: f64) -> Self {
        TraceLayout {
            arx: None,
            dt_s,
            truth: true,
            estimator: false,
            design: false,
            pole_analysis: false,
            compute_time: false,
            link: false,
            twin: false,
            events: false,
            rejection: false,
        }
    }

    /// The layout for a law with an m-output ARX(na, nb) model in millimetres (every column of a
    /// self-tuning law; see [`TraceLayout::without_estimator`] for a fixed one).
    pub fn for_arx(m: usize, na: usize, nb: usize, dt_s: f64) -> Self {
        TraceLayout {
            arx: Some(ArxShape {
                m,
                na,
                nb,
                unit: OutputUnit::Mm,
            }),
            estimator: true,
            design: true,
            pole_analysis: true,
            ..Self::without_model(dt_s)
        }
    }

    /// The model's output unit is `unit` (default millimetres).
    #[must_use]
    pub fn with_output_unit(mut self, unit: OutputUnit) -> Self {
        if let Some(a) = self.arx.as_mut() {
            a.unit = unit;
        }
        self
    }

    /// With the tones' internal model's columns (a law with `[law.rejection]`).
    #[must_use]
    pub fn with_rejection(mut self, on: bool) -> Self {
        self.rejection = on;
        self
    }

    /// No estimator columns (a fixed law with a model).
    #[must_use]
    pub fn without_estimator(mut self) -> Self {
        self.estimator = false;
        self
    }

    /// The z-plane analysis columns on or off (off leaves them out).
    #[must_use]
    pub fn with_pole_analysis(mut self, on: bool) -> Self {
        self.pole_analysis = on && self.design;
        self
    }

    /// With the law's measured compute time (`law_compute_s`): only for runs that measure it
    /// (a wall clock; simulated runs stay deterministic without it).
    #[must_use]
    pub fn with_compute_time(mut self) -> Self {
        self.compute_time = true;
        self
    }

    /// With the `event` text column (what the user changed, at the tick it applied from): for
    /// recordings of an interactive run.
    #[must_use]
    pub fn with_events(mut self) -> Self {
        self.events = true;
        self
    }

    /// The layout of a physical rig: the rig's own counters, the link and shadow-twin columns,
    /// no simulated true state.
    #[must_use]
    pub fn with_rig_columns(mut self) -> Self {
        self.link = true;
        self.twin = true;
        self.truth = false;
        self
    }

    /// Number of estimated open-loop pole pairs recorded (`model_f{j}_hz`): m·na/2 with the
    /// z-plane analysis, else 0.
    pub fn model_pole_pairs(&self) -> usize {
        match &self.arx {
            Some(a) if self.pole_analysis => (a.m * a.na) / 2,
            _ => 0,
        }
    }

    /// The θ column names (empty without a model).
    pub fn theta_names(&self) -> Vec<String> {
        self.arx
            .map_or_else(Vec::new, |a| theta_column_names(a.m, a.na, a.nb, a.unit))
    }

    /// All column names, in order (the names of [`TraceLayout::dictionary`]).
    pub fn columns(&self) -> Vec<String> {
        self.dictionary().into_iter().map(|c| c.name).collect()
    }

    /// The layout with every group of columns a trace can have: a 2×2 ARX(2,2) self-tuning law
    /// in millimetres with the z-plane analysis and the tones' internal model, the simulated
    /// plant's true state, compute time, link and shadow-twin columns and the `event` column. No
    /// run writes all of them (a rig trace has no true state); its dictionary
    /// ([`full_dictionary`]) is the superset that documents them all.
    pub fn full() -> Self {
        TraceLayout {
            arx: Some(ArxShape {
                m: 2,
                na: 2,
                nb: 2,
                unit: OutputUnit::Mm,
            }),
            dt_s: crate::TICK_S,
            truth: true,
            estimator: true,
            design: true,
            pole_analysis: true,
            compute_time: true,
            link: true,
            twin: true,
            events: true,
            rejection: true,
        }
    }

    /// Every column of a trace with this layout, in order: name, unit, meaning, timing, export
    /// group, older names, and how the writer fills it. The one table of the trace's columns:
    /// the writer, the reader's older names, the exporters and docs/trace-columns.md all read
    /// it.
    pub fn dictionary(&self) -> Vec<ColumnInfo> {
        use Cell::{Empty, Flag, Int, Num};
        use Group::*;
        use timing::*;
        let mut t = Table::default();
        t.col(
            "tick",
            "1",
            "the rig's tick index of the sample (consecutive unless a physical rig's samples \
             were skipped)",
            AT_SAMPLE,
            Time,
            |r, _| Int(r.rec.sample.tick),
        )
        .at_end(|e| Int(e.tick));
        t.col(
            "t_s",
            "s",
            "rig time of the sample",
            AT_SAMPLE,
            Time,
            |r, _| Num(r.rec.sample.t_s),
        )
        .at_end(|e| Num(e.t_s));
        t.axes(
            |i| format!("y{i}_m"),
            "m",
            |i| format!("measured position of mass {i}, positive up (what the law sees)"),
            AT_SAMPLE,
            Positions,
            |r, i| Num(r.rec.sample.y_m[i]),
        );
        t.axes(
            |i| format!("r{i}_m"),
            "m",
            |i| format!("reference of mass {i}"),
            AT_SAMPLE,
            Positions,
            |r, i| Num(r.rec.reference_m[i]),
        );
        t.axes(
            |i| format!("u{i}_v"),
            "V",
            |i| format!("command of motor {i} computed from this sample"),
            NEXT_INTERVAL,
            Voltages,
            |r, i| Num(r.rec.command.volts[i]),
        );
        t.axes(
            |i| format!("u{i}_applied_v"),
            "V",
            |i| {
                format!(
                    "voltage motor {i} had: row k-2's command after the rig's clamp and DAC (0 V \
                     in rows 0 and 1, while disarmed and in the e-stop)"
                )
            },
            OVER_LAST_INTERVAL,
            Voltages,
            |r, i| Num(r.rec.sample.applied_v[i]),
        );
        t.axes(
            |i| format!("u{i}_unsat_v"),
            "V",
            |i| format!("the law's command {i} before its own saturation"),
            AT_STEP,
            Voltages,
            |r, i| Num(r.rec.diagnostics.unsaturated_v[i]),
        );
        t.axes(
            |i| format!("sat{i}"),
            "1",
            |i| format!("flag: the law saturated command {i} at its rail"),
            AT_STEP,
            Voltages,
            |r, i| Flag(r.rec.diagnostics.saturated[i]),
        );
        if self.truth {
            t.axes(
                |i| format!("x{i}_true_m"),
                "m",
                |i| format!("true position of mass {i} (the simulated plant, before the encoder)"),
                AT_SAMPLE,
                Positions,
                |r, i| r.rec.truth.map_or(Empty, |s| Num(s.x_m[i])),
            );
            t.axes(
                |i| format!("v{i}_true_m_per_s"),
                "m/s",
                |i| format!("true velocity of mass {i} (simulated plant)"),
                AT_SAMPLE,
                Plant,
                |r, i| r.rec.truth.map_or(Empty, |s| Num(s.v_m_per_s[i])),
            );
            t.axes(
                |i| format!("wheel{i}_rad"),
                "rad",
                |i| format!("angle of the eccentric wheel on mass {i} (simulated plant)"),
                AT_SAMPLE,
                Plant,
                |r, i| r.rec.truth.map_or(Empty, |s| Num(s.wheel_angle_rad[i])),
            );
            t.axes(
                |i| format!("fd{i}_n"),
                "N",
                |i| format!("disturbance force on mass {i} (simulated plant)"),
                OVER_LAST_INTERVAL,
                Plant,
                |r, i| r.rec.truth.map_or(Empty, |s| Num(s.disturbance_n[i])),
            );
        }
        t.axes(
            |i| format!("end_stop{i}"),
            "1",
            |i| format!("flag: mass {i} touches an end stop"),
            AT_SAMPLE,
            Plant,
            |r, i| Flag(r.rec.sample.status.end_stop[i]),
        );
        if let Some(a) = self.arx {
            let names = theta_column_names(a.m, a.na, a.nb, a.unit);
            let base = theta_names(a.m, a.na, a.nb);
            let n = a.m * (a.na + a.nb);
            let b_unit = b_unit(a.unit);
            for (k, (name, short)) in names.into_iter().zip(base).enumerate() {
                let row = k / n + 1;
                let is_b = theta_is_b(a.m, a.na, a.nb, k);
                t.col(
                    name,
                    if is_b { b_unit } else { "1" },
                    format!(
                        "θ estimate {short} (row {row}, {} coefficient; paper layout, model in {} \
                         and V): θ(k), the model row k's command was designed from (θ(0) until \
                         the first update, at tick max(na, nb))",
                        if is_b { "B" } else { "A" },
                        a.unit.symbol()
                    ),
                    AFTER_STEP,
                    Estimator,
                    |r, k| Cell::num_or_empty(r.rec.diagnostics.theta.get(k).copied()),
                )
                .at(k);
                // Traces before the b coefficients carried their unit: the paper's `b11` ….
                if is_b && a.unit == OutputUnit::Mm && short.len() == 3 {
                    t.formerly(|_| short.clone(), 1.0);
                }
            }
        }
        if self.estimator {
            t.axes(
                |i| format!("trP{i}"),
                "1",
                |i| {
                    format!(
                        "tr P of estimator {i} (a pure number of the mm/V model: its diagonal \
                         mixes 1/mm² and 1/V² weights)"
                    )
                },
                AFTER_STEP,
                Estimator,
                |r, i| {
                    r.rec
                        .diagnostics
                        .estimator
                        .map_or(Empty, |e| Num(e[i].trace_p))
                },
            );
            t.axes(
                |i| format!("e{i}_m"),
                "m",
                |i| format!("a-priori prediction error y{i}(k) − θ(k−1)ᵀΨ(k) of estimator {i}"),
                AFTER_STEP,
                Estimator,
                // Model units (mm) to metres.
                |r, i| {
                    r.rec
                        .diagnostics
                        .estimator
                        .map_or(Empty, |e| Num(e[i].prediction_error / r.per_m))
                },
            )
            .formerly(|i| format!("e{i}_mm"), 1e3);
            t.axes(
                |i| format!("dz{i}"),
                "1",
                |i| format!("flag: the dead zone held estimator {i}'s update"),
                AFTER_STEP,
                Estimator,
                |r, i| {
                    r.rec
                        .diagnostics
                        .estimator
                        .map_or(Empty, |e| Flag(e[i].dead_zone_active))
                },
            );
        }
        if self.design {
            t.col(
                "cond",
                "1",
                "condition number of the last good Diophantine (pole-placement) solve",
                AFTER_STEP,
                Design,
                |r, _| {
                    let d = r.rec.diagnostics.design.as_ref();
                    Cell::num_or_empty(d.and_then(|d| d.condition))
                },
            );
            t.col(
                "held",
                "1",
                "flag: the last redesign failed and the last good controller is held",
                AFTER_STEP,
                Design,
                |r, _| {
                    r.rec
                        .diagnostics
                        .design
                        .as_ref()
                        .map_or(Empty, |d| Flag(d.held))
                },
            );
            t.col(
                "supervisor_fallback",
                "1",
                "flag: the supervisor rejected the last redesign it judged and the last good \
                 controller is applied, or its prediction-error criterion tripped and the law \
                 applies its fallback (self-tuning law with `supervisor`)",
                AFTER_STEP,
                Design,
                |r, _| {
                    let d = r.rec.diagnostics.design.as_ref();
                    d.map_or(Empty, |d| Flag(d.supervisor_fallback))
                },
            );
            t.col(
                "supervisor_reason",
                "1",
                "code: why supervisor_fallback is 1: 0 none, 1 modulus margin below \
                 modulus_margin_min, 2 a root of det R beyond max_r_root, 3 the prediction error's \
                 windowed RMS above its bound, 4 the modulus margin with the tones' internal model \
                 below modulus_margin_min (the internal model fades out; \
                 controller::law::FallbackReason)",
                AFTER_STEP,
                Design,
                |r, _| {
                    let d = r.rec.diagnostics.design.as_ref();
                    d.map_or(Empty, |d| {
                        Int(d.supervisor_reason.map_or(0, |c| u64::from(c.code())))
                    })
                },
            );
            t.col(
                "state_limited",
                "1",
                "flag: the RST controller's state hit its bound and was clipped",
                AFTER_STEP,
                Design,
                |r, _| Flag(r.rec.diagnostics.state_limited),
            );
            t.col(
                "conditioned",
                "1",
                "flag: the RST controller's state was back-calculated from the saturated output",
                AFTER_STEP,
                Design,
                |r, _| Flag(r.rec.diagnostics.conditioned),
            );
        }
        if self.rejection {
            t.axes(
                |i| format!("tone{i}_hz"),
                "Hz",
                |i| {
                    format!(
                        "frequency of internal-model section {i} (adaptive: output {i}'s tone \
                         estimate; docs/rejection.md)"
                    )
                },
                AFTER_STEP,
                Design,
                |r, i| {
                    r.rec
                        .diagnostics
                        .rejection
                        .map_or(Empty, |j| Num(j.tone_hz[i]))
                },
            );
            t.axes(
                |i| format!("im{i}_gain"),
                "1",
                |i| format!("gain of internal-model section {i}: 1 full rejection, 0 faded out"),
                AFTER_STEP,
                Design,
                |r, i| {
                    r.rec
                        .diagnostics
                        .rejection
                        .map_or(Empty, |j| Num(j.gain[i]))
                },
            );
            t.axes(
                |i| format!("tone{i}_strength"),
                "1",
                |i| format!("share of output {i}'s observed in-band disturbance that is the tone"),
                AFTER_STEP,
                Design,
                |r, i| {
                    r.rec
                        .diagnostics
                        .rejection
                        .map_or(Empty, |j| Num(j.strength[i]))
                },
            );
            t.axes(
                |i| format!("w{i}_m"),
                "m",
                |i| format!("disturbance observer A y - B u of output {i}, in metres"),
                AT_SAMPLE,
                Design,
                |r, i| {
                    let j = r.rec.diagnostics.rejection.as_ref();
                    j.map_or(Empty, |j| Num(j.w_mm[i] / r.per_m))
                },
            );
            t.axes(
                |i| format!("u{i}_q_v"),
                "V",
                |i| format!("the internal model's share -Q w of command {i}"),
                AT_STEP,
                Voltages,
                |r, i| {
                    r.rec
                        .diagnostics
                        .rejection
                        .map_or(Empty, |j| Num(j.u_q_v[i]))
                },
            );
        }
        if self.pole_analysis && self.design {
            t.col(
                "cl_pole_max_abs",
                "1",
                "largest |z| of the achieved closed-loop poles (the design on the current \
                 estimate)",
                AFTER_STEP,
                Design,
                |r, _| {
                    if r.poles.report {
                        Num(r.poles.cl_max_abs)
                    } else {
                        Empty
                    }
                },
            );
            t.col(
                "ctrl_pole_max_abs",
                "1",
                "largest |z| of the roots of det R (> 1: R⁻¹ is unstable)",
                AFTER_STEP,
                Design,
                |r, _| {
                    if r.poles.report {
                        Num(r.poles.ctrl_max_abs)
                    } else {
                        Empty
                    }
                },
            );
            for j in 1..=self.model_pole_pairs() {
                t.col(
                    format!("model_f{j}_hz"),
                    "Hz",
                    format!(
                        "natural frequency of the estimate's open-loop pole pair {j} (by frequency)"
                    ),
                    AFTER_STEP,
                    Design,
                    |r, j| Cell::num_or_empty(r.poles.pairs.get(j).map(|p| p.0)),
                )
                .at(j - 1);
                t.col(
                    format!("model_z{j}_abs"),
                    "1",
                    format!("|z| of the estimate's open-loop pole pair {j}"),
                    AFTER_STEP,
                    Design,
                    |r, j| Cell::num_or_empty(r.poles.pairs.get(j).map(|p| p.1)),
                )
                .at(j - 1);
            }
        }
        if self.compute_time {
            t.col(
                "law_compute_s",
                "s",
                "the law's compute time for this tick, on the wall clock",
                DURING_STEP,
                Link,
                |r, _| Num(r.rec.compute_s),
            )
            .formerly(|_| "compute_us".into(), 1e6);
        }
        if self.link {
            self.link_columns(&mut t);
        }
        if self.twin {
            t.axes(
                |i| format!("y{i}_twin_m"),
                "m",
                |i| format!("the shadow twin's position of mass {i} (a simulator in lockstep)"),
                AT_SAMPLE,
                Positions,
                |r, i| r.rec.shadow_m.map_or(Empty, |t| Num(t[i])),
            );
            t.axes(
                |i| format!("y{i}_residual_m"),
                "m",
                |i| format!("measured minus twin position of mass {i}"),
                AT_SAMPLE,
                Positions,
                |r, i| {
                    let y = r.rec.sample.y_m[i];
                    r.rec.shadow_m.map_or(Empty, |t| Num(y - t[i]))
                },
            );
        }
        if self.events {
            t.col(
                "event",
                "text",
                "what the user changed, `;`-separated `key=value` items: `law=KIND`, a \
                 parameter (`zeta_m1=0.9`, `estimator.delta=0.001`), `ref_m1=KIND`, \
                 `dist_m1=KIND`, `estop=on|off`, `reset=rig|estimator`, `rec=start` (the first \
                 row); empty when nothing changed",
                BEFORE_STEP,
                Events,
                |_, _| Cell::Event,
            )
            .at_end(|_| Cell::Event);
        }
        t.c
    }

    /// The rig's own counters and the link columns of a rig trace (docs/design.md §11's
    /// timing vocabulary).
    fn link_columns(&self, t: &mut Table) {
        use Cell::{Empty, Int, Num};
        use Group::Link;
        use timing::*;
        t.col(
            "rig_missed_cmds",
            "1",
            "rig_missed_cmds: commands the rig expected but did not receive in time, as the rig \
             counts them (since it booted)",
            CUMULATIVE,
            Link,
            |r, _| Int(r.rec.sample.status.missed_cmds.into()),
        )
        .at_end(|e| e.last.map_or(Empty, |s| Int(s.missed_cmds.into())))
        .formerly(|_| "missed".into(), 1.0)
        .formerly(|_| "rig_missed_commands".into(), 1.0);
        t.col(
            "rig_late_ticks",
            "1",
            "rig_late_ticks: the rig's ticks whose processing started more than half a period \
             after schedule, as the rig counts them (since it booted)",
            CUMULATIVE,
            Link,
            |r, _| Int(r.rec.sample.status.late_ticks.into()),
        )
        .at_end(|e| e.last.map_or(Empty, |s| Int(s.late_ticks.into())));
        t.col(
            "rig_fault_code",
            "1",
            "the rig's latched fault code (0 = none; docs/protocol.md §10); in a stopped run's \
             end row (its last, with empty sample cells) the end code: the rig's fault code (1 \
             watchdog, 2 e-stop, …) or the host's (256 stale link, 257 disconnected, 258 \
             interrupted, 259 invalid plant state, 260 other)",
            AT_SAMPLE,
            Link,
            |r, _| Int(r.rec.sample.status.fault_code.into()),
        )
        .at_end(|e| Int(e.end.code.into()))
        .formerly(|_| "fault".into(), 1.0);
        t.col(
            "link_state",
            "1",
            "link state code: 0 disconnected, 1 handshaking, 2 up, 3 stale (in an end row: the \
             state the run ended in)",
            AT_SAMPLE,
            Link,
            |r, _| r.rec.link.map_or(Empty, |k| Int(k.health.code().into())),
        )
        .at_end(|e| e.end.link.map_or(Empty, |k| Int(k.health.code().into())));
        t.col(
            "rtt_s",
            "s",
            "round trip the rig measured for the command that started at this tick (empty on \
             ticks that started none)",
            AT_SAMPLE,
            Link,
            |r, _| {
                let rtt = r.rec.link.and_then(|k| k.rtt_us);
                Cell::num_or_empty(rtt.map(|v| f64::from(v) / 1e6))
            },
        )
        .formerly(|_| "rtt_us".into(), 1e6);
        t.col(
            "jitter_s",
            "s",
            "arrival jitter of this sample against the rig's tick interval",
            AT_SAMPLE,
            Link,
            |r, _| {
                r.rec
                    .link
                    .map_or(Empty, |k| Num(f64::from(k.jitter_us) / 1e6))
            },
        )
        .formerly(|_| "jitter_us".into(), 1e6);
        t.col(
            "host_answer_s",
            "s",
            "the host's whole answer to this sample: from its arrival (decoded) to its command \
             handed to the port, the law's compute included (empty when the host did not answer \
             it)",
            AT_SAMPLE,
            Link,
            |r, _| {
                let answer = r.rec.link.and_then(|k| k.answer_us);
                Cell::num_or_empty(answer.map(|v| f64::from(v) / 1e6))
            },
        );
        t.col(
            "frame_errors",
            "1",
            "frames rejected (CRC, length, COBS, unknown type)",
            CUMULATIVE,
            Link,
            |r, _| r.rec.link.map_or(Empty, |k| Int(k.frame_errors)),
        )
        .at_end(|e| e.end.link.map_or(Empty, |k| Int(k.frame_errors)));
        t.col(
            "link_lost_samples",
            "1",
            "link_lost_samples: samples lost on the link (sequence gaps), as the host counts \
             them",
            CUMULATIVE,
            Link,
            |r, _| r.rec.link.map_or(Empty, |k| Int(k.link_lost_samples)),
        )
        .at_end(|e| e.end.link.map_or(Empty, |k| Int(k.link_lost_samples)))
        .formerly(|_| "samples_lost".into(), 1.0);
        t.col(
            "reconnects",
            "1",
            "reconnections",
            CUMULATIVE,
            Link,
            |r, _| r.rec.link.map_or(Empty, |k| Int(k.reconnects)),
        )
        .at_end(|e| e.end.link.map_or(Empty, |k| Int(k.reconnects)));
        // An old `missed_deadlines` also counted the ticks the rig reported without a fresh
        // command, so read as `host_late_ticks` it is an upper bound of it.
        t.col(
            "host_late_ticks",
            "1",
            "host_late_ticks: samples the host answered after its answer budget (2 ms) or never \
             answered because a newer one was already waiting",
            CUMULATIVE,
            Link,
            |r, _| r.rec.link.map_or(Empty, |k| Int(k.host_late_ticks)),
        )
        .at_end(|e| e.end.link.map_or(Empty, |k| Int(k.host_late_ticks)))
        .formerly(|_| "missed_deadlines".into(), 1.0);
    }

    /// The units dictionary as JSON (schema `rig-trace-units/1`): what `NAME.units.json` holds.
    pub fn dictionary_json(&self) -> String {
        #[derive(Serialize)]
        struct Doc<'a> {
            schema: &'static str,
            naming: &'static str,
            columns: &'a [ColumnInfo],
        }
        let cols = self.dictionary();
        let doc = Doc {
            schema: "rig-trace-units/1",
            naming: "SI units; each name ends in its unit (_s, _m, _m_per_s, _v, _n, _rad, _hz; \
                     the ARX b coefficients _mm_per_v); a name without a unit suffix is a pure \
                     number (flag 0/1, count, code, ratio, |z|, condition number, a coefficient, \
                     tr P); unit `text`: the `event` column's words. Empty cells: no value at \
                     that tick.",
            columns: &cols,
        };
        // Serialising plain strings cannot fail.
        serde_json::to_string_pretty(&doc).unwrap_or_default() + "\n"
    }
}

/// The dictionary being built: each call appends one column, or one per axis, and the methods
/// after it (`at`, `at_end`, `formerly`) complete the column(s) it appended.
#[derive(Default)]
struct Table {
    c: Vec<ColumnInfo>,
    /// The columns the last `col` or `axes` appended, and the axis text (`"1"`, `"2"`; `""`
    /// for a single column) `formerly` is given for each.
    last: std::ops::Range<usize>,
}

impl Table {
    /// Appends one column, read by `get` (index 0 unless [`Table::at`] says otherwise).
    fn col(
        &mut self,
        name: impl Into<String>,
        unit: &'static str,
        meaning: impl Into<String>,
        timing: &'static str,
        group: Group,
        get: Get,
    ) -> &mut Self {
        let start = self.c.len();
        self.c.push(ColumnInfo {
            name: name.into(),
            unit,
            meaning: meaning.into(),
            timing,
            group,
            generic: None,
            formerly: Vec::new(),
            index: 0,
            get,
            get_end: empty_at_end,
        });
        self.last = start..self.c.len();
        self
    }

    /// Appends one column per axis (i = 1, 2: `name("1")`, `name("2")`; the getter is told the
    /// axis, 0-based). `name("{i}")` and `meaning("{i}")` are the pair's generic entry.
    fn axes(
        &mut self,
        name: impl Fn(&str) -> String,
        unit: &'static str,
        meaning: impl Fn(&str) -> String,
        timing: &'static str,
        group: Group,
        get: Get,
    ) -> &mut Self {
        let start = self.c.len();
        for i in 0..AXES {
            let axis = (i + 1).to_string();
            self.col(name(&axis), unit, meaning(&axis), timing, group, get)
                .at(i);
            self.c[start + i].generic = Some((name("{i}"), meaning("{i}")));
        }
        self.last = start..self.c.len();
        self
    }

    /// The index the last column's getters are told.
    fn at(&mut self, index: usize) -> &mut Self {
        for c in &mut self.c[self.last.clone()] {
            c.index = index;
        }
        self
    }

    /// The end-row getter of the last column(s).
    fn at_end(&mut self, get_end: GetEnd) -> &mut Self {
        for c in &mut self.c[self.last.clone()] {
            c.get_end = get_end;
        }
        self
    }

    /// An older name of the last column(s) (`old(axis)`, the axis `"1"`, `"2"`, or `""`), and
    /// how many old units make one new one.
    fn formerly(&mut self, old: impl Fn(&str) -> String, per_new_unit: f64) -> &mut Self {
        let axes = self.last.len() > 1;
        for (k, c) in self.c[self.last.clone()].iter_mut().enumerate() {
            let axis = if axes {
                (k + 1).to_string()
            } else {
                String::new()
            };
            c.formerly.push((old(&axis), per_new_unit));
        }
        self
    }
}

/// The unit of the b coefficients of a model in `unit`.
fn b_unit(unit: OutputUnit) -> &'static str {
    match unit {
        OutputUnit::Mm => "mm/V",
        OutputUnit::M => "m/V",
    }
}

/// The name suffix of a dictionary unit (`Some("")` for a pure number; `None`: not a unit of
/// [`UNIT_SUFFIXES`]).
pub fn unit_suffix(unit: &str) -> Option<&'static str> {
    UNIT_SUFFIXES
        .iter()
        .find(|(u, _)| *u == unit)
        .map(|(_, s)| *s)
}

/// θ short names: the paper's (a11 … b42) for a 2×2 ARX(2,2), else `theta{row}_{k}`. The viewer's
/// channels use these; trace columns add the unit ([`theta_column_names`]).
pub fn theta_names(m: usize, na: usize, nb: usize) -> Vec<String> {
    if m == 2 && na == 2 && nb == 2 {
        [
            "a11", "a12", "a21", "a22", "b11", "b12", "b21", "b22", "a31", "a32", "a41", "a42",
            "b31", "b32", "b41", "b42",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    } else {
        let n = m * (na + nb);
        (1..=m)
            .flat_map(|i| (1..=n).map(move |k| format!("theta{i}_{k}")))
            .collect()
    }
}

/// Whether θ entry `k` (row after row) is a B coefficient of an m-output ARX(na, nb).
pub fn theta_is_b(m: usize, na: usize, nb: usize, k: usize) -> bool {
    let n = m * (na + nb);
    n > 0 && k % n >= m * na
}

/// θ trace column names: [`theta_names`] with the b coefficients' unit (`b11_mm_per_v`,
/// `theta1_5_mm_per_v`); the a coefficients are pure numbers.
pub fn theta_column_names(m: usize, na: usize, nb: usize, unit: OutputUnit) -> Vec<String> {
    let suffix = unit_suffix(b_unit(unit)).unwrap_or("");
    theta_names(m, na, nb)
        .into_iter()
        .enumerate()
        .map(|(k, n)| {
            if theta_is_b(m, na, nb, k) {
                format!("{n}{suffix}")
            } else {
                n
            }
        })
        .collect()
}

/// The dictionary of [`TraceLayout::full`]: every column a trace can have (the paper's θ
/// shape), built once.
pub fn full_dictionary() -> &'static [ColumnInfo] {
    static FULL: LazyLock<Vec<ColumnInfo>> = LazyLock::new(|| TraceLayout::full().dictionary());
    &FULL
}

/// The dictionary entry of a column name ([`full_dictionary`]); `None` for a name no layout of
/// the paper's θ shape writes.
pub fn column(name: &str) -> Option<&'static ColumnInfo> {
    full_dictionary().iter().find(|c| c.name == name)
}

/// The export group of a column name: its dictionary entry's, [`Group::Estimator`] for the θ of
/// any other shape or unit ([`is_theta_column`]), else [`Group::Other`].
pub fn group_of(name: &str) -> Group {
    match column(name) {
        Some(c) => c.group,
        None if is_theta_column(name) => Group::Estimator,
        None => Group::Other,
    }
}

/// Whether a column holds text rather than numbers (unit `text`: the `event` column).
pub fn is_text_column(name: &str) -> bool {
    column(name).is_some_and(|c| c.unit == "text")
}

/// Whether `name` is a θ column of [`theta_column_names`] for some shape and unit: the paper's
/// `a11` … `b42` or `theta{row}_{k}`, the b part with its unit suffix.
pub fn is_theta_column(name: &str) -> bool {
    let base = [b_unit(OutputUnit::Mm), b_unit(OutputUnit::M)]
        .iter()
        .filter_map(|u| unit_suffix(u))
        .find_map(|s| name.strip_suffix(s))
        .unwrap_or(name);
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    theta_names(2, 2, 2).iter().any(|n| n == base)
        || base
            .strip_prefix("theta")
            .and_then(|r| r.split_once('_'))
            .is_some_and(|(row, k)| digits(row) && digits(k))
}
