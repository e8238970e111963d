//! Writes a small file atomically and prints its FNV-1a fingerprint.
//! `cargo run --release -p nav-core --example atomic_write -- /tmp/out.txt`

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::env::temp_dir().join("nav-core-example.txt"));
    let text = "seed = 42\n";
    nav_core::write_atomic(&path, text.as_bytes())?;
    println!(
        "wrote {} (fnv1a {:016x})",
        path.display(),
        nav_core::fnv1a(text)
    );
    Ok(())
}
