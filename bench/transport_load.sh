#!/usr/bin/env bash
# A transport's load against one read of its bytes (build/bench/transport_load, each a median of 5), for this build
# and a baseline build, interleaved in the same run, in two page-cache states:
#   cached  the file as the page cache holds it now (its folios are what the last write or read left)
#   cold    dropped from the page cache (posix_fadvise), then read from disk by the build's own
#           `inspect --verify` (its Container::open), as a first reader after a reboot or eviction would
# Medians over ROUNDS rounds of load seconds, read seconds and load ÷ read; this build's runs also print the share
# of the mapping in 2 MiB pages. The load depends on that share far more than on the hash (README).
# Usage: bench/transport_load.sh BUILD_DIR BASELINE_BUILD_DIR FILE.transport... (ROUNDS, default 3)
set -euo pipefail
build=$1
baseline=$2
shift 2
rounds=${ROUNDS:-3}
drop() {
  python3 -c 'import os, sys
fd = os.open(sys.argv[1], os.O_RDONLY); os.posix_fadvise(fd, 0, 0, os.POSIX_FADV_DONTNEED); os.close(fd)' "$1"
}
results=$(mktemp)
trap 'rm -f "$results"' EXIT
for round in $(seq "$rounds"); do
  for file in "$@"; do
    for state in cached cold; do
      for which in baseline build; do
        dir=$([ $which = build ] && echo "$build" || echo "$baseline")
        if [ $state = cold ]; then
          drop "$file"
          "$dir/inspect" --verify "$file" > /dev/null
        fi
        echo "$file $state $which $("$dir/bench/transport_load" "$file" --repeat 5 --no-decode)" >> "$results"
      done
    done
  done
done
python3 - "$results" <<'PY'
import collections, json, statistics, sys
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    file, state, which, text = line.split(" ", 3)
    runs[(file, state, which)].append(json.loads(text))
print("transport load against one read of the file (medians of the rounds; each run a median of 5)")
print(f"  {'file':<40} {'state':<7} {'build':<9} {'load s':>8} {'read s':>8} {'load/read':>10} {'2 MiB share':>12}")
for (file, state, which), js in runs.items():
    med = lambda key: statistics.median(j[key] for j in js)
    share = med("pmd_mapped_share") if all("pmd_mapped_share" in j for j in js) else float("nan")
    print(f"  {file[-40:]:<40} {state:<7} {which:<9} {med('load_seconds'):>8.4f} {med('read_seconds'):>8.4f} "
          f"{med('load_over_read'):>9.2f}x {share:>12.2f}")
print("  target: load <= 3x read")
PY
