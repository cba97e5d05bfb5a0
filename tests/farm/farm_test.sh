#!/usr/bin/env bash
# The farm layer (mk/farm.mk) on a local one-node Slurm (scripts/local-slurm.sh), on a small
# shot: cornell 80x60, gather 1024, FRAMES=0-2 with the key at frame 0 (frames 1 and 2 get
# interp-keys edits), 2 row shards per transport. cornell is static, so the three frames
# share frame 0's transport (Makefile.shots' transport reuse).
#   farm_test.sh compare BUILD WORK  the shot without FARM and with FARM=slurm: the same
#                                    files, every container section's checksum equal and
#                                    every output byte-identical (same output paths)
#   farm_test.sh cancel BUILD WORK   one shard's job cancelled: the run fails, leaves no
#                                    partial output; the same make command then submits
#                                    only that shard and what follows, and completes
# Exit 77 (ctest: skipped) when it cannot run: not root, or Slurm not installed
# (scripts/install-deps.sh --farm installs it).
set -euo pipefail
mode="$1" build="$(cd "$2" && pwd)" work="$3"
src="$(cd "$(dirname "$0")/../.." && pwd)"
cd "$src"

[ "$(id -u)" = 0 ] || { echo "farm test: skipped, the local Slurm needs root"; exit 77; }
for c in sbatch slurmctld slurmd munged; do
  command -v "$c" >/dev/null || { echo "farm test: skipped, $c is missing (scripts/install-deps.sh --farm)"; exit 77; }
done
started=0
scripts/local-slurm.sh status >/dev/null 2>&1 || { scripts/local-slurm.sh start; started=1; }
[ "$started" = 1 ] && trap 'scripts/local-slurm.sh stop >/dev/null' EXIT
. scripts/farm/common.sh

# The shot's make variables.
vars=(RES=80x60 GATHER=1024 SPP=16)
shot=(-f Makefile.shots -o build -o setup --no-print-directory BUILD="$build" SCENE=cornell "${vars[@]}")
fail() { echo "farm test: FAILED: $*" >&2; exit 1; }
rm -rf "$work"; mkdir -p "$work"
out="$work/shot"

if [ "$mode" = compare ]; then
  make "${shot[@]}" OUT="$out" FRAMES=0-2 >/dev/null
  mv "$out" "$work/local"
  make "${shot[@]}" OUT="$out" FRAMES=0-2 FARM=slurm SHARDS=2
  compared="$(tests/farm/same_data.sh "$build" "$work/local/cornell" "$out/cornell")" || fail "the farm's data differ"
  [ "$compared" = "6 containers 7 images" ] ||
    fail "compared $compared, expected 6 containers (gather, the shared transport, the key's edit and cedit, 2 interpolated cedits) and 7 images (3 previews, 3 unedited, the contact sheet)"
  # The same output paths, so the same bytes everywhere (headers and EXR metadata too).
  (cd "$work/local/cornell" && find . -type f) | while read -r f; do cmp "$work/local/cornell/$f" "$out/cornell/$f" || exit 1; done ||
    fail "files differ"
  [ -z "$(ls "$out/cornell/farm/shards")" ] || fail "shards left after their merges"
  ls "$out/cornell/farm/logs/f0000.transport.shard1."*.log >/dev/null || fail "no log of frame 0's shard 1"
  [ ! -e "$out/cornell/f0001.transport" ] && [ ! -e "$out/cornell/f0002.transport" ] ||
    fail "frames 1 and 2 computed a transport of their own"
  echo "farm test: $compared with equal sections, every file byte-identical"
  exit 0
fi

[ "$mode" = cancel ] || { echo "usage: farm_test.sh compare|cancel BUILD WORK" >&2; exit 2; }
goal="$out/cornell/f0000_unedited.exr"
shard1="$out/cornell/farm/shards/f0000.transport.rows2400-4800"
make "${shot[@]}" OUT="$work/local" FRAME=0 "$work/local/cornell/f0000.transport" >/dev/null
# Held jobs, so that shard 1 is cancelled before it can run; the rest is released after.
make "${shot[@]}" OUT="$out" FRAME=0 FARM=slurm SHARDS=2 FARM_WAIT=0 FARM_SBATCH=--hold "$goal"
run="$(ls "$out"/cornell/farm/runs/*.jobs)"
task="$(cat "$out/cornell/farm/jobs/farm/shards/f0000.transport.rows2400-4800.job")"
scancel "$task"
xargs -r scontrol release < "$run" 2>/dev/null || true
if scripts/farm/wait.sh "$run"; then fail "the run with a cancelled shard reported success"; fi
[ -e "$out/cornell/farm/shards/f0000.transport.rows0-2400" ] || fail "shard 0 was not made"
for f in "$shard1" "$out/cornell/f0000.transport" "$goal"; do [ ! -e "$f" ] || fail "$f exists after its job was cancelled"; done
[ -z "$(find "$out" -name '.tmp-*')" ] || fail "temporary files left: $(find "$out" -name '.tmp-*')"
! ls "$out"/cornell/farm/logs/f0000.transport.[0-9]*.log 2>/dev/null || fail "the merge ran without its shard"
gather_time="$(stat -c %Y.%y "$out/cornell/shot.gather")"
log="$work/rerun.log"
make "${shot[@]}" OUT="$out" FRAME=0 FARM=slurm SHARDS=2 "$goal" | tee "$log"
array="$(sed -n 's/^farm: f0000.transport: shards 1 of 2, array job \([0-9]*\).*/\1/p' "$log")"
[ -n "$array" ] || fail "the re-run did not submit shard 1 alone"
grep -q "f0000.transport: job [0-9]* (merge, --dependency=afterok:.*$array" "$log" || fail "the merge does not wait for array $array"
! grep -q "shot.gather: job" "$log" || fail "the re-run submitted the gather set again"
[ "$(stat -c %Y.%y "$out/cornell/shot.gather")" = "$gather_time" ] || fail "the gather set was remade"
[ -e "$goal" ] || fail "$goal missing after the re-run"
tests/farm/same_data.sh "$build" "$work/local/cornell/f0000.transport" "$out/cornell/f0000.transport" ||
  fail "the re-run's transport differs from the local one"
echo "farm test: the cancelled shard was re-submitted alone and the transport equals the local one"
