//! Time to quality of a run folder: the training wall time (`metrics.csv`'s `wall_s`, which
//! counts the validation passes before) at the first validation whose success rate reaches a
//! threshold, with the env and gradient steps by then, and whether every later validation
//! stayed above a floor. Read from `eval.csv` and `metrics.csv`, so it works on any finished or
//! running run, and on kept logs.

use std::path::Path;

use crate::error::{AgentError, Result, io_err};

/// When a run's validation success rate first reached one threshold.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Reached {
    /// The threshold, a fraction.
    pub threshold: f64,
    /// Episodes trained at that validation.
    pub episode: u64,
    /// Training wall time by then, seconds (validation passes before it included).
    pub wall_s: f64,
    /// Environment steps by then.
    pub env_steps: u64,
    /// Gradient steps by then.
    pub grad_steps: u64,
}

/// A run's time to quality under one validation column (shielded `sr` or unshielded
/// `sr_off`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Quality {
    /// `sr`, `sr_off` or `sr_crowd`.
    pub column: String,
    /// One entry per threshold, `None` when no validation reached it.
    pub reached: Vec<(f64, Option<Reached>)>,
    /// The lowest success rate of the validations after the first that reached the highest
    /// threshold (`None` when none reached it or none came after).
    pub min_after_highest: Option<f64>,
    /// Validation passes read.
    pub validations: usize,
}

fn bad(path: &Path, reason: String) -> AgentError {
    AgentError::State {
        path: path.into(),
        reason,
    }
}

/// Reads `run/eval.csv` and `run/metrics.csv`; `column` is `sr`, `sr_off` or `sr_crowd`.
pub fn time_to_quality(run: &Path, column: &str, thresholds: &[f64]) -> Result<Quality> {
    let eval_path = run.join("eval.csv");
    let metrics_path = run.join("metrics.csv");
    let eval = std::fs::read_to_string(&eval_path).map_err(io_err(&eval_path))?;
    let metrics = std::fs::read_to_string(&metrics_path).map_err(io_err(&metrics_path))?;
    let header: Vec<&str> = eval.lines().next().unwrap_or("").split(',').collect();
    let col = header.iter().position(|h| *h == column).ok_or_else(|| {
        bad(
            &eval_path,
            format!("no column `{column}` (header: {})", header.join(",")),
        )
    })?;
    let mut rows: Vec<(u64, f64)> = Vec::new();
    for (i, line) in eval.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let parse = || -> Option<(u64, f64)> {
            Some((f.first()?.parse().ok()?, f.get(col)?.parse().ok()?))
        };
        rows.push(parse().ok_or_else(|| bad(&eval_path, format!("line {} is malformed", i + 1)))?);
    }
    // metrics.csv: `episode` first; `env_steps`, `grad_steps` and `wall_s` found by name (the
    // DQN's and the soft actor-critic's files have different loss columns before them).
    let mheader: Vec<&str> = metrics.lines().next().unwrap_or("").split(',').collect();
    let find = |name: &str| {
        mheader.iter().position(|h| *h == name).ok_or_else(|| {
            bad(
                &metrics_path,
                format!("no column `{name}` (header: {})", mheader.join(",")),
            )
        })
    };
    let (ce, cg, cw) = (find("env_steps")?, find("grad_steps")?, find("wall_s")?);
    let mut at = std::collections::BTreeMap::new();
    for (i, line) in metrics.lines().enumerate().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let parse = || -> Option<(u64, (u64, u64, f64))> {
            Some((
                f.first()?.parse().ok()?,
                (
                    f.get(ce)?.parse().ok()?,
                    f.get(cg)?.parse().ok()?,
                    f.get(cw)?.parse().ok()?,
                ),
            ))
        };
        let (ep, v) =
            parse().ok_or_else(|| bad(&metrics_path, format!("line {} is malformed", i + 1)))?;
        at.insert(ep, v);
    }
    let mut reached = Vec::new();
    for &th in thresholds {
        let hit = rows.iter().find(|r| r.1 >= th - 1e-9).and_then(|&(ep, _)| {
            // A validation after `ep` episodes follows the row of episode ep - 1.
            let &(env_steps, grad_steps, wall_s) = at.get(&ep.checked_sub(1)?)?;
            Some(Reached {
                threshold: th,
                episode: ep,
                wall_s,
                env_steps,
                grad_steps,
            })
        });
        reached.push((th, hit));
    }
    let highest = thresholds.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min_after_highest = rows
        .iter()
        .position(|r| r.1 >= highest - 1e-9)
        .and_then(|i| rows[i + 1..].iter().map(|r| r.1).reduce(f64::min));
    Ok(Quality {
        column: column.into(),
        reached,
        min_after_highest,
        validations: rows.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_validation_at_a_threshold_gives_the_time_before_it() {
        let dir = std::env::temp_dir().join(format!("nav-quality-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("eval.csv"),
            "episode,n,sr,cr,timeout,mean_return,mean_length,best,sr_off,cr_off,timeout_off\n\
             2,100,0.5,0,0.5,1,1,true,0.4,0,0.6\n\
             4,100,0.92,0,0.08,1,1,true,0.8,0,0.2\n\
             6,100,0.96,0,0.04,1,1,true,0.9,0,0.1\n\
             8,100,0.94,0,0.06,1,1,false,0.91,0,0.09\n",
        )
        .unwrap();
        let mut m = String::from(
            "episode,layout,return,length,outcome,r_dist,r_col,r_smooth,r_terminal,epsilon,loss,env_steps,grad_steps,wall_s\n",
        );
        for ep in 0..8 {
            m.push_str(&format!(
                "{ep},0,0,1,success,0,0,0,0,1,,{},{},{}.5\n",
                100 * (ep + 1),
                25 * (ep + 1),
                10 * (ep + 1)
            ));
        }
        std::fs::write(dir.join("metrics.csv"), m).unwrap();
        let q = time_to_quality(&dir, "sr", &[0.9, 0.95]).unwrap();
        assert_eq!(q.validations, 4);
        let r90 = q.reached[0].1.clone().unwrap();
        assert_eq!(
            (r90.episode, r90.wall_s, r90.env_steps, r90.grad_steps),
            (4, 40.5, 400, 100)
        );
        let r95 = q.reached[1].1.clone().unwrap();
        assert_eq!((r95.episode, r95.wall_s), (6, 60.5));
        assert_eq!(q.min_after_highest, Some(0.94));
        let off = time_to_quality(&dir, "sr_off", &[0.9, 0.95]).unwrap();
        assert_eq!(off.reached[0].1.as_ref().unwrap().episode, 6);
        assert!(off.reached[1].1.is_none());
        assert_eq!(off.min_after_highest, None);
        let e = time_to_quality(&dir, "nope", &[0.9])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no column `nope`"), "{e}");
        std::fs::write(dir.join("eval.csv"), "episode,n,sr\n4,100,x\n").unwrap();
        let e = time_to_quality(&dir, "sr", &[0.9]).unwrap_err().to_string();
        assert!(e.contains("line 2 is malformed"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_soft_actor_critics_run_is_read_by_its_own_headers() {
        use crate::train::sac::{SAC_EVAL_HEADER, SAC_METRICS_HEADER};
        let dir = std::env::temp_dir().join(format!("nav-quality-sac-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("eval.csv"),
            format!("{SAC_EVAL_HEADER}\n2,100,0.5,0.1,0.4,1,true\n4,100,0.93,0.02,0.05,2,true\n"),
        )
        .unwrap();
        let mut m = format!("{SAC_METRICS_HEADER}\n");
        for ep in 0..4 {
            m.push_str(&format!(
                "{ep},0,0,1,success,0.1,0.5,-1,{},{},{}.25\n",
                100 * (ep + 1),
                25 * (ep + 1),
                10 * (ep + 1)
            ));
        }
        std::fs::write(dir.join("metrics.csv"), m).unwrap();
        let q = time_to_quality(&dir, "sr_off", &[0.9]).unwrap();
        let r = q.reached[0].1.clone().unwrap();
        assert_eq!(
            (r.episode, r.wall_s, r.env_steps, r.grad_steps),
            (4, 40.25, 400, 100)
        );
        // A metrics file without the step columns is named, not misread.
        std::fs::write(dir.join("metrics.csv"), "episode,return\n0,1\n").unwrap();
        let e = time_to_quality(&dir, "sr_off", &[0.9])
            .unwrap_err()
            .to_string();
        assert!(e.contains("no column `env_steps`"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
