//! Records the source commit this build was made from, for the provenance every stored group
//! carries (src/store/provenance.rs): `WHIRL_GIT_COMMIT` (40 hex digits, or `unknown`) and
//! `WHIRL_GIT_TREE` (`clean`, `modified` or `unknown`: whether the sources compiled into whirl,
//! [`SOURCES`], differ from that commit).
//!
//! Without git, or outside a git checkout of whirl itself (a crate tarball, or one unpacked inside
//! another project's repository), both are `unknown`.
//!
//! The script reruns when a source changes (which recompiles whirl anyway) and when HEAD or the
//! branch it points to moves (a commit, a checkout). It does not watch the git index: `git status`
//! rewrites it to refresh file times, which would recompile whirl for nothing; staging or
//! committing a change either touches a source or moves the branch, both watched.

use std::path::PathBuf;
use std::process::Command;

/// What is compiled into whirl: an edit of any of these makes the tree `modified`.
const SOURCES: [&str; 4] = ["src", "build.rs", "Cargo.toml", "Cargo.lock"];

/// The package folder, as cargo sets it when it runs this script: read at run time, not compiled
/// in (`env!`), since cargo reuses one compiled build script for checkouts of the same sources
/// at other paths sharing a target folder, which would then record the first checkout's commit.
fn package_dir() -> PathBuf {
    PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"))
}

/// The trimmed standard output of `git ARGS` in the package folder, if it succeeds.
fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .args(args)
        .current_dir(package_dir())
        .output()
        .ok()?;
    if !out.status.success() {
        return None;
    }
    String::from_utf8(out.stdout)
        .ok()
        .map(|s| s.trim().to_string())
}

/// The commit of HEAD if the package folder is the top of a git work tree.
fn commit() -> Option<String> {
    let top = PathBuf::from(git(&["rev-parse", "--show-toplevel"])?);
    if top.canonicalize().ok()? != package_dir().canonicalize().ok()? {
        return None;
    }
    git(&["rev-parse", "--verify", "HEAD"])
        .filter(|c| c.len() == 40 && c.bytes().all(|b| b.is_ascii_hexdigit()))
}

/// Asks cargo to rerun this script when the git file `name` (`HEAD`, a ref) changes, if it exists
/// (a missing path would make cargo rerun it on every build).
fn watch_git_path(name: &str) {
    if let Some(path) = git(&["rev-parse", "--git-path", name]) {
        let path = package_dir().join(path);
        if path.exists() {
            println!("cargo:rerun-if-changed={}", path.display());
        }
    }
}

fn main() {
    for source in SOURCES {
        println!("cargo:rerun-if-changed={source}");
    }
    let commit = commit();
    let tree = match &commit {
        None => "unknown",
        Some(_) => {
            watch_git_path("HEAD");
            watch_git_path("packed-refs");
            if let Some(branch) = git(&["symbolic-ref", "-q", "HEAD"]) {
                watch_git_path(&branch);
            }
            let mut status = vec!["--no-optional-locks", "status", "--porcelain", "--"];
            status.extend(SOURCES);
            match git(&status) {
                Some(s) if s.is_empty() => "clean",
                Some(_) => "modified",
                None => "unknown",
            }
        }
    };
    println!(
        "cargo:rustc-env=WHIRL_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
    println!("cargo:rustc-env=WHIRL_GIT_TREE={tree}");
}
