#!/usr/bin/env bash
# The composed pipeline on one bag: starts `skytrack run` with the bag's config.yaml, plays the
# bag's camera topics into it, then stops the node and prints both summaries. Everything runs in
# one network namespace.
#
# usage: launch_scripts/demo.sh BAG [--rate R] [--netns NAME | --real-network]
#   e.g. launch_scripts/demo.sh bags/thesis_short --rate 0.5
source "$(dirname "$0")/lib.sh"
parse_network_args "$@"
[[ ${#REST[@]} -ge 1 ]] || die "usage: $0 BAG [--rate R] [--netns NAME | --real-network]"
bag="${REST[0]}"
play_args=("${REST[@]:1}")
config="$bag/config.yaml"
[[ -f "$config" ]] || die "$config not found: the demo needs a bag with its skytrack config (skytrack synth writes one)"
ensure_netns
bin="$(skytrack_bin)"
image_topic="$(awk '/image_topic:/ {print $2; exit}' "$config")"
info_topic="$(awk '/info_topic:/ {print $2; exit}' "$config")"
( IN_NETWORK_EXEC=1 in_network "$bin" run --config "$config" ) &
node=$!
trap 'kill -TERM $node 2>/dev/null || true' EXIT
in_network "$bin" play "$bag" --delay 2 \
  --topics "${image_topic:-/camera/image_raw},${image_topic:-/camera/image_raw}/compressed,${info_topic:-/camera/camera_info}" \
  "${play_args[@]}"
sleep 1
kill -TERM "$node"
wait "$node"
trap - EXIT
