//! The unit tests' shared fixtures: a synthetic spring plant behind [`RigIo`], the plan the
//! procedure tests run, and the reference rig's HELLO_ACK.

use super::measure::{AxisReport, run_procedure};
use super::plan::Plan;
use crate::commission::Result;
use controller::bridge::{RigInfo, fault};
use controller::io::{Command, RigIo, RigIoError, RigStatus, Sample};

pub(super) const M_PER_COUNT: f64 = 2.0 * std::f64::consts::PI * 0.01 / 1600.0;
pub(super) const LSB: f64 = 9.0 / 127.0;

/// A linear spring plant with a dead band: each axis's force is the voltage beyond the dead
/// band, the static positions are `compliance · force` [mm/V], reached with a first-order lag.
/// The encoders are quantised and may be wired backwards; a fault can be latched at a tick.
pub(super) struct SpringRig {
    compliance_mm_per_v: [[f64; 2]; 2],
    dead_band_v: [f64; 2],
    /// Coulomb friction as play on the position [mm]: the mass stops `play` short of its
    /// spring equilibrium and only moves when the equilibrium is more than `play` away
    /// (a friction force Fc on a spring K: play = Fc/K).
    pub(super) play_mm: [f64; 2],
    pub(super) encoder_sign: [f64; 2],
    tau_s: f64,
    pub(super) x_mm: [f64; 2],
    held_v: [f64; 2],
    pub(super) tick: u64,
    pub(super) fault_at: Option<u64>,
}

impl SpringRig {
    pub(super) fn new(compliance: [[f64; 2]; 2], dead_band_v: [f64; 2]) -> Self {
        SpringRig {
            compliance_mm_per_v: compliance,
            dead_band_v,
            play_mm: [0.0; 2],
            encoder_sign: [1.0, 1.0],
            tau_s: 0.03,
            x_mm: [0.0; 2],
            held_v: [0.0; 2],
            tick: 0,
            fault_at: None,
        }
    }
}

impl RigIo for SpringRig {
    fn dt_s(&self) -> f64 {
        controller::io::TICK_S
    }

    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        if self.fault_at.is_some_and(|t| self.tick >= t) {
            return Err(RigIoError::Fault {
                code: fault::ESTOP_BUTTON,
                text: fault::text(fault::ESTOP_BUTTON).into(),
            });
        }
        // Over the tick that ends now, the rig applied the command it held (DAC-quantised).
        let applied = self.held_v;
        let force = [0, 1].map(|i| {
            let v = applied[i];
            v.signum() * (v.abs() - self.dead_band_v[i]).max(0.0)
        });
        let c = &self.compliance_mm_per_v;
        let target = [0, 1].map(|i| c[i][0] * force[0] + c[i][1] * force[1]);
        let a = self.dt_s() / self.tau_s;
        for ((x, p), t) in self.x_mm.iter_mut().zip(self.play_mm).zip(target) {
            let goal = if t > *x + p {
                t - p
            } else if t < *x - p {
                t + p
            } else {
                *x
            };
            *x += (goal - *x) * a;
        }
        self.held_v = command
            .volts
            .map(|v| (v.clamp(-9.0, 9.0) / LSB).round() * LSB);
        let y_m = [0, 1].map(|i| {
            (self.encoder_sign[i] * self.x_mm[i] * 1e-3 / M_PER_COUNT).round() * M_PER_COUNT
        });
        let s = Sample {
            tick: self.tick,
            t_s: self.tick as f64 * controller::io::TICK_S,
            y_m,
            applied_v: applied,
            status: RigStatus {
                armed: true,
                ..RigStatus::default()
            },
        };
        self.tick += 1;
        Ok(s)
    }
}

pub(super) fn plan() -> Plan {
    Plan {
        axes: vec![0, 1],
        jog_v: 1.5,
        jog_s: 0.3,
        settle_s: 0.4,
        max_travel_m: 0.010,
        dead_band_step_v: LSB,
        m_per_count: M_PER_COUNT,
        limits_counts: [[-1273.0, 1273.0]; 2],
    }
}

fn never() -> bool {
    false
}

pub(super) fn run(rig: &mut SpringRig, plan: &Plan) -> (Result<Vec<AxisReport>>, Vec<String>) {
    let mut lines = Vec::new();
    let r = run_procedure(rig, plan, &never, &mut |l: &str| lines.push(l.to_string()));
    (r, lines)
}

/// The paper rig's statics: M1 driven moves both masses g/K1; M2 driven moves M1 g/K1 and
/// M2 g/K1 + g/K2 (g = 4 N/V).
pub(super) fn paper_compliance() -> [[f64; 2]; 2] {
    let (g, k1, k2) = (4.0, 1640.0, 2090.0);
    let c11 = g / k1 * 1e3;
    [[c11, c11], [c11, c11 + g / k2 * 1e3]]
}

pub(super) fn info(f: impl FnOnce(&mut controller::bridge::codec::HelloAck)) -> RigInfo {
    let cfg = controller::bridge::RigConfig::default();
    let mut a = controller::bridge::codec::HelloAck {
        protocol_version: controller::bridge::PROTOCOL_VERSION,
        schema_hash: controller::bridge::SCHEMA_HASH,
        result: controller::bridge::codec::HelloResult::Ok,
        axes: 2,
        rig_serial: cfg.rig_serial,
        sample_rate_hz: cfg.sample_rate_hz,
        counts_per_rev: cfg.counts_per_rev,
        um_per_rev: cfg.um_per_rev,
        dac_bits: cfg.dac_bits,
        watchdog_ticks: cfg.watchdog_ticks,
        dac_full_scale_mv: cfg.dac_full_scale_mv,
        v_clamp_mv: cfg.v_clamp_mv,
        limit_lo_counts: cfg.limit_lo_counts,
        limit_hi_counts: cfg.limit_hi_counts,
    };
    f(&mut a);
    RigInfo::from_hello_ack(&a)
}
