//! `nav export`: a trained policy's Q-network as an ONNX file (opset 17; inputs `map` NCHW and
//! `state`, output `q`), for ONNX Runtime and other runtimes (`docs/formats.md`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;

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

/// Writes the ONNX graph of `args.policy` to `args.out`.
pub fn run(args: ExportArgs) -> Result<()> {
    let ck = nav_cnn::checkpoint::load(&args.policy)
        .with_context(|| format!("loading {}", args.policy.display()))?;
    if ck.metadata.get("agent").map(String::as_str) == Some("sac") {
        // Its raw outputs are the Gaussian's means and log standard deviations, not an action:
        // exporting them as `q` would mislead.
        return Err(crate::bad_input(format!(
            "{} is a soft actor-critic's actor: its ONNX export (the mean action) is not built yet",
            args.policy.display()
        )));
    }
    let bytes = ck
        .network
        .to_onnx_bytes(concat!("nav ", env!("CARGO_PKG_VERSION")));
    nav_core::write_atomic(&args.out, &bytes)?;
    println!(
        "wrote {} ({} bytes; ONNX opset {}, inputs map {:?}{}, output q [{}])",
        args.out.display(),
        bytes.len(),
        nav_cnn::onnx::OPSET,
        ck.network.config().input,
        if ck.network.config().aux_inputs > 0 {
            format!(" and state [{}]", ck.network.config().aux_inputs)
        } else {
            String::new()
        },
        ck.network.output_len()
    );
    Ok(())
}
