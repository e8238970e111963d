//! Building a RunSpec from the shipped configuration files.

use std::path::{Path, PathBuf};

use nav_agents::RunSpec;

#[derive(serde::Deserialize)]
struct Files {
    seed: u64,
    sim: nav_sim::SimConfig,
    lidar: nav_grid::ScanGeometry,
    local_map: nav_grid::LocalMapConfig,
    model: nav_cnn::ModelConfig,
    train: nav_agents::TrainConfig,
}

/// The learning regression tests' task and network (`tests/data/open_room.toml` is set by
/// each test): 15 s episodes, 90 rays, a 32 x 32 window and a small multi-scale CNN, so that a
/// training runs in seconds in a release build. Each test appends its `[train]` settings.
pub const OPEN_ROOM: &str = r#"
[sim.episode]
timeout = 15.0

[lidar]
rays = 90

[local_map]
size = 32

[model]
input = [4, 32, 32]
layers = [
  { kind = "multi_scale", branches = [ { out = 4, kernel = 3, stride = 2, padding = 1 }, { out = 4, kernel = 5, stride = 2, padding = 2 } ] },
  { kind = "relu" },
  { kind = "conv", out = 16, kernel = 3, stride = 2, padding = 1 },
  { kind = "relu" },
  { kind = "conv", out = 16, kernel = 3, stride = 2, padding = 1 },
  { kind = "relu" },
  { kind = "flatten" },
  { kind = "linear", out = 64 },
  { kind = "relu" },
  { kind = "linear", out = 15 },
]

"#;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The default config with `configs/profiles/<profile>.toml` (none for "") and `extra`
/// (TOML) overlaid.
pub fn spec(profile: &str, extra: &str) -> RunSpec {
    let read = |p: PathBuf| -> toml::Table {
        toml::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap()
    };
    let mut t = read(root().join("configs/default.toml"));
    if !profile.is_empty() {
        merge(
            &mut t,
            read(root().join(format!("configs/profiles/{profile}.toml"))),
        );
    }
    merge(&mut t, toml::from_str(extra).unwrap());
    let text = toml::to_string(&t).unwrap();
    let f: Files = toml::from_str(&text).unwrap();
    RunSpec {
        seed: f.seed,
        sim: f.sim,
        lidar: f.lidar,
        local_map: f.local_map,
        model: f.model,
        train: f.train,
        config_toml: text,
    }
}

/// A fresh temporary folder under the target directory.
pub fn tmp(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    d
}
