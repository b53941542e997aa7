#!/usr/bin/env bash
# Cargo's RUSTC_WORKSPACE_WRAPPER under scripts/test.sh: clippy's lints come with the one build
# instead of a second, check-only `cargo clippy` pass over the whole dependency tree.
#
# Cargo calls it as `clippy-wrapper.sh RUSTC ARGS...` for each of our own crates (never for a
# dependency). It compiles the crate with RUSTC exactly as asked, so the binaries are those of a
# plain build: not with clippy-driver as the compiler, which turns MIR optimisations off (slower
# code, and core's build takes minutes longer). Then it lints the crate with clippy-driver, check
# only (its metadata into a scratch folder), warnings as errors, as
# `cargo clippy --all-targets -- -D warnings` would.
set -euo pipefail
rustc=$1
shift
"$rustc" "$@"
# Cargo's queries (`-vV`, `--print=...`) build nothing: nothing to lint.
[[ " $* " == *" --emit="* && " $* " != *" --print"* ]] || exit 0
# scripts/test.sh finds the driver once (MAVTEAM_CLIPPY_DRIVER); alone, the wrapper finds it itself.
driver=${MAVTEAM_CLIPPY_DRIVER:-$(rustup which clippy-driver 2>/dev/null || command -v clippy-driver)}
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
args=()
while (($#)); do
  case $1 in
    # Metadata only, and the diagnostics alone: the build above already told cargo of its
    # artifacts (a second notice would name the scratch folder's).
    --emit=*) args+=(--emit=metadata) ;;
    --json=*) args+=(--json=diagnostic-rendered-ansi) ;;
    --out-dir) shift ;;
    --out-dir=*) ;;
    -C) if [[ ${2:-} == incremental=* ]]; then shift; else args+=("$1" "${2:-}"); shift; fi ;;
    -Cincremental=*) ;;
    *) args+=("$1") ;;
  esac
  shift
done
CLIPPY_ARGS="-D__CLIPPY_HACKERY__warnings__CLIPPY_HACKERY__" "$driver" "$rustc" "${args[@]}" --out-dir "$scratch"
