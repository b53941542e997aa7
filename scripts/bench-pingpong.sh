#!/usr/bin/env bash
# Round-trip latency benchmark (not a test): rclpy pinger vs our echo node and vs an rclpy echo node,
# inside a private loopback-only network namespace. Needs root, a release build and the venv.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet --bin mavteam_echo
scripts/setup-python.sh
exec unshare --net -- bash -c 'ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo;
  ROS_DOMAIN_ID=77 ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python tests/interop/bench_pingpong.py'
