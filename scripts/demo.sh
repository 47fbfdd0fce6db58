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
$SB analyze "$run/bag_reaction" --compare "$run/bag_no_reaction" --out "$run/analysis" > /dev/null
.venv/bin/python - "$run" <<'PY'
import json, sys
run = sys.argv[1]
r = json.load(open(f"{run}/metrics_reaction.json"))
n = json.load(open(f"{run}/metrics_no_reaction.json"))
L = json.load(open(f"{run}/launch/launch.json"))
def f(x, fmt="{:.3f}"):
    return "n/a" if x is None else fmt.format(x)
print(f"[demo] detected: {r['detected']} after {f(r['detection_delay_s'] and r['detection_delay_s'] * 1e3, '{:.0f}')} ms;"
      f" isolated link: {r['isolated_link']} (true: {r['true_link']}); mode REACTION at {f(r['mode_switch_time_s'])} s")
print(f"[demo] contact with reaction:    {r['contact_episodes']} episode(s), peak {r['peak_contact_force_N']:.1f} N,"
      f" impulse {r['contact_impulse_Ns']:.3f} N s")
print(f"[demo] contact without reaction: {n['contact_episodes']} episode(s), peak {n['peak_contact_force_N']:.1f} N,"
      f" impulse {n['contact_impulse_Ns']:.3f} N s")
def settled(m):
    if m["isolation_error_max_m"] is None:
        return "n/a (the contact ended before detection + 0.25 s)"
    return (f"point error {m['isolation_error_max_m'] * 1e3:.1f} mm max, force error {m['force_error_rms_N']:.2f} N RMS"
            f" over {m['settled_window_s']:.2f} s")
print(f"[demo] settled window (detection + 0.25 s to contact end): with reaction {settled(r)};"
      f" without reaction {settled(n)}")
d = r["com_displacement_m"]
print(f"[demo] CoM moved {sum(x*x for x in d) ** 0.5:.3f} m away; max attitude error {r['max_attitude_error_rad']:.2e} rad;"
      f" false alarms {r['false_alarms']}")
print(f"[demo] node suite: {L['sim_time_s']:.1f} s simulated in {L['run_wall_time_s']:.1f} s (lock-step)")
PY
echo "[demo] bags, metrics, per-node logs in $run/"
