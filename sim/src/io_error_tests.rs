//! Every error of this crate that comes from the file system carries a [`controller::FileError`]:
//! its message names the file and holds the OS's own reason, and its `source()` is the
//! `std::io::Error` the OS gave (checked here for each loader and writer, on real files).

use controller::{FileError, FileOp};
use std::error::Error;
use std::io;
use std::path::{Path, PathBuf};

/// A fresh folder holding a regular file `plain` (a file where a folder is expected gives ENOTDIR).
fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("sim-io-errors-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("plain"), "x").unwrap();
    d
}

/// The message names `path` and holds the OS's reason; the source is an OS `io::Error` of `kind`.
fn assert_io(e: &dyn Error, path: &Path, kinds: &[io::ErrorKind]) {
    let text = e.to_string();
    assert!(
        text.contains(&path.display().to_string()),
        "the message names {path:?}: {text}"
    );
    let source = e.source().expect("an I/O error has a source");
    let os = source
        .downcast_ref::<io::Error>()
        .unwrap_or_else(|| panic!("the source is the io::Error, not {source:?}"));
    assert!(os.raw_os_error().is_some(), "the OS's error: {os:?}");
    assert!(kinds.contains(&os.kind()), "{:?} in {kinds:?}", os.kind());
    assert!(
        text.contains(&os.to_string()),
        "the OS's reason `{os}` in: {text}"
    );
}

#[test]
fn rig_files_traces_and_models_that_cannot_be_read() {
    let d = scratch("read");
    let missing = d.join("no-such.toml");
    let nf = [io::ErrorKind::NotFound];
    let e = crate::RigParams::from_toml_file(&missing).unwrap_err();
    assert!(matches!(&e, crate::ParamError::Io(f) if f.op() == FileOp::Read));
    assert_io(&e, &missing, &nf);

    let model = crate::scenario::files::load_model("no-such.toml", &d, None);
    // Nowhere to be found is not an I/O error: the paths tried are named instead.
    let e = model.unwrap_err();
    assert!(e.source().is_none(), "{e}");
    assert!(e.to_string().contains("no-such.toml"), "{e}");
    // A model path that is there but unreadable (a folder) is one.
    std::fs::create_dir_all(d.join("dir.toml")).unwrap();
    let e = controller::arx::ArxModel::from_toml_file(&d.join("dir.toml")).unwrap_err();
    assert_io(&e, &d.join("dir.toml"), &[io::ErrorKind::IsADirectory]);

    let trace = d.join("no-such.csv");
    let e = crate::trace::TraceReader::open(&trace).unwrap_err();
    assert_io(&e, &trace, &nf);
    let e = crate::trace_stream::TraceStream::open(&trace)
        .err()
        .unwrap();
    assert!(matches!(&e, crate::trace::TraceError::Io(f) if f.op() == FileOp::Open));
    assert_io(&e, &trace, &nf);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn traces_exports_and_runs_that_cannot_be_written() {
    let d = scratch("write");
    // Under a regular file: no folder can be made and no file created.
    let under = d.join("plain/sub");
    let not_dir = [io::ErrorKind::NotADirectory];
    let out = under.join("trace.csv");
    let e = crate::trace::TraceWriter::create(&out, crate::trace::TraceLayout::full())
        .err()
        .unwrap();
    assert!(matches!(&e, crate::trace::TraceError::Io(f) if f.op() == FileOp::Create));
    assert_io(&e, &out, &not_dir);

    // A real trace to export, then outputs that cannot be created.
    let trace = d.join("t.csv");
    std::fs::write(&trace, "tick,t_s,x1_m\n0,0,0\n1,0.0025,0.001\n").unwrap();
    let mat = under.join("t.mat");
    let e = crate::export::mat5::write(&trace, &mat).unwrap_err();
    assert_io(&e, &mat, &not_dir);
    let mcap = under.join("t.mcap");
    let e = crate::export::to_mcap::write(&trace, &mcap).unwrap_err();
    assert_io(&e, &mcap, &not_dir);
    // A units dictionary beside the trace that cannot be read (a folder).
    std::fs::create_dir_all(crate::trace::units_beside(&trace)).unwrap();
    let e = crate::export::mat5::write(&trace, &d.join("t.mat")).unwrap_err();
    assert_io(
        &e,
        &crate::trace::units_beside(&trace),
        &[io::ErrorKind::IsADirectory],
    );

    let text =
        "name = \"t\"\nduration_s = 0.1\n[plant]\nkind = \"linear\"\n[law]\nkind = \"none\"\n";
    let loaded = crate::scenario::LoadedScenario::from_str(text, &d.join("s.toml")).unwrap();
    let opts = crate::experiment::RunOptions {
        out_dir: Some(under.clone()),
        progress: None,
    };
    let e = crate::experiment::run(&loaded, opts).unwrap_err();
    assert!(matches!(&e, crate::experiment::RunError::Io(_)), "{e:?}");
    assert_io(&e, &under, &not_dir);

    let scenario = d.join("no-such-scenario.toml");
    let e = crate::identify::into::into_scenario(&scenario, &trace, "", false).unwrap_err();
    assert_io(&e, &scenario, &[io::ErrorKind::NotFound]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_file_error_converts_into_each_enum_keeping_its_source() {
    let f = FileError::new("a/b.csv", FileOp::Flush, io::Error::from_raw_os_error(28));
    let os = io::Error::from_raw_os_error(28).to_string();
    for e in [
        Box::new(crate::trace::TraceError::from(f.clone())) as Box<dyn Error>,
        Box::new(crate::export::ExportError::from(f.clone())),
        Box::new(crate::ParamError::from(f.clone())),
        Box::new(crate::experiment::RunError::from(f.clone())),
    ] {
        assert_eq!(e.to_string(), format!("a/b.csv: cannot flush: {os}"));
        let src = e.source().and_then(|s| s.downcast_ref::<io::Error>());
        assert_eq!(src.and_then(io::Error::raw_os_error), Some(28));
    }
}
