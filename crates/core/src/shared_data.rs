//! Locating the project's outside reference data (`shared/`: Moving AI maps, ROS maps,
//! PyTorch vectors) for tests and examples.
//!
//! The folder is `NAV_SHARED_DIR` if set, else `shared/` next to the repository root. When it
//! is missing, tests print a skip notice, unless `NAV_REQUIRE_SHARED=1` (set by `.ci/run`),
//! in which case they fail: CI must never pass by skipping its oracles.

use std::path::{Path, PathBuf};

/// The shared folder (holding `data/` and `vectors/`), if it exists.
///
/// `manifest_dir` is the calling crate's `CARGO_MANIFEST_DIR`; the repository root is found as
/// the nearest ancestor holding a `Cargo.toml` with a `[workspace]` table.
pub fn shared_dir(manifest_dir: &str) -> Option<PathBuf> {
    if let Some(d) = std::env::var_os("NAV_SHARED_DIR") {
        let d = PathBuf::from(d);
        return d.is_dir().then_some(d);
    }
    let mut dir = Path::new(manifest_dir);
    loop {
        let manifest = dir.join("Cargo.toml");
        if std::fs::read_to_string(&manifest).is_ok_and(|t| t.contains("[workspace]")) {
            let d = dir.parent()?.join("shared");
            return d.is_dir().then_some(d);
        }
        dir = dir.parent()?;
    }
}

/// `shared/<sub>` for a test: `Some(path)` if present; `None` with a skip notice on stderr if
/// absent; panics if absent while `NAV_REQUIRE_SHARED=1`.
pub fn require(manifest_dir: &str, sub: &str) -> Option<PathBuf> {
    let found = shared_dir(manifest_dir)
        .map(|d| d.join(sub))
        .filter(|p| p.exists());
    if found.is_none() {
        if std::env::var("NAV_REQUIRE_SHARED").is_ok_and(|v| v == "1") {
            panic!(
                "shared reference data `{sub}` not found (NAV_REQUIRE_SHARED=1): set NAV_SHARED_DIR \
                 or place `shared/` next to the repository root"
            );
        }
        eprintln!("skipping: shared reference data `{sub}` not found (set NAV_SHARED_DIR)");
    }
    found
}
