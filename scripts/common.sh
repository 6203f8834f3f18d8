#!/usr/bin/env bash
# Shared set-up for scripts/run.sh and scripts/test.sh: sourced, not run.
# Creates the venv if missing or out of date, applies the ROS-on-pip build workarounds once,
# builds the colcon workspace if its sources changed, and sources the result.
# Every step is skipped when nothing it depends on changed, so a no-op set-up takes seconds.
set -euo pipefail

MR_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
MR_VENV=${MR_VENV:-$MR_ROOT/.venv}
MR_PYTHON=${MR_PYTHON:-python3}

mr_log() { printf '[mr_dynamics] %s\n' "$*" >&2; }

mr_hash_files() {  # content hash of the given files/dirs (sorted; caches and MR_HASH_SKIP excluded)
  (cd "$MR_ROOT" && find "$@" -type f ! -path '*/__pycache__/*' ! -path '*/.mypy_cache/*' \
    ! -name '*.pyc' \
    ${MR_HASH_SKIP:+! -path "$MR_HASH_SKIP"} -print0 2>/dev/null \
    | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
}

mr_ensure_build_tools() {
  # The interface packages compile C/C++ with CMake; Debian's packages provide them if missing.
  local missing=()
  command -v cmake >/dev/null || missing+=(cmake)
  command -v g++ >/dev/null || missing+=(g++)
  "$MR_PYTHON" -c 'import venv, ensurepip' 2>/dev/null || missing+=(python3-venv)
  [[ ${#missing[@]} -eq 0 ]] && return 0
  if [[ $(id -u) -eq 0 ]] && command -v apt-get >/dev/null; then
    mr_log "installing ${missing[*]} with apt-get"
    apt-get update -qq >&2 && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >&2
  else
    mr_log "missing ${missing[*]}: install them (e.g. sudo apt-get install ${missing[*]})"
    return 1
  fi
}

mr_ensure_venv() {
  local want have stamp="$MR_VENV/.mr_requirements.sha256"
  want=$(mr_hash_files requirements.txt constraints.txt)
  have=$(cat "$stamp" 2>/dev/null || true)
  if [[ -x "$MR_VENV/bin/python" && "$want" == "$have" ]]; then return 0; fi
  mr_ensure_build_tools
  mr_log "installing the Python environment into $MR_VENV (pinned, about a minute)"
  [[ -x "$MR_VENV/bin/python" ]] || "$MR_PYTHON" -m venv "$MR_VENV"
  "$MR_VENV/bin/python" -m pip install -q --disable-pip-version-check \
    -r "$MR_ROOT/requirements.txt" -c "$MR_ROOT/constraints.txt"
  mr_patch_cmake_exports
  echo "$want" > "$stamp"
}

mr_patch_cmake_exports() {
  # Workaround 2 of ROS_ON_PIP.md: the message wheels' CMake exports name the wheel builder's
  # Python paths; point them at this venv's include dirs.
  local py_inc np_inc
  py_inc=$("$MR_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  np_inc=$("$MR_VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
  { grep -l '/opt/python/cp311-cp311' "$MR_VENV"/share/*/cmake/*Export.cmake 2>/dev/null || true; } \
    | xargs -r sed -i \
      -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include#$np_inc#g" \
      -e "s#/opt/python/cp311-cp311/include/python3.11#$py_inc#g"
}

# Interface packages vendored under src/ because the ros-jazzy-* wheels lack them; each is
# built only when no underlay provides it, so a full ROS install is never shadowed.
MR_VENDORED_PACKAGES=(tf2_msgs simulation_interfaces)

mr_underlay_has() {
  # True when a ROS underlay (not this workspace) already provides package $1.
  local package=$1 prefix prefixes
  IFS=: read -ra prefixes <<< "${AMENT_PREFIX_PATH:-}"
  for prefix in "${prefixes[@]}"; do
    [[ -z "$prefix" || "$prefix" == "$MR_ROOT/install"* ]] && continue
    [[ -e "$prefix/share/ament_index/resource_index/packages/$package" ]] && return 0
  done
  return 1
}

mr_colcon_skip() {
  # colcon's arguments that skip each vendored package an underlay provides (empty when none).
  local package provided=()
  for package in "${MR_VENDORED_PACKAGES[@]}"; do
    if mr_underlay_has "$package"; then provided+=("$package"); fi
  done
  echo "${provided[*]:+--packages-skip ${provided[*]}}"
}

mr_ensure_build() {
  local want have stamp="$MR_ROOT/install/.mr_build.sha256" skip
  read -ra skip <<< "$(mr_colcon_skip)"
  # The Python package is symlink-installed: its modules are live, so editing them needs no
  # rebuild; the package metadata, interfaces and robot files do.
  want=$(MR_HASH_SKIP='src/mr_dynamics/mr_dynamics/*' mr_hash_files src config colcon.meta \
    "$MR_VENV/.mr_requirements.sha256")"${skip[*]:-}"
  have=$(cat "$stamp" 2>/dev/null || true)
  if [[ "$want" == "$have" && -f "$MR_ROOT/install/setup.bash" ]]; then return 0; fi
  mr_log "building the colcon workspace${skip[*]:+ (an underlay provides ${skip[*]:1}: skipped)}"
  (cd "$MR_ROOT" && colcon --log-base log build --symlink-install --metas colcon.meta "${skip[@]}" \
     --event-handlers console_cohesion- summary+ --cmake-args -DBUILD_TESTING=OFF >&2)
  echo "$want" > "$stamp"
}

mr_link_library() {
  # The pure model library imports from the venv's Python without sourcing anything.
  local site pth
  site=$("$MR_VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
  pth="$site/mr_dynamics_library.pth"
  [[ "$(cat "$pth" 2>/dev/null)" == "$MR_ROOT/src/mr_dynamics" ]] || echo "$MR_ROOT/src/mr_dynamics" > "$pth"
}

mr_setup() {
  mr_ensure_venv
  mr_link_library
  # shellcheck disable=SC1091
  source "$MR_VENV/bin/activate"
  # Workaround 1 of ROS_ON_PIP.md: point ament and CMake at the wheels' prefix.
  export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  mr_ensure_build
  set +u
  # shellcheck disable=SC1091
  source "$MR_ROOT/install/setup.bash"
  set -u
  # The package's executables (simulator, cmd_vel_bridge, recorder, player, plot, sysid_run,
  # identify) as commands,
  # which is what `ros2 run mr_dynamics NAME` would start.
  export PATH="$MR_ROOT/install/mr_dynamics/lib/mr_dynamics:$PATH"
  # Keep DDS discovery on this machine unless the user widened it.
  export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
}
