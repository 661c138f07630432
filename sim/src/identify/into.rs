//! `rig identify --into SCENARIO.toml`: the identified model goes beside the scenario, and the
//! scenario's `[law] model` points at it (a path relative to the scenario), the rest of the file
//! (comments, order, spacing) as it was: the loop from a recorded trace back to a new θ(0) in one
//! command.

use std::path::{Path, PathBuf};

/// Errors of `--into`, each naming the file.
#[derive(Debug, thiserror::Error)]
pub enum IntoError {
    /// A file could not be read or written: its path, what was being done and the OS's error.
    #[error(transparent)]
    Io(#[from] controller::FileError),
    /// The scenario is not TOML, or its law reads no model.
    #[error("{file}: {message}")]
    Scenario {
        /// The scenario file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The model file exists and `--force` was not given.
    #[error("{file} exists; pass --force to overwrite it")]
    Exists {
        /// The model file.
        file: String,
    },
}

/// The model's file name for a trace: `identified-<stem>.toml`, the stem being the trace's file
/// stem, or its folder's name when the stem is `trace` (as every `rig run` writes it):
/// `runs/paper-01-identification/trace.csv` → `identified-paper-01-identification.toml`.
pub fn model_file_name(trace: &Path) -> String {
    let stem = trace
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let name = if stem == "trace" || stem.is_empty() {
        trace
            .parent()
            .and_then(|p| p.file_name())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or(stem)
    } else {
        stem
    };
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '-'
            }
        })
        .collect();
    if clean.is_empty() {
        "identified.toml".into()
    } else {
        format!("identified-{clean}.toml")
    }
}

/// Writes `model_toml` beside `scenario` under [`model_file_name`]`(trace)` (refusing to replace
/// an existing file unless `force`), then sets the scenario's `[law] model` to that file name
/// (relative to the scenario), keeping the value's comment and the rest of the file. Returns the
/// model's path. The scenario is checked before anything is written.
pub fn into_scenario(
    scenario: &Path,
    trace: &Path,
    model_toml: &str,
    force: bool,
) -> Result<PathBuf, IntoError> {
    let sfile = scenario.display().to_string();
    let text = controller::file_error::read_to_string(scenario)?;
    let mut doc: toml_edit::DocumentMut =
        text.parse()
            .map_err(|e: toml_edit::TomlError| IntoError::Scenario {
                file: sfile.clone(),
                message: e.to_string(),
            })?;
    let name = model_file_name(trace);
    let law = doc
        .get_mut("law")
        .and_then(|l| l.as_table_like_mut())
        .ok_or_else(|| IntoError::Scenario {
            file: sfile.clone(),
            message: "has no [law] table whose `model` could point at the identified model".into(),
        })?;
    let kind = law
        .get("kind")
        .and_then(|k| k.as_str())
        .unwrap_or("?")
        .to_string();
    let value = law
        .get_mut("model")
        .and_then(|m| m.as_value_mut())
        .ok_or_else(|| IntoError::Scenario {
            file: sfile.clone(),
            message: format!(
                "the law (kind = \"{kind}\") reads no model: --into needs a law with a `model` \
                 key (fixed_rst, self_tuning)"
            ),
        })?;
    let decor = value.decor().clone();
    *value = toml_edit::Value::from(name.as_str());
    *value.decor_mut() = decor;
    let dir = scenario.parent().unwrap_or(Path::new(""));
    let model_path = dir.join(&name);
    if model_path.exists() && !force {
        return Err(IntoError::Exists {
            file: model_path.display().to_string(),
        });
    }
    controller::file_error::write(&model_path, model_toml)?;
    controller::file_error::write(scenario, doc.to_string())?;
    Ok(model_path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_model_name_comes_from_the_trace_or_its_folder() {
        assert_eq!(
            model_file_name(Path::new("/tmp/r/paper-01-identification/trace.csv")),
            "identified-paper-01-identification.toml"
        );
        assert_eq!(
            model_file_name(Path::new("rig run 3.csv")),
            "identified-rig-run-3.toml"
        );
    }

    #[test]
    fn the_law_model_is_rewritten_and_everything_else_kept() {
        let d = std::env::temp_dir().join(format!("rig-into-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        let s = d.join("s.toml");
        let text = "# top comment\nname = \"x\"\n\n[law]\nkind = \"self_tuning\"\nmodel = \
                    \"../../models/paper-rig.toml\"   # theta(0)\nd = 2\n";
        std::fs::write(&s, text).unwrap();
        let m = into_scenario(&s, Path::new("/x/run/trace.csv"), "model", false).unwrap();
        assert_eq!(m, d.join("identified-run.toml"));
        let out = std::fs::read_to_string(&s).unwrap();
        assert_eq!(
            out,
            text.replace("../../models/paper-rig.toml", "identified-run.toml")
        );
        let e = into_scenario(&s, Path::new("/x/run/trace.csv"), "model", false).unwrap_err();
        assert!(matches!(e, IntoError::Exists { .. }), "{e}");
        into_scenario(&s, Path::new("/x/run/trace.csv"), "model2", true).unwrap();
        assert_eq!(std::fs::read_to_string(&m).unwrap(), "model2");
        std::fs::write(&s, "[law]\nkind = \"open_loop\"\n").unwrap();
        let e = into_scenario(&s, Path::new("/x/other.csv"), "model", false).unwrap_err();
        assert!(e.to_string().contains("reads no model"), "{e}");
        assert!(!d.join("identified-other.toml").exists());
        let _ = std::fs::remove_dir_all(&d);
    }
}
