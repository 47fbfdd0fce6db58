#!/usr/bin/env bash
# Build msg_defs/spacebot_msgs with cmake + rosidl (C, C++, Python type support) and
# install it into the virtual environment prefix, so `import spacebot_msgs.msg` works
# with no sourcing. Usage: scripts/build_msgs.sh VENV_DIR
set -euo pipefail
venv=$(cd "${1:?usage: build_msgs.sh VENV_DIR}" && pwd)
repo=$(cd "$(dirname "$0")/.." && pwd)
py="$venv/bin/python"
build="$repo/build/spacebot_msgs"

# The message wheels' CMake export files name the include directories of the machine
# they were built on (/opt/python/cp3XX-...); point them at this interpreter's Python
# and numpy include directories (idempotent).
py_inc=$("$py" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
np_inc=$("$py" -c 'import numpy; print(numpy.get_include())')
py_tag=$("$py" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
{ grep -rl '/opt/python/' "$venv/share" --include='*.cmake' 2>/dev/null || true; } | while read -r f; do
  sed -i -E \
    -e "s#/opt/python/[^/;\"]+/include/python${py_tag}#${py_inc}#g" \
    -e "s#/opt/python/[^/;\"]+/lib/python${py_tag}/site-packages/numpy/_core/include#${np_inc}#g" \
    "$f"
done

export AMENT_PREFIX_PATH="$venv"
export CMAKE_PREFIX_PATH="$venv"
export PATH="$venv/bin:$PATH"
export LD_LIBRARY_PATH="$venv/lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
# Make sure the python-side generators (rosidl_*, em, lark, catkin_pkg) resolve in the venv.
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

mkdir -p "$build"
cmake -S "$repo/msg_defs/spacebot_msgs" -B "$build" \
  -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$venv" \
  -DPython3_EXECUTABLE="$py" \
  -DPython3_FIND_VIRTUALENV=ONLY \
  -DPYTHON_INSTALL_DIR="lib/python${py_tag}/site-packages" \
  -DBUILD_TESTING=OFF > "$build/cmake-configure.log" 2>&1 || { tail -40 "$build/cmake-configure.log"; exit 1; }
cmake --build "$build" -j 2 > "$build/cmake-build.log" 2>&1 || { grep -m20 -iE 'error' "$build/cmake-build.log"; tail -30 "$build/cmake-build.log"; exit 1; }
cmake --install "$build" > "$build/cmake-install.log" 2>&1 || { tail -30 "$build/cmake-install.log"; exit 1; }
echo "spacebot_msgs installed into $venv"
