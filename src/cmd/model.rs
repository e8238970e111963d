//! `nav model info`: parameter count and FLOPs of a model description.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Subcommand;
use nav_cnn::Network;

use crate::config::{self, Config};

/// `nav model` subcommands.
#[derive(Debug, Subcommand)]
pub enum ModelCommand {
    /// Print the layers, output shapes, parameter count and FLOPs per sample of the model in
    /// CONFIG (a config file overlaid on the default, e.g. `configs/models/mlp.toml`), or of
    /// the configured model.
    Info {
        /// Config file holding a `[model]` table.
        config: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
}

/// Runs a `nav model` subcommand.
pub fn run(cmd: ModelCommand, cfg: &Config, sets: &[String]) -> Result<()> {
    let ModelCommand::Info { config: file, json } = cmd;
    let cfg = match &file {
        Some(f) => config::load(Some(f), sets).map_err(|e| crate::bad_input(format!("{e:#}")))?,
        None => cfg.clone(),
    };
    let net = Network::new(&cfg.model, 0).context("building the model")?;
    let ops = net.op_labels();
    if json {
        let v = serde_json::json!({
            "params": net.param_count(),
            "flops_per_sample": net.flops_per_sample(),
            "outputs": net.output_len(),
            "input": cfg.model.input,
            "aux_inputs": cfg.model.aux_inputs,
            "ops": ops.iter().map(|(l, f)| serde_json::json!({"op": l, "flops": f})).collect::<Vec<_>>(),
        });
        println!("{v}");
        return Ok(());
    }
    println!(
        "input {:?} + {} aux -> {} outputs",
        cfg.model.input,
        cfg.model.aux_inputs,
        net.output_len()
    );
    for (label, flops) in &ops {
        println!("  {label:<44} {:>8.3} MFLOP", *flops as f64 / 1e6);
    }
    println!("parameters: {}", net.param_count());
    println!(
        "FLOPs per sample (forward): {} ({:.2} MFLOP)",
        net.flops_per_sample(),
        net.flops_per_sample() as f64 / 1e6
    );
    println!(
        "kernels on this CPU: {} (NAV_CNN_ISA=scalar|avx2 forces a lower level)",
        nav_cnn::simd::isa().name()
    );
    Ok(())
}
