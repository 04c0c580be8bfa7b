//! Records the git revision the crate is built from, for the MCAP run logs' `run` metadata.
//!
//! `THERMODEM_GIT_REVISION` set in the environment wins (release builds from a tarball, CI);
//! otherwise `git rev-parse HEAD` is asked; without git or outside a repository nothing is set
//! and the logs say the revision is unknown. Never fails the build.

use std::path::PathBuf;
use std::process::Command;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    if !out.status.success() {
        return None;
    }
    let s = String::from_utf8(out.stdout).ok()?.trim().to_string();
    (!s.is_empty()).then_some(s)
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=THERMODEM_GIT_REVISION");
    if std::env::var_os("THERMODEM_GIT_REVISION").is_some() {
        // rustc sees the variable directly through `option_env!`.
        return;
    }
    let Some(rev) = git(&["rev-parse", "HEAD"]) else {
        return;
    };
    println!("cargo:rustc-env=THERMODEM_GIT_REVISION={rev}");
    // Rebuild when HEAD moves: watch HEAD, the branch it names and the packed refs.
    if let Some(dir) = git(&["rev-parse", "--absolute-git-dir"]) {
        let dir = PathBuf::from(dir);
        let mut watch = vec![dir.join("HEAD"), dir.join("packed-refs")];
        if let Some(r) = git(&["symbolic-ref", "-q", "HEAD"]) {
            let f = dir.join(&r);
            watch.push(if f.exists() {
                f
            } else {
                f.parent().map(PathBuf::from).unwrap_or(f)
            });
        }
        for p in watch.into_iter().filter(|p| p.exists()) {
            println!("cargo:rerun-if-changed={}", p.display());
        }
    }
}
