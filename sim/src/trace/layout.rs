//! The trace layout: which columns a run writes, in order, with unit, meaning and timing.
//! The one definition the writer, the reader's checks, the dictionary and the exporters ask.

use super::{LINK_COLUMNS, UNIT_SUFFIXES, timing};
use controller::arx::OutputUnit;
use controller::io::AXES;
use serde::Serialize;

/// One column of a trace: its name, unit, meaning and timing. [`TraceLayout::dictionary`] lists
/// every column of a trace, in order.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ColumnInfo {
    /// The header name.
    pub name: String,
    /// The unit, one of [`UNIT_SUFFIXES`] (`"1"`: a pure number, flags 0/1 included).
    pub unit: &'static str,
    /// What it is.
    pub meaning: String,
    /// When in the tick it holds ([`timing`]).
    pub timing: &'static str,
}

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

    /// Every column of a trace with this layout, in order: name, unit, meaning, timing.
    pub fn dictionary(&self) -> Vec<ColumnInfo> {
        use timing::*;
        let mut c: Vec<ColumnInfo> = Vec::new();
        col(
            &mut c,
            "tick",
            "1",
            "the rig's tick index of the sample (consecutive unless a physical rig's samples \
             were skipped)",
            AT_SAMPLE,
        );
        col(&mut c, "t_s", "s", "rig time of the sample", AT_SAMPLE);
        axes(
            &mut c,
            |i| format!("y{i}_m"),
            "m",
            |i| format!("measured position of mass {i}, positive up (what the law sees)"),
            AT_SAMPLE,
        );
        axes(
            &mut c,
            |i| format!("r{i}_m"),
            "m",
            |i| format!("reference of mass {i}"),
            AT_SAMPLE,
        );
        axes(
            &mut c,
            |i| format!("u{i}_v"),
            "V",
            |i| format!("command of motor {i} computed from this sample"),
            NEXT_INTERVAL,
        );
        axes(
            &mut c,
            |i| format!("u{i}_applied_v"),
            "V",
            |i| {
                format!(
                    "voltage motor {i} had: row k-2's command after the rig's clamp and DAC (0 V \
                     in rows 0 and 1, while disarmed and in the e-stop)"
                )
            },
            OVER_LAST_INTERVAL,
        );
        axes(
            &mut c,
            |i| format!("u{i}_unsat_v"),
            "V",
            |i| format!("the law's command {i} before its own saturation"),
            AT_STEP,
        );
        axes(
            &mut c,
            |i| format!("sat{i}"),
            "1",
            |i| format!("flag: the law saturated command {i} at its rail"),
            AT_STEP,
        );
        if self.truth {
            axes(
                &mut c,
                |i| format!("x{i}_true_m"),
                "m",
                |i| format!("true position of mass {i} (the simulated plant, before the encoder)"),
                AT_SAMPLE,
            );
            axes(
                &mut c,
                |i| format!("v{i}_true_m_per_s"),
                "m/s",
                |i| format!("true velocity of mass {i} (simulated plant)"),
                AT_SAMPLE,
            );
            axes(
                &mut c,
                |i| format!("wheel{i}_rad"),
                "rad",
                |i| format!("angle of the eccentric wheel on mass {i} (simulated plant)"),
                AT_SAMPLE,
            );
            axes(
                &mut c,
                |i| format!("fd{i}_n"),
                "N",
                |i| format!("disturbance force on mass {i} (simulated plant)"),
                OVER_LAST_INTERVAL,
            );
        }
        axes(
            &mut c,
            |i| format!("end_stop{i}"),
            "1",
            |i| format!("flag: mass {i} touches an end stop"),
            AT_SAMPLE,
        );
        if let Some(a) = self.arx {
            let names = theta_column_names(a.m, a.na, a.nb, a.unit);
            let base = theta_names(a.m, a.na, a.nb);
            let n = a.m * (a.na + a.nb);
            let b_unit = b_unit(a.unit);
            for (k, (name, short)) in names.into_iter().zip(base).enumerate() {
                let row = k / n + 1;
                let is_b = theta_is_b(a.m, a.na, a.nb, k);
                col(
                    &mut c,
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
                );
            }
        }
        if self.estimator {
            axes(
                &mut c,
                |i| format!("trP{i}"),
                "1",
                |i| {
                    format!(
                        "tr P of estimator {i} (a pure number of the mm/V model: its diagonal \
                         mixes 1/mm² and 1/V² weights)"
                    )
                },
                AFTER_STEP,
            );
            axes(
                &mut c,
                |i| format!("e{i}_m"),
                "m",
                |i| format!("a-priori prediction error y{i}(k) − θ(k−1)ᵀΨ(k) of estimator {i}"),
                AFTER_STEP,
            );
            axes(
                &mut c,
                |i| format!("dz{i}"),
                "1",
                |i| format!("flag: the dead zone held estimator {i}'s update"),
                AFTER_STEP,
            );
        }
        if self.design {
            col(
                &mut c,
                "cond",
                "1",
                "condition number of the last good Diophantine (pole-placement) solve",
                AFTER_STEP,
            );
            col(
                &mut c,
                "held",
                "1",
                "flag: the last redesign failed and the last good controller is held",
                AFTER_STEP,
            );
            col(
                &mut c,
                "supervisor_fallback",
                "1",
                "flag: the supervisor rejected the last redesign it judged and the last good \
                 controller is applied, or its prediction-error criterion tripped and the law \
                 applies its fallback (self-tuning law with `supervisor`)",
                AFTER_STEP,
            );
            col(
                &mut c,
                "supervisor_reason",
                "1",
                "code: why supervisor_fallback is 1: 0 none, 1 modulus margin below \
                 modulus_margin_min, 2 a root of det R beyond max_r_root, 3 the prediction error's \
                 windowed RMS above its bound (controller::law::FallbackReason)",
                AFTER_STEP,
            );
            col(
                &mut c,
                "state_limited",
                "1",
                "flag: the RST controller's state hit its bound and was clipped",
                AFTER_STEP,
            );
            col(
                &mut c,
                "conditioned",
                "1",
                "flag: the RST controller's state was back-calculated from the saturated output",
                AFTER_STEP,
            );
        }
        if self.rejection {
            axes(
                &mut c,
                |i| format!("tone{i}_hz"),
                "Hz",
                |i| {
                    format!(
                        "frequency of internal-model section {i} (adaptive: output {i}'s tone                          estimate; docs/rejection.md)"
                    )
                },
                AFTER_STEP,
            );
            axes(
                &mut c,
                |i| format!("im{i}_gain"),
                "1",
                |i| format!("gain of internal-model section {i}: 1 full rejection, 0 faded out"),
                AFTER_STEP,
            );
            axes(
                &mut c,
                |i| format!("tone{i}_strength"),
                "1",
                |i| format!("share of output {i}'s observed in-band disturbance that is the tone"),
                AFTER_STEP,
            );
            axes(
                &mut c,
                |i| format!("w{i}_m"),
                "m",
                |i| format!("disturbance observer A y - B u of output {i}, in metres"),
                AT_SAMPLE,
            );
            axes(
                &mut c,
                |i| format!("u{i}_q_v"),
                "V",
                |i| format!("the internal model's share -Q w of command {i}"),
                AT_STEP,
            );
        }
        if self.pole_analysis && self.design {
            col(
                &mut c,
                "cl_pole_max_abs",
                "1",
                "largest |z| of the achieved closed-loop poles (the design on the current \
                 estimate)",
                AFTER_STEP,
            );
            col(
                &mut c,
                "ctrl_pole_max_abs",
                "1",
                "largest |z| of the roots of det R (> 1: R⁻¹ is unstable)",
                AFTER_STEP,
            );
            for j in 1..=self.model_pole_pairs() {
                col(
                    &mut c,
                    format!("model_f{j}_hz"),
                    "Hz",
                    format!(
                        "natural frequency of the estimate's open-loop pole pair {j} (by frequency)"
                    ),
                    AFTER_STEP,
                );
                col(
                    &mut c,
                    format!("model_z{j}_abs"),
                    "1",
                    format!("|z| of the estimate's open-loop pole pair {j}"),
                    AFTER_STEP,
                );
            }
        }
        if self.compute_time {
            col(
                &mut c,
                "law_compute_s",
                "s",
                "the law's compute time for this tick, on the wall clock",
                DURING_STEP,
            );
        }
        if self.link {
            col(
                &mut c,
                "rig_missed_cmds",
                "1",
                "rig_missed_cmds: commands the rig expected but did not receive in time, as the \
                 rig counts them (since it booted)",
                CUMULATIVE,
            );
            col(
                &mut c,
                "rig_late_ticks",
                "1",
                "rig_late_ticks: the rig's ticks whose processing started more than half a \
                 period after schedule, as the rig counts them (since it booted)",
                CUMULATIVE,
            );
            col(
                &mut c,
                "rig_fault_code",
                "1",
                "the rig's latched fault code (0 = none; docs/protocol.md §10); in a stopped run's \
                 end row (its last, with empty sample cells) the end code: the rig's fault code \
                 (1 watchdog, 2 e-stop, …) or the host's (256 stale link, 257 disconnected, 258 \
                 interrupted, 259 invalid plant state, 260 other)",
                AT_SAMPLE,
            );
            let link: [(&str, &'static str, &str, &'static str); 8] = [
                (
                    "link_state",
                    "1",
                    "link state code: 0 disconnected, 1 handshaking, 2 up, 3 stale (in an end \
                     row: the state the run ended in)",
                    AT_SAMPLE,
                ),
                (
                    "rtt_s",
                    "s",
                    "round trip the rig measured for the command that started at this tick \
                     (empty on ticks that started none)",
                    AT_SAMPLE,
                ),
                (
                    "jitter_s",
                    "s",
                    "arrival jitter of this sample against the rig's tick interval",
                    AT_SAMPLE,
                ),
                (
                    "host_answer_s",
                    "s",
                    "the host's whole answer to this sample: from its arrival (decoded) to its \
                     command handed to the port, the law's compute included (empty when the \
                     host did not answer it)",
                    AT_SAMPLE,
                ),
                (
                    "frame_errors",
                    "1",
                    "frames rejected (CRC, length, COBS, unknown type)",
                    CUMULATIVE,
                ),
                (
                    "link_lost_samples",
                    "1",
                    "link_lost_samples: samples lost on the link (sequence gaps), as the host \
                     counts them",
                    CUMULATIVE,
                ),
                ("reconnects", "1", "reconnections", CUMULATIVE),
                (
                    "host_late_ticks",
                    "1",
                    "host_late_ticks: samples the host answered after its answer budget (2 ms) \
                     or never answered because a newer one was already waiting",
                    CUMULATIVE,
                ),
            ];
            debug_assert!(link.iter().map(|l| l.0).eq(LINK_COLUMNS));
            for (name, unit, meaning, t) in link {
                col(&mut c, name, unit, meaning, t);
            }
        }
        if self.twin {
            axes(
                &mut c,
                |i| format!("y{i}_twin_m"),
                "m",
                |i| format!("the shadow twin's position of mass {i} (a simulator in lockstep)"),
                AT_SAMPLE,
            );
            axes(
                &mut c,
                |i| format!("y{i}_residual_m"),
                "m",
                |i| format!("measured minus twin position of mass {i}"),
                AT_SAMPLE,
            );
        }
        if self.events {
            col(
                &mut c,
                "event",
                "text",
                "what the user changed, `;`-separated `key=value` items: `law=KIND`, a \
                 parameter (`zeta_m1=0.9`, `estimator.delta=0.001`), `ref_m1=KIND`, \
                 `dist_m1=KIND`, `estop=on|off`, `reset=rig|estimator`, `rec=start` (the first \
                 row); empty when nothing changed",
                BEFORE_STEP,
            );
        }
        c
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

/// Appends one column to a dictionary.
fn col(
    c: &mut Vec<ColumnInfo>,
    name: impl Into<String>,
    unit: &'static str,
    meaning: impl Into<String>,
    timing: &'static str,
) {
    c.push(ColumnInfo {
        name: name.into(),
        unit,
        meaning: meaning.into(),
        timing,
    });
}

/// Appends one column per axis (i = 1, 2).
fn axes(
    c: &mut Vec<ColumnInfo>,
    name: impl Fn(usize) -> String,
    unit: &'static str,
    meaning: impl Fn(usize) -> String,
    timing: &'static str,
) {
    for i in 1..=AXES {
        col(c, name(i), unit, meaning(i), timing);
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
