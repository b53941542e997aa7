#!/usr/bin/env bash
# Create (once) the Python venv of the interop tests in .venv/ (ignored by git): real rclpy (ROS 2
# Kilted, Fast DDS), Eclipse Cyclone DDS's Python binding, pytest, and colcon + ament + rosidl, all
# from PyPI at the versions of tests/interop/constraints.txt; then build msgs/mav_team_msgs with
# colcon into the venv, so rclpy can import our own interfaces. Redone when those files change.
set -euo pipefail
cd "$(dirname "$0")/.."
here=$(pwd)
inputs=(tests/interop/requirements.txt tests/interop/constraints.txt msgs/mav_team_msgs/package.xml msgs/mav_team_msgs/CMakeLists.txt msgs/mav_team_msgs/msg/*.msg)
stamp=.venv/.installed-$(cat "${inputs[@]}" | sha256sum | cut -c1-16)

# The mavteam Python package (python/), built from this checkout every time (the model may have
# changed since the venv was made): `pip install ./python`, as the README says, with the venv's
# pinned maturin (on PATH: its build hook runs it). The package is a member of the workspace, so
# cargo builds it in target/ and reuses what the workspace's build compiled there (core and its
# dependencies; python/Cargo.toml says how). Under scripts/test.sh, which runs
# this beside that build, cargo waits for it to release target/, and the crate is also linted in
# this build (scripts/clippy-wrapper.sh, warnings are errors).
install_package() {
  echo "== the mavteam Python package (python/: PyO3, maturin) into .venv [$(date +%T)]"
  PATH=$here/.venv/bin:$PATH .venv/bin/pip install --quiet --no-cache-dir --disable-pip-version-check \
    --no-deps --no-build-isolation --force-reinstall ./python
  .venv/bin/python -c "import mavteam, numpy"
  echo "== the mavteam Python package is installed [$(date +%T)]"
}

if [[ -f $stamp ]]; then
  install_package
  exit 0
fi
echo "== python venv (.venv): rclpy, cyclonedds, pytest, colcon; then mav_team_msgs for rclpy [$(date +%T)]"
rm -rf .venv
python3 -m venv .venv
.venv/bin/pip install --no-cache-dir --quiet --disable-pip-version-check --no-input -r tests/interop/requirements.txt -c tests/interop/constraints.txt
.venv/bin/python -c "import rclpy, cyclonedds, pytest"

# The ROS wheels' exported CMake targets name the include folders of the machine that built them
# (/opt/python/cp311-cp311/...); point them at this venv's Python instead.
py_include=$(.venv/bin/python -c "import sysconfig; print(sysconfig.get_paths()['include'])")
site=$here/.venv/lib/python3.11/site-packages
grep -rl "/opt/python/cp311-cp311" .venv/share --include='*.cmake' | while read -r f; do
  sed -i -e "s#/opt/python/cp311-cp311/include/python3.11#$py_include#g" \
         -e "s#/opt/python/cp311-cp311/lib/python3.11/site-packages#$site#g" "$f"
done

# Build mav_team_msgs (C, C++ and Python type support) straight into the venv's prefix, where the
# ROS wheels' loader already looks for libraries.
ws=$(mktemp -d)
mkdir -p "$ws/src" && cp -r msgs/mav_team_msgs "$ws/src/"
(
  cd "$ws"
  PATH=$here/.venv/bin:$PATH CMAKE_PREFIX_PATH=$here/.venv AMENT_PREFIX_PATH=$here/.venv \
    colcon --log-base "$ws/log" build --merge-install --install-base "$here/.venv" --packages-select mav_team_msgs \
    --event-handlers console_direct- --cmake-args -DPython3_EXECUTABLE="$here/.venv/bin/python" -DBUILD_TESTING=OFF > "$ws/build.log" 2>&1 \
    || { tail -40 "$ws/build.log"; exit 1; }
)
rm -rf "$ws"
.venv/bin/python -c "from mav_team_msgs.msg import EpisodeResult, MavCommand, MavStatus, GenomeInfo"
touch "$stamp"
install_package
