//! The setters the viewer's live tuning uses: parameters change in a running law without losing its
//! state, and a `Box<dyn ControlLaw>` reaches them through `as_any_mut`.

mod common;

use controller::design::{AxisPoles, DesignSpec};
use controller::estimator::EstimatorConfig;
use controller::io::Sample;
use controller::law::{ControlLaw, FixedRst, Pid, PidGains, SelfTuning, SelfTuningConfig};

fn run(law: &mut dyn ControlLaw, ticks: u64) {
    for k in 0..ticks {
        let s = Sample {
            tick: k,
            t_s: k as f64 * 0.0025,
            y_m: [
                1e-4 * (k as f64 * 0.3).sin(),
                -2e-4 * (k as f64 * 0.17).cos(),
            ],
            applied_v: [0.5 * (k as f64 * 0.21).sin(), 0.3 * (k as f64 * 0.11).cos()],
            ..Default::default()
        };
        law.step(&s, &[1e-3, 0.0]);
    }
}

#[test]
fn retuning_the_estimator_in_place_keeps_theta_and_p() {
    let cfg = SelfTuningConfig {
        estimator: EstimatorConfig::paper_modified(),
        ..Default::default()
    };
    let mut law: Box<dyn ControlLaw> =
        Box::new(SelfTuning::new(common::table1(), cfg).expect("law"));
    run(&mut *law, 200);
    let st = law
        .as_any_mut()
        .and_then(|a| a.downcast_mut::<SelfTuning>())
        .expect("a self-tuning law");
    let theta = st.model().theta().clone();
    let p = st.estimators()[0].p().clone();
    let moved = (theta.clone() - common::table1().theta().clone()).norm();
    assert!(moved > 0.0, "the estimate moved during the run");
    st.retune_estimator(EstimatorConfig::ConstantTraceDeadZone {
        c1: 0.002,
        c2: 0.0,
        a_bar: 0.5,
        delta: 0.001,
        c_bar: 0.0,
        p0: 0.2,
    })
    .expect("valid parameters");
    assert_eq!(st.model().theta(), &theta, "θ kept");
    assert_eq!(st.estimators()[0].p(), &p, "P kept");
    assert_eq!(st.config().estimator.p0(), 0.2);

    // Invalid values change nothing.
    let before = st.config().estimator.clone();
    assert!(
        st.retune_estimator(EstimatorConfig::ConstantTraceDeadZone {
            c1: -1.0,
            c2: 0.0,
            a_bar: 1.0,
            delta: 0.0,
            c_bar: 0.0,
            p0: 0.1,
        })
        .is_err()
    );
    assert_eq!(st.config().estimator, before);

    // Another kind restarts from θ(0).
    st.retune_estimator(EstimatorConfig::paper_ls())
        .expect("LS-λ");
    assert_eq!(st.model().theta(), common::table1().theta());
}

#[test]
fn fixed_rst_redesigns_in_place_and_pid_takes_a_new_rail() {
    let mut rst = FixedRst::new(common::table1(), DesignSpec::default()).expect("design");
    run(&mut rst, 50);
    let spec = DesignSpec {
        poles: vec![AxisPoles {
            zeta: 0.9,
            wn_rad_per_s: 150.0,
        }],
        ..DesignSpec::default()
    };
    rst.set_design(spec.clone()).expect("redesign");
    assert_eq!(rst.spec(), &spec);
    let report = rst.design_report().expect("report");
    assert!(report.pole_error() < 1e-6, "{}", report.pole_error());
    let bad = DesignSpec {
        d: 0,
        ..DesignSpec::default()
    };
    assert!(rst.set_design(bad).is_err());
    assert_eq!(rst.spec(), &spec, "a failed redesign keeps the design");

    let g = PidGains {
        kp_v_per_m: 1000.0,
        ki_v_per_m_s: 0.0,
        kd_v_s_per_m: 0.0,
        derivative_filter_s: 0.0025,
        tracking_time_s: 0.0,
    };
    let mut pid: Box<dyn ControlLaw> = Box::new(Pid::new([g, g], 0.0025).expect("pid"));
    let p = pid
        .as_any_mut()
        .and_then(|a| a.downcast_mut::<Pid>())
        .expect("a PID");
    p.set_u_max_v(4.0);
    assert_eq!(p.u_max_v(), 4.0);
    let s = Sample::default();
    let u = pid.step(&s, &[1.0, -1.0]);
    assert_eq!(u.volts, [4.0, -4.0]);
}
