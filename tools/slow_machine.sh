#!/usr/bin/env bash
# Run a command as on a machine 5x slower: in a cgroup (v1 cpu controller) capped at
# QUOTA_US of CPU time per 100 ms period (default 40000: 0.4 of one core, a fifth of
# this 2-core machine). Needs root. The cgroup is removed afterwards.
#
#   tools/slow_machine.sh [--quota-us N] -- CMD [ARGS...]
set -euo pipefail
quota=40000
if [ "${1:-}" = "--quota-us" ]; then quota=$2; shift 2; fi
[ "${1:-}" = "--" ] && shift
[ $# -gt 0 ] || { echo "usage: $0 [--quota-us N] -- CMD [ARGS...]" >&2; exit 2; }
base=/sys/fs/cgroup/cpu
[ -w "$base" ] || { echo "$0: needs root and the cgroup v1 cpu controller at $base" >&2; exit 2; }
group="$base/wmr_slow_$$"
mkdir "$group"
cleanup() {
  # move anything left back to the root group, then remove ours
  if [ -f "$group/tasks" ]; then
    while read -r pid; do echo "$pid" > "$base/tasks" 2>/dev/null || true; done < "$group/tasks"
    rmdir "$group" 2>/dev/null || true
  fi
}
trap cleanup EXIT
echo 100000 > "$group/cpu.cfs_period_us"
echo "$quota" > "$group/cpu.cfs_quota_us"
echo "slow_machine: ${quota} us of CPU per 100000 us ($(awk "BEGIN{print $quota/100000}") of a core)" >&2
# the command runs in a child shell that joins the group first; its children inherit it
bash -c 'echo $$ > "$1/tasks"; shift; exec "$@"' _ "$group" "$@"
