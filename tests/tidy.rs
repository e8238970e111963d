//! Tidy checks (after rust-analyzer's): the architecture documents name only paths that exist,
//! every crate has a crate-level doc comment, no test is left ignored, and no module imports,
//! directly or through others, a module that imports it (a child may use its ancestors). Stale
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
        // ROS names are not repository paths: topics are absolute (`/scan`, the DDS topic
        // `rt/scan`), interface types are `package/msg/Type`.
        let ros_name = part.starts_with('/') || part.starts_with("rt/") || part.contains("/msg/");
        if looks_like_path
            && !ros_name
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

/// Identifiers and the punctuation of paths and use-trees in Rust source, with comments,
/// string and character literals and everything after the first `#[cfg(test)]` dropped (test
/// modules use their parent by design). Other characters become a `.` separator.
fn path_tokens(src: &str) -> Vec<String> {
    let src = src.split("#[cfg(test)]").next().unwrap_or("");
    let b: Vec<char> = src.chars().collect();
    let (mut out, mut i) = (Vec::new(), 0);
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == '*' && b[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c == '"' || (c == 'r' && matches!(next, Some('"' | '#'))) {
            // A string literal (raw ones with any number of '#').
            let mut hashes = 0;
            if c == 'r' {
                i += 1;
                while b.get(i) == Some(&'#') {
                    hashes += 1;
                    i += 1;
                }
                if b.get(i) != Some(&'"') {
                    continue;
                }
            }
            i += 1;
            while i < b.len() {
                if c != 'r' && b[i] == '\\' {
                    i += 2;
                    continue;
                }
                if b[i] == '"' && (0..hashes).all(|k| b.get(i + 1 + k) == Some(&'#')) {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
            out.push(".".into());
        } else if c == '\'' {
            // A character literal, or a lifetime (skipped as a separator).
            if next == Some('\\') {
                i += 2;
                while i < b.len() && b[i] != '\'' {
                    i += 1;
                }
                i += 1;
            } else if b.get(i + 2) == Some(&'\'') {
                i += 3;
            } else {
                i += 1;
            }
            out.push(".".into());
        } else if c.is_alphanumeric() || c == '_' {
            let s = i;
            while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(b[s..i].iter().collect());
        } else if c == ':' && next == Some(':') {
            out.push("::".into());
            i += 2;
        } else {
            if matches!(c, '{' | '}' | ',' | '*' | ';') {
                out.push(c.to_string());
            } else if !c.is_whitespace() {
                out.push(".".into());
            }
            i += 1;
        }
    }
    out
}

/// The paths written from `toks[*i]` on (`a::b::{c, d::e}` gives `a::b::c` and `a::b::d::e`).
fn paths_at(toks: &[String], i: &mut usize, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = prefix.to_vec();
    loop {
        match toks.get(*i).map(String::as_str) {
            Some("{") => {
                *i += 1;
                loop {
                    match toks.get(*i).map(String::as_str) {
                        Some("}") => {
                            *i += 1;
                            return;
                        }
                        Some(",") => *i += 1,
                        None => return,
                        _ => {
                            let before = *i;
                            paths_at(toks, i, &path, out);
                            if *i == before {
                                *i += 1;
                            }
                        }
                    }
                }
            }
            Some("*") => {
                *i += 1;
                out.push(path);
                return;
            }
            Some(t) if t.chars().all(|c| c.is_alphanumeric() || c == '_') => {
                path.push(t.to_string());
                *i += 1;
                if toks.get(*i).map(String::as_str) == Some("::") {
                    *i += 1;
                } else {
                    out.push(path);
                    return;
                }
            }
            _ => {
                out.push(path);
                return;
            }
        }
    }
}

/// A crate's file modules (`a::b` for `src/a/b.rs` or `src/a/b/mod.rs`; the root is empty),
/// each with the modules of the same crate it refers to by `crate::`, `super::`, `self::` or a
/// child's name, the deepest module of each path.
fn module_edges(src_dir: &Path) -> std::collections::BTreeMap<Vec<String>, Vec<Vec<String>>> {
    let mut files = Vec::new();
    rust_files(src_dir, &mut files);
    let module_of = |f: &Path| -> Vec<String> {
        let rel = f.strip_prefix(src_dir).unwrap().with_extension("");
        let mut parts: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect();
        if matches!(
            parts.last().map(String::as_str),
            Some("lib" | "main" | "mod")
        ) {
            parts.pop();
        }
        parts
    };
    let modules: std::collections::BTreeSet<Vec<String>> =
        files.iter().map(|f| module_of(f)).collect();
    let mut edges = std::collections::BTreeMap::new();
    for f in &files {
        let me = module_of(f);
        let toks = path_tokens(&std::fs::read_to_string(f).unwrap());
        let mut paths = Vec::new();
        let mut i = 0;
        while i < toks.len() {
            let starts_path = toks.get(i + 1).map(String::as_str) == Some("::")
                && toks[i].chars().all(|c| c.is_alphanumeric() || c == '_')
                && (i == 0 || toks[i - 1] != "::");
            if starts_path {
                let (mut p, before) = (Vec::new(), i);
                paths_at(&toks, &mut i, &[], &mut p);
                paths.extend(p);
                i = i.max(before + 1);
            } else {
                i += 1;
            }
        }
        let mut to = std::collections::BTreeSet::new();
        for p in paths {
            let mut abs = match p.first().map(String::as_str) {
                Some("crate") => Vec::new(),
                Some("self") => me.clone(),
                Some("super") => me.clone(),
                Some(first)
                    if modules.contains(&[me.clone(), vec![first.to_string()]].concat()) =>
                {
                    me.clone()
                }
                _ => continue,
            };
            let mut rest = p.as_slice();
            if matches!(rest.first().map(String::as_str), Some("crate" | "self")) {
                rest = &rest[1..];
            }
            while rest.first().map(String::as_str) == Some("super") {
                abs.pop();
                rest = &rest[1..];
            }
            abs.extend(rest.iter().cloned());
            while !abs.is_empty() && !modules.contains(&abs) {
                abs.pop();
            }
            // A module may use its own ancestors (a child shares its parent's items by design);
            // every other reference, a parent's use or re-export of its child included, counts.
            if !me.starts_with(&abs) {
                to.insert(abs);
            }
        }
        edges.insert(me, to.into_iter().collect());
    }
    edges
}

/// A cycle of `edges`, if any, as the list of modules along it.
fn find_cycle(
    edges: &std::collections::BTreeMap<Vec<String>, Vec<Vec<String>>>,
) -> Option<Vec<Vec<String>>> {
    fn visit(
        m: &Vec<String>,
        edges: &std::collections::BTreeMap<Vec<String>, Vec<Vec<String>>>,
        state: &mut std::collections::BTreeMap<Vec<String>, u8>,
        stack: &mut Vec<Vec<String>>,
    ) -> Option<Vec<Vec<String>>> {
        state.insert(m.clone(), 1);
        stack.push(m.clone());
        for n in edges.get(m).into_iter().flatten() {
            match state.get(n).copied().unwrap_or(0) {
                0 => {
                    if let Some(c) = visit(n, edges, state, stack) {
                        return Some(c);
                    }
                }
                1 => {
                    let at = stack.iter().position(|x| x == n).unwrap();
                    let mut c = stack[at..].to_vec();
                    c.push(n.clone());
                    return Some(c);
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(m.clone(), 2);
        None
    }
    let mut state = std::collections::BTreeMap::new();
    for m in edges.keys() {
        if state.get(m).copied().unwrap_or(0) == 0
            && let Some(c) = visit(m, edges, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_module_imports_a_module_that_imports_it() {
    let mut dirs: Vec<PathBuf> = crate_dirs().into_iter().map(|d| d.join("src")).collect();
    dirs.push(root().join("src"));
    let mut checked = 0;
    for dir in dirs {
        let edges = module_edges(&dir);
        checked += edges.len();
        if let Some(c) = find_cycle(&edges) {
            let names: Vec<String> = c
                .iter()
                .map(|m| {
                    if m.is_empty() {
                        "(root)".into()
                    } else {
                        m.join("::")
                    }
                })
                .collect();
            panic!(
                "an import cycle among the modules of {}: {}",
                dir.display(),
                names.join(" -> ")
            );
        }
    }
    assert!(checked > 50, "only {checked} modules found");
}

#[test]
fn the_cycle_check_finds_a_cycle() {
    let dir = std::env::temp_dir().join(format!("nav-tidy-cycle-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("b")).unwrap();
    std::fs::write(dir.join("lib.rs"), "mod a;\nmod b;\n").unwrap();
    std::fs::write(
        dir.join("a.rs"),
        "// crate::c is a comment\nuse crate::b::{self as bee, x::Y};\nconst S: &str = \"crate::c\";\n",
    )
    .unwrap();
    std::fs::write(dir.join("b/mod.rs"), "mod x;\npub use x::Y;\n").unwrap();
    std::fs::write(
        dir.join("b/x.rs"),
        "pub struct Y;\nfn f() { super::super::a::g(); }\n",
    )
    .unwrap();
    let edges = module_edges(&dir);
    let m = |s: &str| -> Vec<String> { s.split("::").map(String::from).collect() };
    assert_eq!(edges[&m("a")], vec![m("b"), m("b::x")]);
    assert_eq!(edges[&m("b")], vec![m("b::x")]);
    assert_eq!(edges[&m("b::x")], vec![m("a")]);
    let c = find_cycle(&edges).expect("a -> b::x -> a");
    assert!(c.contains(&m("a")) && c.contains(&m("b::x")), "{c:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every file of the given extensions under `dir`, skipping build output, virtual environments,
/// run and result folders made by the tools, and hidden folders.
fn project_files(dir: &Path, exts: &[&str], out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if p.is_dir() {
            let skip = name.starts_with('.')
                || ["target", "runs", "results", "node_modules", "__pycache__"]
                    .contains(&name.as_str());
            if !skip {
                project_files(&p, exts, out);
            }
        } else if exts.iter().any(|x| name.ends_with(x)) {
            out.push(p);
        }
    }
}

/// The project speaks of the project: results are dated and name a commit and a machine, never
/// the period of work that made them. No Markdown, Rust, Python, shell or TOML file names one
/// (ONNX Runtime's object names, `InferenceSession` and the like, excepted).
#[test]
fn no_file_narrates_how_it_was_worked_on() {
    // The words are built here so that this file passes its own check.
    let words = [["ses", "sion"].concat(), ["sit", "ting"].concat()];
    let allowed = [
        ["Inference", "Ses", "sion"].concat(),
        ["Ses", "sionOptions"].concat(),
        ["Ort::", "Ses", "sion"].concat(),
        ["ort.", "Ses", "sion"].concat(),
    ];
    let mut files = Vec::new();
    project_files(&root(), &[".md", ".rs", ".py", ".sh", ".toml"], &mut files);
    assert!(files.len() > 100, "only {} files found", files.len());
    let mut bad = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let mut l = line.to_string();
            for a in &allowed {
                l = l.replace(a.as_str(), "");
            }
            let lower = l.to_lowercase();
            if words.iter().any(|w| lower.contains(w.as_str())) {
                bad.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
            }
        }
    }
    assert!(
        bad.is_empty(),
        "narration of the work, not of the project (date the result and name its commit and machine instead):\n{}",
        bad.join("\n")
    );
}
