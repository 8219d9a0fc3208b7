#!/usr/bin/env bash
# `make setup`: make .venv/ a ROS 2 Jazzy prefix from the ros-jazzy-* wheels and build mike_ros into it.
# Idempotent: every stage is skipped when its inputs did not change (stamp files in .venv/).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
VENV=$ROOT/.venv
PY=${PYTHON:-python3}

die() { echo "make setup: $*" >&2; exit 1; }

# --- prerequisites: one clear line each -------------------------------------------------------
command -v "$PY" >/dev/null 2>&1 || die "no '$PY' found: install Python 3.10-3.13 (e.g. 'apt-get install python3 python3-venv') or set PYTHON=/path/to/python3"
"$PY" - <<'PYCHK' || die "$("$PY" -c 'import sys;print(sys.version.split()[0])' 2>/dev/null || echo '?') is not a usable Python: install Python 3.10-3.13 with venv (the ros-jazzy wheels exist for 3.10-3.13) or set PYTHON=..."
import sys, venv
sys.exit(0 if (3, 10) <= sys.version_info[:2] <= (3, 13) else 1)
PYCHK
command -v cmake >/dev/null 2>&1 || die "no 'cmake' found: install CMake >= 3.16 (e.g. 'apt-get install cmake')"
cmv=$(cmake --version | head -1 | sed 's/[^0-9.]*\([0-9.]*\).*/\1/')
[ "$(printf '%s\n3.16\n' "$cmv" | sort -V | head -1)" = "3.16" ] || die "cmake $cmv is too old: install CMake >= 3.16"
for cc in gcc g++; do
  command -v $cc >/dev/null 2>&1 || die "no '$cc' found: install a C/C++ compiler (e.g. 'apt-get install build-essential')"
done
command -v make >/dev/null 2>&1 || die "no 'make' found: install GNU make"

# --- venv and pinned dependencies -------------------------------------------------------------
if [ ! -x "$VENV/bin/python" ]; then
  echo "make setup: creating .venv with $("$PY" --version)"
  "$PY" -m venv "$VENV"
fi
REQ="requirements/ros-jazzy.txt requirements/python.txt requirements/constraints.txt"
req_hash=$(cat $REQ | sha256sum | cut -c1-16)
if [ "$(cat "$VENV/.stamp-deps" 2>/dev/null)" != "$req_hash" ]; then
  echo "make setup: installing pinned ros-jazzy wheels and Python dependencies (about a minute)"
  mkdir -p "$ROOT/build"
  "$VENV/bin/python" -m pip install --disable-pip-version-check \
      -r requirements/ros-jazzy.txt -r requirements/python.txt -c requirements/constraints.txt \
      > "$ROOT/build/pip.log" 2>&1 \
    || { grep -E "ERROR|error:" "$ROOT/build/pip.log" | head -5 >&2; die "pip install failed (log: build/pip.log); check the package index is reachable"; }
  rm -f "$VENV/.stamp-cmakefix"
  echo "$req_hash" > "$VENV/.stamp-deps"
fi

# --- repair the wheels' exported CMake targets (build-machine include paths), inside .venv only ---
if [ ! -f "$VENV/.stamp-cmakefix" ]; then
  "$VENV/bin/python" "$ROOT/tools/fix_wheel_cmake.py" "$VENV"
  touch "$VENV/.stamp-cmakefix"
fi

# --- build and install this package into the venv prefix --------------------------------------
BUILD=$ROOT/build/venv
mkdir -p "$ROOT/build"
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  echo "make setup: configuring mike_ros (rosidl interfaces) into .venv"
  env AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" \
    cmake -S "$ROOT" -B "$BUILD" -DCMAKE_INSTALL_PREFIX="$VENV" -DPython3_EXECUTABLE="$VENV/bin/python" \
      -DPython3_FIND_STRATEGY=LOCATION -DBUILD_TESTING=OFF -DCMAKE_BUILD_TYPE=Release > "$BUILD.configure.log" 2>&1 \
    || { rm -f "$BUILD/CMakeCache.txt"; tail -20 "$BUILD.configure.log" >&2; die "cmake configure failed (log: $BUILD.configure.log)"; }
fi
env AMENT_PREFIX_PATH="$VENV" CMAKE_PREFIX_PATH="$VENV" \
  cmake --build "$BUILD" -j "$(nproc)" > "$BUILD.build.log" 2>&1 \
  || { tail -30 "$BUILD.build.log" >&2; die "build failed (log: $BUILD.build.log)"; }
cmake --install "$BUILD" > "$BUILD.install.log" 2>&1 \
  || { tail -20 "$BUILD.install.log" >&2; die "install failed (log: $BUILD.install.log)"; }

"$VENV/bin/python" -c "import mike_ros.msg, mike_ros.srv, mike_ros.cli" \
  || die "the installed package does not import; see $BUILD.build.log"
echo "make setup: ready: .venv/bin/mike-ros --help"
