#!/usr/bin/env bash
# `make demo`: the collision-handling scenario (paper VI.C.2) with the full node suite
# (spacebot launch, one process per node, lock-step over DDS), recorded and analysed;
# the same scenario without reaction in-process (spacebot sim) for comparison.
set -euo pipefail
cd "$(dirname "$0")/.."
run=runs/demo-$(date +%Y%m%d-%H%M%S)
mkdir -p "$run"
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
export ROS_DOMAIN_ID=${ROS_DOMAIN_ID:-$(( ($$ % 90) + 10 ))}
SB=.venv/bin/spacebot
echo "[demo] 1/3 spacebot launch --scenario config/scenarios/collision_handling.yaml (10 nodes, lock-step)"
$SB launch --scenario config/scenarios/collision_handling.yaml --record "$run/bag_reaction" \
    --metrics "$run/metrics_reaction.json" --run-dir "$run/launch" --quiet > "$run/launch.out"
echo "[demo] 2/3 spacebot sim --scenario config/scenarios/collision_handling_no_reaction.yaml"
$SB sim --scenario config/scenarios/collision_handling_no_reaction.yaml --record "$run/bag_no_reaction" \
    --metrics "$run/metrics_no_reaction.json" --quiet
echo "[demo] 3/3 spacebot analyze"
$SB analyze "$run/bag_reaction" --compare "$run/bag_no_reaction" --out "$run/analysis" > /dev/null 2> "$run/analyze.err" \
    || { cat "$run/analyze.err" >&2; exit 1; }
grep '^figures: ' "$run/analyze.err"
sed 's/^/[demo] /' "$run/analysis/summary.txt"
.venv/bin/python - "$run" <<'PY'
import json, sys
L = json.load(open(f"{sys.argv[1]}/launch/launch.json"))
stolen = L.get("steal_share")     # the host's share of the CPUs' time over the run (runner/host.py)
print(f"[demo] node suite: {L['sim_time_s']:.1f} s simulated in {L['run_wall_time_s']:.1f} s (lock-step)"
      + (f"; the host took {100 * stolen:.1f} % of the CPUs' time (steal)" if stolen else ""))
PY
echo "[demo] bags, metrics, per-node logs in $run/"
