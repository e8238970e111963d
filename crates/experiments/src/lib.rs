//! `nav-experiments`: what turns episodes into the paper's tables and figures. Metrics with
//! 95% confidence intervals, paired t-tests and the two-sample Kolmogorov-Smirnov test (the
//! distributions from `statrs`, not hand-rolled), and SVG plots drawn with `plotters`.
//! Method-agnostic: it reads `nav_sim::EpisodeRecord`s, whichever policy produced them.
//!
//! # Quick start
//!
//! ```
//! use nav_experiments::config::Config;
//! use nav_experiments::eval::{Method, measure, run_method};
//! let cfg = Config::embedded_default()?; // what `nav` runs with
//! let spec = nav_sim::ScenarioSpec::load("office")?;
//! let recs = run_method(Method::Astar, None, &cfg, &spec, &[0, 1])?;
//! let (_, summary) = measure(&recs, &cfg);
//! assert_eq!(summary.n, 2); // SR, CR, APL, SPL, PL... with 95 % intervals
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! More in `crates/experiments/examples/` (`one_unit`: a method on a family's test layouts).

pub mod config;
pub mod error;

/// The README's Rust snippets ("Use the crates from your own code"), compiled and run as
/// doctests so they cannot rot.
#[cfg(doctest)]
#[doc = include_str!("../../../README.md")]
pub struct ReadmeSnippets;
pub mod eval;
pub mod metrics;
pub mod plot;
pub mod runner;
pub mod suite;

pub use metrics::{
    EpisodeMetrics, Estimate, Failure, Summary, episode_metrics, estimate, ks_exact_p,
    ks_two_sample, paired_t_test, summarize,
};
