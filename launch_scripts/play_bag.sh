#!/usr/bin/env bash
# Plays a bag onto DDS (`skytrack play`, like `ros2 bag play`) inside a network namespace.
#
# usage: launch_scripts/play_bag.sh BAG [--rate R] [--loop] [--topics A,B] [--netns NAME | --real-network]
source "$(dirname "$0")/lib.sh"
parse_network_args "$@"
[[ ${#REST[@]} -ge 1 ]] || die "usage: $0 BAG [--rate R] [--loop] [--topics A,B] [--netns NAME | --real-network]"
ensure_netns
exec_bin="$(skytrack_bin)"
in_network "$exec_bin" play "${REST[@]}"
