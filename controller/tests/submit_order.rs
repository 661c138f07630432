//! The loop hands each command to the rig before it records the tick (`RigIo::submit`), so a rig
//! behind a link gets its answer while the recorder, the viewer's stores and a shadow twin are
//! still to run; the next exchange hands over the same command.

use controller::control_loop::{
    ControlLoop, NoClock, RecordError, Recorder, References, TickRecord,
};
use controller::io::{Command, RigIo, RigIoError, Sample};
use controller::law::OpenLoop;
use controller::signal::Signal;
use std::cell::RefCell;
use std::rc::Rc;

#[derive(Debug, Clone, PartialEq)]
enum Event {
    Exchange([f64; 2]),
    Submit([f64; 2]),
    Record([f64; 2]),
}

struct LoggingRig {
    log: Rc<RefCell<Vec<Event>>>,
    tick: u64,
}

impl RigIo for LoggingRig {
    fn dt_s(&self) -> f64 {
        0.0025
    }
    fn exchange(&mut self, command: &Command) -> Result<Sample, RigIoError> {
        self.log.borrow_mut().push(Event::Exchange(command.volts));
        let s = Sample {
            tick: self.tick,
            t_s: self.tick as f64 * 0.0025,
            ..Default::default()
        };
        self.tick += 1;
        Ok(s)
    }
    fn submit(&mut self, command: &Command) -> Result<(), RigIoError> {
        self.log.borrow_mut().push(Event::Submit(command.volts));
        Ok(())
    }
}

struct LoggingRecorder(Rc<RefCell<Vec<Event>>>);

impl Recorder for LoggingRecorder {
    fn record(&mut self, rec: &TickRecord<'_>) -> Result<(), RecordError> {
        self.0.borrow_mut().push(Event::Record(rec.command.volts));
        Ok(())
    }
}

#[test]
fn each_command_is_submitted_before_the_tick_is_recorded() {
    let log = Rc::new(RefCell::new(Vec::new()));
    let mut rig = LoggingRig {
        log: log.clone(),
        tick: 0,
    };
    let ramp = |v: f64| Signal::Step {
        amplitude: v,
        at_s: 0.0,
        offset: 0.0,
    };
    let mut law = OpenLoop::new([ramp(1.5), ramp(-0.5)], 0.0025).expect("open loop");
    let zero = Signal::Step {
        amplitude: 0.0,
        at_s: 0.0,
        offset: 0.0,
    };
    let mut refs = References::new(&[zero.clone(), zero], 0.0025).expect("references");
    let mut rec = LoggingRecorder(log.clone());
    let mut lp = ControlLoop::new();
    for _ in 0..3 {
        lp.step(&mut rig, &mut law, &mut refs, &mut rec, &mut NoClock)
            .expect("a tick");
    }
    let log = log.borrow().clone();
    assert_eq!(log.len(), 9, "{log:?}");
    for k in 0..3 {
        let (ex, sub, recd) = (&log[3 * k], &log[3 * k + 1], &log[3 * k + 2]);
        let Event::Submit(u) = sub else {
            panic!("tick {k}: submit second: {log:?}")
        };
        assert_eq!(
            recd,
            &Event::Record(*u),
            "tick {k}: the recorded command is the submitted one"
        );
        // The next exchange hands over the previous tick's (already submitted) command again;
        // the first has none (0 V).
        let handed = if k == 0 { [0.0, 0.0] } else { [1.5, -0.5] };
        assert_eq!(ex, &Event::Exchange(handed), "tick {k}: {log:?}");
        assert_eq!(*u, [1.5, -0.5]);
    }
}
