//! The viewer demo:
//! `cargo run -p render --example demo [-- --prefill-s S --window-s W]` opens the window;
//! `cargo run -p render --example demo -- --headless --frames N --out DIR [--rig-only]` renders
//! viewer frames (or only the 3D rig) to PNG without a window.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let value = |name: &str| {
        args.iter()
            .position(|a| a == name)
            .and_then(|i| args.get(i + 1))
            .cloned()
    };
    if args.iter().any(|a| a == "--headless") {
        let frames = match value("--frames").map(|s| s.parse::<usize>()) {
            None => 10,
            Some(Ok(n)) => n,
            Some(Err(e)) => {
                eprintln!("--frames: {e}");
                return ExitCode::from(2);
            }
        };
        let out = PathBuf::from(value("--out").unwrap_or_else(|| "frames".into()));
        let rig_only = args.iter().any(|a| a == "--rig-only");
        let (w, h) = if rig_only { (640, 800) } else { (1280, 800) };
        return match render::demo::run_headless(frames, &out, w, h, rig_only) {
            Ok(paths) => {
                println!("wrote {} frames to {}", paths.len(), out.display());
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    let mut opts = render::demo::DemoOptions::default();
    for (name, slot) in [
        ("--prefill-s", &mut opts.prefill_s),
        ("--window-s", &mut opts.window_s),
    ] {
        match value(name).map(|s| s.parse::<f64>()) {
            None => {}
            Some(Ok(v)) => *slot = v,
            Some(Err(e)) => {
                eprintln!("{name}: {e}");
                return ExitCode::from(2);
            }
        }
    }
    match render::demo::run(opts) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
