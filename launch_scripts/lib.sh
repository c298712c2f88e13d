# Shared by the launch scripts (source it, do not run it).
# Every DDS participant the scripts start runs inside a network namespace (default "skytrack"),
# whose only interface is loopback, unless the user passes --real-network explicitly.

set -euo pipefail

SKYTRACK_NETNS="${SKYTRACK_NETNS:-skytrack}"
SKYTRACK_REAL_NETWORK=0
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

die() { echo "$(basename "$0"): $*" >&2; exit 1; }

# The skytrack binary: $SKYTRACK, else the release build of this checkout, else PATH.
skytrack_bin() {
  if [[ -n "${SKYTRACK:-}" ]]; then echo "$SKYTRACK"
  elif [[ -x "$ROOT/target/release/skytrack" ]]; then echo "$ROOT/target/release/skytrack"
  elif command -v skytrack >/dev/null; then command -v skytrack
  else die "no skytrack binary: run 'cargo build --release -p skytrack' or set SKYTRACK"
  fi
}

# Handles --netns NAME and --real-network; prints the remaining arguments NUL-separated.
# Usage: parse_network_args "$@"; then use "${REST[@]}".
parse_network_args() {
  REST=()
  while [[ $# -gt 0 ]]; do
    case "$1" in
      --netns) [[ $# -ge 2 ]] || die "--netns needs a name"; SKYTRACK_NETNS="$2"; shift 2 ;;
      --real-network) SKYTRACK_REAL_NETWORK=1; shift ;;
      *) REST+=("$1"); shift ;;
    esac
  done
}

# Creates the namespace if it does not exist: loopback up, multicast on, multicast routed to lo.
ensure_netns() {
  [[ "$SKYTRACK_REAL_NETWORK" == 1 ]] && return 0
  [[ $EUID -eq 0 ]] || die "creating network namespace '$SKYTRACK_NETNS' needs root (or pass --real-network)"
  if ! ip netns list | awk '{print $1}' | grep -qx "$SKYTRACK_NETNS"; then
    ip netns add "$SKYTRACK_NETNS"
    ip netns exec "$SKYTRACK_NETNS" ip link set lo up
    ip netns exec "$SKYTRACK_NETNS" ip link set lo multicast on
    ip netns exec "$SKYTRACK_NETNS" ip route add 224.0.0.0/4 dev lo
    echo "created network namespace '$SKYTRACK_NETNS' (loopback only); remove it with launch_scripts/netns_down.sh $SKYTRACK_NETNS" >&2
  fi
}

# Runs a command where DDS may talk: inside the namespace, or, with --real-network, on the
# machine's real interfaces after a loud warning. With IN_NETWORK_EXEC=1 it replaces the
# (sub)shell, so that `( IN_NETWORK_EXEC=1 in_network cmd ) &` leaves cmd's own pid in $!.
in_network() {
  local run=()
  [[ "${IN_NETWORK_EXEC:-0}" == 1 ]] && run=(exec)
  if [[ "$SKYTRACK_REAL_NETWORK" == 1 ]]; then
    echo "################################################################################" >&2
    echo "# WARNING: --real-network: DDS traffic of '$1 ${2:-}' goes onto this machine's"    >&2
    echo "# real network interfaces (domain ${ROS_DOMAIN_ID:-0}); other hosts can see it."   >&2
    echo "################################################################################" >&2
    "${run[@]}" "$@"
  else
    "${run[@]}" ip netns exec "$SKYTRACK_NETNS" env ROS_LOCALHOST_ONLY=1 "$@"
  fi
}
