# Conveniences only: every recipe is a thin call of the `nav` binary or of `.ci/run`,
# so nothing here needs `just` to work (`cargo install just` gives `just`).
# Experiment recipes take a profile: smoke, quick (default) or paper.

# List the recipes.
default:
    @just --list

# Train the CNN-DQN (`nav train`) with the embedded default; extra options go before the
# subcommand: `just train --profile quick`, `just train --profile paper --seed 43`.
train *OPTIONS:
    cargo run --release -- {{OPTIONS}} train

# Table 1: A*, DWA, standard DQN, CNN-DQN.
compare PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} compare

# Table 2: the ablations.
ablation PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} ablation

# Table 3: zero-shot generalisation (and the real ROS maps next to the repository).
generalize PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} generalize --maps ../shared/data/rosmaps

# Figure 2: learning curves over seeds.
convergence PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} convergence

# Figure 3: branch activations against obstacle distance.
interpret PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} interpret

# The BARN benchmark: every method on its 300 worlds (data: NAV_BARN_DATA or ../shared/data/barn).
barn PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} barn

# The crowd benchmark: every method on the mall from empty to 0.5 people per m², under
# social-force and unaware pedestrians (the committed policy; drop --policy to train one).
crowd PROFILE="quick":
    cargo run --release -- --profile {{PROFILE}} crowd --policy policies/cnn-dqn.safetensors

# One Markdown report and HTML page from results/.
report:
    cargo run --release -- report

# The benchmarks with their in-run baselines.
bench:
    cargo run --release -- bench grid
    cargo run --release -- bench cnn
    cargo run --release -- bench sim
    cargo run --release -- bench astar
    cargo run --release -- bench train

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
