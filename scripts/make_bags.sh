#!/usr/bin/env bash
# Renders the larger synthetic bags into bags/cache/ (not in git). Each is skipped if present.
# Usage: scripts/make_bags.sh [scene ...]   (default: every scene at its natural length)
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q -p skytrack
scenes=("$@"); [ ${#scenes[@]} -gt 0 ] || scenes=(thesis grid tilt match decoys fullfield)
mkdir -p bags/cache
for s in "${scenes[@]}"; do
  out="bags/cache/$s"
  if [ -f "$out/metadata.yaml" ] && [ -f "$out/config.yaml" ]; then echo "bags/cache/$s exists"; continue; fi
  rm -rf "$out"
  target/release/skytrack synth --scene "$s" --out "$out" --seed 1
done
