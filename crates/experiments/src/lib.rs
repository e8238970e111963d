//! `nav-experiments`: what turns episodes into the paper's tables and figures. Metrics with
//! 95% confidence intervals, paired t-tests and the two-sample Kolmogorov-Smirnov test (the
//! distributions from `statrs`, not hand-rolled), and SVG plots drawn with `plotters`.
//! Method-agnostic: it reads `nav_sim::EpisodeRecord`s, whichever policy produced them.

pub mod barn;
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
    EpisodeMetrics, Estimate, Failure, Summary, episode_metrics, estimate, ks_two_sample,
    paired_t_test, summarize,
};
