//! The viewer's loop thread driving the emulated rig over a pty (the serial source), with the
//! scenario's plant as its shadow twin: samples flow, the link is up, the twin tracks the
//! wheel-less rig within 3 encoder counts (its residual in the diagnostics store), the e-stop
//! zeroes the output, and a 150 ms stall stops the loop "stale" until Reset re-arms the rig.

use controller::bridge::{EmulatorConfig, PtyEmulator, SerialConfig, SerialRig};
use render::live::{LinkStatus, LoopCommand, LoopConfig, LoopHandle, SerialConnection};
use sim::mirror::{EmulatedSim, rig_side_config};
use sim::scenario::LoadedScenario;
use std::path::Path;
use std::time::{Duration, Instant};

#[test]
fn the_viewer_loop_drives_the_emulated_rig_with_a_shadow_twin() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../assets/scenarios/paper/05-vibration-suppression.toml");
    let loaded = LoadedScenario::load(&path).unwrap();
    // The emulated rig is the scenario's rapier plant with its wheels stopped, like the twin
    // (which never models the rig's disturbances): the same model fed the same applied voltages
    // must then track the measured positions to within the encoder's resolution.
    let mut plant_cfg = loaded.scenario.plant.clone();
    plant_cfg.sensors.dac = false;
    plant_cfg.disturbance.m1 = sim::config::Disturbance::Off;
    plant_cfg.disturbance.m2 = sim::config::Disturbance::Off;
    let count_m = loaded.params.metres_per_count(0);
    let plant = plant_cfg.build(&loaded.params).unwrap();
    let emu = PtyEmulator::spawn(
        EmulatedSim::new(plant, loaded.params.metres_per_count(0)),
        EmulatorConfig {
            rig: rig_side_config(&loaded.params).unwrap(),
            ..EmulatorConfig::default()
        },
    )
    .unwrap();
    let port = emu.path().display().to_string();
    let rig = SerialRig::connect(port.clone(), SerialConfig::default()).unwrap();
    let mut cfg = LoopConfig::new(loaded);
    cfg.serial = Some(SerialConnection {
        port: port.clone(),
        rig: Box::new(rig),
    });
    let handle = LoopHandle::spawn(cfg).unwrap();
    let stores = handle.stores().clone();
    // Let it run about two seconds on the rig's clock. On a loaded machine the pty can stall
    // past the 20 ms stale limit; the loop then stops the law with "link stale" (as designed), and
    // the user's Reset re-arms the rig: do the same here, at most three times, and say so.
    let start = Instant::now();
    let mut link_ok = false;
    let mut resets = 0;
    while start.elapsed() < Duration::from_secs(12) {
        std::thread::sleep(Duration::from_millis(100));
        let snap = handle.snapshot();
        if let LinkStatus::Serial { ok, port: p, .. } = &snap.link {
            assert_eq!(p, &port);
            link_ok |= ok;
        }
        if let Some(why) = &snap.stopped {
            eprintln!(
                "the loop stopped at t = {:.3} s: {why}; {:?}",
                snap.t_s, snap.link
            );
            assert!(why.contains("stale"), "an unexpected stop: {why}");
            resets += 1;
            assert!(resets <= 3, "the link went stale {resets} times");
            handle.commands().send(LoopCommand::Reset);
            std::thread::sleep(Duration::from_millis(200));
            continue;
        }
        let n = stores
            .signals
            .read()
            .time_range_s()
            .map_or(0.0, |(a, b)| b - a);
        if n > 2.0 && link_ok {
            break;
        }
    }
    assert!(link_ok, "the status line never showed the link up");
    let sig = stores.signals.read();
    let (t0, t1) = sig.time_range_s().expect("samples from the rig");
    assert!(t1 - t0 > 1.0, "only {:.2} s of samples", t1 - t0);
    drop(sig);
    let dia = stores.diag.read();
    let (d0, d1) = dia.time_range_s().expect("diagnostics rows");
    assert!(d1 - d0 > 1.0, "only {:.2} s of diagnostics", d1 - d0);
    for axis in 0..2 {
        let twin = dia.latest(stores.dia.twin[axis]).expect("a twin row").value;
        let col = dia
            .column_extrema(
                stores.dia.residual[axis],
                render::store::TimeWindow::new(d0, d1 + 1.0),
                1,
            )
            .unwrap()[0]
            .expect("residual rows");
        let worst = (col.min.value, col.max.value);
        assert!(twin.is_finite(), "twin {twin}");
        // Residual in mm; the rig's sample is quantised to one count, the twin's is exact
        // (or quantised the same way), so a lockstep twin stays within a few counts.
        let bound_mm = 3.0 * count_m * 1e3;
        assert!(
            worst.0.abs() <= bound_mm && worst.1.abs() <= bound_mm,
            "axis {axis}: residual range {worst:?} mm exceeds {bound_mm} mm (3 counts)"
        );
    }
    drop(dia);
    // E-stop: 0 V from the next tick on.
    handle.commands().send(LoopCommand::EStop(true));
    std::thread::sleep(Duration::from_millis(300));
    let u = stores.signals.read();
    let u1 = u.latest(stores.sig.u[0]).unwrap().value;
    let u2 = u.latest(stores.sig.u[1]).unwrap().value;
    assert_eq!(
        (u1, u2),
        (0.0, 0.0),
        "the e-stop must zero the applied voltage"
    );
    drop(u);
    handle.commands().send(LoopCommand::EStop(false));

    // A stall past the 20 ms stale limit: the loop stops the law and says why; the viewer's
    // Reset re-arms the rig (FAULT_CLEAR + ARM) and samples flow again.
    emu.stall(Duration::from_millis(150));
    let t_stop = Instant::now();
    let why = loop {
        assert!(
            t_stop.elapsed() < Duration::from_secs(5),
            "the stall never stopped the loop"
        );
        std::thread::sleep(Duration::from_millis(20));
        if let Some(why) = handle.snapshot().stopped {
            break why;
        }
    };
    assert!(why.contains("stale"), "{why}");
    std::thread::sleep(Duration::from_millis(200));
    handle.commands().send(LoopCommand::Reset);
    let t_reset = Instant::now();
    loop {
        assert!(
            t_reset.elapsed() < Duration::from_secs(5),
            "no samples after the reset: {:?}",
            handle.snapshot()
        );
        std::thread::sleep(Duration::from_millis(50));
        let snap = handle.snapshot();
        let span = stores
            .signals
            .read()
            .time_range_s()
            .map_or(0.0, |(a, b)| b - a);
        if snap.stopped.is_none() && span > 0.25 {
            break;
        }
    }
    drop(handle);
    let status = emu.stop();
    assert!(status.frames_sent > 400, "{} frames", status.frames_sent);
}
