#!/usr/bin/env bash
# submit.sh STEP TARGET "PREREQUISITES" -- COMMAND...
# One step of the shot as a Slurm job that runs COMMAND (which writes TARGET atomically),
# after the queued jobs of PREREQUISITES (afterok). Run by make's recipes through
# $(call RUN_STEP,STEP) when FARM=slurm (mk/farm.mk). When a job of the same command for
# TARGET is still queued it is reused, so running make again never submits a step twice.
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
. "$here/common.sh"
[ $# -ge 5 ] && [ "$4" = -- ] || farm_die "usage: submit.sh STEP TARGET PREREQUISITES -- COMMAND..."
step="$1" target="$2" prereqs="$3"; shift 4

rel="$(farm_rel "$target")"
rec="$(farm_record "$target")"
script="$FARM_DIR/jobs/$rel.sh"
mkdir -p "${rec%/*}" "$(dirname "$FARM_DIR/logs/$rel")"
farm_write_script "$script.new" "$@"
queued="$(farm_queued_job "$target")"
if [ -n "$queued" ] && cmp -s "$script.new" "$script"; then
  rm "$script.new"
  [ -n "${FARM_RUN:-}" ] && echo "$queued" >> "$FARM_RUN"
  echo "farm: $rel: job $queued is already queued"
  exit 0
fi
# A queued job of another command line (changed variables) is replaced.
[ -n "$queued" ] && scancel "$queued"
# The job of an earlier run may have finished since make looked.
# shellcheck disable=SC2086  # the prerequisites are make's word list $^
if [ -z "$queued" ] && farm_made "$target" $prereqs && cmp -s "$script.new" "$script"; then
  rm "$script.new"
  echo "farm: $rel: made by job $(cat "$rec" 2>/dev/null || echo '?') meanwhile"
  exit 0
fi
mv "$script.new" "$script"
# shellcheck disable=SC2086  # the prerequisites are make's word list $^
dep="$(farm_dependency $prereqs)"
id="$(farm_sbatch "$step" "$rel" "$script" --output="$FARM_DIR/logs/$rel.%j.log" ${dep:+"$dep"})"
echo "$id" > "$rec"
echo "farm: $rel: job $id ($step${dep:+, $dep})"
