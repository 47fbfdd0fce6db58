#!/usr/bin/env bash
# Lock-step launches of another commit's code alternated with this checkout's, so both
# see the same phase of the machine (its speed drifts by up to 2x within minutes, and
# separate benches minutes apart differ by more than a change does).
#
# Usage: scripts/launch_ab.sh REV [PAIRS] [-- LAUNCH_OPTIONS...]
#   REV      a commit (e.g. a2faa0e); its tree goes to a temporary worktree, with its own
#            build of the plant's compiled step (~2 min) and its numba kernels compiled
#            once before the launches (~30 s)
#   PAIRS    launch pairs (default 4), the order swapped every pair
#   LAUNCH_OPTIONS are given to both, e.g. -- --set time.actuation_delay_ticks=1
# Each launch: the 12 s collision-handling scenario, one process per node, each in a
# ROS domain of its own (160 + i). Prints per launch its real-time factor and the chain's
# main-thread CPU per tick (launch.json's cpu_ms_per_tick summed over the nodes but the
# recorder), then the medians. The other code runs from its worktree on PYTHONPATH with
# SPACEBOT_NATIVE_LIB at its build, so its message package must be the installed one
# (the same msg_defs).
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
rev=${1:?usage: scripts/launch_ab.sh REV [PAIRS] [-- LAUNCH_OPTIONS...]}
shift
pairs=4
if [ $# -gt 0 ] && [ "$1" != "--" ]; then pairs=$1; shift; fi
[ $# -gt 0 ] && [ "$1" = "--" ] && shift
extra=("$@")
py="$repo/.venv/bin/python"
sb="$repo/.venv/bin/spacebot"
[ -x "$sb" ] || { echo "launch_ab: $sb missing (run make setup)" >&2; exit 1; }
work=$(mktemp -d /tmp/launch_ab.XXXXXX)
wt="$work/tree"
cleanup() { git -C "$repo" worktree remove --force "$wt" 2>/dev/null || true; rm -rf "$work"; }
trap cleanup EXIT
git -C "$repo" worktree add -q --detach "$wt" "$rev"
# (build_native.sh writes into VENV/lib/spacebot and asks VENV/bin/python for the wheels'
# headers: a stand-in VENV whose python runs ours)
mkdir -p "$work/venv/bin"
printf '#!/bin/sh\nexec "%s" "$@"\n' "$py" > "$work/venv/bin/python"
chmod +x "$work/venv/bin/python"
echo "launch_ab: building $rev's compiled step (~2 min)" >&2
bash "$wt/scripts/build_native.sh" "$work/venv" > /dev/null
lib="$work/venv/lib/spacebot/libspacebot_plant.so"
echo "launch_ab: compiling $rev's numba kernels" >&2
PYTHONPATH="$wt/src" SPACEBOT_NATIVE_LIB="$lib" "$sb" sim --config "$wt/config" \
  --scenario "$wt/config/scenarios/collision_handling.yaml" --duration 0.5 --quiet > /dev/null
results="$work/results.txt"
: > "$results"
run() {     # run LABEL I
  local label=$1 i=$2 rd="$work/$1-$2" dom=$((160 + 2 * $2))
  [ "$label" = other ] && dom=$((dom + 1))
  if [ "$label" = other ]; then
    env PYTHONPATH="$wt/src" SPACEBOT_NATIVE_LIB="$lib" ROS_DOMAIN_ID=$dom ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
      "$sb" launch --config "$wt/config" --scenario "$wt/config/scenarios/collision_handling.yaml" \
      --run-dir "$rd" --quiet "${extra[@]}" > /dev/null 2> "$rd.err" || { tail -3 "$rd.err" >&2; return 1; }
  else
    env ROS_DOMAIN_ID=$dom ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
      "$sb" launch --scenario "$repo/config/scenarios/collision_handling.yaml" \
      --run-dir "$rd" --quiet "${extra[@]}" > /dev/null 2> "$rd.err" || { tail -3 "$rd.err" >&2; return 1; }
  fi
  "$py" - "$rd/launch.json" "$label" "$i" >> "$results" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1]))
cpu = sum(v["main_thread"] for n, v in d["cpu_ms_per_tick"].items() if n != "recorder" and v.get("main_thread"))
print(sys.argv[2], sys.argv[3], f"{d['real_time_factor']:.3f}", f"{cpu:.2f}")
EOF
  tail -1 "$results" | awk '{printf "%-5s pair %s: %sx real time, chain main threads %s ms CPU per tick\n", $1, $2, $3, $4}'
}
for i in $(seq 1 "$pairs"); do
  if [ $((i % 2)) -eq 1 ]; then run other "$i"; run this "$i"; else run this "$i"; run other "$i"; fi
done
"$py" - "$results" "$rev" <<'EOF'
import statistics, sys
rows = [l.split() for l in open(sys.argv[1])]
for label, name in (("other", sys.argv[2]), ("this", "this checkout")):
    r = [float(x[2]) for x in rows if x[0] == label]
    c = [float(x[3]) for x in rows if x[0] == label]
    print(f"{name}: median {statistics.median(r):.3f}x ({min(r):.3f}-{max(r):.3f}), "
          f"chain CPU median {statistics.median(c):.2f} ms per tick")
EOF
