#!/usr/bin/env bash
# Installs the Debian packages the build, tests and benchmarks need, only when missing.
# Runs apt-get update once, then one apt-get install. Needs root; otherwise prints the
# exact command and stops with exit 1. With --fixtures it also installs what regenerates the
# Blender-made test fixture and runs bench/blender_cycles.sh (Blender, and numpy for its
# glTF exporter); the tests never need them, the fixture is committed.
set -eu
packages=(
  cmake ninja-build g++ pkg-config python3
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libimath-dev
  libtinygltf-dev libglm-dev libcli11-dev nlohmann-json3-dev
  libtbb-dev libxxhash-dev libzstd-dev libgtest-dev gnuplot-nox libnanoflann-dev
)
if [ "${1:-}" = "--fixtures" ]; then packages+=(blender python3-numpy); fi
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
cmd="apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" != 0 ]; then
  echo "install-deps: missing Debian packages: ${missing[*]}" >&2
  echo "install-deps: run as root: $cmd" >&2
  exit 1
fi
echo "install-deps: installing ${missing[*]}" >&2
apt-get update -qq
DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
