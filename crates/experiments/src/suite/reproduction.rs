//! `docs/reproduction.md`: the paper claim by claim, the paper's figure beside ours under
//! `--profile paper` and under the default, with a verdict computed from the committed result
//! files (never typed), so the page cannot drift from them: `nav reproduction` writes it and a
//! test regenerates it from the committed folders.
//!
//! The paper's figures come from [`CLAIMS`], each checked against `shared/paper.md` by a test.
//! A claim holds under a profile when our measurement is not worse than the paper's figure
//! beyond our 95 % interval (for a figure of the proposed method), or when the comparison the
//! paper reports comes out the same way, significant where the paper says so (for a
//! comparison between methods).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{ExpError, Result, io};

/// Where the committed results of each profile are, relative to the repository root.
#[derive(Debug, Clone)]
pub struct Sources {
    /// The paper profile's protocol folder (compare, ablation, generalize, convergence,
    /// interpret).
    pub paper: PathBuf,
    /// The default's protocol folder (compare, ablation, convergence, interpret).
    pub default: PathBuf,
    /// The default's Table 3 folder (`generalize`), when newer than the protocol folder's.
    pub default_generalize: PathBuf,
}

impl Default for Sources {
    fn default() -> Self {
        Self {
            paper: "docs/results/2026-12-21-protocol-paper".into(),
            default: "docs/results/2026-12-15-protocol-default".into(),
            default_generalize: "docs/results/generalize".into(),
        }
    }
}

/// How a claim is read from our results.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Check {
    /// A figure of the proposed method, higher is better: `(experiment, row, metric)`, held
    /// when mean + CI ≥ the paper's figure. Rates are fractions in the file, % in the page.
    AtLeast(&'static str, &'static str, &'static str),
    /// A figure of the proposed method, lower is better (a rate or a latency, ms).
    AtMost(&'static str, &'static str, &'static str),
    /// Table 1: the proposed method's SR above this baseline's, Holm-corrected McNemar p < 0.05.
    Beats(&'static str),
    /// Table 2: the full framework's SR above this variant's, Holm-corrected McNemar p < 0.05.
    FullBeats(&'static str),
    /// Table 2: the variant's MAVV above the full framework's (intervals apart where given).
    MavvAboveFull(&'static str),
    /// Table 2: the full framework has the highest SR and the lowest MAVV of the paper's three.
    FullBest,
    /// Figure 2: the CNN-DQN's steady reference return above the standard DQN's, the 95 %
    /// intervals over seeds apart.
    ConvergesHigher,
    /// Figure 2: the KS test on the per-seed steady returns gives p < 0.01.
    KsBelow,
    /// Figure 3: statement `i` of `interpret`'s claims.
    Interpret(usize),
}

/// One claim of the paper.
#[derive(Debug, Clone, Copy)]
pub struct Claim {
    /// Where in the paper.
    pub source: &'static str,
    /// What the paper says, in a few words.
    pub what: &'static str,
    /// The paper's figure, quoted from `shared/paper.md` (a test checks every number).
    pub paper: &'static str,
    /// The paper's figure the verdict compares against (in `paper`; % for rates, ms, (rad/s)²).
    pub threshold: f64,
    check: Check,
}

/// The claims of `shared/paper.md`, in the paper's order.
pub const CLAIMS: [Claim; 18] = [
    Claim {
        source: "Table 1",
        what: "CNN-DQN success rate",
        paper: "93.8 ± 2.5 %",
        threshold: 93.8,
        check: Check::AtLeast("compare", "CNN-DQN (proposed)", "sr"),
    },
    Claim {
        source: "Table 1",
        what: "CNN-DQN collision rate",
        paper: "4.1 ± 1.2 %",
        threshold: 4.1,
        check: Check::AtMost("compare", "CNN-DQN (proposed)", "cr"),
    },
    Claim {
        source: "Table 1",
        what: "CNN-DQN beats A* (p < 0.05)",
        paper: "93.8 against 78.4 ± 4.1 %",
        threshold: 78.4,
        check: Check::Beats("A*"),
    },
    Claim {
        source: "Table 1",
        what: "CNN-DQN beats DWA (p < 0.05)",
        paper: "93.8 against 82.1 ± 3.6 %",
        threshold: 82.1,
        check: Check::Beats("DWA"),
    },
    Claim {
        source: "Table 1",
        what: "CNN-DQN beats the standard DQN (p < 0.05)",
        paper: "93.8 against 75.6 ± 5.2 %",
        threshold: 75.6,
        check: Check::Beats("Standard DQN"),
    },
    Claim {
        source: "Table 2",
        what: "without the CNN (Model A) success drops",
        paper: "81.2 ± 3.8 % against 93.8 %",
        threshold: 81.2,
        check: Check::FullBeats("Model A (MLP, composite reward)"),
    },
    Claim {
        source: "Table 2",
        what: "without R_smooth (Model B) MAVV rises",
        paper: "1.84 ± 0.3 against 0.62 ± 0.1 (rad/s)²",
        threshold: 1.84,
        check: Check::MavvAboveFull("Model B (CNN, no R_smooth)"),
    },
    Claim {
        source: "Table 2",
        what: "the full framework has the best SR and the lowest MAVV of the three",
        paper: "93.8 %, 0.62 ± 0.1 (rad/s)²",
        threshold: 93.8,
        check: Check::FullBest,
    },
    Claim {
        source: "Table 3",
        what: "static office, zero-shot",
        paper: "95.2 ± 1.8 %",
        threshold: 95.2,
        check: Check::AtLeast("generalize", "Static office", "sr"),
    },
    Claim {
        source: "Table 3",
        what: "dynamic factory, zero-shot",
        paper: "89.7 ± 3.1 %",
        threshold: 89.7,
        check: Check::AtLeast("generalize", "Dynamic factory", "sr"),
    },
    Claim {
        source: "Table 3",
        what: "crowded mall, zero-shot",
        paper: "84.5 ± 4.2 %",
        threshold: 84.5,
        check: Check::AtLeast("generalize", "Crowded mall", "sr"),
    },
    Claim {
        source: "Figure 2",
        what: "the CNN-DQN converges to a higher return than the standard DQN",
        paper: "plateau near episode 800",
        threshold: 800.0,
        check: Check::ConvergesHigher,
    },
    Claim {
        source: "Figure 2",
        what: "the difference is significant (KS test)",
        paper: "p < 0.01",
        threshold: 0.01,
        check: Check::KsBelow,
    },
    Claim {
        source: "Figure 3",
        what: "3x3 activation rises at 0.6-1.0 m",
        paper: "0.6 to 1.0 m",
        threshold: 0.6,
        check: Check::Interpret(0),
    },
    Claim {
        source: "Figure 3",
        what: "5x5 activation plateaus beyond 1.5 m",
        paper: "exceeding 1.5 m",
        threshold: 1.5,
        check: Check::Interpret(1),
    },
    Claim {
        source: "Figure 3",
        what: "both drop to near zero below 0.5 m",
        paper: "below 0.5 m",
        threshold: 0.5,
        check: Check::Interpret(2),
    },
    Claim {
        source: "Section 4.2",
        what: "planning latency (real time: under 50 ms)",
        paper: "25 ± 3 ms, within the 50 ms threshold",
        threshold: 50.0,
        check: Check::AtMost("compare", "CNN-DQN (proposed)", "pl_ms"),
    },
    Claim {
        source: "Abstract, Table 2",
        what: "MAVV of the proposed method",
        paper: "0.62 ± 0.1 (rad/s)²",
        threshold: 0.62,
        check: Check::AtMost("compare", "CNN-DQN (proposed)", "mavv"),
    },
];

/// One profile's committed results: the folders each experiment is read from.
struct Profile<'a> {
    name: &'static str,
    root: &'a Path,
    dir: &'a Path,
    generalize: &'a Path,
}

/// What a claim came to under one profile.
struct Reading {
    text: String,
    holds: Option<bool>,
}

fn missing(text: &str) -> Reading {
    Reading {
        text: text.into(),
        holds: None,
    }
}

impl Profile<'_> {
    fn folder(&self, experiment: &str) -> PathBuf {
        if experiment == "generalize" {
            self.root.join(self.generalize)
        } else {
            self.root.join(self.dir).join(experiment)
        }
    }

    /// `results.json` of an experiment, or `None` when the folder has none.
    fn results(&self, experiment: &str) -> Result<Option<Value>> {
        let path = self.folder(experiment).join("results.json");
        if !path.is_file() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|e| ExpError::Format {
                path,
                reason: e.to_string(),
            })
    }

    /// The commit an experiment's folder names (`experiment.json`, or for a table assembled
    /// by hand the "Binary <commit>" its `table.md` names).
    fn commit(&self, experiment: &str) -> Result<String> {
        let path = self.folder(experiment).join("experiment.json");
        if !path.is_file() {
            let table = self.folder(experiment).join("table.md");
            let text = std::fs::read_to_string(&table).map_err(io(&table))?;
            return Ok(text
                .split("Binary ")
                .nth(1)
                .and_then(|t| t.split(|c: char| !c.is_ascii_hexdigit()).next())
                .filter(|c| !c.is_empty())
                .unwrap_or("?")
                .to_string());
        }
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        let v: Value = serde_json::from_str(&text).map_err(|e| ExpError::Format {
            path: path.clone(),
            reason: e.to_string(),
        })?;
        Ok(v["commit"].as_str().unwrap_or("?").to_string())
    }

    /// A row of an experiment's Markdown table (`table.md`), by its first cell, as cells.
    fn table_row(&self, experiment: &str, first: &str) -> Result<Option<Vec<String>>> {
        let path = self.folder(experiment).join("table.md");
        let text = std::fs::read_to_string(&path).map_err(io(&path))?;
        Ok(text.lines().find_map(|l| {
            let cells: Vec<String> = l
                .trim()
                .trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect();
            cells
                .first()
                .is_some_and(|c| c.starts_with(first))
                .then_some(cells)
        }))
    }

    fn read(&self, claim: &Claim) -> Result<Reading> {
        let pct = |m: &Value| m["mean"].as_f64().map(|x| 100.0 * x);
        Ok(match claim.check {
            Check::AtLeast(exp, row, metric) | Check::AtMost(exp, row, metric) => {
                let Some(r) = self.results(exp)? else {
                    return Ok(missing("not in the committed results"));
                };
                let m = if exp == "generalize" {
                    &r[row][metric]
                } else {
                    &r[row]["summary"][metric]
                };
                let scale = if matches!(metric, "sr" | "cr") {
                    100.0
                } else {
                    1.0
                };
                let (Some(mean), Some(ci)) = (m["mean"].as_f64(), m["ci95"].as_f64()) else {
                    return Ok(missing("not in the committed results"));
                };
                let (mean, ci) = (mean * scale, ci * scale);
                let holds = if matches!(claim.check, Check::AtLeast(..)) {
                    mean + ci >= claim.threshold
                } else {
                    mean - ci <= claim.threshold
                };
                let text = match metric {
                    "sr" | "cr" => format!("{mean:.1} ± {ci:.1} %"),
                    "pl_ms" => format!("{mean:.3} ± {ci:.3} ms"),
                    _ => format!("{mean:.3} ± {ci:.3}"),
                };
                Reading {
                    text,
                    holds: Some(holds),
                }
            }
            Check::Beats(baseline) => match self.results("compare")? {
                Some(r) => paired_sr(&r, "CNN-DQN (proposed)", baseline, false),
                None => missing("not in the committed results"),
            },
            Check::FullBeats(variant) => match self.results("ablation")? {
                Some(r) => paired_sr(&r, "Full framework", variant, true),
                None => {
                    // The table's columns: variant, validation, env steps, wall, test SR, ..., and
                    // the McNemar cell "a / b, p = x" last.
                    let (Some(v), Some(full)) = (
                        self.table_row("ablation", variant)?,
                        self.table_row("ablation", "Full framework")?,
                    ) else {
                        return Ok(missing("not in the committed results"));
                    };
                    let sr = |cells: &[String]| leading_number(&cells[4]);
                    let p = v
                        .last()
                        .and_then(|c| c.split("p = ").nth(1))
                        .and_then(leading_number)
                        .unwrap_or(1.0);
                    let (Some(vs), Some(fs)) = (sr(&v), sr(&full)) else {
                        return Ok(missing("not in the committed results"));
                    };
                    Reading {
                        text: format!(
                            "{vs:.1} against {fs:.1} %, McNemar p {} (uncorrected)",
                            p_text(p)
                        ),
                        holds: Some(fs > vs && p < 0.05),
                    }
                }
            },
            Check::MavvAboveFull(variant) => match self.results("ablation")? {
                Some(r) => {
                    let m = |row: &str| {
                        let s = &r[row]["summary"]["mavv"];
                        (s["mean"].as_f64(), s["ci95"].as_f64())
                    };
                    let ((Some(vm), Some(vc)), (Some(fm), Some(fc))) =
                        (m(variant), m("Full framework"))
                    else {
                        return Ok(missing("not in the committed results"));
                    };
                    Reading {
                        text: format!("{vm:.3} ± {vc:.3} against {fm:.3} ± {fc:.3}"),
                        holds: Some(vm - vc > fm + fc),
                    }
                }
                None => {
                    let (Some(v), Some(full)) = (
                        self.table_row("ablation", variant)?,
                        self.table_row("ablation", "Full framework")?,
                    ) else {
                        return Ok(missing("not in the committed results"));
                    };
                    let (Some(vm), Some(fm)) = (leading_number(&v[8]), leading_number(&full[8]))
                    else {
                        return Ok(missing("not in the committed results"));
                    };
                    Reading {
                        text: format!("{vm:.3} against {fm:.3} (means; the table has no interval)"),
                        holds: Some(vm > fm),
                    }
                }
            },
            Check::FullBest => {
                let rows = [
                    "Model A (MLP, composite reward)",
                    "Model B (CNN, no R_smooth)",
                ];
                let mut vals = Vec::new();
                for row in ["Full framework", rows[0], rows[1]] {
                    let pair = match self.results("ablation")? {
                        Some(r) => (
                            pct(&r[row]["summary"]["sr"]),
                            r[row]["summary"]["mavv"]["mean"].as_f64(),
                        ),
                        None => match self.table_row("ablation", row)? {
                            Some(c) => (leading_number(&c[4]), leading_number(&c[8])),
                            None => (None, None),
                        },
                    };
                    let (Some(sr), Some(mavv)) = pair else {
                        return Ok(missing("not in the committed results"));
                    };
                    vals.push((sr, mavv));
                }
                let best_sr = vals[1..].iter().all(|v| vals[0].0 >= v.0);
                let low_mavv = vals[1..].iter().all(|v| vals[0].1 <= v.1);
                Reading {
                    text: format!(
                        "SR {:.1} (A {:.1}, B {:.1}) %, MAVV {:.3} (A {:.3}, B {:.3})",
                        vals[0].0, vals[1].0, vals[2].0, vals[0].1, vals[1].1, vals[2].1
                    ),
                    holds: Some(best_sr && low_mavv),
                }
            }
            Check::ConvergesHigher | Check::KsBelow => {
                let Some(r) = self.results("convergence")? else {
                    return Ok(missing("not in the committed results"));
                };
                let steady = |k: &str| {
                    let v: Vec<f64> = r["steady_reference_return"][k]
                        .as_array()
                        .map(|a| a.iter().filter_map(Value::as_f64).collect())
                        .unwrap_or_default();
                    (!v.is_empty()).then(|| crate::metrics::estimate(&v))
                };
                let seeds = r["seeds"].as_u64().unwrap_or(0);
                if claim.check == Check::KsBelow {
                    let (Some(d), Some(p)) = (r["ks_d"].as_f64(), r["ks_p"].as_f64()) else {
                        return Ok(missing("not in the committed results"));
                    };
                    Reading {
                        text: format!("D = {d:.3}, p {} ({seeds} seeds each)", p_text(p)),
                        holds: Some(p < claim.threshold),
                    }
                } else {
                    let (Some(ours), Some(theirs)) = (steady("proposed"), steady("standard"))
                    else {
                        return Ok(missing("not in the committed results"));
                    };
                    Reading {
                        text: format!(
                            "steady return {:.2} ± {:.2} against {:.2} ± {:.2} ({seeds} seeds each)",
                            ours.mean, ours.ci95, theirs.mean, theirs.ci95
                        ),
                        holds: Some(ours.mean - ours.ci95 > theirs.mean + theirs.ci95),
                    }
                }
            }
            Check::Interpret(i) => {
                let Some(r) = self.results("interpret")? else {
                    return Ok(missing("not in the committed results"));
                };
                let c = &r["claims"][i];
                let Some(holds) = c["holds"].as_bool() else {
                    return Ok(missing("not in the committed results"));
                };
                Reading {
                    text: c["measured"].as_str().unwrap_or("").to_string(),
                    holds: Some(holds),
                }
            }
        })
    }
}

/// A claim that `ours` beats `theirs` in a table's `results.json`: the two SRs (%) and the
/// Holm-corrected McNemar p of `theirs` against `ours`; held when ours is higher and p < 0.05.
/// `theirs_first` prints `theirs` first (Table 2's rows read variant against full).
fn paired_sr(r: &Value, ours: &str, theirs: &str, theirs_first: bool) -> Reading {
    let pct = |row: &str| r[row]["summary"]["sr"]["mean"].as_f64().map(|x| 100.0 * x);
    let (Some(o), Some(t)) = (pct(ours), pct(theirs)) else {
        return missing("not in the committed results");
    };
    let p = r[theirs]["mcnemar_holm_p"].as_f64().unwrap_or(1.0);
    let (a, b) = if theirs_first { (t, o) } else { (o, t) };
    Reading {
        text: format!("{a:.1} against {b:.1} %, McNemar p {}", p_text(p)),
        holds: Some(o > t && p < 0.05),
    }
}

/// `= 0.1234`, or `< 1e-4`.
fn p_text(p: f64) -> String {
    if p < 1e-4 {
        "< 1e-4".into()
    } else {
        format!("= {p:.4}")
    }
}

/// The number a cell starts with (`"96.0 ± 3.9"` gives 96.0).
fn leading_number(cell: &str) -> Option<f64> {
    let s: String = cell
        .trim()
        .chars()
        .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == '-')
        .collect();
    s.parse().ok()
}

fn verdict(paper: Option<bool>, default: Option<bool>) -> &'static str {
    match (paper, default) {
        (Some(true), Some(true)) => "holds",
        (Some(true), _) => "holds under the paper's settings only",
        (_, Some(true)) => "holds only with the named departures",
        (Some(false), Some(false)) => "does not hold",
        _ => "not measured",
    }
}

fn mark(r: &Reading) -> String {
    match r.holds {
        Some(true) => format!("{} (holds)", r.text),
        Some(false) => format!("{} (does not hold)", r.text),
        None => r.text.clone(),
    }
}

/// The page: one row per claim of [`CLAIMS`], read from the committed folders under `root`.
pub fn reproduction_page(root: &Path, sources: &Sources) -> Result<String> {
    let paper = Profile {
        name: "paper",
        root,
        dir: &sources.paper,
        generalize: &sources.paper.join("generalize"),
    };
    let default = Profile {
        name: "default",
        root,
        dir: &sources.default,
        generalize: &sources.default_generalize,
    };
    let mut s = String::new();
    s.push_str(
        "# The paper, claim by claim\n\n\
         Generated by `nav reproduction` from the committed result folders below; a test \
         regenerates it, so it cannot drift from them. Each row: the paper's figure (quoted from \
         `../shared/paper.md`, checked by a test), ours under `--profile paper` (the paper as \
         written) and under the default (its departures: `docs/reproducing.md`), and the \
         verdict. A figure of the proposed method holds when ours is not worse than the \
         paper's beyond our 95 % interval; a comparison holds when it comes out the same way, \
         with Holm-corrected exact McNemar p < 0.05 where the paper claims significance. \
         Intervals are over the 100 test episodes (Figure 2: over seeds).\n\n",
    );
    s.push_str("| experiment | `--profile paper` | default |\n|---|---|---|\n");
    for exp in [
        "compare",
        "ablation",
        "generalize",
        "convergence",
        "interpret",
    ] {
        let cell = |p: &Profile| -> Result<String> {
            let f = p.folder(exp);
            let rel = f.strip_prefix(root).unwrap_or(&f).display().to_string();
            Ok(format!("`{rel}/` (commit `{}`)", p.commit(exp)?))
        };
        let _ = writeln!(s, "| {exp} | {} | {} |", cell(&paper)?, cell(&default)?);
    }
    s.push_str(
        "\nPedestrians: the default's Table 3 folder uses the social-force model (people who \
         see the robot, 88 in the mall); every other folder the `unaware` model of its time \
         (30 in the mall). Tables 1 and 2 and Figures 2 and 3 of the default predate the \
         current default (`docs/results/README.md` says which results are current).\n\n",
    );
    s.push_str(
        "| claim | the paper | ours, `--profile paper` | ours, default | verdict |\n\
         |---|---|---|---|---|\n",
    );
    let mut counts = [0usize; 3];
    for c in &CLAIMS {
        let (p, d) = (paper.read(c)?, default.read(c)?);
        let v = verdict(p.holds, d.holds);
        match v {
            "holds" => counts[0] += 1,
            "does not hold" => counts[2] += 1,
            _ => counts[1] += 1,
        }
        let _ = writeln!(
            s,
            "| {}: {} | {} | {} | {} | {} |",
            c.source,
            c.what,
            c.paper,
            mark(&p),
            mark(&d),
            v
        );
    }
    let _ = writeln!(
        s,
        "\nOf {} claims: {} hold under both, {} under one of the two, {} under neither.",
        CLAIMS.len(),
        counts[0],
        counts[1],
        counts[2]
    );
    let _ = writeln!(
        s,
        "\nThe results behind each row, with the commands that made them: \
         `docs/results/README.md`. Profiles read: {} and {}.",
        paper.name, default.name
    );
    Ok(s)
}

/// The README's headline table begins after this line.
pub const HEADLINE_BEGIN: &str =
    "<!-- headline table: written by `nav reproduction` from the committed results -->";
/// ... and ends before this one.
pub const HEADLINE_END: &str = "<!-- end of the headline table -->";

/// A JSON file under `root`.
fn json(root: &Path, rel: &str) -> Result<Value> {
    let path = root.join(rel);
    let text = std::fs::read_to_string(&path).map_err(io(&path))?;
    serde_json::from_str(&text).map_err(|e| ExpError::Format {
        path,
        reason: e.to_string(),
    })
}

/// `SR / CR` (%) of a summary object with `sr` and `cr` estimates (fractions).
fn sr_cr(v: &Value) -> Option<(f64, f64)> {
    Some((
        100.0 * v["sr"]["mean"].as_f64()?,
        100.0 * v["cr"]["mean"].as_f64()?,
    ))
}

/// The README's headline table: the committed policy with and without the shield, A*, DWA
/// and MPPI on the warehouse and mall test layouts (`docs/results/headline/`, one `nav eval`
/// folder per cell), BARN (`docs/results/barn/`) and the real ROS maps
/// (`docs/results/generalize/`), SR / CR in %, with the commits the files name.
pub fn headline_table(root: &Path) -> Result<String> {
    let methods = [
        (
            "CNN-DQN, committed policy (shield on)",
            "cnn-dqn",
            "CNN-DQN",
            "",
        ),
        (
            "the network alone (shield off)",
            "cnn-dqn-no-shield",
            "CNN-DQN (no shield)",
            " / no shield",
        ),
        ("A* navigator", "astar", "A*", " / A*"),
        ("DWA", "dwa", "DWA", " / DWA"),
        ("MPPI", "mppi", "MPPI", " / MPPI"),
    ];
    let fmt = |x: Option<(f64, f64)>| match x {
        Some((sr, cr)) => format!("{sr:.0} / {cr:.0}"),
        None => "not measured".into(),
    };
    let maps = json(root, "docs/results/generalize/results.json")?;
    let barn = json(root, "docs/results/barn/results.json")?;
    let mut commits = std::collections::BTreeSet::new();
    let mut s = String::from(
        "| method | warehouse, 100 test layouts | mall, 88 people, zero-shot | BARN, 300 worlds | 13 real building maps, zero-shot (mean SR) |\n|---|---|---|---|---|\n",
    );
    for (label, dir, barn_name, suffix) in methods {
        let mut cells = Vec::new();
        for family in ["warehouse", "mall"] {
            let rel = format!("docs/results/headline/{family}-{dir}");
            let summary = root.join(&rel).join("summary.json");
            cells.push(if summary.is_file() {
                let p = json(root, &format!("{rel}/protocol.json"))?;
                if let Some(c) = p["commit"].as_str() {
                    commits.insert(c.to_string());
                }
                fmt(sr_cr(&json(root, &format!("{rel}/summary.json"))?))
            } else {
                fmt(None)
            });
        }
        let b = &barn[format!("our robot (r = 0.25 m) / {barn_name}")];
        cells.push(match sr_cr(b) {
            Some((sr, cr)) => format!("{sr:.1} / {cr:.1}"),
            None => "not measured".into(),
        });
        // The maps' rows: `map <name>` (the policy) and `map <name><suffix>`.
        let srs: Vec<f64> = maps
            .as_object()
            .map(|o| {
                o.iter()
                    .filter(|(k, _)| {
                        k.starts_with("map ")
                            && match suffix {
                                "" => !k.contains(" / "),
                                sfx => k.ends_with(sfx),
                            }
                    })
                    .filter_map(|(_, v)| v["sr"]["mean"].as_f64())
                    .collect()
            })
            .unwrap_or_default();
        cells.push(if srs.is_empty() {
            "not measured".into()
        } else {
            format!("{:.1}", 100.0 * srs.iter().sum::<f64>() / srs.len() as f64)
        });
        let _ = writeln!(s, "| {label} | {} |", cells.join(" | "));
    }
    for rel in [
        "docs/results/barn/experiment.json",
        "docs/results/generalize/experiment.json",
    ] {
        if let Some(c) = json(root, rel)?["commit"].as_str() {
            commits.insert(c.to_string());
        }
    }
    let _ = writeln!(
        s,
        "\nSR / CR in % (CR: collisions of any kind); social-force pedestrians, Nav2's recoveries for \
         the classic planners. Read by `nav reproduction` from `docs/results/headline/`, \
         `docs/results/barn/` and `docs/results/generalize/` (commits {}); how each was made: \
         `docs/results/README.md`.",
        commits
            .iter()
            .map(|c| format!("`{c}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(s)
}

/// `readme` with its headline block replaced by `table` (an error naming the markers when they
/// are missing).
pub fn with_headline(readme: &str, table: &str) -> Result<String> {
    let (Some(a), Some(b)) = (readme.find(HEADLINE_BEGIN), readme.find(HEADLINE_END)) else {
        return Err(ExpError::Format {
            path: "README.md".into(),
            reason: format!("the markers `{HEADLINE_BEGIN}` and `{HEADLINE_END}` are missing"),
        });
    };
    let start = a + HEADLINE_BEGIN.len();
    Ok(format!(
        "{}\n\n{}\n{}",
        &readme[..start],
        table,
        &readme[b..]
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_threshold_is_in_its_quoted_figure() {
        for c in &CLAIMS {
            let t = format!("{}", c.threshold);
            assert!(c.paper.contains(&t), "{}: {t} not in `{}`", c.what, c.paper);
        }
    }

    #[test]
    fn verdicts_combine_the_two_profiles() {
        assert_eq!(verdict(Some(true), Some(true)), "holds");
        assert_eq!(
            verdict(Some(false), Some(true)),
            "holds only with the named departures"
        );
        assert_eq!(verdict(Some(false), Some(false)), "does not hold");
        assert_eq!(verdict(None, None), "not measured");
        assert_eq!(leading_number("96.0 ± 3.9"), Some(96.0));
        assert_eq!(p_text(0.00001), "< 1e-4");
    }
}
