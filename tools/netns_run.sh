#!/usr/bin/env bash
# Runs a command inside a private network namespace whose only interface is loopback, with the
# multicast route LCM needs on it: no LCM datagram can reach any other host (SPEC section 9).
#   tools/netns_run.sh COMMAND [ARGS...]
# The namespace is set up by the flight launcher, the one implementation of it:
#   python -m ffm.flight.launcher --netns-exec COMMAND [ARGS...]
# (`unshare --net` as root, `unshare --net --map-root-user` otherwise; inside an FFM_IN_NETNS=1 one, as is.)
set -euo pipefail
exec "${PY:-$(dirname "$0")/../.venv/bin/python}" -m ffm.flight.launcher --netns-exec "$@"
