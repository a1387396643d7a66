#!/usr/bin/env bash
# Vendors the pieces of three.js the dashboard uses (the core, its PLY loader and orbit
# controls, and the license) from the npm package at a pinned version into
# crates/lgsf-server/ui/vendor/three, where they are embedded into the binary. No build
# step: the files are copied as published. Usage: scripts/vendor-three.sh [VERSION]
set -euo pipefail
version="${1:-0.187.0}"
root="$(cd "$(dirname "$0")/.." && pwd)"
dest="$root/crates/lgsf-server/ui/vendor/three"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
(cd "$work" && npm pack --silent "three@$version" >/dev/null && tar xzf "three-$version.tgz")
rm -rf "$dest" && mkdir -p "$dest"
cp "$work/package/build/three.module.js" "$work/package/build/three.core.js" "$work/package/LICENSE" "$dest/"
cp "$work/package/examples/jsm/loaders/PLYLoader.js" "$work/package/examples/jsm/controls/OrbitControls.js" "$dest/"
echo "three@$version from the npm registry (https://www.npmjs.com/package/three), copied unchanged by scripts/vendor-three.sh" > "$dest/VERSION"
echo "vendored three@$version into $dest"
