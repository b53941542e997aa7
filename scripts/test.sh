#!/usr/bin/env bash
# The one test command (README): on a fresh machine it builds everything, then runs every test inside a
# private network namespace that has only loopback, so no test can send a packet off this machine.
#   scripts/test.sh            all tests
#   scripts/test.sh -- ARGS    extra arguments for `cargo test`
set -euo pipefail
cd "$(dirname "$0")/.."
here=$(pwd)

if [[ -z "${MAVTEAM_IN_NETNS:-}" ]]; then
  # Outside the namespace: everything that needs the package registries.
  echo "== build (registries reachable here)"
  cargo fetch --locked 2>/dev/null || cargo fetch
  cargo test --workspace --no-run --quiet
  echo "== clippy (warnings are errors)"
  cargo clippy --workspace --all-targets --quiet -- -D warnings
  cargo build --workspace --release --quiet   # the interop tests drive the release binaries
  if [[ -x scripts/setup-python.sh ]]; then
    scripts/setup-python.sh
  fi
  if [[ $(id -u) -ne 0 ]]; then
    echo "scripts/test.sh: needs root for 'unshare -n' (a private loopback-only network namespace)" >&2
    exit 2
  fi
  echo "== tests (inside a private loopback-only network namespace)"
  exec unshare --net -- env MAVTEAM_IN_NETNS=1 bash "$here/scripts/test.sh" "$@"
fi

# Inside the namespace: loopback up, multicast (DDS discovery) routed to it, nothing else exists.
ip link set lo up
ip link set lo multicast on
ip route add 224.0.0.0/4 dev lo 2>/dev/null || true
if tail -n +3 /proc/self/net/dev | cut -d: -f1 | tr -d " " | grep -vx lo | grep -q .; then
  echo "scripts/test.sh: the test namespace has a non-loopback interface; refusing to run" >&2
  exit 2
fi
[[ "${1:-}" == "--" ]] && shift
# The shipped-genome re-derivations run the release mav-evolve built above (same code, faster).
MAVTEAM_BIN_DIR="$here/target/release" cargo test --workspace --offline "$@"
echo "== interop tests against real rclpy and Cyclone DDS (pytest)"
MAVTEAM_BIN_DIR="$here/target/release" .venv/bin/python -m pytest -q -p no:cacheprovider tests/interop
