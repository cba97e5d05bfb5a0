#!/usr/bin/env bash
# farm: the wall time of one small shot made here (make, no FARM) against the same shot
# made through Slurm (make FARM=slurm, SHARDS row shards per transport), the local run the
# baseline of the same round, and whether the two made the same data (tests/farm/same_data.sh). The shot is
# cornell over FRAMES with its key at the first frame (the other frames interp-keys edits), a transport per frame. Usage: bench/farm.sh BUILD_DIR OUT_DIR (from the
# repository root; as root, it starts the local Slurm, scripts/local-slurm.sh).
# Environment: RES (80x60), GATHER (1024), SPP (16), FRAMES (0-2), SHARDS (2), RUNS
# (3 interleaved rounds; the summary gives medians).
set -euo pipefail
build="$(cd "$1" && pwd)" out="$2"
mkdir -p "$out"
res=${RES:-80x60} gather=${GATHER:-1024} spp=${SPP:-16} frames=${FRAMES:-0-2} shards=${SHARDS:-2} runs=${RUNS:-3}
scripts/local-slurm.sh status >/dev/null 2>&1 || scripts/local-slurm.sh start
# REUSE=0: cornell is static, and the farm's cost is measured on a transport per frame.
vars=(RES="$res" GATHER="$gather" SPP="$spp" REUSE=0)
csv="$out/farm.csv"
echo "round,resolution,gather,frames,shards,local_seconds,farm_seconds,farm_over_local,identical" > "$csv"
now() { date +%s.%N; }
shot=(-f Makefile.shots -o build -o setup --no-print-directory BUILD="$build" SCENE=cornell FRAMES="$frames" "${vars[@]}")
for ((r = 1; r <= runs; ++r)); do
  rm -rf "$out/local" "$out/farm"
  t0=$(now); make "${shot[@]}" OUT="$out/local" > "$out/local.log" 2>&1; t1=$(now)
  make "${shot[@]}" OUT="$out/farm" FARM=slurm SHARDS="$shards" > "$out/farm.log" 2>&1; t2=$(now)
  identical=yes
  tests/farm/same_data.sh "$build" "$out/local/cornell" "$out/farm/cornell" >/dev/null || identical=no
  printf '%s,%s,%s,%s,%s,%.2f,%.2f,%.3f,%s\n' "$r" "$res" "$gather" "$frames" "$shards" \
    "$(echo "$t1 - $t0" | bc)" "$(echo "$t2 - $t1" | bc)" "$(echo "($t2 - $t1) / ($t1 - $t0)" | bc -l)" "$identical" >> "$csv"
  tail -1 "$csv" >&2
done
python3 - "$csv" > "$out/summary.txt" <<'PY'
import csv, statistics, sys
rows = list(csv.DictReader(open(sys.argv[1])))
med = lambda k: statistics.median(float(r[k]) for r in rows)
print(f"farm bench: {rows[0]['resolution']}, gather {rows[0]['gather']}, {rows[0]['frames']} frames, "
      f"{rows[0]['shards']} shards, medians of {len(rows)} rounds")
print(f"  local make        {med('local_seconds'):7.2f} s   1.00")
print(f"  make FARM=slurm   {med('farm_seconds'):7.2f} s   {med('farm_over_local'):.2f} (ratio per round, median)")
print(f"  same data (container sections, PNGs) in every round: {all(r['identical'] == 'yes' for r in rows)}")
PY
cat "$out/summary.txt"
