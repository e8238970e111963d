//! End-to-end tests of the `nav` binary: the commands a user types first, their output, and
//! their exit codes on bad input (2) — the error must name the file and the key.

// Test and benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

mod commands;
mod crashes;
mod episodes;

use std::path::PathBuf;
use std::process::Command;

pub(crate) fn nav() -> Command {
    Command::new(env!("CARGO_BIN_EXE_nav"))
}

pub(crate) fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nav-cli-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

pub(crate) fn data(sub: &str) -> Option<PathBuf> {
    nav_core::shared_data::require(env!("CARGO_MANIFEST_DIR"), &format!("data/{sub}"))
}

pub(crate) fn run_ok(args: &[&str]) -> String {
    succeed(nav().args(args))
}

/// Runs `cmd` (a `nav()` with its arguments and environment), asserts it succeeded (its
/// stderr in the message otherwise) and returns its stdout.
pub(crate) fn succeed(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "{cmd:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

pub(crate) fn run_bad(args: &[&str]) -> String {
    let out = nav().args(args).output().unwrap();
    assert_eq!(
        out.status.code(),
        Some(2),
        "nav {args:?} should be bad input"
    );
    String::from_utf8(out.stderr).unwrap()
}
