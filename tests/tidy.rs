//! Tidy checks (after rust-analyzer's): the architecture documents name only paths that exist,
//! every crate has a crate-level doc comment, and no test is left ignored. Stale
//! architecture documents are the most common flaw of the codebases we learn from.

// Test and benchmark code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Backticked tokens in a Markdown file that look like repository paths.
fn named_paths(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    for (i, part) in text.split('`').enumerate() {
        if i % 2 == 0 || part.contains(' ') || part.contains('<') || part.contains('*') {
            continue;
        }
        let looks_like_path = part.contains('/')
            || [".rs", ".toml", ".md", ".yaml"]
                .iter()
                .any(|e| part.ends_with(e));
        if looks_like_path
            && !part.starts_with("../")
            && !part.starts_with("http")
            && !part.starts_with('-')
        {
            out.push(part.trim_end_matches('/').to_string());
        }
    }
    out
}

#[test]
fn every_path_named_in_docs_exists() {
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root().join("docs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.push(root().join("README.md"));
    // Names that are not repository paths but look like them: files of the shared design,
    // examples, and files inside run and result folders (documented relative to them).
    let allowed = [
        "DESIGN.md",
        "map.yaml",
        "x.png",
        "config.toml",
        "checkpoints/state.safetensors",
        "table.md",
        "runs",
        "results",
    ];
    let mut missing = Vec::new();
    for doc in docs {
        let text = std::fs::read_to_string(&doc).unwrap();
        for p in named_paths(&text) {
            if allowed.contains(&p.as_str()) || p.starts_with("runs/") || p.starts_with("results/")
            {
                continue;
            }
            if !root().join(&p).exists() {
                missing.push(format!("{}: `{p}`", doc.display()));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "paths named in docs do not exist:\n{}",
        missing.join("\n")
    );
}

fn crate_dirs() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("Cargo.toml").exists())
        .collect();
    v.sort();
    v
}

#[test]
fn every_crate_has_a_crate_doc_and_workspace_lints() {
    for dir in crate_dirs() {
        let lib = std::fs::read_to_string(dir.join("src/lib.rs")).unwrap();
        assert!(
            lib.trim_start().starts_with("//!"),
            "{}: lib.rs must open with a //! crate doc",
            dir.display()
        );
        let manifest = std::fs::read_to_string(dir.join("Cargo.toml")).unwrap();
        assert!(
            manifest.contains("[lints]\nworkspace = true"),
            "{}: missing `[lints] workspace = true`",
            dir.display()
        );
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let arch = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
        assert!(
            arch.contains(&format!("`crates/{name}`")),
            "docs/architecture.md has no paragraph on crates/{name}"
        );
    }
    let main = std::fs::read_to_string(root().join("src/main.rs")).unwrap();
    assert!(main.trim_start().starts_with("//!"));
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir()
            && !p.ends_with("target")
            && !p
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with('.'))
        {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_test_is_ignored() {
    let mut files = Vec::new();
    rust_files(&root().join("crates"), &mut files);
    rust_files(&root().join("src"), &mut files);
    rust_files(&root().join("tests"), &mut files);
    let needle = ["#[", "ignore]"].concat();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        assert!(
            !text.contains(&needle),
            "{} has an ignored test",
            f.display()
        );
    }
}

/// The table of `docs/architecture.md`'s first invariant: crate -> its dependencies of ours.
fn documented_edges() -> std::collections::BTreeMap<String, Vec<String>> {
    let arch = std::fs::read_to_string(root().join("docs/architecture.md")).unwrap();
    let mut out = std::collections::BTreeMap::new();
    for line in arch.lines() {
        let cells: Vec<&str> = line
            .trim()
            .trim_matches('|')
            .split('|')
            .map(str::trim)
            .collect();
        if cells.len() == 2 && cells[0].starts_with("nav") && !cells[0].contains(' ') {
            let deps = if cells[1] == "(none)" {
                Vec::new()
            } else {
                cells[1].split(", ").map(String::from).collect()
            };
            out.insert(cells[0].to_string(), deps);
        }
    }
    out
}

#[test]
fn dependency_edges_are_the_documented_ones() {
    let out = std::process::Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut actual = std::collections::BTreeMap::new();
    for p in meta["packages"].as_array().unwrap() {
        let mut deps: Vec<String> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["kind"].is_null())
            .map(|d| d["name"].as_str().unwrap().to_string())
            .filter(|n| n.starts_with("nav"))
            .collect();
        deps.sort();
        actual.insert(p["name"].as_str().unwrap().to_string(), deps);
    }
    assert_eq!(
        documented_edges(),
        actual,
        "docs/architecture.md's dependency table differs from cargo metadata (left: documented)"
    );
}
