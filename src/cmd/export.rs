//! `nav export`: a trained policy as an ONNX file (opset 17), for ONNX Runtime and other
//! runtimes (`docs/formats.md`). A Q-network: inputs `map` NCHW and `state`, output `q`. A
//! soft actor-critic's actor: the same inputs, output `command`, its deterministic action
//! (v m/s, ω rad/s) scaled to the robot's limits of the configuration, which must be the ones
//! it was trained under.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use nav_experiments::config::Config;

/// `nav export` arguments.
#[derive(Debug, Args)]
pub struct ExportArgs {
    /// The policy checkpoint (`runs/<name>/best.safetensors`, `policies/cnn-dqn.safetensors`).
    #[arg(long)]
    pub policy: PathBuf,
    /// The ONNX file to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// Writes the ONNX graph of `args.policy` to `args.out`; `cfg` gives a soft actor-critic's
/// robot limits.
pub fn run(args: ExportArgs, cfg: &Config) -> Result<()> {
    let ck = nav_cnn::checkpoint::load(&args.policy)
        .with_context(|| format!("loading {}", args.policy.display()))?;
    let producer = concat!("nav ", env!("CARGO_PKG_VERSION"));
    let net = &ck.network;
    let (bytes, output) = if nav_agents::is_sac_actor(&ck.metadata) {
        nav_experiments::eval::check_observation(&args.policy, &ck.metadata, cfg)?;
        let (scale, offset) = nav_agents::ActionScale::for_robot(&cfg.sim).affine();
        (
            net.to_onnx_squashed_bytes(producer, &scale, &offset),
            format!("command [{}] (v m/s, ω rad/s)", scale.len()),
        )
    } else {
        (
            net.to_onnx_bytes(producer),
            format!("q [{}]", net.output_len()),
        )
    };
    nav_core::write_atomic(&args.out, &bytes)?;
    println!(
        "wrote {} ({} bytes; ONNX opset {}, inputs map {:?}{}, output {output})",
        args.out.display(),
        bytes.len(),
        nav_cnn::onnx::OPSET,
        net.config().input,
        if net.config().aux_inputs > 0 {
            format!(" and state [{}]", net.config().aux_inputs)
        } else {
            String::new()
        },
    );
    Ok(())
}
