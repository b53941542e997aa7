#!/usr/bin/env bash
# Rebuilds vendor/<crate> from its crates.io release plus vendor/patches/<crate>/NN-*.patch, applied
# in order (vendor/README.md says what each patch is for).
#   scripts/vendor.sh          rebuild vendor/ in place
#   scripts/vendor.sh --check  rebuild into a temporary directory; fail if vendor/ differs, printing
#                              the difference as a patch (CI runs this; a new fix starts as that diff)
# vendor/patches/<crate>/source names the release and its sha256; downloads are kept in
# target/vendor-crates.
set -euo pipefail
cd "$(dirname "$0")/.."
mode=${1:-rebuild}
case "$mode" in
  rebuild | --check) ;;
  *) echo "usage: scripts/vendor.sh [--check]" >&2; exit 2 ;;
esac
cache=target/vendor-crates
mkdir -p "$cache"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
status=0
for dir in vendor/patches/*/; do
  crate=$(basename "$dir")
  read -r name version sha < "$dir/source"
  file="$cache/$name-$version.crate"
  if ! echo "$sha  $file" | sha256sum --check --status 2>/dev/null; then
    curl -sSfL --retry 3 -o "$file.part" "https://static.crates.io/crates/$name/$name-$version.crate"
    mv "$file.part" "$file"
    echo "$sha  $file" | sha256sum --check --status \
      || { echo "scripts/vendor.sh: $file: sha256 is not the one $dir/source names" >&2; exit 1; }
  fi
  tar -xzf "$file" -C "$tmp"
  release="$tmp/$name-$version"
  out="$tmp/out/$crate"
  mkdir -p "$out"
  # The library only: its manifest, README, licence and sources, without binaries.
  cp "$release/Cargo.toml" "$release/README.md" "$out/"
  for licence in "$release"/LICENSE*; do [[ -e "$licence" ]] && cp "$licence" "$out/"; done
  cp -r "$release/src" "$out/src"
  rm -rf "$out/src/bin"
  for patch in "$dir"[0-9]*.patch; do
    # Exact: git apply takes no fuzz, so a patch that no longer fits fails here.
    (cd "$out" && git apply -p1 --whitespace=nowarn "$OLDPWD/$patch") 2>"$tmp/apply.err" \
      || { echo "scripts/vendor.sh: $patch does not apply:" >&2; cat "$tmp/apply.err" >&2; exit 1; }
  done
  if [[ "$mode" == --check ]]; then
    if ! (cd "$tmp/out" && diff -ruN "$crate" "$OLDPWD/vendor/$crate") > "$tmp/$crate.diff"; then
      echo "scripts/vendor.sh: vendor/$crate is not its release plus vendor/patches/$crate; the difference:" >&2
      cat "$tmp/$crate.diff" >&2
      status=1
    fi
  else
    rm -rf "vendor/$crate"
    cp -r "$out" "vendor/$crate"
  fi
done
exit $status
