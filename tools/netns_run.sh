#!/usr/bin/env bash
# Runs a command inside a private network namespace whose only interface is loopback, with the
# multicast route LCM needs on it: no LCM datagram can reach any other host (SPEC section 9).
#   tools/netns_run.sh COMMAND [ARGS...]
# As root it uses `unshare -n`; otherwise a user namespace (`unshare -rn`).
set -euo pipefail
if [ "${FFM_IN_NETNS:-}" = 1 ]; then exec "$@"; fi
if [ "$(id -u)" -eq 0 ]; then flags=(--net); else flags=(--net --map-root-user); fi
exec unshare "${flags[@]}" env FFM_IN_NETNS=1 bash -c '
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
  exec "$@"' netns_run "$@"
