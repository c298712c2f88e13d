#!/usr/bin/env bash
# The main job on the bundled example: replays bags/thesis_short (8 frames of the thesis set-up,
# 2048x1536, JPEG-compressed, with exact ground truth) through skytrack and prints what it tracked.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup.sh
cargo build --release --locked -q -p skytrack
out="${1:-target/example/thesis_short.mcap}"
mkdir -p "$(dirname "$out")"
rm -f "$out"
target/release/skytrack replay --config bags/thesis_short/config.yaml --input bags/thesis_short --output "$out"
target/release/skytrack bag info "$out"
# Score the output against the bag's exact ground truth.
target/release/skytrack eval --input "$out"
