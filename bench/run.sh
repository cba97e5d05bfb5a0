#!/usr/bin/env bash
# Runs every benchmark: bench/run.sh BUILD_DIR OUT_DIR [NAME...]. Each writes CSV, a
# summary with ratios against a baseline measured in the same run, and gnuplot plots.
set -euo pipefail
build=${1:?usage: bench/run.sh BUILD_DIR OUT_DIR [NAME...]}
out=${2:?usage: bench/run.sh BUILD_DIR OUT_DIR [NAME...]}
shift 2
names=("$@")
[ ${#names[@]} -gt 0 ] || names=(pathtracer transport relight edits interp_keys)
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$out"
for name in "${names[@]}"; do
  echo "== bench $name" >&2
  bash "$here/$name.sh" "$build" "$out/$name"
done
