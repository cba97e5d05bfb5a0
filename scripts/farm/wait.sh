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
  if [ -f "$a" ]; then mapfile -t -O "${#ids[@]}" ids < "$a"; else ids+=("$a"); fi
done
[ ${#ids[@]} -gt 0 ] || exit 0
list="$(printf '%s\n' "${ids[@]}" | sort -u | paste -sd, -)"
last=""
while :; do
  out="$(squeue -h -j "$list" -o '%i %T %r' 2>&1)" || case "$out" in
    *"Invalid job id"*) out="" ;;
    *) echo "farm: squeue: $out (retrying)" >&2; sleep "${FARM_POLL:-1}"; continue ;;
  esac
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
    echo "farm: job $(grep -o 'JobId=[0-9]*' <<< "$line" | cut -d= -f2)$(grep -o ' ArrayTaskId=[0-9]*' <<< "$line" | sed 's/ ArrayTaskId=/_/') ($(grep -o 'JobName=[^ ]*' <<< "$line" | cut -d= -f2)): $state; log: $(grep -o 'StdOut=[^ ]*' <<< "$line" | cut -d= -f2)" >&2
  done <<< "$info"
done
exit "$failed"
