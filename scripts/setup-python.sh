#!/usr/bin/env bash
# Create (once) the Python venv of the interop tests in .venv/ (ignored by git): real rclpy (ROS 2
# Kilted, Fast DDS) and Eclipse Cyclone DDS's Python binding, at the exact versions of
# tests/interop/requirements.lock. Re-installs when the lock file changes.
set -euo pipefail
cd "$(dirname "$0")/.."
lock=tests/interop/requirements.lock
stamp=.venv/.installed-$(sha256sum "$lock" | cut -c1-16)
if [[ -f $stamp ]]; then
  exit 0
fi
echo "== python venv (.venv) from $lock"
rm -rf .venv
python3 -m venv .venv
.venv/bin/pip install --quiet --disable-pip-version-check --no-input -r "$lock"
.venv/bin/python -c "import rclpy, cyclonedds, pytest" 
touch "$stamp"
