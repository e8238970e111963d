#!/usr/bin/env bash
# Builds a throwaway crate outside this workspace that depends on nav-sim and nav-baselines (and
# nav-grid, whose config types they take) by path, runs the README's simulator and A* snippets
# (extracted from README.md, so they are the text users read) and checks that each episode
# ends with a reported event. A change
# that only works inside the workspace (a feature unified by a sibling crate, a path into
# ../shared or the repository root) fails here. Used by .ci/run; needs only cargo and python3.
# Shares the workspace's target folder so dependencies are not compiled twice.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/outside/src"
cat > "$tmp/outside/Cargo.toml" <<TOML
[package]
name = "nav-outside-check"
version = "0.0.0"
edition = "2024"
publish = false

[dependencies]
nav-grid = { path = "$root/crates/grid" }
nav-sim = { path = "$root/crates/sim" }
nav-baselines = { path = "$root/crates/baselines" }

[profile.release]
debug = "line-tables-only"
TOML
# The README's simulator and A* snippets: the Rust blocks that step a NavEnv.
python3 - "$root/README.md" "$tmp/outside/src/main.rs" <<'PY'
import re, sys
readme, out = sys.argv[1], sys.argv[2]
blocks = re.findall(r"```rust\n(.*?)```", open(readme).read(), re.S)
want = [b for b in blocks if "NavEnv::new" in b and "nav_experiments" not in b]
if len(want) != 2:
    sys.exit(f"expected the simulator and A* snippets in {readme}, found {len(want)} blocks")
parts = []
for b in want:
    # rustdoc's hidden lines (`# ...`) are part of the program.
    lines = [l[2:] if l.startswith("# ") else l for l in b.splitlines()]
    body = "\n".join(lines).rstrip()
    # Each doctest's last expression, `Ok::<(), E>(())`, ends its closure.
    parts.append("    (|| -> Result<(), Box<dyn std::error::Error>> {\n" + body + "\n    })()?;\n")
open(out, "w").write(
    "fn main() -> Result<(), Box<dyn std::error::Error>> {\n" + "".join(parts) + "    Ok(())\n}\n"
)
PY
cd "$tmp/outside"
# The workspace's lock file: the same dependency versions, so the shared target folder's
# artifacts serve both builds and neither rebuilds the other's.
cp "$root/Cargo.lock" Cargo.lock
out="$(CARGO_TARGET_DIR="$root/target" cargo run --release --quiet)"
echo "$out"
for who in "random policy" "A\\*"; do
  if ! grep -Eq "^$who: (Success|Collision|Timeout)" <<<"$out"; then
    echo "outside-workspace check: the $who snippet did not report an event" >&2
    exit 1
  fi
done
echo "outside-workspace check: ok"
