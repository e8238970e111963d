//! Builds the paper's multi-scale Q-network, runs one forward pass on a synthetic local map,
//! saves it as a safetensors checkpoint and loads it back.
//!
//! `cargo run --release -p nav-cnn --example q_values`

use nav_cnn::{ModelConfig, Network, checkpoint};

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let cfg = ModelConfig::paper();
    let mut net = Network::new(&cfg, 42)?;
    println!("{} parameters, input {:?}", net.param_count(), cfg.input);
    // A 4 x 64 x 64 local map with a straight wall 1 m from the centre in the occupancy channel.
    let [c, h, w] = cfg.input;
    let mut map = vec![0.0f32; c * h * w];
    for row in 0..h {
        map[row * w + w / 2 + 10] = 1.0;
    }
    let q = net.infer(&map, &[], 1).to_vec();
    let best = (0..q.len()).fold(0, |b, a| if q[a] > q[b] { a } else { b });
    println!("Q-values {q:.3?}; greedy action {best}");
    let path = std::env::temp_dir().join(format!(
        "nav-cnn-example-{}.safetensors",
        std::process::id()
    ));
    checkpoint::save(&net, &path, &[])?;
    let mut back = checkpoint::load(&path)?.network;
    assert_eq!(back.infer(&map, &[], 1), q.as_slice());
    println!("saved and reloaded {} (same Q-values)", path.display());
    std::fs::remove_file(&path)?;
    Ok(())
}

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}
