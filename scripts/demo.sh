#!/usr/bin/env bash
# `make demo`: run the main scenario, record a bag, print a short summary.
set -euo pipefail
cd "$(dirname "$0")/.."
run=runs/demo-$(date +%Y%m%d-%H%M%S)
mkdir -p "$run"
scenario=${DEMO_SCENARIO:-config/scenarios/free_floating.yaml}
echo "[demo] spacebot sim --scenario $scenario --record $run/bag --metrics $run/metrics.json"
.venv/bin/spacebot sim --scenario "$scenario" --record "$run/bag" --metrics "$run/metrics.json" --quiet
.venv/bin/python - "$run/metrics.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
d = m["com_displacement_m"]
print(f"[demo] {m['scenario']}: {m['duration_s']:.1f} s simulated in {m['wall_time_s']:.1f} s "
      f"({m['real_time_factor']:.1f}x real time)")
print(f"[demo] system CoM displacement over the run: {max(abs(x) for x in d):.2e} m "
      "(no external force: must stay below 1e-9 m)")
print(f"[demo] contact episodes: {m['contact_episodes']}, detected: {m['detected']}")
PY
echo "[demo] bag and metrics in $run/"
