//! The one route from a name written in a scenario (or given on the command line) to a model or
//! a rig file. The scenario loader (`[law] model`, `[plant] arx_model`, `[rig] preset`), the
//! viewer, `rig design --model` and `rig excite|frf|calibrate --rig` all ask [`find`],
//! [`load_model`] or [`load_rig`]; nothing else reads a model or a rig file by name.
//!
//! A name is, in this order:
//!
//! 1. a **built-in**: `builtin:table1` (the paper's Table 1) and `builtin:paper-rig` (the paper
//!    rig's identified model) for models; `paper` or `builtin:paper` (the paper preset) for rig
//!    files. Compiled in, so a scenario that names one runs from anywhere. Any other `builtin:`
//!    name is an error that lists the built-ins.
//! 2. a **path**. An absolute path is taken as written. A relative path is relative to the
//!    scenario's folder (`base_dir`; on the command line, the current folder) and, when no file
//!    is there, looked for by file name in the assets directory (`models/NAME` or `rigs/NAME`;
//!    [`crate::assets::find`]), so a scenario copied out of the assets still finds
//!    `../../models/paper-rig.toml`.
//! 3. for a rig file, a **bare name** (no extension, no `/`): `NAME.toml`, looked for as above,
//!    so `preset = "nucleo"` is `rigs/nucleo.toml` of the assets (or `nucleo.toml` beside the
//!    scenario).

use super::diag::{self, ScenarioError};
use crate::assets::{self, Kind, NotFound};
use crate::params::{ParamError, RigParams};
use controller::arx::{ArxModel, ModelError};
use std::borrow::Cow;
use std::path::{Path, PathBuf};

/// The paper's Table 1, built in (`model = "builtin:table1"`).
pub const TABLE1_TOML: &str = include_str!("../../../assets/models/table1.toml");

/// The name of the built-in Table 1 model.
pub const BUILTIN_TABLE1: &str = "builtin:table1";

/// The paper rig's identified model, built in (`model = "builtin:paper-rig"`): a copy of
/// `assets/models/paper-rig.toml` as it was when the binary was built.
pub const PAPER_RIG_MODEL_TOML: &str = include_str!("../../../assets/models/paper-rig.toml");

/// The name of the built-in paper-rig model.
pub const BUILTIN_PAPER_RIG: &str = "builtin:paper-rig";

/// The paper preset, built in (`preset = "paper"`): a copy of `assets/rigs/paper.toml`.
pub const PAPER_RIG_TOML: &str = include_str!("../../../assets/rigs/paper.toml");

/// The name of the built-in paper preset (`paper` is accepted too).
pub const BUILTIN_PAPER: &str = "builtin:paper";

/// The prefix of every built-in name.
pub const BUILTIN_PREFIX: &str = "builtin:";

/// The built-ins of a kind: (name, text).
pub fn builtins(kind: Kind) -> &'static [(&'static str, &'static str)] {
    match kind {
        Kind::Model => &[
            (BUILTIN_TABLE1, TABLE1_TOML),
            (BUILTIN_PAPER_RIG, PAPER_RIG_MODEL_TOML),
        ],
        Kind::Rig => &[(BUILTIN_PAPER, PAPER_RIG_TOML)],
    }
}

/// What a name resolved to.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Named {
    /// A built-in: its canonical name (`builtin:…`) and its text.
    Builtin {
        /// `builtin:table1`, `builtin:paper-rig` or `builtin:paper`.
        name: &'static str,
        /// The file's text, compiled in.
        text: &'static str,
    },
    /// A file on disk (tidied: no `..` after a folder).
    File(PathBuf),
}

impl Named {
    /// How messages name it: the built-in's name or the file's path.
    pub fn label(&self) -> String {
        match self {
            Named::Builtin { name, .. } => (*name).to_string(),
            Named::File(p) => p.display().to_string(),
        }
    }

    /// The file, when it is one.
    pub fn path(&self) -> Option<&Path> {
        match self {
            Named::Builtin { .. } => None,
            Named::File(p) => Some(p),
        }
    }

    /// Its text; a file is read with the scenario loader's limits ([`diag::read_text`]: at most
    /// 1 MiB, UTF-8, located at its first bad byte). `what` names it in errors (`model`, `rig
    /// preset`).
    pub fn text(&self, what: &str) -> Result<Cow<'static, str>, ScenarioError> {
        match self {
            Named::Builtin { text, .. } => Ok(Cow::Borrowed(text)),
            Named::File(p) => diag::read_text(p, what).map(Cow::Owned),
        }
    }
}

/// Why a name resolves to nothing.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FindError {
    /// A path that is in none of the places looked at (each one is named).
    #[error(transparent)]
    NotFound(#[from] NotFound),
    /// A `builtin:` name that is not one.
    #[error("`{written}` is not a built-in {what}; the built-ins are {known}")]
    UnknownBuiltin {
        /// The name as written (shortened when very long).
        written: String,
        /// `model` or `rig file`.
        what: &'static str,
        /// The built-in names, comma-separated.
        known: String,
    },
}

impl FindError {
    /// The message without the name it starts with: `not found; tried …` or `… is not a
    /// built-in …` (for errors that name the file themselves).
    pub fn why(&self) -> String {
        match self {
            FindError::NotFound(n) => format!("not found; {}", n.tried_text()),
            FindError::UnknownBuiltin { what, known, .. } => {
                format!("not a built-in {what}; the built-ins are {known}")
            }
        }
    }
}

/// Resolves `written`, a name of `kind` in a scenario whose folder is `base_dir` (the current
/// folder for a command-line argument), with `assets` the assets directory if any (see the
/// [module docs](self) for the rules).
pub fn find(
    written: &str,
    kind: Kind,
    base_dir: &Path,
    assets: Option<&Path>,
) -> Result<Named, FindError> {
    if let Some(b) = builtin(written, kind)? {
        return Ok(b);
    }
    let bare = kind == Kind::Rig
        && Path::new(written).extension().is_none()
        && !written.contains(['/', '\\'])
        && !written.is_empty();
    let as_path: Cow<'_, str> = if bare {
        Cow::Owned(format!("{written}.toml"))
    } else {
        Cow::Borrowed(written)
    };
    Ok(Named::File(assets::find(&as_path, base_dir, kind, assets)?))
}

/// The built-in `written` names (`Ok(None)`: it names none and is not a `builtin:` name).
fn builtin(written: &str, kind: Kind) -> Result<Option<Named>, FindError> {
    let list = builtins(kind);
    let canonical = if kind == Kind::Rig && written == "paper" {
        BUILTIN_PAPER
    } else {
        written
    };
    if let Some(&(name, text)) = list.iter().find(|(n, _)| *n == canonical) {
        return Ok(Some(Named::Builtin { name, text }));
    }
    if written.starts_with(BUILTIN_PREFIX) {
        return Err(FindError::UnknownBuiltin {
            written: assets::short_path(written),
            what: match kind {
                Kind::Model => "model",
                Kind::Rig => "rig file",
            },
            known: list.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", "),
        });
    }
    Ok(None)
}

/// Resolves a name given on the command line (`--model`, `--rig`): a built-in as in a scenario,
/// else the path as given, relative to the current folder (no assets search: the user named the
/// file, and a missing one is the OS's "No such file" with its path).
pub fn find_arg(written: &str, kind: Kind) -> Result<Named, FindError> {
    Ok(builtin(written, kind)?.unwrap_or_else(|| Named::File(PathBuf::from(written))))
}

/// [`load_model`] of a command-line argument ([`find_arg`]).
pub fn load_model_arg(written: &str) -> Result<(ArxModel, Named), ModelError> {
    model_from(find_arg(written, Kind::Model), written)
}

/// [`load_rig`] of a command-line argument ([`find_arg`]).
pub fn load_rig_arg(written: &str) -> Result<(RigParams, Named), ParamError> {
    rig_from(find_arg(written, Kind::Rig), written)
}

fn model_from(
    found: Result<Named, FindError>,
    written: &str,
) -> Result<(ArxModel, Named), ModelError> {
    let file = assets::short_path(written);
    let named = found.map_err(|e| ModelError::NotFound { file, why: e.why() })?;
    Ok((read_model(&named)?, named))
}

fn rig_from(
    found: Result<Named, FindError>,
    written: &str,
) -> Result<(RigParams, Named), ParamError> {
    let file = assets::short_path(written);
    let named = found.map_err(|e| ParamError::NotFound { file, why: e.why() })?;
    Ok((read_rig(&named)?, named))
}

fn read_model(named: &Named) -> Result<ArxModel, ModelError> {
    match named {
        Named::Builtin { name, text } => ArxModel::from_toml_str(text, name),
        Named::File(p) => ArxModel::from_toml_file(p),
    }
}

fn read_rig(named: &Named) -> Result<RigParams, ParamError> {
    match named {
        Named::Builtin { name, text } => RigParams::from_toml_str(text, name),
        Named::File(p) => RigParams::from_toml_file(p),
    }
}

/// Reads the model `written` (see [`find`]). A model found nowhere is a
/// [`ModelError::NotFound`] naming every path tried.
pub fn load_model(
    written: &str,
    base_dir: &Path,
    assets: Option<&Path>,
) -> Result<(ArxModel, Named), ModelError> {
    model_from(find(written, Kind::Model, base_dir, assets), written)
}

/// Reads and validates the rig file `written` (see [`find`]). A file found nowhere is a
/// [`ParamError::NotFound`] naming every path tried.
pub fn load_rig(
    written: &str,
    base_dir: &Path,
    assets: Option<&Path>,
) -> Result<(RigParams, Named), ParamError> {
    rig_from(find(written, Kind::Rig, base_dir, assets), written)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scenario folder `deep/er` inside a scratch folder, and an assets folder beside it.
    struct Tree {
        root: PathBuf,
        scenario_dir: PathBuf,
        assets: PathBuf,
    }

    fn tree(name: &str) -> Tree {
        let root = std::env::temp_dir().join(format!("sim-files-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let scenario_dir = root.join("work/deep/er");
        let assets = root.join("assets");
        for d in [&scenario_dir, &assets.join("models"), &assets.join("rigs")] {
            std::fs::create_dir_all(d).unwrap();
        }
        Tree {
            root,
            scenario_dir,
            assets,
        }
    }

    /// Table 1 with another name, so that which copy was read shows in the model.
    fn model_named(name: &str) -> String {
        TABLE1_TOML.replacen("name = ", &format!("name = \"{name}\"\n# was: "), 1)
    }

    #[test]
    fn builtins_need_no_file_and_an_unknown_builtin_lists_the_known_ones() {
        let nowhere = Path::new("/nonexistent-dir");
        let (m, named) = load_model(BUILTIN_TABLE1, nowhere, None).unwrap();
        assert_eq!(named.label(), BUILTIN_TABLE1);
        assert_eq!(named.path(), None);
        // The paper's Table 1 itself (eq. 3's first coefficient of A1, −1.8656 for y1).
        let t1 = ArxModel::from_toml_str(TABLE1_TOML, "t").unwrap();
        assert_eq!(m.theta(), t1.theta());
        assert!(load_model(BUILTIN_PAPER_RIG, nowhere, None).is_ok());
        for written in ["paper", BUILTIN_PAPER] {
            let (rig, named) = load_rig(written, nowhere, None).unwrap();
            assert_eq!(named.label(), BUILTIN_PAPER);
            assert_eq!(rig, RigParams::from_toml_str(PAPER_RIG_TOML, "p").unwrap());
        }
        let e = load_model("builtin:table2", nowhere, None).unwrap_err();
        let text = e.to_string();
        assert_eq!(text.matches("builtin:table2").count(), 1, "{text}");
        assert!(
            text.contains("builtin:table2")
                && text.contains(BUILTIN_TABLE1)
                && text.contains(BUILTIN_PAPER_RIG),
            "{text}"
        );
        let e = load_rig("builtin:nucleo", nowhere, None).unwrap_err();
        assert!(e.to_string().contains(BUILTIN_PAPER), "{e}");
        // The command line knows the same built-ins, and reads any other name as a path.
        assert_eq!(
            load_model_arg(BUILTIN_TABLE1).unwrap().0.theta(),
            t1.theta()
        );
        assert_eq!(load_rig_arg("paper").unwrap().1.label(), BUILTIN_PAPER);
        let e = load_model_arg("/nonexistent-dir/m.toml").unwrap_err();
        assert!(matches!(&e, ModelError::Io(f) if f.kind() == std::io::ErrorKind::NotFound));
        assert!(e.to_string().contains("/nonexistent-dir/m.toml"), "{e}");
    }

    #[test]
    fn a_relative_path_is_relative_to_the_scenario_then_found_in_the_assets() {
        let t = tree("relative");
        let assets = Some(t.assets.as_path());
        std::fs::write(t.assets.join("models/m.toml"), model_named("in-assets")).unwrap();
        // Not beside the scenario: the assets' models/ by file name.
        let (m, named) = load_model("../../models/m.toml", &t.scenario_dir, assets).unwrap();
        assert_eq!(m.name(), "in-assets");
        assert_eq!(named, Named::File(t.assets.join("models/m.toml")));
        // Beside it (relative to the scenario's folder, not the current one): that one wins.
        std::fs::create_dir_all(t.root.join("work/models")).unwrap();
        std::fs::write(t.root.join("work/models/m.toml"), model_named("beside")).unwrap();
        let (m, named) = load_model("../../models/m.toml", &t.scenario_dir, assets).unwrap();
        assert_eq!(m.name(), "beside");
        assert_eq!(named, Named::File(t.root.join("work/models/m.toml")));
        // An absolute path as written.
        let abs = t.assets.join("models/m.toml");
        let (m, _) = load_model(&abs.display().to_string(), &t.scenario_dir, None).unwrap();
        assert_eq!(m.name(), "in-assets");
        // Nowhere: each path tried is named.
        let e = load_model("gone.toml", &t.scenario_dir, assets).unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, ModelError::NotFound { .. }), "{e:?}");
        for p in [
            t.scenario_dir.join("gone.toml"),
            t.assets.join("models/gone.toml"),
        ] {
            assert!(text.contains(&p.display().to_string()), "{p:?} in {text}");
        }
        let _ = std::fs::remove_dir_all(&t.root);
    }

    #[test]
    fn a_bare_rig_name_is_a_toml_file_of_the_assets_rigs() {
        let t = tree("bare");
        let assets = Some(t.assets.as_path());
        let other = PAPER_RIG_TOML.replace("mass_kg = 5.0", "mass_kg = 4.2");
        assert_ne!(other, PAPER_RIG_TOML, "the preset's M1 is 5.0 kg");
        std::fs::write(t.assets.join("rigs/heavy.toml"), &other).unwrap();
        let (rig, named) = load_rig("heavy", &t.scenario_dir, assets).unwrap();
        assert_eq!(named, Named::File(t.assets.join("rigs/heavy.toml")));
        assert_eq!(rig.m1.mass_kg, 4.2);
        // The same file by path.
        let (same, _) = load_rig("../../../assets/rigs/heavy.toml", &t.scenario_dir, None).unwrap();
        assert_eq!(same, rig);
        // A bare name found nowhere says where it looked.
        let e = load_rig("light", &t.scenario_dir, assets).unwrap_err();
        assert!(matches!(e, ParamError::NotFound { .. }), "{e:?}");
        assert!(
            e.to_string()
                .contains(&t.assets.join("rigs/light.toml").display().to_string()),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(&t.root);
    }
}
