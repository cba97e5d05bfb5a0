#!/usr/bin/env bash
# wait.sh ID|FILE...: waits until the Slurm jobs ID (or those listed in FILE, one a line, as
# a make run with FARM=slurm writes them) have left the queue, printing progress as it
# changes. A job whose dependency failed is cancelled, not waited for. Then reports every
# job that did not complete, with its log; exit 0 when all completed, 1 otherwise.
# FARM_POLL: seconds between looks at the queue (default 1).
set -eu
here="$(cd "$(dirname "$0")" && pwd)"
. "$here/common.sh"
ids=()
for a in "$@"; do
  if [[ "$a" =~ ^[0-9]+(_[0-9]+)?$ ]]; then ids+=("$a")
  elif [ -f "$a" ]; then mapfile -t -O "${#ids[@]}" ids < "$a"
  fi  # a list that is gone (make clean) has nothing to wait for
done
[ ${#ids[@]} -gt 0 ] || exit 0
list="$(printf '%s\n' "${ids[@]}" | sort -u | paste -sd, -)"
last="" errors=0
while :; do
  out="$(squeue -h -j "$list" -o '%i %T %r' 2>&1)" || case "$out" in
    *"Invalid job id"*) out="" ;;
    *) errors=$((errors + 1))
       [ "$errors" -le 60 ] || farm_die "squeue keeps failing: $out"
       echo "farm: squeue: $out (retrying)" >&2; sleep "${FARM_POLL:-1}"; continue ;;
  esac
  errors=0
  [ -z "$out" ] && break
  # Jobs waiting on a failed job: cancel them (Slurm's kill_invalid_depend may be off).
  printf '%s\n' "$out" | awk '/DependencyNeverSatisfied/ {print $1}' | xargs -r scancel
  now="farm: $(printf '%s\n' "$out" | awk '{print tolower($2)}' | sort | uniq -c | awk '{printf "%s%s %s", s, $1, $2; s=", "}')"
  [ "$now" != "$last" ] && echo "$now" >&2 && last="$now"
  sleep "${FARM_POLL:-1}"
done
failed=0
for id in ${list//,/ }; do
  info="$(scontrol -o show job "$id" 2>/dev/null || true)"
  [ -n "$info" ] || continue  # forgotten by the controller: the make check that follows judges its output
  # An array record lists one line per task; every task must have completed.
  while read -r line; do
    state="$(grep -o 'JobState=[A-Z_]*' <<< "$line" | cut -d= -f2)"
    [ "$state" = COMPLETED ] && continue
    failed=1
    job="$(grep -o 'JobId=[0-9]*' <<< "$line" | head -1 | cut -d= -f2)"
    task="$(grep -o ' ArrayTaskId=[0-9]*' <<< "$line" | cut -d= -f2)"
    [ -n "$task" ] && job="$(grep -o 'ArrayJobId=[0-9]*' <<< "$line" | cut -d= -f2)_$task"
    reason="$(grep -o ' Reason=[^ ]*' <<< "$line" | cut -d= -f2)"
    echo "farm: job $job ($(grep -o 'JobName=[^ ]*' <<< "$line" | cut -d= -f2)): $state${reason:+ ($reason)}; log: $(grep -o 'StdOut=[^ ]*' <<< "$line" | cut -d= -f2)" >&2
  done <<< "$info"
done
exit "$failed"
