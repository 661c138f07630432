//! Benchmark of the serial bridge over a pty: the self-tuning law (Table 1) closes the loop
//! through `SerialRig` against the pty emulator (rig side + Table 1 ARX plant) at 400 Hz of wall
//! clock, and the link figures are printed.
//!
//! ```text
//! cargo run --release -p controller --features serial --example bridge_rtt -- [seconds, default 60]
//! ```
//!
//! Figures: the round trip as the rig measures it (SAMPLE tick → CMD arrival, host compute
//! included), the host's answer time, the loop period jitter (host side), the rig's tick jitter,
//! and every kind of missed deadline. First, in the same run, the baseline: a raw pty round trip
//! with the same frame sizes at the same 400 Hz (a 32-byte "sample" written on the master, a
//! 9-byte "command" answered on the slave by a thread blocked in read), and at the end the ratio
//! of the two medians. `RIG_NO_RT=1` runs without real-time scheduling, for the comparison.

use controller::arx::ArxModel;
use controller::bridge::link::Histogram;
use controller::bridge::{
    ArxPlant, EmulatorConfig, PtyEmulator, RigConfig, SerialConfig, SerialRig,
};
use controller::control_loop::{ControlLoop, NullRecorder, References};
use controller::law::{ControlLaw, SelfTuning, SelfTuningConfig};
use controller::signal::Signal;
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::time::{Duration, Instant};

/// Raw pty round trips at 400 Hz for `seconds`: the same sizes as SAMPLE (32 B) and CMD (9 B).
fn raw_pty_rtt(seconds: f64) -> Result<Histogram, Box<dyn std::error::Error>> {
    let (mut master, mut slave) = TTYPort::pair()?;
    master.set_timeout(Duration::from_millis(20))?;
    slave.set_timeout(Duration::from_millis(200))?;
    let echo = std::thread::spawn(move || {
        let _rt = controller::realtime::RealtimeScope::enter("the raw pty echo", 20);
        let mut buf = [0u8; 64];
        let mut got = 0usize;
        loop {
            match slave.read(&mut buf[got..]) {
                Ok(0) => return,
                Ok(n) => {
                    got += n;
                    if got >= 32 {
                        got = 0;
                        if slave.write_all(&[0x55; 9]).is_err() {
                            return;
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return,
                Err(_) => return,
            }
        }
    });
    let _rt = controller::realtime::RealtimeScope::enter("the raw pty rig", 20);
    let mut h = Histogram::default();
    let period = Duration::from_micros(2500);
    let n = (seconds * 400.0) as u64;
    let mut next = Instant::now() + period;
    let mut buf = [0u8; 64];
    for _ in 0..n {
        while Instant::now() < next {
            std::thread::sleep(next - Instant::now());
        }
        let t = Instant::now();
        master.write_all(&[0xAA; 32])?;
        let mut got = 0;
        while got < 9 {
            got += master.read(&mut buf[got..])?;
        }
        h.record(t.elapsed().as_micros() as u64);
        next += period;
    }
    drop(master);
    let _ = echo.join();
    Ok(h)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let seconds: f64 = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(60.0);
    let raw = raw_pty_rtt(seconds.min(10.0))?;
    println!(
        "raw pty round trip (32 B out, 9 B back, 400 Hz): {}",
        raw.summary()
    );
    let model_path = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets/models/table1.toml");
    let model = ArxModel::from_toml_file(std::path::Path::new(model_path))?;
    let rig_cfg = RigConfig {
        counts_per_rev: 1600,
        um_per_rev: 1600,
        dac_bits: 12,
        limit_lo_counts: [-50_000; 2],
        limit_hi_counts: [50_000; 2],
        ..RigConfig::default()
    };
    let emu = PtyEmulator::spawn(
        ArxPlant::new(model.clone(), rig_cfg.m_per_count()),
        EmulatorConfig {
            rig: rig_cfg,
            ..Default::default()
        },
    )?;
    let path = emu.path().display().to_string();
    let mut rig = SerialRig::connect(path.clone(), SerialConfig::default())?;
    let mut law = SelfTuning::new(model, SelfTuningConfig::default())?;
    let dt_s = 0.0025;
    let mut refs = References::new(
        &[
            Signal::Sine {
                amplitude: 0.0003,
                frequency_hz: 1.0,
                phase_rad: 0.0,
                offset: 0.0,
            },
            Signal::Zero,
        ],
        dt_s,
    )?;
    let n = (seconds / dt_s).round() as u64;
    println!("pty {path}: {n} ticks ({seconds} s) of the self-tuning law at 400 Hz");
    let mut lp = ControlLoop::new();
    let mut period = Histogram::default();
    let mut rec = NullRecorder;
    let t0 = Instant::now();
    let mut last = Instant::now();
    let mut errors = 0u64;
    for k in 0..n {
        match lp.step(
            &mut rig,
            &mut law as &mut dyn ControlLaw,
            &mut refs,
            &mut rec,
            &mut controller::control_loop::NoClock,
        ) {
            Ok(_) => {}
            Err(e) => {
                errors += 1;
                eprintln!("tick {k}: {e}; re-arming");
                rig.rearm()?;
                law.reset();
                lp = ControlLoop::new();
            }
        }
        let now = Instant::now();
        if k > 0 {
            let us = now.duration_since(last).as_secs_f64() * 1e6;
            period.record((us - dt_s * 1e6).abs().round() as u64);
        }
        last = now;
    }
    let wall = t0.elapsed().as_secs_f64();
    let s = rig.link_stats();
    let st = emu.status();
    println!("wall time {wall:.2} s for {n} ticks");
    println!(
        "round trip (rig: SAMPLE tick -> CMD arrival): {}",
        s.rtt.summary()
    );
    println!(
        "host answer (SAMPLE arrival -> CMD written):  {}",
        s.answer.summary()
    );
    println!(
        "loop period jitter |period - 2.5 ms| (host):  {}",
        period.summary()
    );
    println!(
        "arrival jitter (host vs rig intervals):      {}",
        s.arrival_jitter.summary()
    );
    println!(
        "rig tick jitter (emulator thread):           {}",
        s.rig_jitter.summary()
    );
    println!(
        "host_late_ticks {} (late answers {}, skipped samples {}); rig_missed_cmds {}; \
         rig_late_ticks {}; link_lost_samples {}; loop errors {errors}; emulator overruns {}",
        s.host_late_ticks(),
        s.host_late_answers,
        s.host_skipped_samples,
        s.rig_missed_cmds,
        s.rig_late_ticks,
        s.link_lost_samples,
        st.overruns
    );
    println!("link: {}", s);
    let (a, b) = (s.rtt.summary(), raw.summary());
    println!(
        "bridge / raw pty: median {:.1}x ({} / {} µs), p99 {} µs against {} µs",
        a.median_us as f64 / (b.median_us.max(1) as f64),
        a.median_us,
        b.median_us,
        a.p99_us,
        b.p99_us
    );
    Ok(())
}
