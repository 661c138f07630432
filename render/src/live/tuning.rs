//! The settings the tuning panel edits and the loop thread runs: the law with all its parameters,
//! the references and the disturbances. Plain data (the scenario file's own types), so the same
//! value is shown, sent, applied and written back as a scenario.

use super::command::LawParam;
use controller::design::DEFAULT_CONDITION_LIMIT;
use controller::estimator::EstimatorConfig;
use controller::io::AXES;
use controller::law::{DEFAULT_STATE_LIMIT, DEFAULT_U_MAX_V, PidGains};
use controller::signal::Signal;
use serde::{Deserialize, Serialize};
use sim::config::Disturbance;
use sim::scenario::{LawSection, PerAxis, Scenario};

/// Law, references and disturbances.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// The law and its parameters, as in a scenario's `[law]`.
    pub law: LawSection,
    /// The reference of M1 and M2 [m].
    pub reference: [Signal; AXES],
    /// The disturbance on M1 and M2.
    pub disturbance: [Disturbance; AXES],
}

impl Tuning {
    /// The settings of a scenario.
    pub fn from_scenario(s: &Scenario) -> Self {
        Tuning {
            law: s.law.clone(),
            reference: [s.reference.m1.clone(), s.reference.m2.clone()],
            disturbance: [s.plant.disturbance.m1, s.plant.disturbance.m2],
        }
    }

    /// Writes these settings into a scenario (law, references, `[plant.disturbance]`).
    pub fn write_into(&self, s: &mut Scenario) {
        s.law = self.law.clone();
        s.reference.m1 = self.reference[0].clone();
        s.reference.m2 = self.reference[1].clone();
        s.plant.disturbance.m1 = self.disturbance[0];
        s.plant.disturbance.m2 = self.disturbance[1];
    }

    /// Applies a parameter to the law section. Errors name the parameter and the law when the
    /// parameter does not belong to the law (e.g. λ with a PID).
    pub fn apply(&mut self, p: &LawParam) -> Result<(), String> {
        apply_param(&mut self.law, p)
    }
}

/// The laws the tuning panel offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LawKind {
    /// One PID per axis.
    Pid,
    /// Self-tuning with least squares and forgetting factor λ (the paper's Figs. 5–6).
    SelfTuningLs,
    /// Self-tuning with the modified, constant-trace dead-zone least squares (Figs. 7–8).
    SelfTuningModified,
    /// Pole placement on the fixed model θ(0).
    FixedRst,
    /// Open-loop voltages.
    OpenLoop,
    /// No control: 0 V.
    None,
}

impl LawKind {
    /// All kinds, in the panel's order.
    pub const ALL: [LawKind; 6] = [
        LawKind::Pid,
        LawKind::SelfTuningLs,
        LawKind::SelfTuningModified,
        LawKind::FixedRst,
        LawKind::OpenLoop,
        LawKind::None,
    ];

    /// The kind of a law section.
    pub fn of(law: &LawSection) -> Self {
        match law {
            LawSection::None => LawKind::None,
            LawSection::OpenLoop { .. } => LawKind::OpenLoop,
            LawSection::Pid { .. } => LawKind::Pid,
            LawSection::FixedRst { .. } => LawKind::FixedRst,
            LawSection::SelfTuning { estimator, .. } => match estimator {
                EstimatorConfig::RlsForgetting { .. } => LawKind::SelfTuningLs,
                EstimatorConfig::ConstantTraceDeadZone { .. } => LawKind::SelfTuningModified,
            },
        }
    }

    /// The label in the panel.
    pub fn label(self) -> &'static str {
        match self {
            LawKind::Pid => "PID",
            LawKind::SelfTuningLs => "Self-tuning, LS-λ",
            LawKind::SelfTuningModified => "Self-tuning, modified LS",
            LawKind::FixedRst => "Fixed RST",
            LawKind::OpenLoop => "Open loop",
            LawKind::None => "None (0 V)",
        }
    }

    /// Whether the law needs a model (θ(0) or the fixed model).
    pub fn needs_model(self) -> bool {
        matches!(
            self,
            LawKind::SelfTuningLs | LawKind::SelfTuningModified | LawKind::FixedRst
        )
    }

    /// A law section of this kind that carries over what it can from `from` (ζ, ωn, d, the rail,
    /// conditioning, the model) and takes the paper's values for the rest. `model` is used when
    /// `from` has no model.
    pub fn section(self, from: &LawSection, model: &str) -> LawSection {
        let rail = from.u_max_v();
        let (zeta, wn, d, conditioning) = match from {
            LawSection::FixedRst {
                zeta,
                wn_rad_per_s,
                d,
                conditioning,
                ..
            }
            | LawSection::SelfTuning {
                zeta,
                wn_rad_per_s,
                d,
                conditioning,
                ..
            } => (*zeta, *wn_rad_per_s, *d, *conditioning),
            _ => (PerAxis::One(0.7), PerAxis::One(200.0), 2, false),
        };
        let model = from.model().unwrap_or(model).to_string();
        let (state_limit, condition_limit) = match from {
            LawSection::SelfTuning {
                state_limit,
                condition_limit,
                ..
            } => (*state_limit, *condition_limit),
            _ => (DEFAULT_STATE_LIMIT, DEFAULT_CONDITION_LIMIT),
        };
        let self_tuning = |estimator: EstimatorConfig| {
            // Keep the other estimator's P(0) when switching between the two.
            let estimator = match (from, estimator) {
                (
                    LawSection::SelfTuning { estimator: old, .. },
                    EstimatorConfig::RlsForgetting { lambda, .. },
                ) => EstimatorConfig::RlsForgetting {
                    lambda,
                    p0: old.p0(),
                },
                (LawSection::SelfTuning { estimator: old, .. }, e) => with_p0(e, old.p0()),
                (_, e) => e,
            };
            LawSection::SelfTuning {
                model: model.clone(),
                estimator,
                zeta,
                wn_rad_per_s: wn,
                d,
                u_max_v: rail,
                conditioning,
                state_limit,
                condition_limit,
            }
        };
        match self {
            LawKind::Pid => match from {
                LawSection::Pid { .. } => from.clone(),
                _ => LawSection::Pid {
                    m1: default_pid(0),
                    m2: default_pid(1),
                    u_max_v: rail,
                },
            },
            LawKind::SelfTuningLs => match from {
                LawSection::SelfTuning {
                    estimator: EstimatorConfig::RlsForgetting { .. },
                    ..
                } => from.clone(),
                _ => self_tuning(EstimatorConfig::paper_ls()),
            },
            LawKind::SelfTuningModified => match from {
                LawSection::SelfTuning {
                    estimator: EstimatorConfig::ConstantTraceDeadZone { .. },
                    ..
                } => from.clone(),
                _ => self_tuning(EstimatorConfig::paper_modified()),
            },
            LawKind::FixedRst => match from {
                LawSection::FixedRst { .. } => from.clone(),
                _ => LawSection::FixedRst {
                    model,
                    zeta,
                    wn_rad_per_s: wn,
                    d,
                    u_max_v: rail,
                    conditioning,
                },
            },
            LawKind::OpenLoop => match from {
                LawSection::OpenLoop { .. } => from.clone(),
                _ => LawSection::OpenLoop {
                    m1: Signal::Zero,
                    m2: Signal::Zero,
                    u_max_v: rail,
                },
            },
            LawKind::None => LawSection::None,
        }
    }
}

fn with_p0(e: EstimatorConfig, p0_new: f64) -> EstimatorConfig {
    match e {
        EstimatorConfig::RlsForgetting { lambda, .. } => {
            EstimatorConfig::RlsForgetting { lambda, p0: p0_new }
        }
        EstimatorConfig::ConstantTraceDeadZone {
            c1,
            c2,
            a_bar,
            delta,
            c_bar,
            ..
        } => EstimatorConfig::ConstantTraceDeadZone {
            c1,
            c2,
            a_bar,
            delta,
            c_bar,
            p0: p0_new,
        },
    }
}

/// The PID gains of `assets/scenarios/paper/02-pid-tracking.toml` (tuned on this rig).
pub fn default_pid(axis: usize) -> PidGains {
    if axis == 0 {
        PidGains {
            kp_v_per_m: 1500.0,
            ki_v_per_m_s: 3000.0,
            kd_v_s_per_m: 15.0,
            derivative_filter_s: 0.005,
            tracking_time_s: 0.0,
        }
    } else {
        PidGains {
            kp_v_per_m: 800.0,
            ki_v_per_m_s: 1600.0,
            kd_v_s_per_m: 4.0,
            derivative_filter_s: 0.005,
            tracking_time_s: 0.0,
        }
    }
}

/// Sets one axis of a [`PerAxis`], splitting `One` into `Two` when the axes differ.
pub fn set_axis(v: &mut PerAxis, axis: usize, value: f64) {
    let mut both = [v.get(0), v.get(1)];
    both[axis.min(AXES - 1)] = value;
    *v = if both[0] == both[1] {
        PerAxis::One(both[0])
    } else {
        PerAxis::Two(both)
    };
}

fn not_for(p: &LawParam, law: &LawSection) -> String {
    format!(
        "{} does not apply to the {} law",
        p.name(),
        LawKind::of(law).label()
    )
}

fn set_estimator_param(e: &mut EstimatorConfig, p: &LawParam) -> bool {
    match (e, p) {
        (EstimatorConfig::RlsForgetting { lambda, .. }, LawParam::Lambda(v)) => *lambda = *v,
        (EstimatorConfig::ConstantTraceDeadZone { c1, .. }, LawParam::C1(v)) => *c1 = *v,
        (EstimatorConfig::ConstantTraceDeadZone { c2, .. }, LawParam::C2(v)) => *c2 = *v,
        (EstimatorConfig::ConstantTraceDeadZone { a_bar, .. }, LawParam::ABar(v)) => *a_bar = *v,
        (EstimatorConfig::ConstantTraceDeadZone { delta, .. }, LawParam::Delta(v)) => *delta = *v,
        (
            EstimatorConfig::RlsForgetting { p0, .. }
            | EstimatorConfig::ConstantTraceDeadZone { p0, .. },
            LawParam::P0(v),
        ) => *p0 = *v,
        _ => return false,
    }
    true
}

/// Applies `p` to `law` (see [`Tuning::apply`]).
pub fn apply_param(law: &mut LawSection, p: &LawParam) -> Result<(), String> {
    let err = not_for(p, law);
    let ok = match (&mut *law, p) {
        (
            LawSection::OpenLoop { u_max_v, .. }
            | LawSection::Pid { u_max_v, .. }
            | LawSection::FixedRst { u_max_v, .. }
            | LawSection::SelfTuning { u_max_v, .. },
            LawParam::UMax(v),
        ) => {
            *u_max_v = *v;
            true
        }
        (
            LawSection::FixedRst { zeta, .. } | LawSection::SelfTuning { zeta, .. },
            LawParam::Zeta { axis, value },
        ) => {
            set_axis(zeta, *axis, *value);
            true
        }
        (
            LawSection::FixedRst { wn_rad_per_s, .. } | LawSection::SelfTuning { wn_rad_per_s, .. },
            LawParam::Wn {
                axis,
                value_rad_per_s,
            },
        ) => {
            set_axis(wn_rad_per_s, *axis, *value_rad_per_s);
            true
        }
        (LawSection::FixedRst { d, .. } | LawSection::SelfTuning { d, .. }, LawParam::Delay(v)) => {
            *d = *v;
            true
        }
        (
            LawSection::FixedRst { conditioning, .. } | LawSection::SelfTuning { conditioning, .. },
            LawParam::Conditioning(v),
        ) => {
            *conditioning = *v;
            true
        }
        (LawSection::SelfTuning { estimator, .. }, _) => set_estimator_param(estimator, p),
        (LawSection::Pid { m1, m2, .. }, LawParam::PidGains { axis, gains }) => {
            if *axis == 0 {
                *m1 = *gains;
            } else {
                *m2 = *gains;
            }
            true
        }
        (LawSection::OpenLoop { m1, m2, .. }, LawParam::OpenLoopSignal { axis, signal }) => {
            if *axis == 0 {
                *m1 = signal.clone();
            } else {
                *m2 = signal.clone();
            }
            true
        }
        _ => false,
    };
    if ok { Ok(()) } else { Err(err) }
}

/// The rail of a law section [V] (the paper's 9 V for `none`).
pub fn rail_v(law: &LawSection) -> f64 {
    match law {
        LawSection::None => DEFAULT_U_MAX_V,
        _ => law.u_max_v(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switching_kinds_carries_the_design_over() {
        let st = LawKind::SelfTuningModified.section(&LawSection::None, "builtin:table1");
        let mut st2 = st.clone();
        apply_param(
            &mut st2,
            &LawParam::Zeta {
                axis: 1,
                value: 0.9,
            },
        )
        .expect("ζ");
        let fixed = LawKind::FixedRst.section(&st2, "x");
        match fixed {
            LawSection::FixedRst { zeta, model, .. } => {
                assert_eq!(zeta, PerAxis::Two([0.7, 0.9]));
                assert_eq!(model, "builtin:table1");
            }
            other => panic!("{other:?}"),
        }
        let ls = LawKind::SelfTuningLs.section(&st2, "x");
        assert_eq!(LawKind::of(&ls), LawKind::SelfTuningLs);
        assert_eq!(LawKind::of(&LawKind::Pid.section(&ls, "x")), LawKind::Pid);
    }

    #[test]
    fn parameters_that_do_not_belong_are_refused() {
        let mut pid = LawKind::Pid.section(&LawSection::None, "x");
        let e = apply_param(&mut pid, &LawParam::Lambda(0.99)).unwrap_err();
        assert!(e.contains("λ") && e.contains("PID"), "{e}");
        apply_param(&mut pid, &LawParam::UMax(5.0)).expect("rail");
        assert_eq!(pid.u_max_v(), 5.0);
        let mut ls = LawKind::SelfTuningLs.section(&LawSection::None, "m");
        assert!(apply_param(&mut ls, &LawParam::Delta(0.1)).is_err());
        apply_param(&mut ls, &LawParam::Lambda(0.98)).expect("λ");
    }
}
