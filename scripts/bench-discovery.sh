#!/usr/bin/env bash
# Discovery benchmark (not a test): how long an rclpy peer takes to list a whole team's nodes and
# topics (scripts/discovery_time.py), inside a private loopback-only network namespace. Needs root,
# a release build and the venv. Arguments go to discovery_time.py (default: --team-size 64).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin mavteam --bin mav_sim --bin target_tracker --bin mav_controller --bin controller_container
scripts/setup-python.sh
exec unshare --net -- bash -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo;
  exec .venv/bin/python scripts/discovery_time.py "$@"' discovery "$@"
