#!/usr/bin/env bash
# Removes a network namespace the launch scripts created (default "skytrack").
#
# usage: launch_scripts/netns_down.sh [NAME]
set -euo pipefail
name="${1:-${SKYTRACK_NETNS:-skytrack}}"
if ip netns list | awk '{print $1}' | grep -qx "$name"; then
  ip netns del "$name"
  echo "removed network namespace '$name'"
else
  echo "no network namespace '$name'"
fi
