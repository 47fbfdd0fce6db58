#!/usr/bin/env bash
# Build the plant's compiled step (src/spacebot/plant/native/plant_step.cpp) against the
# pinocchio wheel's headers and libraries in the virtual environment, into
# VENV/lib/spacebot/libspacebot_plant.so, where spacebot/plant/native.py loads it.
# Usage: scripts/build_native.sh VENV_DIR   (~2 min: pinocchio's serialization headers)
set -euo pipefail
venv=$(cd "${1:?usage: build_native.sh VENV_DIR}" && pwd)
repo=$(cd "$(dirname "$0")/.." && pwd)
py="$venv/bin/python"
prefix=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')/cmeel.prefix
for d in "$prefix/include/pinocchio" "$prefix/include/eigen3"; do
  [ -d "$d" ] || { echo "build_native: $d missing (requirements.lock not installed?)" >&2; exit 1; }
done
out="$venv/lib/spacebot"
mkdir -p "$out"
# pinocchio's CMake export (cmeel.prefix/lib/cmake/pinocchio/pinocchioTargets.cmake)
# gives these definitions but PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION: without it ABA is
# compiled here from the headers, at -O3, instead of linked from the wheel's own
# instantiation (libpinocchio_default): 7 % faster a plant tick (session 37: a 5-step
# tick 103 against 111 us), the same values bit for bit (ddq of 5000 random states with
# and without f_ext, the golden bags' every topic; test_plant_physics checks the step
# against the numpy reference, whose ABA is the Python binding's). No -march: the
# library must run on any x86-64 the venv is copied to (docker/). -ffp-contract=off: no
# fused multiply-adds, so the arithmetic rounds as numpy's does. -DNDEBUG: Eigen's
# debug assertions off (eigen_assert checks every coefficient access and block; the
# wheel's own libraries are built so too), with -fno-math-errno (sqrt as the instruction,
# the same correctly rounded value): a 5-step tick 121 -> 93 us (session 38), the same
# values bit for bit (the golden bags' every topic). pinocchio's argument checks
# (PINOCCHIO_CHECK_INPUT_ARGUMENT, exceptions) stay. -w: the headers' deprecation
# warnings.
g++ -O3 -DNDEBUG -fno-math-errno -ffp-contract=off -w -std=c++17 -shared -fPIC -pthread \
  -DBOOST_MPL_LIMIT_LIST_SIZE=30 \
  -DBOOST_MPL_LIMIT_VECTOR_SIZE=30 -DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS \
  -DBOOST_FUSION_INVOKE_MAX_ARITY=12 \
  -I"$prefix/include" -I"$prefix/include/eigen3" \
  "$repo/src/spacebot/plant/native/plant_step.cpp" -o "$out/libspacebot_plant.so.tmp" \
  -L"$prefix/lib" -lpinocchio_default -lboost_serialization -Wl,-rpath,"$prefix/lib"
mv "$out/libspacebot_plant.so.tmp" "$out/libspacebot_plant.so"
echo "built $out/libspacebot_plant.so"
