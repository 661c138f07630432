//! Build script of the `rig` binary: the git revision for `rig --version`.
//!
//! `RIG_GIT_REVISION` is `git describe --always --abbrev=12` of the checkout (a commit
//! hash, `-dirty` with uncommitted changes); a source tree without git (an unpacked archive, a
//! crate download) or without the `git` command gets `unknown`, and the build goes on.

use std::path::Path;
use std::process::Command;

/// Runs git without its optional locks: a read never rewrites `.git/index`. `git describe
/// --dirty` and a plain `git status` refresh the index's stat data and write it back, which on
/// a fresh clone (whose index entries are racily clean) moved the index this script watches, so
/// the next cargo command re-ran the script and rebuilt the binary and its tests (57 s of a cold
/// `scripts/test` on a 2-core machine).
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("--no-optional-locks")
        .args(args)
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn main() {
    let revision = match git(&["describe", "--always", "--abbrev=12"]) {
        // `--dirty`'s meaning (tracked files changed), from a status that writes nothing.
        Some(rev) => match git(&["status", "--porcelain", "--untracked-files=no"]) {
            Some(_) => format!("{rev}-dirty"),
            None => rev,
        },
        None => "unknown".into(),
    };
    println!("cargo:rustc-env=RIG_GIT_REVISION={revision}");
    // Rerun when HEAD moves (a commit, a checkout) or the index changes (dirty or clean again).
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        let dir = Path::new(&dir);
        for f in ["HEAD", "index", "packed-refs"] {
            println!("cargo:rerun-if-changed={}", dir.join(f).display());
        }
        if let Some(head_ref) = git(&["symbolic-ref", "-q", "HEAD"]) {
            // In a worktree the branch refs live in the common directory.
            let common = git(&["rev-parse", "--git-common-dir"])
                .unwrap_or_else(|| dir.display().to_string());
            println!(
                "cargo:rerun-if-changed={}",
                Path::new(&common).join(head_ref).display()
            );
        }
    }
    println!("cargo:rerun-if-changed=build.rs");
}
