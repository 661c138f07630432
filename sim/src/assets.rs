//! Where the shipped assets are (`scenarios/`, `models/`, `rigs/`, `golden/`), and how a path
//! written in a scenario file is found.
//!
//! # The assets directory
//!
//! [`locate`] takes the first of:
//!
//! 1. `--assets DIR`, when given (it must exist: a wrong path is an error, not a fallback);
//! 2. the `RIG_ASSETS` environment variable, when set (likewise);
//! 3. an installed layout beside the executable: `assets/` in the executable's directory or any
//!    of its parents, or `share/rig/assets/` beside its `bin/` (`/usr/local/bin/rig` →
//!    `/usr/local/share/rig/assets`);
//! 4. `assets/` in the current directory;
//! 5. the checkout the binary was built from ([`BUILD_ASSETS_DIR`]), last, and only if it still
//!    exists (a binary copied to another machine must not point at the build machine's disk).
//!
//! Candidates 3–5 count only when they hold `scenarios/` or `models/`, so an unrelated `assets/`
//! folder is passed over. When nothing is found, [`AssetsNotFound`] lists every place looked at
//! and why each was refused.
//!
//! The `rig` commands that take `--assets` resolve it once and [`set_dir`] the result; everything
//! else (scenario loading, the viewer) asks [`dir`], which falls back to [`locate`]`(None)`.
//!
//! # Paths in scenarios
//!
//! A relative path in a scenario (`[law] model`, `[plant] arx_model`, a `[rig] preset` file) is
//! looked for beside the scenario first, then under the assets directory by file name
//! (`models/<name>` for models, `rigs/<name>` for rig files), so a paper scenario copied anywhere
//! still finds `../../models/paper-rig.toml`. [`find`] returns the file or a [`NotFound`] that
//! names every path tried.

use std::path::{Path, PathBuf};
use std::sync::RwLock;

/// The environment variable naming the assets directory.
pub const ENV_VAR: &str = "RIG_ASSETS";

/// The checkout's `assets/` at build time: the last candidate, used only if it exists.
pub const BUILD_ASSETS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../assets");

/// How many parent directories of the executable are searched for `assets/`.
const EXE_PARENT_LEVELS: usize = 4;

/// One place [`locate`] looked at, and why it was not taken.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Looked {
    /// The directory.
    pub path: PathBuf,
    /// Where the candidate came from (`--assets`, `RIG_ASSETS`, `beside the executable`, ...).
    pub source: String,
    /// Why it was refused.
    pub refused: String,
}

/// No assets directory: every place looked at, in order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AssetsNotFound {
    /// The candidates, in search order.
    pub looked: Vec<Looked>,
}

impl std::fmt::Display for AssetsNotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.looked.as_slice() {
            // An explicit choice (--assets, RIG_ASSETS) that is wrong.
            [one] if one.source == "--assets" || one.source.starts_with(ENV_VAR) => write!(
                f,
                "the assets directory {} ({}): {}",
                one.path.display(),
                one.source,
                one.refused
            ),
            all => {
                write!(
                    f,
                    "no assets directory found (pass --assets DIR or set {ENV_VAR}); looked at:"
                )?;
                for l in all {
                    write!(f, "\n  {} ({}): {}", l.path.display(), l.source, l.refused)?;
                }
                Ok(())
            }
        }
    }
}

impl std::error::Error for AssetsNotFound {}

/// What the search starts from; [`Inputs::current`] reads the process's.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// `--assets DIR`.
    pub explicit: Option<PathBuf>,
    /// The value of `RIG_ASSETS`.
    pub env: Option<PathBuf>,
    /// The running executable.
    pub exe: Option<PathBuf>,
    /// The current directory.
    pub cwd: Option<PathBuf>,
    /// The build checkout's `assets/` ([`BUILD_ASSETS_DIR`]).
    pub build: Option<PathBuf>,
}

impl Inputs {
    /// This process's inputs, with `explicit` as `--assets`.
    pub fn current(explicit: Option<&Path>) -> Self {
        Inputs {
            explicit: explicit.map(Path::to_path_buf),
            env: std::env::var_os(ENV_VAR)
                .filter(|v| !v.is_empty())
                .map(PathBuf::from),
            exe: std::env::current_exe().ok(),
            cwd: std::env::current_dir().ok(),
            build: Some(PathBuf::from(BUILD_ASSETS_DIR)),
        }
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// Tidies `a/b/../c` to `a/c` for display and for saved paths (no file system access).
fn tidy(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            std::path::Component::ParentDir
                if out
                    .components()
                    .next_back()
                    .is_some_and(|l| matches!(l, std::path::Component::Normal(_))) =>
            {
                out.pop();
            }
            std::path::Component::CurDir => {}
            other => out.push(other),
        }
    }
    out
}

fn looks_like_assets(p: &Path) -> bool {
    p.join("scenarios").is_dir() || p.join("models").is_dir()
}

/// The assets directory from `inputs` (see the [module docs](self) for the order).
pub fn locate_from(inputs: &Inputs) -> Result<PathBuf, AssetsNotFound> {
    let mut looked = Vec::new();
    // Explicit choices: taken if they are directories, an error otherwise.
    for (p, source) in [
        (&inputs.explicit, "--assets".to_string()),
        (&inputs.env, format!("{ENV_VAR} environment variable")),
    ] {
        if let Some(p) = p {
            let abs = tidy(&absolute(p));
            if abs.is_dir() {
                return Ok(abs);
            }
            looked.push(Looked {
                path: abs,
                source,
                refused: "no such directory".into(),
            });
            return Err(AssetsNotFound { looked });
        }
    }
    let mut candidates: Vec<(PathBuf, String)> = Vec::new();
    if let Some(exe) = &inputs.exe {
        let mut dir = exe.parent().map(Path::to_path_buf);
        for level in 0..=EXE_PARENT_LEVELS {
            let Some(d) = dir else { break };
            let source = if level == 0 {
                "beside the executable".to_string()
            } else {
                format!("{level} level(s) above the executable")
            };
            candidates.push((d.join("assets"), source));
            if level == 1 {
                candidates.push((
                    d.join("share/rig/assets"),
                    "installed layout (PREFIX/share/rig/assets)".into(),
                ));
            }
            dir = d.parent().map(Path::to_path_buf);
        }
    }
    if let Some(cwd) = &inputs.cwd {
        candidates.push((cwd.join("assets"), "the current directory".into()));
    }
    if let Some(b) = &inputs.build {
        candidates.push((b.clone(), "the checkout the binary was built from".into()));
    }
    for (p, source) in candidates {
        let p = tidy(&absolute(&p));
        if looked.iter().any(|l: &Looked| l.path == p) {
            continue;
        }
        if looks_like_assets(&p) {
            return Ok(p);
        }
        let refused = if p.is_dir() {
            "has neither scenarios/ nor models/".to_string()
        } else {
            "does not exist".to_string()
        };
        looked.push(Looked {
            path: p,
            source,
            refused,
        });
    }
    Err(AssetsNotFound { looked })
}

/// The assets directory of this process, with `explicit` as `--assets`.
pub fn locate(explicit: Option<&Path>) -> Result<PathBuf, AssetsNotFound> {
    locate_from(&Inputs::current(explicit))
}

static CHOSEN: RwLock<Option<PathBuf>> = RwLock::new(None);

/// Makes `dir` the assets directory of this process (the `rig` commands do, from `--assets`).
pub fn set_dir(dir: PathBuf) {
    if let Ok(mut g) = CHOSEN.write() {
        *g = Some(dir);
    }
}

/// Resolves `explicit` (`--assets`) with [`locate`], makes it this process's assets directory
/// and returns it.
pub fn resolve_and_set(explicit: Option<&Path>) -> Result<PathBuf, AssetsNotFound> {
    let d = locate(explicit)?;
    set_dir(d.clone());
    Ok(d)
}

/// This process's assets directory: the one [`set_dir`] chose, else [`locate`]`(None)` (looked
/// up once and remembered). `None` when there is none.
pub fn dir() -> Option<PathBuf> {
    if let Some(d) = CHOSEN.read().ok().and_then(|g| g.clone()) {
        return Some(d);
    }
    let found = locate(None).ok()?;
    if let Ok(mut g) = CHOSEN.write()
        && g.is_none()
    {
        *g = Some(found.clone());
    }
    Some(found)
}

/// What a path in a scenario names, which decides the assets subdirectory searched.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// An ARX model: `models/`.
    Model,
    /// A rig file: `rigs/`.
    Rig,
}

impl Kind {
    /// The assets subdirectory.
    pub fn subdir(self) -> &'static str {
        match self {
            Kind::Model => "models",
            Kind::Rig => "rigs",
        }
    }
}

/// A file named in a scenario that is nowhere: the name as written and each path tried.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct NotFound {
    /// The path as written.
    pub written: String,
    /// The paths tried, in order.
    pub tried: Vec<PathBuf>,
    /// Set when no assets directory was found, so none of it could be tried.
    pub no_assets: Option<String>,
}

impl std::fmt::Display for NotFound {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "`{}` not found; {}",
            short_path(&self.written),
            self.tried_text()
        )
    }
}

/// The longest path a message prints whole [characters]; a longer one keeps its first 30 and
/// last 50 characters around "…", so a 3,000-character name in a scenario gives a short message.
pub const MESSAGE_PATH_CHARS: usize = 100;

/// `path` cut to [`MESSAGE_PATH_CHARS`] (its start and its file name stay readable).
pub fn short_path(path: &str) -> String {
    let n = path.chars().count();
    if n <= MESSAGE_PATH_CHARS {
        return path.to_string();
    }
    let head: String = path.chars().take(30).collect();
    let tail: String = path.chars().skip(n - 50).collect();
    format!("{head}…{tail} ({n} characters)")
}

impl std::error::Error for NotFound {}

impl NotFound {
    /// `tried A (beside the scenario), then B (the assets' models/)`.
    pub fn tried_text(&self) -> String {
        let mut s = String::from("tried ");
        for (i, p) in self.tried.iter().enumerate() {
            if i > 0 {
                s.push_str(", then ");
            }
            s.push_str(&short_path(&p.display().to_string()));
            s.push_str(if i == 0 {
                " (beside the scenario)"
            } else {
                " (in the assets directory)"
            });
        }
        if self.no_assets.is_some() {
            s.push_str(
                "; no assets directory was found to look in as well (pass --assets DIR or set \
                 RIG_ASSETS)",
            );
        }
        s
    }
}

/// Finds a file `written` in a scenario whose directory is `base_dir`: beside the scenario, then
/// (for a relative path) `<assets>/<kind subdir>/<file name>`. Absolute paths are taken as they
/// are. `assets` is the assets directory, if any.
pub fn find(
    written: &str,
    base_dir: &Path,
    kind: Kind,
    assets: Option<&Path>,
) -> Result<PathBuf, NotFound> {
    let p = Path::new(written);
    let beside = tidy(&base_dir.join(p));
    if beside.is_file() {
        return Ok(beside);
    }
    let mut tried = vec![beside];
    let mut no_assets = None;
    if p.is_relative() {
        match (assets, p.file_name()) {
            (Some(a), Some(name)) => {
                let cand = tidy(&a.join(kind.subdir()).join(name));
                if cand.is_file() {
                    return Ok(cand);
                }
                if !tried.contains(&cand) {
                    tried.push(cand);
                }
            }
            (None, _) => no_assets = Some("no assets directory".to_string()),
            _ => {}
        }
    }
    Err(NotFound {
        written: written.to_string(),
        tried,
        no_assets,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("rig-assets-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_long_name_not_found_gives_a_short_message() {
        let t = tmp("long-name");
        let name = format!("{}.toml", "m".repeat(3000));
        let e = find(&name, &t, Kind::Model, None).expect_err("nowhere");
        let text = e.to_string();
        assert!(text.len() < 600, "{} bytes: {text}", text.len());
        assert!(
            text.contains("(3005 characters)") && text.contains("mmm.toml"),
            "{text}"
        );
        // A short name is printed whole.
        assert_eq!(short_path("models/x.toml"), "models/x.toml");
    }

    #[test]
    fn the_search_order_and_its_report() {
        let t = tmp("order");
        let exe_dir = t.join("prefix/bin");
        std::fs::create_dir_all(&exe_dir).unwrap();
        let exe = exe_dir.join("rig");
        let cwd = t.join("work");
        std::fs::create_dir_all(cwd.join("assets")).unwrap(); // empty: not an assets dir
        let build = t.join("gone/assets");
        let inputs = Inputs {
            explicit: None,
            env: None,
            exe: Some(exe.clone()),
            cwd: Some(cwd.clone()),
            build: Some(build.clone()),
        };
        // Nothing anywhere: every place is named, with why it was refused.
        let e = locate_from(&inputs).unwrap_err();
        let text = e.to_string();
        for p in [
            exe_dir.join("assets"),
            t.join("prefix/assets"),
            t.join("prefix/share/rig/assets"),
            cwd.join("assets"),
            build.clone(),
        ] {
            assert!(text.contains(&p.display().to_string()), "{p:?} in {text}");
        }
        assert!(
            text.contains("has neither scenarios/ nor models/"),
            "{text}"
        );
        assert!(text.contains("does not exist"), "{text}");
        assert!(text.contains("RIG_ASSETS"), "{text}");

        // The current directory's, once it holds models/.
        std::fs::create_dir_all(cwd.join("assets/models")).unwrap();
        assert_eq!(locate_from(&inputs).unwrap(), cwd.join("assets"));
        // An installed layout beside the executable wins over the current directory.
        std::fs::create_dir_all(t.join("prefix/share/rig/assets/scenarios")).unwrap();
        assert_eq!(
            locate_from(&inputs).unwrap(),
            t.join("prefix/share/rig/assets")
        );
        // The environment wins over the search, and --assets over the environment.
        let env_dir = t.join("env-assets");
        std::fs::create_dir_all(&env_dir).unwrap();
        let with_env = Inputs {
            env: Some(env_dir.clone()),
            ..inputs.clone()
        };
        assert_eq!(locate_from(&with_env).unwrap(), env_dir);
        let with_both = Inputs {
            explicit: Some(t.join("work/assets")),
            ..with_env.clone()
        };
        assert_eq!(locate_from(&with_both).unwrap(), cwd.join("assets"));
        // A wrong --assets is an error naming it, not a silent fallback.
        let wrong = Inputs {
            explicit: Some(t.join("nope")),
            ..with_env
        };
        let e = locate_from(&wrong).unwrap_err();
        assert_eq!(e.looked.len(), 1);
        assert_eq!(e.looked[0].path, t.join("nope"));
        assert!(e.to_string().contains("--assets"), "{e}");
        let _ = std::fs::remove_dir_all(&t);
    }

    #[test]
    fn the_build_checkout_is_the_last_resort_and_exists_here() {
        let inputs = Inputs {
            build: Some(PathBuf::from(BUILD_ASSETS_DIR)),
            ..Default::default()
        };
        let d = locate_from(&inputs).expect("this checkout has assets/");
        assert!(d.join("models/paper-rig.toml").is_file(), "{d:?}");
        assert!(!d.display().to_string().contains(".."), "tidied: {d:?}");
    }

    #[test]
    fn scenario_paths_beside_then_in_the_assets() {
        let t = tmp("find");
        let assets = t.join("assets");
        std::fs::create_dir_all(assets.join("models")).unwrap();
        std::fs::write(assets.join("models/m.toml"), "x").unwrap();
        let sc = t.join("elsewhere/deep");
        std::fs::create_dir_all(&sc).unwrap();
        // Not beside: found in the assets by file name.
        let got = find("../../models/m.toml", &sc, Kind::Model, Some(&assets)).unwrap();
        assert_eq!(got, assets.join("models/m.toml"));
        // Beside wins.
        std::fs::write(sc.join("m.toml"), "y").unwrap();
        assert_eq!(
            find("m.toml", &sc, Kind::Model, Some(&assets)).unwrap(),
            sc.join("m.toml")
        );
        // Nowhere: both paths named.
        let e = find("../nowhere.toml", &sc, Kind::Model, Some(&assets)).unwrap_err();
        assert_eq!(
            e.tried,
            vec![
                t.join("elsewhere/nowhere.toml"),
                assets.join("models/nowhere.toml")
            ]
        );
        let s = e.to_string();
        assert!(s.contains("`../nowhere.toml`") && s.contains("then"), "{s}");
        // Without assets, the message says so.
        let e = find("nowhere.toml", &sc, Kind::Rig, None).unwrap_err();
        assert!(e.to_string().contains("no assets directory"), "{e}");
        let _ = std::fs::remove_dir_all(&t);
    }
}
