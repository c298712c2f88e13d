#!/usr/bin/env bash
# Starts the split pipeline: one process per stage (`skytrack node <stage>`), talking over DDS
# topics, inside a network namespace (see README.md). Per config (one camera each): undistort
# (exits at once in points mode, where it is not needed), tags and balls; then one fusion node
# over every config's camera. Stops every node on Ctrl-C / SIGTERM, or when one of them fails.
#
# usage: launch_scripts/run_split.sh --config FILE [--config FILE ...] [--cameras A,B] [--stages LIST]
#                                    [--netns NAME | --real-network] [skytrack node options...]
#   --cameras: for a config with a `cameras:` list, the cameras to start detectors for (by name;
#             needed when the list has several); fusion always takes every camera
#   --stages: comma-separated subset of undistort,tags,balls,fusion (default: all), e.g. only
#             the detectors on a second computer: --stages undistort,tags,balls --real-network
#   e.g. launch_scripts/run_split.sh --config bags/thesis_short/config.yaml
source "$(dirname "$0")/lib.sh"
parse_network_args "$@"
configs=()
stages="undistort,tags,balls,fusion"
cameras=""
node_args=()
set -- "${REST[@]}"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --config) [[ $# -ge 2 ]] || die "--config needs a file"; configs+=("$2"); shift 2 ;;
    --stages) [[ $# -ge 2 ]] || die "--stages needs a list"; stages="$2"; shift 2 ;;
    --cameras) [[ $# -ge 2 ]] || die "--cameras needs a list"; cameras="$2"; shift 2 ;;
    *) node_args+=("$1"); shift ;;
  esac
done
[[ ${#configs[@]} -ge 1 ]] || die "usage: $0 --config FILE [--config FILE ...] [--stages LIST] [--netns NAME | --real-network] [skytrack node options]"
for c in "${configs[@]}"; do [[ -f "$c" ]] || die "config $c not found"; done
IFS=, read -r -a wanted <<< "$stages"
for s in "${wanted[@]}"; do
  case "$s" in undistort|tags|balls|fusion) ;; *) die "unknown stage '$s' in --stages (undistort, tags, balls, fusion)" ;; esac
done
want() { [[ ",$stages," == *",$1,"* ]]; }
ensure_netns
bin="$(skytrack_bin)"

pids=()
stop_all() {
  for p in "${pids[@]}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap 'stop_all; exit 130' INT TERM
trap 'stop_all' EXIT

start() {
  ( IN_NETWORK_EXEC=1 in_network "$bin" node "$@" "${node_args[@]}" ) &
  pids+=("$!")
  echo "run_split: started skytrack node $* (pid $!)" >&2
}

# Fusion first, so the detectors' first observations find their reader.
if want fusion; then
  fusion_args=()
  for c in "${configs[@]}"; do fusion_args+=(--config "$c"); done
  start fusion "${fusion_args[@]}"
fi
IFS=, read -r -a camera_names <<< "$cameras"
for c in "${configs[@]}"; do
  for cam in "${camera_names[@]:-}"; do
    pick=()
    [[ -n "$cam" ]] && pick=(--camera "$cam")
    want undistort && start undistort --config "$c" "${pick[@]}"
    want tags && start tags --config "$c" "${pick[@]}"
    want balls && start balls --config "$c" "${pick[@]}"
  done
done

# Until one node ends: undistort in points mode ends at once with status 0 (nothing to do);
# any other end, or a failure, stops the rest.
while true; do
  if ! wait -n "${pids[@]}"; then
    echo "run_split: a node failed; stopping the others" >&2
    exit 1
  fi
  alive=()
  for p in "${pids[@]}"; do kill -0 "$p" 2>/dev/null && alive+=("$p"); done
  [[ ${#alive[@]} -gt 0 ]] || exit 0
  # A node that exited cleanly is only expected from undistort in points mode; keep going.
  pids=("${alive[@]}")
done
