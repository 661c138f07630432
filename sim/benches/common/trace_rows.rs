//! Synthetic ticks for the trace writer: every group of columns filled with values that change
//! from tick to tick (long and short decimals, empty cells, flags, counters, events), shared by
//! the writer's benchmark (benches/trace_writer.rs) and its allocation test
//! (tests/trace_alloc.rs).

// Each user (the benchmark, the allocation test, the byte-identity dump) takes what it needs.
#![allow(dead_code)]
use controller::arx::ArxModel;
use controller::control_loop::{Recorder, RunEnd, TickRecord};
use controller::design::DesignSpec;
use controller::estimator::EstimatorDiagnostics;
use controller::io::{Command, LinkInfo, LinkState, RigIoError, RigStatus, Sample, TrueState};
use controller::law::{DesignStatus, FallbackReason, FixedRst, LawDiagnostics};
use controller::rejection::RejectionDiagnostics;
use sim::trace::{TraceLayout, TraceWriter};

const TABLE1: &str = include_str!("../../../assets/models/table1.toml");

/// The paper's model with a fixed RST design: the law a record points at (its `design_report`
/// feeds the z-plane columns).
pub fn law() -> FixedRst {
    let model = ArxModel::from_toml_str(TABLE1, "table1").expect("Table 1 parses");
    FixedRst::new(model, DesignSpec::default()).expect("Table 1 designs")
}

/// The layouts a run writes: a simulated self-tuning run (without and with the z-plane
/// analysis), a rejection run, a rig trace and a viewer recording of a rig (events).
pub fn layouts() -> Vec<(&'static str, TraceLayout)> {
    let dt = 0.0025;
    vec![
        (
            "sim-self-tuning",
            TraceLayout::for_arx(2, 2, 2, dt).with_pole_analysis(false),
        ),
        ("sim-self-tuning-poles", TraceLayout::for_arx(2, 2, 2, dt)),
        (
            "sim-rejection",
            TraceLayout::for_arx(2, 2, 2, dt)
                .with_pole_analysis(false)
                .with_rejection(true),
        ),
        ("sim-pid", TraceLayout::without_model(dt)),
        (
            "rig",
            TraceLayout::for_arx(2, 2, 2, dt)
                .with_pole_analysis(false)
                .with_rig_columns()
                .with_compute_time(),
        ),
        (
            "rig-recording",
            TraceLayout::for_arx(2, 2, 2, dt)
                .with_rig_columns()
                .with_compute_time()
                .with_events(),
        ),
    ]
}

/// The diagnostics of tick `k`.
pub fn diagnostics(k: u64) -> LawDiagnostics {
    let x = k as f64;
    let e = |i: f64| EstimatorDiagnostics {
        trace_p: 1e3 / (1.0 + x) + i,
        prediction_error: (x * 0.37 + i).sin() * 1e-2,
        dead_zone_active: k.is_multiple_of(3),
        ..Default::default()
    };
    LawDiagnostics {
        unsaturated_v: [(x * 0.1).sin() * 12.0, -(x * 0.07).cos() * 3.0],
        saturated: [k.is_multiple_of(5), k.is_multiple_of(7)],
        estimator: Some([e(0.0), e(1.0)]),
        theta: (0..16).map(|j| (x + j as f64).sin() / 7.0).collect(),
        design: Some(DesignStatus {
            condition: (!k.is_multiple_of(4)).then_some(1e3 + x / 3.0),
            held: k.is_multiple_of(11),
            supervisor_fallback: k.is_multiple_of(13),
            supervisor_reason: (k.is_multiple_of(13)).then_some(FallbackReason::RRoot),
            ..Default::default()
        }),
        state_limited: k.is_multiple_of(17),
        conditioned: k.is_multiple_of(19),
        rejection: Some(RejectionDiagnostics {
            tone_hz: [6.0 + x * 1e-3, 9.0 - x * 1e-3],
            gain: [1.0, 0.5],
            strength: [0.9, (x * 0.01).sin().abs()],
            w_mm: [(x * 0.2).sin(), f64::NAN],
            u_q_v: [-(x * 0.2).sin() * 0.3, 0.0],
            ..Default::default()
        }),
    }
}

/// Writes `n` ticks and a stopped run's end row (written for layouts with link or event
/// columns) to `w`, with the law's diagnostics `diag[k % diag.len()]`.
pub fn write(w: &mut TraceWriter, law: &FixedRst, diag: &[LawDiagnostics], n: u64) {
    for k in 0..n {
        record(w, law, diag, k);
    }
    end(w, n);
}

/// Writes tick `k`'s row to `w`.
pub fn record(w: &mut TraceWriter, law: &FixedRst, diag: &[LawDiagnostics], k: u64) {
    {
        let x = k as f64;
        let s = Sample {
            tick: k,
            t_s: x * 0.0025,
            y_m: [
                (x * 0.05).sin() * 1e-3,
                if k.is_multiple_of(29) {
                    f64::NAN
                } else {
                    -x * 1e-6
                },
            ],
            applied_v: [(x * 0.1).sin() * 12.0, 0.25],
            status: RigStatus {
                fault_code: 0,
                armed: true,
                end_stop: [k.is_multiple_of(23), false],
                missed_cmds: (k / 50) as u32,
                late_ticks: (k / 70) as u32,
            },
        };
        let link = LinkInfo {
            health: if k.is_multiple_of(31) {
                LinkState::Stale
            } else {
                LinkState::Up
            },
            rtt_us: (k.is_multiple_of(2)).then_some(400 + (k % 9) as u32),
            jitter_us: (k % 13) as u32,
            answer_us: (!k.is_multiple_of(3)).then_some(120 + (k % 5) as u32),
            frame_errors: k / 100,
            link_lost_samples: k / 90,
            reconnects: k / 400,
            host_late_ticks: k / 60,
            ..Default::default()
        };
        let truth = (!k.is_multiple_of(37)).then_some(TrueState {
            x_m: [(x * 0.05).sin() * 1e-3, -x * 1e-6],
            v_m_per_s: [(x * 0.05).cos() * 2e-2, 1e-4],
            wheel_angle_rad: [x * 0.15, x * 0.2],
            disturbance_n: [(x * 0.15).sin() * 3.0, 0.0],
        });
        if k % 41 == 5 {
            w.note_event("law=pid");
            w.note_event("zeta_m1=0.9");
        }
        w.record(&TickRecord {
            sample: &s,
            reference_m: [0.015 * (k % 2) as f64, 0.0],
            command: Command {
                volts: [(x * 0.3).sin() * 10.0, -1.5],
            },
            diagnostics: &diag[k as usize % diag.len()],
            truth,
            compute_s: 1e-5 + x * 1e-9,
            law,
            link: Some(link),
            shadow_m: (!k.is_multiple_of(43)).then_some([1e-4 + x * 1e-7, -1e-4]),
        })
        .expect("the row is written");
    }
}

/// Ends a run stopped by a stale link after tick `n - 1`.
pub fn end(w: &mut TraceWriter, n: u64) {
    let error = RigIoError::LinkStale {
        elapsed_ms: 20.1,
        limit_ms: 20.0,
    };
    w.end(&RunEnd {
        tick: n,
        error: &error,
        code: error.end_code(),
        link: Some(LinkInfo {
            health: LinkState::Stale,
            link_lost_samples: 9,
            host_late_ticks: 2,
            ..Default::default()
        }),
    })
    .expect("the end row is written");
}
