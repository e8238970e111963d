//! Records the git commit the binary was built from (`NAV_COMMIT`), so every result folder
//! can say which code produced it. Outside a git checkout it is "unknown".

fn main() {
    let out = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output();
    let commit = match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        _ => "unknown".to_string(),
    };
    let dirty = std::process::Command::new("git")
        .args(["status", "--porcelain", "--untracked-files=no"])
        .output()
        .map(|o| o.status.success() && !o.stdout.is_empty())
        .unwrap_or(false);
    let tag = if dirty {
        format!("{commit}-dirty")
    } else {
        commit
    };
    println!("cargo:rustc-env=NAV_COMMIT={tag}");
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    // An edit to any source makes the tree dirty without touching the index: without these
    // (directories are scanned recursively) a binary rebuilt from edited crates kept the clean
    // commit of its last build script run, and its results named code they did not run.
    for dir in [
        "src",
        "crates",
        "scenarios",
        "configs",
        "Cargo.toml",
        "Cargo.lock",
    ] {
        println!("cargo:rerun-if-changed={dir}");
    }
}
