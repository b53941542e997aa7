#!/usr/bin/env bash
# The one test command (README): on a fresh machine it builds everything, then runs every test inside a
# private network namespace that has only loopback, so no test can send a packet off this machine.
#   scripts/test.sh            all tests
#   scripts/test.sh -- ARGS    extra arguments for `cargo test`
set -euo pipefail
cd "$(dirname "$0")/.."
here=$(pwd)
# A phase heading with the wall-clock time, so a slow CI run shows where its minutes went.
phase() { echo "== $* [$(date +%T)]"; }

# Clippy lints our crates in the one build (scripts/clippy-wrapper.sh: rustc builds each, then
# clippy checks it, warnings are errors) instead of a second, check-only pass over the whole tree.
# Cargo keys a crate's build on its wrapper, so the test run below (and the Python package's build
# in setup-python.sh) keeps the same one: exported.
# The driver is found once here, not by the wrapper at each crate.
if [[ -z "${MAVTEAM_CLIPPY_DRIVER:-}" ]]; then
  MAVTEAM_CLIPPY_DRIVER=$(rustup which clippy-driver 2>/dev/null || command -v clippy-driver) \
    || { echo "scripts/test.sh: needs clippy-driver (rustup component add clippy)" >&2; exit 2; }
fi
export MAVTEAM_CLIPPY_DRIVER RUSTC_WORKSPACE_WRAPPER="$here/scripts/clippy-wrapper.sh"

if [[ -z "${MAVTEAM_IN_NETNS:-}" ]]; then
  # Outside the namespace: everything that needs the package registries.
  phase "build and clippy (registries reachable here; warnings are errors), beside them the Python venv and package"
  cargo fetch --locked 2>/dev/null || cargo fetch
  # vendor/ is the crates.io releases plus vendor/patches (vendor/README.md), nothing else.
  scripts/vendor.sh --check
  # The Python venv (scripts/setup-python.sh: downloads, a colcon build) needs nothing of the build
  # below, so it runs beside it: each fills the other's waits (downloads, links). The package's own
  # cargo build then waits for this one to release target/, and reuses its crates. The set-up's
  # output is shown once it is done.
  python_log=$(mktemp)
  python_pid=
  # A failed build stops the set-up, with what it runs (pip, maturin, its cargo build: a process
  # group of their own, started with job control on), and leaves no log file behind.
  trap 'if [[ -n $python_pid ]]; then kill -- "-$python_pid" 2> /dev/null || true; fi; rm -f "$python_log"' EXIT
  if [[ -x scripts/setup-python.sh ]]; then
    set -m
    scripts/setup-python.sh < /dev/null > "$python_log" 2>&1 &
    python_pid=$!
    set +m
  fi
  # Tests build in the release profile, as the binaries the DDS and interop tests drive: one build
  # of the dependency tree instead of two (time and disk on a fresh machine). `cargo test` builds
  # every binary too (for the integration tests), with the dev-dependencies' features: a separate
  # `cargo build` would build the core crate and much of the tree a second time with other ones.
  # Every target is built, so linted: the benchmarks and examples too (what `--all-targets` adds,
  # but for the binaries built a second time as tests, which hold none: `test = false`; the
  # binaries themselves are built for the integration tests). `--bench '*'`, not `--benches`, which
  # would build the library and every binary once more, as benchmarks.
  cargo test --workspace --release --tests --bench '*' --examples --no-run --quiet
  if [[ -n $python_pid ]]; then
    phase "the Rust build is done; waiting for the Python venv and package (the package's crate linted in its build)"
    python_ok=0
    wait "$python_pid" || python_ok=$?
    python_pid=
    cat "$python_log"
    [[ $python_ok -eq 0 ]] || { echo "scripts/test.sh: scripts/setup-python.sh failed (exit $python_ok)" >&2; exit 1; }
  fi
  if [[ $(id -u) -ne 0 ]]; then
    echo "scripts/test.sh: needs root for 'unshare -n' (a private loopback-only network namespace)" >&2
    exit 2
  fi
  rm -f "$python_log"
  trap - EXIT
  phase "tests (inside a private loopback-only network namespace)"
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
# The DDS tests and the shipped-genome re-derivations run the release binaries built above.
MAVTEAM_BIN_DIR="$here/target/release" cargo test --workspace --release --offline "$@"
phase "interop tests against real rclpy and Cyclone DDS (pytest)"
MAVTEAM_BIN_DIR="$here/target/release" .venv/bin/python -m pytest -q -p no:cacheprovider tests/interop
phase "done"
