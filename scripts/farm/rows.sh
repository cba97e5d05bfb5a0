#!/usr/bin/env bash
# rows.sh STEP TARGET ROWS SHARDS "PREREQUISITES" -- COMMAND...
# A transport in SHARDS row shards (precompute-transport --rows A:B) and their exact merge
# (--merge), which gives TARGET byte for byte as one run would. ROWS bounds the row count
# (the frame's pixels; rows past the last view sample are empty). COMMAND is the
# precompute-transport command line of one run, ending with -o TARGET. Run by $(call RUN_ROWS,...) (mk/farm.mk):
#   FARM_STAGE=submit  the missing shards as one Slurm array job (STEP's resources), the
#                      merge a job after it (afterok; the merge step's resources)
#   otherwise          the shards one after another here, then the merge
# A shard is kept until the merge has succeeded, and counts as made while it is newer
# than every prerequisite, so after a failure only what is missing runs again.
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
. "$here/common.sh"
[ $# -ge 7 ] && [ "$6" = -- ] || farm_die "usage: rows.sh STEP TARGET ROWS SHARDS PREREQUISITES -- COMMAND..."
step="$1" target="$2" rows="$3" shards="$4" prereqs="$5"; shift 6
# The command's own output, "-o TARGET" at its end, becomes each shard's.
[ $# -ge 3 ] && [ "${*: -2:1}" = -o ] && [ "${*: -1}" = "$target" ] || farm_die "rows.sh: the command must end with -o $target"
set -- "${@:1:$#-2}"
case "$rows$shards" in *[!0-9]*) farm_die "ROWS '$rows' and SHARDS '$shards' must be counts" ;; esac
[ "$shards" -ge 1 ] || farm_die "SHARDS=$shards: at least 1"

if [ "$shards" -eq 1 ]; then
  if [ "${FARM_STAGE:-}" = submit ]; then exec "$here/submit.sh" "$step" "$target" "$prereqs" -- "$@" -o "$target"; fi
  exec "$@" -o "$target"
fi

rel="$(farm_rel "$target")"
size=$(( (rows + shards - 1) / shards ))
files=() ranges=()
for ((k = 0; k < shards; ++k)); do
  a=$(( k * size )); b=$(( (k + 1) * size )); [ "$b" -le "$rows" ] || b="$rows"
  ranges+=("$a:$b")
  files+=("$FARM_DIR/shards/$rel.rows$a-$b")
done
mkdir -p "$(dirname "${files[0]}")"

# shellcheck disable=SC2086  # the prerequisites are make's word list $^
made() { farm_made "$1" $prereqs; }

tool="$1"
if [ "${FARM_STAGE:-}" != submit ]; then
  for ((k = 0; k < shards; ++k)); do
    made "${files[k]}" || "$@" --rows "${ranges[k]}" -o "${files[k]}"
  done
  "$tool" --merge "${files[@]}" -o "$target" --quiet
  rm -f "${files[@]}"
  exit 0
fi

# The missing shards, as one array: task k computes shard k.
missing=() queued=() array=
for ((k = 0; k < shards; ++k)); do
  made "${files[k]}" && continue
  id="$(farm_queued_job "${files[k]}")"
  if [ -n "$id" ]; then queued+=("$id"); else missing+=("$k"); fi
done
if [ ${#missing[@]} -gt 0 ]; then
  script="$FARM_DIR/jobs/$rel.shards.sh"
  mkdir -p "$(dirname "$script")" "$(dirname "$FARM_DIR/logs/$rel")"
  { echo '#!/bin/bash'
    echo 'set -eu'
    echo 'case "$SLURM_ARRAY_TASK_ID" in'
    for k in "${missing[@]}"; do
      printf '  %s) ' "$k"; printf '%q ' "$@" --rows "${ranges[k]}" -o "${files[k]}"; echo ';;'
    done
    echo '  *) echo "no shard $SLURM_ARRAY_TASK_ID" >&2; exit 1 ;;'
    echo 'esac'
  } > "$script"
  list="$(IFS=,; echo "${missing[*]}")"
  # shellcheck disable=SC2086  # the prerequisites are make's word list $^
  dep="$(farm_dependency $prereqs)"
  array="$(farm_sbatch "$step" "$rel" "$script" --array="$list" \
           --output="$FARM_DIR/logs/$rel.shard%a.%A_%a.log" ${dep:+"$dep"})"
  for k in "${missing[@]}"; do
    rec="$(farm_record "${files[k]}")"; mkdir -p "$(dirname "$rec")"; echo "${array}_$k" > "$rec"
  done
  echo "farm: $rel: shards $list of $shards, array job $array${dep:+ ($dep)}"
fi
if [ ${#queued[@]} -gt 0 ]; then
  echo "farm: $rel: shard jobs ${queued[*]} are already queued"
  [ -z "${FARM_RUN:-}" ] || printf '%s\n' "${queued[@]}" >> "$FARM_RUN"
fi

# The merge waits for every shard's job: on a new array as a whole (Slurm takes afterok on
# one task of an array whose task was cancelled while pending as satisfied; on the array,
# as failed), on a queued task of an earlier run by its id. The shards go once the merged
# file is written.
after="${array:-}"
for id in ${queued[@]+"${queued[@]}"}; do after="${after:+$after:}$id"; done
merge_cmd=("$tool" --merge "${files[@]}" -o "$target" --quiet)
FARM_AFTER="$after" FARM_CLEANUP="${files[*]}" exec "$here/submit.sh" merge "$target" "$prereqs" -- "${merge_cmd[@]}"
