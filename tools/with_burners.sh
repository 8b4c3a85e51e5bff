#!/usr/bin/env bash
# Run a command beside N CPU-burning processes (a loaded machine), then stop them by PID.
#
#   tools/with_burners.sh N -- CMD [ARGS...]
# Inside tools/slow_machine.sh the burners share its CPU quota with CMD.
set -uo pipefail
[ $# -ge 3 ] && [ "$2" = "--" ] || { echo "usage: $0 N -- CMD [ARGS...]" >&2; exit 2; }
n=$1
shift 2
pids=()
for _ in $(seq "$n"); do python3 -c 'while True: pass' & pids+=($!); done
stop() { kill "${pids[@]}" 2>/dev/null; wait "${pids[@]}" 2>/dev/null; }
trap stop EXIT
"$@"
