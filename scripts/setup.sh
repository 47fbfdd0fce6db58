#!/usr/bin/env bash
# One setup for README, Makefile, CI and Docker: makes .venv in the repo, installs the
# pinned wheels of requirements.lock, builds and installs spacebot_msgs (cmake + rosidl),
# builds the plant's compiled step (g++ against the pinocchio wheel) and installs
# spacebot itself (editable). Idempotent: each step is skipped when the
# stamp of its inputs is unchanged, so a second run takes about a second.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
venv="${SPACEBOT_VENV:-$repo/.venv}"
python="${PYTHON:-python3}"
cd "$repo"

stamp() { cat "$@" | sha256sum | cut -d' ' -f1; }
step_done() { [ -f "$venv/.stamp-$1" ] && [ "$(cat "$venv/.stamp-$1")" = "$2" ]; }
mark() { echo "$2" > "$venv/.stamp-$1"; }

if [ ! -x "$venv/bin/python" ]; then
  echo "[setup] creating virtual environment $venv"
  "$python" -m venv "$venv"
fi

s=$(stamp requirements.lock)
if ! step_done deps "$s"; then
  echo "[setup] installing pinned dependencies (requirements.lock)"
  "$venv/bin/python" -m pip install -q --upgrade "pip==26.3"
  "$venv/bin/python" -m pip install -q -r requirements.lock
  rm -f "$venv/.stamp-msgs"   # new wheels: regenerate the interfaces against them
  mark deps "$s"
fi

s=$(stamp scripts/build_msgs.sh msg_defs/spacebot_msgs/package.xml msg_defs/spacebot_msgs/CMakeLists.txt msg_defs/spacebot_msgs/msg/*.msg)
if ! step_done msgs "$s" || ! "$venv/bin/python" -c 'import spacebot_msgs.msg' 2>/dev/null; then
  echo "[setup] building spacebot_msgs (cmake + rosidl)"
  rm -rf build/spacebot_msgs
  bash scripts/build_msgs.sh "$venv"
  mark msgs "$s"
fi

s=$(stamp scripts/build_native.sh src/spacebot/plant/native/plant_step.cpp requirements.lock)
if ! step_done native "$s" || [ ! -f "$venv/lib/spacebot/libspacebot_plant.so" ]; then
  echo "[setup] building the plant's compiled step (g++ + pinocchio; ~2 min)"
  bash scripts/build_native.sh "$venv"
  mark native "$s"
fi

s=$(stamp pyproject.toml)
if ! step_done pkg "$s"; then
  echo "[setup] installing spacebot (editable)"
  "$venv/bin/python" -m pip install -q --no-deps --no-build-isolation -e .
  mark pkg "$s"
fi
# compile the cores' numba kernels once (cached next to the source; ~40 s from scratch,
# ~1 s when cached): else a fresh checkout's first launch compiles them in every node at once
echo "[setup] compiling (or loading) the cores' numba kernels (~40 s the first time)"
"$venv/bin/python" -c "
from spacebot.observer import episode_kernel, momentum_kernel
from spacebot.sensors import imu_kernel
from spacebot.model import centroidal_kernel
from spacebot.estimation import filter_kernel
from spacebot.control import law_kernel
from spacebot.actuation import bvls_kernel, steering_kernel
from spacebot.plant import thruster_kernel
for m in (episode_kernel, momentum_kernel, centroidal_kernel, filter_kernel, law_kernel, steering_kernel,
          bvls_kernel, thruster_kernel, imu_kernel):
    m.warm_up()"
echo "[setup] ready: $venv"
