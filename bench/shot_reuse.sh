#!/usr/bin/env bash
# Transport reuse on a shot with a static stretch: the anim walk ends at frame 47 and holds
# still after it, so FRAMES=36-59 (keys 36 and 59) has 12 walking frames and 12 held ones.
# The shot with REUSE=0 (a transport per frame) and REUSE=1 (one per distinct state key),
# the same make -j, one after the other: wall times, transports computed, and every preview
# and unedited frame compared pixel for pixel between the two (idiff: the error of reuse).
# Usage: bench/shot_reuse.sh BUILD_DIR OUT_DIR (from the repository root); SHOT_RES and
# SHOT_GATHER (default 96x54, 1024) size it, FRAMES and KEYS override the shot, JOBS -j.
set -euo pipefail
build=$1 out=$2
mkdir -p "$out"
res=${SHOT_RES:-96x54} gather=${SHOT_GATHER:-1024} frames=${FRAMES:-36-59} keys=${KEYS:-36 59} jobs=${JOBS:-2}
now() { date +%s.%N; }
for reuse in 0 1; do
  rm -rf "$out/reuse$reuse"
  t0=$(now)
  make -s -f Makefile.shots -o build -o setup BUILD="$build" OUT="$out/reuse$reuse" SCENE=anim EDIT=walk_keyed \
    FRAMES="$frames" KEYS="$keys" RES="$res" GATHER="$gather" KEEP=256 REUSE=$reuse QUIET=-q -j"$jobs" shot >/dev/null 2>&1
  t1=$(now)
  eval "wall$reuse=$(echo "$t1 - $t0" | bc)"
  eval "transports$reuse=$(ls "$out/reuse$reuse"/anim/f*.transport | wc -l)"
done
frames_n=$(ls "$out"/reuse0/anim/f*_preview.exr | wc -l)
differ=0
for f in "$out"/reuse0/anim/f*_preview.exr "$out"/reuse0/anim/f*_unedited.exr; do
  idiff -q -fail 0 -warn 0 "$f" "$out/reuse1/anim/$(basename "$f")" >/dev/null || { differ=$((differ + 1)); echo "differs: $f" >&2; }
done
{
  echo "anim FRAMES=$frames KEYS=$keys RES=$res GATHER=$gather KEEP=256, make -j$jobs"
  echo "  REUSE=0: $transports0 transports, ${wall0} s"
  echo "  REUSE=1: $transports1 transports, ${wall1} s (ratio $(echo "scale=3; $wall1 / $wall0" | bc)), $((transports0 - transports1)) transports saved"
  echo "  previews and unedited frames differing in any pixel: $differ of $((2 * frames_n))"
} | tee "$out/summary.txt"
