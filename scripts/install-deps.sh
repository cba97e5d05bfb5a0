#!/usr/bin/env bash
# Installs the Debian packages the build, tests and benchmarks need, only when missing.
# Runs apt-get update once, then one apt-get install. Needs root; otherwise prints the
# exact command and stops with exit 1.
#   install-deps.sh             the build, the shot, the benchmarks
#   install-deps.sh --farm      and a Slurm for scripts/local-slurm.sh and the farm test
#   install-deps.sh --fixtures  and what regenerates the Blender-made test fixture and runs
#                               bench/blender_cycles.sh (Blender, and numpy for its glTF
#                               exporter); the tests never need them, the fixture is committed
set -eu
packages=(
  cmake ninja-build g++ pkg-config python3
  libembree-dev libopenimageio-dev openimageio-tools libopenexr-dev libimath-dev
  libtinygltf-dev libglm-dev libcli11-dev nlohmann-json3-dev
  libtbb-dev libxxhash-dev libzstd-dev libgtest-dev gnuplot-nox libnanoflann-dev
)
case "${1:-}" in
  "") ;;
  --farm) packages+=(slurm-wlm munge) ;;
  --fixtures) packages+=(blender python3-numpy) ;;
  *) echo "install-deps: usage: install-deps.sh [--farm|--fixtures]" >&2; exit 2 ;;
esac
# One dpkg-query for all of them: the names of those installed, one a line.
installed="$(dpkg-query -W -f='${Package} ${db:Status-Abbrev}\n' "${packages[@]}" 2>/dev/null | awk '$2 == "ii" {print $1}' || true)"
missing=()
for p in "${packages[@]}"; do
  [[ $'\n'"$installed"$'\n' == *$'\n'"$p"$'\n'* ]] || missing+=("$p")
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
