#!/usr/bin/env bash
# Runs nav-cnn's tests on emulated CPUs without AVX-512 (Haswell: AVX2 + FMA) and without AVX
# (Nehalem: SSE4 only), so every runtime-dispatched kernel path runs on a CPU that has only its
# own instructions: a kernel that used an instruction of a higher level would die with SIGILL.
# Needs qemu-user (`apt-get install qemu-user`); optional, not part of CI (about 2 minutes).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bins=$(cargo test --release -p nav-cnn --no-run --message-format=json 2>/dev/null \
  | python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["profile"]["test"]:
        print(m["executable"])')
for cpu in Haswell Nehalem; do
  echo "== qemu -cpu $cpu"
  qemu-x86_64 -cpu "$cpu" target/release/nav model info | tail -1
  for b in $bins; do
    qemu-x86_64 -cpu "$cpu" "$b" --quiet
  done
done
