//! Build script of the `propsonar` binary: stamps the git revision into `--version`
//! (`PROPSONAR_GIT_REV`), "unknown" when built outside this repository's git checkout.

use std::path::{Path, PathBuf};
use std::process::Command;

/// What `--version` shows when no revision can be found (a tarball, `cargo install` from a copy).
const UNKNOWN_REV: &str = "unknown";

/// Runs `git` in `dir` and returns its trimmed stdout, or `None` when git is missing or fails.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git").arg("-C").arg(dir).args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let text = String::from_utf8(out.stdout).ok()?;
    let text = text.trim();
    (!text.is_empty()).then(|| text.to_string())
}

/// The short revision of the checkout holding `workspace`, only if `workspace` is that checkout's
/// top level (a copy unpacked inside some other repository must not take that repository's hash).
fn git_rev(workspace: &Path) -> Option<String> {
    let top = PathBuf::from(git(workspace, &["rev-parse", "--show-toplevel"])?);
    if top.canonicalize().ok()? != workspace.canonicalize().ok()? {
        return None;
    }
    // Rebuild when HEAD moves: the reflog of HEAD changes on every commit and checkout.
    for file in ["HEAD", "logs/HEAD"] {
        if let Some(path) = git(workspace, &["rev-parse", "--git-path", file]) {
            let path = workspace.join(path);
            if path.exists() {
                println!("cargo:rerun-if-changed={}", path.display());
            }
        }
    }
    git(workspace, &["rev-parse", "--short", "HEAD"])
}

fn main() {
    println!("cargo:rerun-if-env-changed=PROPSONAR_GIT_REV");
    let rev = match std::env::var("PROPSONAR_GIT_REV") {
        // A packager building from a tarball can pass the revision in.
        Ok(rev) if !rev.trim().is_empty() => rev.trim().to_string(),
        _ => std::env::var_os("CARGO_MANIFEST_DIR")
            .map(PathBuf::from)
            .and_then(|dir| dir.parent().map(Path::to_path_buf))
            .and_then(|workspace| git_rev(&workspace))
            .unwrap_or_else(|| UNKNOWN_REV.to_string()),
    };
    println!("cargo:rustc-env=PROPSONAR_GIT_REV={rev}");
}
