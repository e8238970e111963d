# Conveniences only: every recipe is a thin call of the `nav` binary or of `.ci/run`,
# so nothing here needs `just` to work (`cargo install just` gives `just`).

# List the recipes.
default:
    @just --list

# The benchmarks with their in-run baselines (`nav bench grid`).
bench:
    cargo run --release -- bench grid

# Criterion benchmarks of the kernels.
criterion:
    cargo bench --workspace

# The test suite, as the README runs it.
test:
    cargo test --workspace --release

# Everything CI runs.
ci:
    bash .ci/run

# Print size, counts and clearance of a map: `just map-info path/to/map.yaml`.
map-info FILE:
    cargo run --release -- map info {{FILE}}
