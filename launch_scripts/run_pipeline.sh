#!/usr/bin/env bash
# Starts the live skytrack node (`skytrack run`) inside a network namespace.
#
# usage: launch_scripts/run_pipeline.sh --config FILE [--netns NAME | --real-network] [skytrack run options...]
#   e.g. launch_scripts/run_pipeline.sh --config bags/thesis_short/config.yaml --qos reliable
#   local sources instead of DDS input (outputs still on DDS):
#        ... --images 'frames/*.png' --calibration camera.yaml --rate 30
#        ... --v4l2 /dev/video0 --calibration camera.yaml
#        ... --bag bags/thesis_short [--speed 2 | --fast]
source "$(dirname "$0")/lib.sh"
parse_network_args "$@"
[[ " ${REST[*]:-} " == *" --config "* ]] || die "usage: $0 --config FILE [--netns NAME | --real-network] [skytrack run options]"
ensure_netns
exec_bin="$(skytrack_bin)"
in_network "$exec_bin" run "${REST[@]}"
