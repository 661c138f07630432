//! Driving the rig, one tick at a time: [`Driver`] answers each sample with the next voltages,
//! so the rig's clock paces everything; it holds and ramps [`Segment`]s under a travel
//! [`Guard`], and waits for an axis to come to rest ([`Driver::still_after`]).

use super::plan::Plan;
use super::rest::RestBand;
use crate::commission::{During, Result};
use controller::bridge::fault;
use controller::io::{AXES, Command, RigIo};

/// Longest extra wait for an axis to come to rest beyond the settle time [s].
pub(super) const MAX_EXTRA_SETTLE_S: f64 = 3.0;
/// The guard keeps this share of the half-span of the soft limits away from them.
const LIMIT_MARGIN: f64 = 0.1;

/// One tick as the procedure sees it: raw encoder counts (as the rig reports them, before any
/// sign correction) and the voltages the rig applied over the tick that ended there.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Tick {
    pub(super) counts: [f64; AXES],
    pub(super) applied_v: [f64; AXES],
}

/// Ends a segment early when an axis leaves its travel budget or nears its soft limits.
#[derive(Clone, Copy, Debug)]
pub(super) struct Guard {
    origin: [f64; AXES],
    max_delta: f64,
    lo: [f64; AXES],
    hi: [f64; AXES],
}

impl Guard {
    /// The first axis out of bounds at `c`.
    fn tripped(&self, c: &[f64; AXES]) -> Option<usize> {
        (0..AXES).find(|&i| {
            (c[i] - self.origin[i]).abs() > self.max_delta || c[i] < self.lo[i] || c[i] > self.hi[i]
        })
    }
}

/// Why a guard of `plan` ended a segment early on `axis`, for a finding.
pub(super) fn tripped_text(plan: &Plan, axis: usize) -> String {
    format!(
        "M{} moved more than {:.1} mm (--max-travel-mm) or neared a soft limit",
        axis + 1,
        plan.max_travel_m * 1e3
    )
}

/// The ticks of one constant or ramped voltage.
#[derive(Clone, Debug, Default)]
pub(super) struct Segment {
    pub(super) ticks: Vec<Tick>,
    /// The axis whose guard ended the segment early.
    pub(super) tripped: Option<usize>,
}

impl Segment {
    /// The last `n` ticks (fewer if the segment is shorter).
    pub(super) fn tail(&self, n: usize) -> &[Tick] {
        &self.ticks[self.ticks.len().saturating_sub(n)..]
    }
}

/// Runs the rig: one [`RigIo::exchange`] per tick, so the rig's clock paces everything.
pub(super) struct Driver<'a> {
    io: &'a mut dyn RigIo,
    pub(super) plan: &'a Plan,
    cancel: &'a dyn Fn() -> bool,
    pub(super) last: Tick,
    /// Lowest and highest raw counts per axis since [`Driver::reset_seen`].
    pub(super) seen: [[f64; 2]; AXES],
    /// Axes that once did not come to rest within [`MAX_EXTRA_SETTLE_S`] (a spinning wheel):
    /// not waited for again.
    restless: [bool; AXES],
}

impl<'a> Driver<'a> {
    /// Takes the first sample (answering nothing yet).
    pub(super) fn start(
        io: &'a mut dyn RigIo,
        plan: &'a Plan,
        cancel: &'a dyn Fn() -> bool,
    ) -> Result<Self> {
        let mut d = Driver {
            io,
            plan,
            cancel,
            last: Tick::default(),
            seen: [[0.0; 2]; AXES],
            restless: [false; AXES],
        };
        d.step([0.0; AXES])
            .during("the first sample after arming")?;
        d.reset_seen();
        Ok(d)
    }

    pub(super) fn dt_s(&self) -> f64 {
        let dt = self.io.dt_s();
        if dt > 0.0 { dt } else { controller::io::TICK_S }
    }

    /// Ticks in `s` seconds (at least one).
    pub(super) fn n(&self, s: f64) -> usize {
        ((s / self.dt_s()).round() as usize).max(1)
    }

    /// Ticks in the averaging window at the end of a settle.
    pub(super) fn n_avg(&self) -> usize {
        self.n(self.plan.average_s())
    }

    pub(super) fn reset_seen(&mut self) {
        self.seen = self.last.counts.map(|c| [c, c]);
    }

    /// One tick: answers the last sample with `volts` and returns the next one. Any fault, a
    /// stale link or a cancel request is an error.
    fn step(&mut self, volts: [f64; AXES]) -> Result<Tick> {
        if (self.cancel)() {
            return Err(crate::commission::CommissionError::Interrupted);
        }
        let s = self.io.exchange(&Command { volts })?;
        let code = s.status.fault_code;
        if code != fault::NONE {
            return Err(crate::commission::CommissionError::Fault {
                code,
                text: fault::text(code),
            });
        }
        let t = Tick {
            counts: s.y_m.map(|y| (y / self.plan.m_per_count).round()),
            applied_v: s.applied_v,
        };
        for (seen, c) in self.seen.iter_mut().zip(t.counts) {
            seen[0] = seen[0].min(c);
            seen[1] = seen[1].max(c);
        }
        self.last = t;
        Ok(t)
    }

    /// The guard of a segment that starts now.
    pub(super) fn guard(&self) -> Guard {
        let l = &self.plan.limits_counts;
        let margin = |i: usize| LIMIT_MARGIN * (l[i][1] - l[i][0]) * 0.5;
        Guard {
            origin: self.last.counts,
            max_delta: self.plan.max_travel_m / self.plan.m_per_count,
            lo: [0, 1].map(|i| l[i][0] + margin(i)),
            hi: [0, 1].map(|i| l[i][1] - margin(i)),
        }
    }

    /// Holds `volts` for `n` ticks, or until `guard` trips.
    pub(super) fn hold(
        &mut self,
        volts: [f64; AXES],
        n: usize,
        guard: Option<&Guard>,
    ) -> Result<Segment> {
        self.ramp(volts, volts, n, guard)
    }

    /// Ramps linearly from `from` (excluded) to `to` (reached at the last tick) over `n` ticks,
    /// or until `guard` trips.
    pub(super) fn ramp(
        &mut self,
        from: [f64; AXES],
        to: [f64; AXES],
        n: usize,
        guard: Option<&Guard>,
    ) -> Result<Segment> {
        let mut seg = Segment::default();
        for k in 1..=n {
            let f = k as f64 / n as f64;
            let v = [0, 1].map(|i| from[i] + (to[i] - from[i]) * f);
            let t = self.step(v)?;
            seg.ticks.push(t);
            if let Some(a) = guard.and_then(|g| g.tripped(&t.counts)) {
                seg.tripped = Some(a);
                break;
            }
        }
        Ok(seg)
    }
}

/// The last averaging window of a settle, extended until the axis was still.
#[derive(Clone, Debug, Default)]
pub(super) struct Settled {
    /// The last averaging window.
    pub(super) window: Vec<Tick>,
    /// The driven axis's spread in it was within the limit.
    pub(super) still: bool,
    /// Time held beyond the settle [s].
    pub(super) extra_s: f64,
    /// The axis whose guard ended the settle or its extension.
    pub(super) tripped: Option<usize>,
}

impl Settled {
    /// Ended by the guard on `axis`, before any averaging window.
    pub(super) fn tripped(axis: usize) -> Self {
        Settled {
            tripped: Some(axis),
            ..Settled::default()
        }
    }
}

impl Driver<'_> {
    /// Holds `volts` for the plan's settle time, then on until `axis` is still
    /// ([`Driver::still_after`], from the settle's last averaging window). A tripped guard ends
    /// it at once, without a window.
    pub(super) fn settle(
        &mut self,
        volts: [f64; AXES],
        axis: usize,
        still_counts: f64,
        guard: Option<&Guard>,
    ) -> Result<Settled> {
        let held = self.hold(volts, self.n(self.plan.settle_s), guard)?;
        if let Some(a) = held.tripped {
            return Ok(Settled::tripped(a));
        }
        let window = held.tail(self.n_avg()).to_vec();
        self.still_after(volts, axis, window, still_counts, guard)
    }

    /// Holds `volts` on, one averaging window at a time, while `axis` spreads over more than
    /// `still_counts` in the last window (`window`, the end of the settle just held), at most
    /// [`MAX_EXTRA_SETTLE_S`] more. A fixed settle is not enough: a jog's step rings for seconds
    /// on a lightly damped rig.
    pub(super) fn still_after(
        &mut self,
        volts: [f64; AXES],
        axis: usize,
        window: Vec<Tick>,
        still_counts: f64,
        guard: Option<&Guard>,
    ) -> Result<Settled> {
        let n = window.len().max(1);
        let max = if self.restless[axis] {
            0
        } else {
            self.n(MAX_EXTRA_SETTLE_S)
        };
        let spread = |w: &[Tick]| RestBand::of(&column(w, axis)).map_or(0.0, |b| b.width());
        let mut out = Settled {
            window,
            ..Settled::default()
        };
        let mut extra = 0;
        while spread(&out.window) > still_counts && extra < max {
            let seg = self.hold(volts, n, guard)?;
            extra += seg.ticks.len();
            out.tripped = seg.tripped;
            out.window = seg.ticks;
            if out.tripped.is_some() {
                break;
            }
        }
        out.still = spread(&out.window) <= still_counts;
        out.extra_s = extra as f64 * self.dt_s();
        if !out.still && out.tripped.is_none() {
            self.restless[axis] = true;
        }
        Ok(out)
    }
}

/// `v` on `axis`, 0 V on the other.
pub(super) fn volts_on(axis: usize, v: f64) -> [f64; AXES] {
    let mut out = [0.0; AXES];
    out[axis] = v;
    out
}

/// The other axis.
pub(super) fn other(axis: usize) -> usize {
    1 - axis
}

/// One axis's counts.
pub(super) fn column(ticks: &[Tick], axis: usize) -> Vec<f64> {
    ticks.iter().map(|t| t.counts[axis]).collect()
}

#[cfg(test)]
mod tests {
    use crate::commission::measure::run_procedure;
    use crate::commission::tests::{SpringRig, paper_compliance, plan, run};
    use std::cell::Cell;

    #[test]
    fn a_cancel_stops_at_the_next_tick() {
        let mut rig = SpringRig::new(paper_compliance(), [0.0, 0.0]);
        let ticks = Cell::new(0u32);
        let cancel = || {
            ticks.set(ticks.get() + 1);
            ticks.get() > 100
        };
        let r = run_procedure(&mut rig, &plan(), &cancel, &mut |_: &str| {});
        let e = format!("{:#}", r.unwrap_err());
        assert!(e.contains("interrupted"), "{e}");
        assert_eq!(rig.tick, 100);
    }

    #[test]
    fn a_fault_stops_the_procedure_and_names_the_axis_and_step() {
        // How many ticks axis 1 takes; 100 ticks later axis 2 is in its first jog.
        let mut rig = SpringRig::new(paper_compliance(), [0.0, 0.0]);
        let mut p = plan();
        p.axes = vec![0];
        run(&mut rig, &p).0.unwrap();
        let at = rig.tick + 100;
        let mut rig = SpringRig::new(paper_compliance(), [0.0, 0.0]);
        rig.fault_at = Some(at);
        let (r, _) = run(&mut rig, &plan());
        let e = format!("{:#}", r.unwrap_err());
        assert!(e.starts_with("axis 2 (M2): jog at +1.50 V"), "{e}");
        assert!(e.contains("rig fault 7"), "{e}");
        // Nothing was exchanged after the fault.
        assert_eq!(rig.tick, at);
    }
}
