//! Golden digests (after rapier's): fixed-seed evaluations of every controller and a smoke
//! training, hashed and compared with `tests/golden/digests.txt`, so that a change of
//! behaviour anywhere in the stack is a visible, deliberate update of that file rather than a
//! silent drift. The determinism tests compare two runs in one process; these compare with
//! the past.
//!
//! Update after an intended change: `NAV_UPDATE_GOLDEN=1 cargo test --release --test golden`,
//! then commit the file with the reason in the message.
//!
//! The evaluations run the CNN with `NAV_CNN_ISA=scalar`, so their digests hold on any x86-64
//! CPU. Training's batched products go through faer, whose SIMD level follows the CPU, so the
//! training digest is kept per instruction-set level and cache sizes (faer's x86 kernels block
//! the products by the sizes Linux reports, and the blocking sets the order of the sums), and
//! checked where one is recorded: a digest recorded as `[avx2; L1d 32K L2 512K L3 32768K]`
//! holds on any machine with that level and those caches. An older digest keyed by the level
//! alone (`[avx512]`) is checked where no key with caches is recorded. The smoke training's
//! digests are recorded for two machines, an AVX-512 one and an AVX2 one (the 2-core AMD EPYC
//! of `docs/results/benchmarks.md`), and are equal at both levels (its products are small);
//! the paper profile's larger ones are not (`docs/results/compare.md`). The committed soft
//! actor-critic's evaluation is hashed twice: with the scalar kernels (any CPU) and with this
//! CPU's own, keyed like training, since its continuous commands carry the last bit of the
//! actor's products into the episodes (a DQN's argmax hides it).

// Test code: a panic is how a failure is reported.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nav-golden-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    let _ = std::fs::remove_dir_all(&p);
    p
}

/// The data and unified caches of CPU 0 as Linux reports them (`L1d 32K L2 512K L3 32768K`),
/// or `caches unknown`.
fn caches() -> String {
    let dir = Path::new("/sys/devices/system/cpu/cpu0/cache");
    let read = |p: PathBuf| {
        std::fs::read_to_string(p)
            .ok()
            .map(|s| s.trim().to_string())
    };
    let mut found: Vec<(String, String)> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with("index"))
        .filter_map(|e| {
            let p = e.path();
            let (level, kind, size) = (
                read(p.join("level"))?,
                read(p.join("type"))?,
                read(p.join("size"))?,
            );
            let name = match kind.as_str() {
                "Data" => format!("L{level}d"),
                "Unified" => format!("L{level}"),
                _ => return None,
            };
            Some((name, size))
        })
        .collect();
    if found.is_empty() {
        return "caches unknown".into();
    }
    found.sort();
    found
        .iter()
        .map(|(n, s)| format!("{n} {s}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn nav(args: &[&str]) {
    nav_isa(args, Some("scalar"));
}

/// `nav` with `NAV_CNN_ISA` set to `isa`, or the kernels this CPU chooses for `None`.
fn nav_isa(args: &[&str], isa: Option<&str>) {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nav"));
    match isa {
        Some(isa) => cmd.env("NAV_CNN_ISA", isa),
        None => cmd.env_remove("NAV_CNN_ISA"),
    };
    let out = cmd.args(args).output().unwrap();
    assert!(
        out.status.success(),
        "nav {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// FNV-1a of the text.
fn fnv(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// `episodes.csv` without its one wall-clock column (`pl_mean_ms`).
fn episodes_digest(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let skip = header.iter().position(|h| *h == "pl_mean_ms").unwrap();
    let kept: Vec<String> = text
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| *i != skip)
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    fnv(&kept.join("\n"))
}

/// `metrics.csv` of a run without its wall-clock column.
fn metrics_digest(dir: &Path) -> String {
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let drop: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| h.contains("wall") || h.ends_with("_s") || h.contains("time"))
        .map(|(i, _)| i)
        .collect();
    let kept: Vec<String> = text
        .lines()
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| !drop.contains(i))
                .map(|(_, f)| f)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect();
    fnv(&kept.join("\n"))
}

#[test]
fn behaviour_matches_the_recorded_digests() {
    let policy = root().join("policies/cnn-dqn.safetensors");
    let policy = policy.to_str().unwrap();
    let sac = root().join("policies/sac.safetensors");
    let sac = sac.to_str().unwrap();
    let mut got = BTreeMap::new();
    for (name, args) in [
        (
            "eval astar warehouse 400-405",
            vec!["eval", "--method", "astar"],
        ),
        (
            "eval dwa warehouse 400-405",
            vec!["eval", "--method", "dwa"],
        ),
        (
            "eval dqn warehouse 400-405",
            vec!["eval", "--policy", policy],
        ),
        (
            "eval dqn mall 0-5",
            vec!["eval", "--policy", policy, "--scenarios", "mall"],
        ),
        ("eval sac warehouse 400-405", vec!["eval", "--policy", sac]),
        (
            "eval stand mall 0-5",
            vec!["eval", "--method", "stand", "--scenarios", "mall"],
        ),
    ] {
        let out = tmp(&name.replace(' ', "-"));
        let mut a = vec!["-q"];
        a.extend(args);
        a.extend(["-n", "6", "--threads", "2", "--out", out.to_str().unwrap()]);
        nav(&a);
        got.insert(name.to_string(), episodes_digest(&out));
    }
    // MPPI, shorter (its decisions are the slow ones).
    let out = tmp("mppi");
    nav(&[
        "-q",
        "--set",
        "baselines.mppi.batch_size=200",
        "eval",
        "--method",
        "mppi",
        "-n",
        "2",
        "--threads",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    got.insert(
        "eval mppi(200) warehouse 400-401".into(),
        episodes_digest(&out),
    );
    let isa = nav_cnn::simd::Isa::detect().name();
    let level = format!("{isa}; {}", caches());
    // The soft actor-critic's actor with this CPU's kernels: its commands are its outputs'
    // bits, where a DQN's are the argmax of them, so a kernel change of the last bit of a
    // product moves its episodes and not the DQN's. Kept per level and caches, as training.
    let out = tmp("sac-native");
    nav_isa(
        &[
            "-q",
            "eval",
            "--policy",
            sac,
            "-n",
            "6",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ],
        None,
    );
    got.insert(
        format!("eval sac warehouse 400-405 native [{level}]"),
        episodes_digest(&out),
    );
    // A smoke training: its per-episode metrics and its best policy's bytes.
    let run = tmp("train");
    nav(&[
        "-q",
        "--profile",
        "smoke",
        "train",
        "--out",
        run.to_str().unwrap(),
    ]);
    got.insert(
        format!("train smoke metrics [{level}]"),
        metrics_digest(&run),
    );
    // The tensor bytes of the best policy (after the safetensors header, whose metadata holds
    // the configuration text, which grows with every new key).
    let best = std::fs::read(run.join("best.safetensors")).unwrap();
    let header = u64::from_le_bytes(best[..8].try_into().unwrap()) as usize;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in &best[8 + header..] {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    got.insert(
        format!("train smoke best weights [{level}]"),
        format!("{h:016x}"),
    );

    let file = root().join("tests/golden/digests.txt");
    let recorded: BTreeMap<String, String> = std::fs::read_to_string(&file)
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .filter_map(|l| l.rsplit_once(" = "))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect();
    if std::env::var("NAV_UPDATE_GOLDEN").is_ok_and(|v| v == "1") {
        let mut all = recorded.clone();
        all.extend(got.clone());
        let mut text = String::from(
            "# Golden digests of tests/golden.rs (FNV-1a). Regenerate after an intended change of\n# behaviour: NAV_UPDATE_GOLDEN=1 cargo test --release --test golden\n",
        );
        for (k, v) in &all {
            text.push_str(&format!("{k} = {v}\n"));
        }
        std::fs::write(&file, text).unwrap();
        return;
    }
    let mut diffs = Vec::new();
    for (k, v) in &got {
        // A training digest recorded before the caches were part of the key.
        let legacy = k.replacen(&format!("[{level}]"), &format!("[{isa}]"), 1);
        match recorded.get(k).or_else(|| recorded.get(&legacy)) {
            Some(r) if r == v => {}
            Some(r) => diffs.push(format!("{k}: recorded {r}, now {v}")),
            // Digests kept per instruction set and caches (training, the native SAC
            // evaluation) are checked only where this CPU's are recorded.
            None if k.ends_with(&format!("[{level}]")) => {
                eprintln!("golden: no digest recorded for `{k}` (another CPU); not checked")
            }
            None => diffs.push(format!("{k}: no digest recorded")),
        }
    }
    assert!(
        diffs.is_empty(),
        "behaviour changed (if intended: NAV_UPDATE_GOLDEN=1 cargo test --release --test golden, and say why in the commit):\n{}",
        diffs.join("\n")
    );
}
