#!/usr/bin/env bash
# shot.sh BUILD OUT FRAME... [-- MAKE VARIABLE=VALUE...]: a small shot over several frames
# with today's one-frame Makefile.shots: frame FRAME[0] is the whole default shot (`all`),
# every other frame its transport and unedited preview. With FARM=slurm among the
# variables, every frame's jobs are submitted first (FARM_WAIT=0), then the same commands
# again wait for them (and check), so the frames run on the cluster together.
# Run from the repository root; used by tests/farm/farm_test.sh and bench/farm.sh.
set -euo pipefail
build="$1" out="$2"; shift 2
frames=()
while [ $# -gt 0 ] && [ "$1" != -- ]; do frames+=("$1"); shift; done
[ $# -gt 0 ] && shift
vars=("$@")
# -o build -o setup: the tools are built already.
shot=(-f Makefile.shots -o build -o setup --no-print-directory BUILD="$build" OUT="$out" SCENE=cornell "${vars[@]}")
goals() {
  if [ "$1" = "${frames[0]}" ]; then echo all; else echo "$out/cornell/$(printf f%04d "$1")_unedited.exr"; fi
}
farm=0
for v in "${vars[@]}"; do [ "$v" = FARM=slurm ] && farm=1; done
if [ "$farm" = 1 ]; then
  # shellcheck disable=SC2046  # goals are words
  for n in "${frames[@]}"; do make "${shot[@]}" FRAME="$n" FARM_WAIT=0 $(goals "$n"); done
fi
# shellcheck disable=SC2046
for n in "${frames[@]}"; do make "${shot[@]}" FRAME="$n" $(goals "$n"); done
