#!/usr/bin/env bash
# Regenerate the golden bags of test/data/ (issue 6): one contact-free run, one
# observer-validation run, one collision-handling run, recorded by `spacebot sim`.
# Each bag's metadata carries the commit, the seed, the scenario and every config file
# verbatim (spacebot.* custom data). Rerun after a change that moves the observer's or
# isolator's outputs on purpose, and commit the new bags with that change.
set -euo pipefail
cd "$(dirname "$0")/.."
SPACEBOT=${SPACEBOT:-.venv/bin/spacebot}
OUT=test/data
mkdir -p "$OUT"
record() {  # name scenario duration
  rm -rf "$OUT/$1"
  "$SPACEBOT" sim --scenario "config/scenarios/$2.yaml" --duration "$3" --record "$OUT/$1" --quiet
  echo "$OUT/$1: $(du -sh "$OUT/$1" | cut -f1)"
}
record golden_contact_free free_floating 4
record golden_observer_validation observer_validation 4
record golden_collision_handling collision_handling 12
