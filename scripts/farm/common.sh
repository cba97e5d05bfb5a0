# Sourced by scripts/farm/*.sh: where Slurm is, job records, and the one sbatch call.
#
# A job record, $FARM_DIR/jobs/REL.job, holds the id of the job that makes the file REL
# (its path below the shot folder). It lets a later make run find a job still in the queue
# (reuse it, or depend on it) instead of submitting the step again. The job's script sits
# beside it as REL.sh and its log (stdout and stderr) is $FARM_DIR/logs/REL.JOBID.log.

# The cluster: the system's Slurm when it is configured, else scripts/local-slurm.sh's.
if [ -z "${SLURM_CONF:-}" ] && [ ! -f /etc/slurm/slurm.conf ] &&
   [ -f "${ICHEAT_SLURM_DIR:-/var/lib/icheat-slurm}/slurm.conf" ]; then
  export SLURM_CONF="${ICHEAT_SLURM_DIR:-/var/lib/icheat-slurm}/slurm.conf"
fi

farm_die() { echo "farm: error: $*" >&2; exit 1; }

# REL: a path below the shot folder $FARM_SHOT (the key of its record and log).
farm_rel() {
  local p="$1"
  case "$p" in "$FARM_SHOT"/*) p="${p#"$FARM_SHOT"/}" ;; esac
  printf '%s' "$p"
}
farm_record() { printf '%s/jobs/%s.job' "$FARM_DIR" "$(farm_rel "$1")"; }

# Prints the state of job ID ("PENDING", "RUNNING", ...) while it is in the queue, nothing
# once it has left. A job whose dependency failed can never start: it is cancelled here
# (it is ours: made from a record) and counts as gone.
farm_queued() {
  local out
  out="$(squeue -h -j "$1" -o '%T %r' 2>&1)" || {
    case "$out" in *"Invalid job id"*) return 0 ;; esac
    farm_die "squeue: $out"
  }
  out="$(printf '%s\n' "$out" | head -1)"
  case "$out" in
    "") ;;
    *DependencyNeverSatisfied*) scancel "$1" 2>/dev/null || true ;;
    *) printf '%s' "${out%% *}" ;;
  esac
}

# Made: FILE exists and is newer than every one of PREREQUISITES, and none of them is
# missing or has a job in the queue (about to be made again).
farm_made() {
  local f="$1" p; shift
  [ -e "$f" ] || return 1
  for p in "$@"; do [ -e "$p" ] && [ "$f" -nt "$p" ] || return 1; done
  for p in "$@"; do [ -z "$(farm_queued_job "$p")" ] || return 1; done
}

# The queued job of the record of FILE, if any.
farm_queued_job() {
  local rec id
  rec="$(farm_record "$1")"
  [ -s "$rec" ] || return 0
  id="$(cat "$rec")"
  [ -n "$(farm_queued "$id")" ] && printf '%s' "$id"
  return 0
}

# --dependency=afterok:ID:... on the queued jobs of FILES and the ids in $FARM_AFTER
# (colon-separated). A missing file with no queued job cannot be waited for: make submits
# prerequisites first, so that job has failed or was cancelled since (its log says why).
farm_dependency() {
  local ids="" f id
  for f in "$@"; do
    id="$(farm_queued_job "$f")"
    if [ -n "$id" ]; then ids="$ids:$id"
    elif [ ! -e "$f" ]; then farm_die "$f: missing and no job is queued to make it (see $FARM_DIR/logs/$(farm_rel "$f").*.log)"
    fi
  done
  ids="$ids${FARM_AFTER:+:$FARM_AFTER}"
  [ -n "$ids" ] && printf -- '--dependency=afterok%s' "$ids"
  return 0
}

# farm_sbatch STEP NAME SCRIPT [SBATCH OPTION...]: submits SCRIPT, prints the job id and
# adds it to this make run's list ($FARM_RUN). Resources of STEP come from the environment
# FARM_MEM_STEP (MiB), FARM_TIME_STEP (minutes), FARM_CPUS_STEP, as mk/farm.mk exports them.
farm_sbatch() {
  local step="$1" name="$2" script="$3"; shift 3
  local mem time cpus id
  # A step without requests of its own (a new recipe) gets the defaults' (FARM_MEM_default, ...).
  mem="$(printenv "FARM_MEM_$step" || printenv FARM_MEM_default || true)"
  time="$(printenv "FARM_TIME_$step" || printenv FARM_TIME_default || true)"
  cpus="$(printenv "FARM_CPUS_$step" || printenv FARM_CPUS_default || true)"
  # shellcheck disable=SC2086  # FARM_SBATCH is a list of options
  id="$(sbatch --parsable --job-name="icheat-$step-$(basename "$name")" --kill-on-invalid-dep=yes \
        ${mem:+--mem=$mem} ${time:+--time=$time} --cpus-per-task="${cpus:-1}" \
        ${FARM_PARTITION:+--partition=$FARM_PARTITION} ${FARM_SBATCH:-} "$@" "$script")" ||
    farm_die "sbatch refused $script"
  id="${id%%;*}"  # --parsable prints ID or ID;CLUSTER
  [ -n "${FARM_RUN:-}" ] && echo "$id" >> "$FARM_RUN"
  printf '%s' "$id"
}

# A job script that runs one command line (quoted word for word), then removes the files
# $FARM_CLEANUP names (a merge's shards) once the command has succeeded.
farm_write_script() {
  local path="$1"; shift
  mkdir -p "${path%/*}"
  { echo '#!/bin/bash'
    echo 'set -eu'
    printf '%q ' "$@"; echo
    # shellcheck disable=SC2086  # a list of paths
    [ -z "${FARM_CLEANUP:-}" ] || { printf 'rm -f '; printf '%q ' $FARM_CLEANUP; echo; }
  } > "$path.tmp"
  mv "$path.tmp" "$path"
}
