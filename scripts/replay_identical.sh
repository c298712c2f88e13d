#!/usr/bin/env bash
# Shows that a change left replay's output alone: replays the bundled bag and the cached synthetic
# bags (bags/cache, rendered by scripts/make_bags.sh's scenes with the BASELINE binary, so both
# sides read the same input) with a baseline build and with this checkout's build, and compares
# the output files byte for byte.
#
# Usage: scripts/replay_identical.sh BASELINE_REV [scene ...]
#   BASELINE_REV  a commit to compare against (built in target/replay-identical/baseline, a git
#                 worktree with its own target directory), or a path to a built skytrack binary
#   scene         synthetic scenes to render and compare (default: thesis grid tilt match decoys
#                 fullfield); each is rendered once into bags/cache/ and reused
#   FRAMES=N      (environment) render only N frames of each scene, into target/replay-identical/
# Exit status 0 only when every output is identical. Needs the set-up of scripts/setup.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
[ $# -ge 1 ] || { echo "usage: $0 BASELINE_REV [scene ...]" >&2; exit 2; }
baseline_rev="$1"; shift
scenes=("$@"); [ ${#scenes[@]} -gt 0 ] || scenes=(thesis grid tilt match decoys fullfield)
work=target/replay-identical
mkdir -p "$work"

if [ -x "$baseline_rev" ] && [ -f "$baseline_rev" ]; then
  baseline_bin="$baseline_rev"
else
  tree="$work/baseline"
  if [ ! -d "$tree" ]; then
    git worktree add --detach "$tree" "$baseline_rev" >/dev/null
  else
    git -C "$tree" checkout -q --detach "$baseline_rev"
  fi
  echo "== building the baseline ($(git -C "$tree" rev-parse --short HEAD))"
  (cd "$tree" && cargo build --release --locked -q -p skytrack)
  baseline_bin="$tree/target/release/skytrack"
fi
echo "== building this checkout ($(git rev-parse --short HEAD)$(git diff --quiet || echo ', with uncommitted changes'))"
cargo build --release --locked -q -p skytrack
current_bin=target/release/skytrack

inputs=(bags/thesis_short)
cache=bags/cache; [ -n "${FRAMES:-}" ] && cache="$work/bags_f$FRAMES"
mkdir -p "$cache"
for s in "${scenes[@]}"; do
  bag="$cache/$s"
  if [ ! -f "$bag/metadata.yaml" ] || [ ! -f "$bag/config.yaml" ]; then
    rm -rf "$bag"
    echo "== rendering $bag with the baseline"
    "$baseline_bin" synth --scene "$s" --out "$bag" --seed 1 ${FRAMES:+--frames "$FRAMES"} >/dev/null
  fi
  inputs+=("$bag")
done

failed=0
for bag in "${inputs[@]}"; do
  name=$(basename "$bag")
  config="$bag/config.yaml"
  [ -f "$bag/config_cameras.yaml" ] && config="$bag/config_cameras.yaml"
  for side in baseline current; do
    bin=$baseline_bin; [ $side = current ] && bin=$current_bin
    rm -f "$work/$name.$side.mcap"
    "$bin" replay --config "$config" --input "$bag" --output "$work/$name.$side.mcap" >/dev/null 2>"$work/$name.$side.log"
  done
  if cmp -s "$work/$name.baseline.mcap" "$work/$name.current.mcap"; then
    echo "identical  $name ($(stat -c %s "$work/$name.current.mcap") bytes)"
  else
    echo "DIFFERENT  $name: $work/$name.baseline.mcap vs $work/$name.current.mcap"
    failed=1
  fi
done
exit $failed
