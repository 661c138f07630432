//! The viewer demo: `cargo run -p render --example demo [-- --headless --frames N --out DIR]`.

use std::path::PathBuf;
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.iter().any(|a| a == "--headless") {
        let value = |name: &str| {
            args.iter()
                .position(|a| a == name)
                .and_then(|i| args.get(i + 1))
                .cloned()
        };
        let frames = match value("--frames").map(|s| s.parse::<usize>()) {
            None => 10,
            Some(Ok(n)) => n,
            Some(Err(e)) => {
                eprintln!("--frames: {e}");
                return ExitCode::from(2);
            }
        };
        let out = PathBuf::from(value("--out").unwrap_or_else(|| "frames".into()));
        return match render::demo::run_headless(frames, &out, 640, 800) {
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
    match render::demo::run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}
