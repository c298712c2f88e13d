#!/usr/bin/env bash
# Replay wall time of two skytrack binaries on the same bags, interleaved in one run (so load
# changes hit both alike): prints "BAG SIDE RUN SECONDS" lines.
#
# Usage: scripts/replay_speed_ab.sh BEFORE_BIN AFTER_BIN BAG [BAG ...]
#   RUNS=N   (environment) runs per side and bag (default 3)
# A bag's config is BAG/config_cameras.yaml when present, else BAG/config.yaml.
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: $0 BEFORE_BIN AFTER_BIN BAG [BAG ...]" >&2; exit 2; }
before=$1; after=$2; shift 2
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
for bag in "$@"; do
  config=$bag/config.yaml; [ -f "$bag/config_cameras.yaml" ] && config=$bag/config_cameras.yaml
  for i in $(seq "${RUNS:-3}"); do
    for side in before after; do
      bin=$before; [ $side = after ] && bin=$after
      rm -f "$out/replay.mcap"
      start=$(date +%s%N)
      "$bin" replay --config "$config" --input "$bag" --output "$out/replay.mcap" >/dev/null 2>&1
      end=$(date +%s%N)
      awk -v b="$(basename "$bag")" -v s="$side" -v i="$i" -v t="$((end - start))" 'BEGIN { printf "%s %s %s %.3f\n", b, s, i, t / 1e9 }'
    done
  done
done
