//! The layered loader: `configs/default.toml` (embedded), a profile, an optional `--config
//! FILE` and `--set key=value` pairs. Every error names its source (file, `--set`, or the
//! embedded default), the dotted key and, for files, the line.
//!
//! Overlays may hold any subset of the default's keys. A key the default does not have, or a
//! value of another TOML type (an integer is accepted where a float is expected), is rejected
//! before deserialising; range checks ([`Config::validate`]) run on the merged result and are
//! traced back to the layer that set the offending key. `toml_edit` keeps the spans that give
//! the line numbers.

use std::path::{Path, PathBuf};

use toml_edit::{DocumentMut, Item, Table, Value};

use super::{Config, DEFAULT_TOML, KeyError, PROFILES};

/// Why a configuration could not be loaded; every variant names where the problem is.
#[derive(Debug, thiserror::Error)]
pub enum LoadError {
    /// A layer is not valid TOML.
    #[error("{source_name}: invalid TOML: {reason}")]
    Toml {
        /// The layer (file name, `--set ...`, or the embedded default).
        source_name: String,
        /// What the parser reported.
        reason: String,
    },
    /// A key the default does not have, or a value of the wrong type.
    #[error("{at}: key `{key}`: {what}")]
    Key {
        /// `file:line` or `--set ...`.
        at: String,
        /// Dotted key.
        key: String,
        /// What is wrong.
        what: String,
    },
    /// A `--set` argument that is not `key=value`.
    #[error("--set {set}: {reason}")]
    Set {
        /// The argument.
        set: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// `--profile NAME` is neither a shipped profile nor a file.
    #[error("--profile {name}: not a profile ({known}) nor a file")]
    Profile {
        /// The name given.
        name: String,
        /// The shipped profiles.
        known: String,
    },
    /// A config or profile file could not be read.
    #[error("reading {what} {path}")]
    Read {
        /// `config file` or `profile file`.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        err: std::io::Error,
    },
    /// The merged configuration does not deserialise.
    #[error("config: {reason}")]
    Deserialize {
        /// What serde reported.
        reason: String,
    },
    /// A value out of range, traced to the layer that set it.
    #[error("{at}: {err}")]
    Invalid {
        /// `file:line`, `--set ...`, or `config`.
        at: String,
        /// The rejected key and why.
        err: KeyError,
    },
}

/// One layer of configuration text and where it came from.
struct Layer {
    source: String,
    /// Whether `source` is a file, whose line numbers mean something to the user.
    is_file: bool,
    text: String,
    doc: toml_edit::Document<String>,
}

impl Layer {
    fn parse(source: String, is_file: bool, text: String) -> Result<Self, LoadError> {
        let doc = toml_edit::Document::parse(text.clone()).map_err(|e| LoadError::Toml {
            source_name: source.clone(),
            reason: e.to_string(),
        })?;
        Ok(Self {
            source,
            is_file,
            text,
            doc,
        })
    }

    /// `source:line` for a key this layer sets (`source` alone for `--set`), if it sets it.
    fn locate(&self, key: &str) -> Option<String> {
        let line = self.line_of(key)?;
        Some(if self.is_file {
            format!("{}:{line}", self.source)
        } else {
            self.source.clone()
        })
    }

    /// Line (1-based) of the value of `key` in this layer, if the layer sets it.
    fn line_of(&self, key: &str) -> Option<usize> {
        let mut item: &Item = self.doc.as_item();
        for part in key.split('.') {
            item = match part.parse::<usize>() {
                Ok(i) => item.get(i)?,
                Err(_) => item.get(part)?,
            };
        }
        let span = item.span()?;
        Some(self.text[..span.start].matches('\n').count() + 1)
    }
}

fn type_name(item: &Item) -> &'static str {
    match item {
        Item::None => "nothing",
        Item::Table(_) => "table",
        Item::ArrayOfTables(_) => "array of tables",
        Item::Value(v) => match v {
            Value::String(_) => "string",
            Value::Integer(_) => "integer",
            Value::Float(_) => "float",
            Value::Boolean(_) => "boolean",
            Value::Datetime(_) => "datetime",
            Value::Array(_) => "array",
            Value::InlineTable(_) => "table",
        },
    }
}

/// Overlays `over` onto `base` (both tables at `prefix`), checking keys and types.
fn merge(
    base: &mut Table,
    over: &toml_edit::Table,
    prefix: &str,
    layer: &Layer,
) -> Result<(), LoadError> {
    for (k, item) in over.iter() {
        let key = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        let at = |what: String| LoadError::Key {
            at: layer.locate(&key).unwrap_or_else(|| layer.source.clone()),
            key: key.clone(),
            what,
        };
        let Some(slot) = base.get_mut(k) else {
            return Err(at(
                "unknown key (see `nav config show` for the valid keys)".into()
            ));
        };
        let over_table = item.as_table_like();
        match (slot.is_table_like(), over_table) {
            (true, Some(t)) => {
                let mut sub = Table::new();
                for (kk, vv) in t.iter() {
                    sub.insert(kk, vv.clone());
                }
                let base_sub = slot
                    .as_table_mut()
                    .ok_or_else(|| at("expected a table".into()))?;
                merge(base_sub, &sub, &key, layer)?;
            }
            (true, None) => return Err(at(format!("expected a table, found {}", type_name(item)))),
            (false, Some(_)) => {
                return Err(at(format!("expected {}, found a table", type_name(slot))));
            }
            (false, None) => {
                let (want, got) = (type_name(slot), type_name(item));
                let value = match (want, item) {
                    (w, _) if w == got => item.clone(),
                    ("float", Item::Value(Value::Integer(i))) => {
                        Item::Value(Value::from(*i.value() as f64))
                    }
                    _ => return Err(at(format!("expected {want}, found {got}"))),
                };
                *slot = value;
            }
        }
    }
    Ok(())
}

/// Loads the configuration: the embedded default, then `file`, then each `key=value` of `sets`.
pub fn load(file: Option<&Path>, sets: &[String]) -> Result<Config, LoadError> {
    load_with_profile(None, file, sets)
}

/// As [`load`], with a profile (a name from [`PROFILES`] or a file path) between the default
/// and `file`.
pub fn load_with_profile(
    profile: Option<&str>,
    file: Option<&Path>,
    sets: &[String],
) -> Result<Config, LoadError> {
    let default = Layer::parse(
        "<embedded default config>".into(),
        false,
        DEFAULT_TOML.into(),
    )?;
    let mut merged: DocumentMut =
        DEFAULT_TOML
            .parse()
            .map_err(|e: toml_edit::TomlError| LoadError::Toml {
                source_name: "<embedded default config>".into(),
                reason: e.to_string(),
            })?;
    let mut layers = vec![default];
    if let Some(p) = profile {
        let layer = match PROFILES.iter().find(|(n, _)| *n == p) {
            Some((n, text)) => {
                Layer::parse(format!("configs/profiles/{n}.toml"), true, (*text).into())?
            }
            None if Path::new(p).is_file() => {
                let text = std::fs::read_to_string(p).map_err(|err| LoadError::Read {
                    what: "profile file",
                    path: p.into(),
                    err,
                })?;
                Layer::parse(p.into(), true, text)?
            }
            None => {
                return Err(LoadError::Profile {
                    name: p.into(),
                    known: PROFILES
                        .iter()
                        .map(|(n, _)| *n)
                        .collect::<Vec<_>>()
                        .join(", "),
                });
            }
        };
        merge(merged.as_table_mut(), layer.doc.as_table(), "", &layer)?;
        layers.push(layer);
    }
    if let Some(path) = file {
        let text = std::fs::read_to_string(path).map_err(|err| LoadError::Read {
            what: "config file",
            path: path.into(),
            err,
        })?;
        let layer = Layer::parse(path.display().to_string(), true, text)?;
        merge(merged.as_table_mut(), layer.doc.as_table(), "", &layer)?;
        layers.push(layer);
    }
    for set in sets {
        let Some((key, raw)) = set.split_once('=') else {
            return Err(LoadError::Set {
                set: set.clone(),
                reason: "expected key=value",
            });
        };
        let key = key.trim();
        let raw = raw.trim();
        // A bare word that is not valid TOML is taken as a string (`--set a.b=foo`).
        let value: Value = raw.parse().unwrap_or_else(|_| Value::from(raw));
        let mut text = String::new();
        let parts: Vec<&str> = key.split('.').collect();
        if parts.iter().any(|p| p.is_empty()) {
            return Err(LoadError::Set {
                set: set.clone(),
                reason: "empty key segment",
            });
        }
        if parts.len() > 1 {
            text.push_str(&format!("[{}]\n", parts[..parts.len() - 1].join(".")));
        }
        text.push_str(&format!("{} = {}\n", parts[parts.len() - 1], value));
        let layer = Layer::parse(format!("--set {set}"), false, text)?;
        merge(merged.as_table_mut(), layer.doc.as_table(), "", &layer)?;
        layers.push(layer);
    }
    let text = merged.to_string();
    let cfg: Config = toml::from_str(&text).map_err(|e| {
        // Name the key (and the layer that set it) whose value has the wrong type or shape.
        let key = e.span().and_then(|sp| key_at(&text, sp.start));
        let at = key
            .as_ref()
            .and_then(|k| layers.iter().rev().find_map(|l| l.locate(k)));
        LoadError::Deserialize {
            reason: match (at, key) {
                (Some(at), Some(k)) => format!("{at}: key `{k}`: {}", e.message()),
                (None, Some(k)) => format!("key `{k}`: {}", e.message()),
                _ => e.message().to_string(),
            },
        }
    })?;
    if let Err(err) = cfg.validate() {
        let at = layers
            .iter()
            .rev()
            .find_map(|l| l.locate(&err.key))
            .unwrap_or_else(|| "config".into());
        return Err(LoadError::Invalid { at, err });
    }
    Ok(cfg)
}

/// The dotted key of the `key = value` line of `text` (a TOML document with `[table]` headers
/// and one key per line, as `toml_edit` writes the merged configuration) that holds byte
/// `offset`.
fn key_at(text: &str, offset: usize) -> Option<String> {
    let mut table = String::new();
    let mut start = 0;
    for line in text.split_inclusive('\n') {
        let end = start + line.len();
        let t = line.trim();
        if t.starts_with('[') && !t.starts_with("[[") {
            table = t
                .trim_start_matches('[')
                .trim_end_matches(']')
                .trim()
                .to_string();
        }
        if (start..end).contains(&offset) {
            let (k, _) = t.split_once('=')?;
            let k = k.trim();
            return Some(if table.is_empty() {
                k.to_string()
            } else {
                format!("{table}.{k}")
            });
        }
        start = end;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_value_of_the_wrong_shape_names_its_key_and_layer() {
        for (set, key) in [
            ("train.crowd_training=[1]", "train.crowd_training"),
            ("train.batch_size=-3", "train.batch_size"),
            ("seed=\"x\"", "seed"),
        ] {
            let e = load(None, &[set.to_string()]).unwrap_err().to_string();
            assert!(e.contains(&format!("key `{key}`")), "{set}: {e}");
            assert!(e.contains("--set"), "{set}: {e}");
        }
        let f = write("shape.toml", "[train]\nbatch_size = \"many\"\n");
        let e = load(Some(&f), &[]).unwrap_err().to_string();
        assert!(
            e.contains("shape.toml") && e.contains("key `train.batch_size`"),
            "{e}"
        );
    }

    fn write(name: &str, text: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("nav-config-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn default_loads_and_validates() {
        let c = load(None, &[]).unwrap();
        assert_eq!(c.seed, 42);
        assert_eq!(c.local_map.size, 64);
        assert_eq!(c.lidar.rays, 360);
    }

    #[test]
    fn overlay_and_set() {
        let p = write("ok.toml", "seed = 7\n[local_map]\nresolution = 1\n");
        let c = load(Some(&p), &["lidar.rays=90".into()]).unwrap();
        assert_eq!((c.seed, c.local_map.resolution, c.lidar.rays), (7, 1.0, 90));
    }

    #[test]
    fn errors_name_file_key_and_line() {
        let cases = [
            (
                "unknown.toml",
                "seed = 1\n[local_map]\nsizee = 3\n",
                ":3: key `local_map.sizee`: unknown key",
            ),
            (
                "type.toml",
                "[sim.robot]\nradius = \"big\"\n",
                ":2: key `sim.robot.radius`: expected float, found string",
            ),
            (
                "neg.toml",
                "\n\n[local_map]\nresolution = -0.1\n",
                ":4: config key `local_map.resolution`",
            ),
            (
                "nan.toml",
                "[sim.robot]\nradius = nan\n",
                ":2: config key `sim.robot.radius`",
            ),
            ("syntax.toml", "[sim.robot\n", "invalid TOML"),
            (
                "model.toml",
                "[model]\ninput = [4, 64, 64]\naux_inputs = 0\ninit = \"kaiming\"\n[[model.layers]]\nkind = \"conv\"\nout = 8\nkernel = 0\nstride = 1\npadding = 0\n",
                ":8: config key `model.layers.0.kernel`",
            ),
            (
                "input.toml",
                "[model]\ninput = [3, 64, 64]\n",
                ":2: config key `model.input`",
            ),
        ];
        for (name, text, needle) in cases {
            let p = write(name, text);
            let e = format!("{:#}", load(Some(&p), &[]).unwrap_err());
            assert!(e.contains(name) && e.contains(needle), "{name}: {e}");
        }
        let e = format!(
            "{:#}",
            load(None, &["lidar.range_max=-1".into()]).unwrap_err()
        );
        assert!(
            e.contains("--set lidar.range_max=-1") && e.contains("lidar.range_max"),
            "{e}"
        );
        let e = format!("{:#}", load(None, &["nope=1".into()]).unwrap_err());
        assert!(e.contains("unknown key"), "{e}");
    }
}

#[cfg(test)]
mod round_trip {
    use super::*;

    /// A run's `config.toml` (its [`Config::to_toml`]) loaded back with `--config`, over the
    /// embedded default as every file is, must give the same configuration: a key the writer
    /// leaves out must be one whose embedded default is the value it left out.
    #[test]
    fn a_written_configuration_loads_back_to_itself() {
        let dir = std::env::temp_dir().join(format!("nav-config-rt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("config.toml");
        let cases: &[&[&str]] = &[
            &[],
            &[
                "train.unshielded_validation=false",
                "train.best_by=shielded",
            ],
            &["train.best_by=shielded"],
            &["train.shield_margin_weight=0"],
            &["train.shield_margin=2"],
            &["train.mirror_probability=0.5"],
            &[
                "train.crowd_validation=150",
                "train.best_by=unshielded_and_crowd",
            ],
            &["train.crowd_training=[0,150]"],
            &["train.agent=sac", "train.shield_margin_weight=0"],
            &["train.sac.lr=0.001"],
            &["sim.episode.movers=replayed"],
            &["sim.reward.approach=1"],
            &["sim.reward.approach_distance=2"],
            &["local_map.previous_lag=3"],
        ];
        for sets in cases {
            let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
            let cfg = load(None, &sets).unwrap();
            std::fs::write(&file, cfg.to_toml().unwrap()).unwrap();
            let back = load(Some(&file), &[]).unwrap();
            assert!(
                back == cfg,
                "{sets:?}: the written config.toml loads back otherwise"
            );
        }
        for (name, _) in PROFILES {
            let cfg = load_with_profile(Some(name), None, &[]).unwrap();
            std::fs::write(&file, cfg.to_toml().unwrap()).unwrap();
            let back = load(Some(&file), &[]).unwrap();
            assert!(
                back == cfg,
                "profile {name}: config.toml loads back otherwise"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// `--profile crowd` adds people to the training layouts and the crowd pass to the
    /// validation, picks by both, and changes nothing else.
    #[test]
    fn the_crowd_profile_sets_its_three_keys_and_nothing_else() {
        let base = load(None, &[]).unwrap();
        let crowd = load_with_profile(Some("crowd"), None, &[]).unwrap();
        assert_eq!(crowd.train.crowd_training, [0, 150]);
        assert_eq!(crowd.train.crowd_validation, 150);
        assert_eq!(crowd.train.best_by, nav_agents::BestBy::UnshieldedAndCrowd);
        let mut back = crowd.clone();
        back.train.crowd_training = base.train.crowd_training;
        back.train.crowd_validation = base.train.crowd_validation;
        back.train.best_by = base.train.best_by;
        assert!(back == base, "the crowd profile changed another key");
    }
}
