#!/usr/bin/env bash
# precompute-transport with skipped rows (--skip-error) against computing every row (--skip-error 0), in one run:
# per scene the wall and CPU time of both, effective pairs/s (n·m / wall) against Embree's 16-wide tile limit
# measured in the same run (ray-limit, before and after the two transports, the higher of the two; also per CPU second),
# the share of rows interpolated, the rays traced (with the cluster visibility decisions and probe rays) and the relit
# one-bounce indirect of the skipped transport against the full one (image-mean difference and relative RMSE). CSV
# and a summary.
# Defaults: room and cornell at 320x240 × 16384 with the default --skip-error and --keep; SCENES, RES, GATHER,
# KEEP and SKIP override. PAPER=1 adds room at 640x480 × 65536 with --keep 256 (about 8 minutes per transport on
# an idle 2-core machine).
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scenes=${SCENES:-"room cornell"}
res=${RES:-320x240}
gather=${GATHER:-16384}
keep=${KEEP:-1024}
skip=${SKIP:-}
csv="$out/transport_skip.csv"
echo "scene,res,gather,keep,skip_error,seconds_full,cpu_full,seconds_skip,cpu_skip,rows,rows_interpolated,limit_mrays_per_s,effective_full,effective_skip,limit_mrays_per_cpu_s,effective_full_cpu,effective_skip_cpu,rays_full,rays_skip,cluster_decisions,cluster_probe_rays,relative_mean_difference,relative_rmse" > "$csv"
cpu_of() { awk '{print $1 + $2}' "$1"; }
run_case() {  # scene res gather keep
  local scene=$1 r=$2 m=$3 k=$4
  local file=scenes/$scene/$scene.gltf dir="$out/$scene-$r-$m"
  mkdir -p "$dir"
  "$build/precompute-transport" --make-gather "$file" --gather "$m" -o "$dir/shot.gather" --quiet
  local limit limit_after
  limit=$("$build/ray-limit" "$file" "$dir/shot.gather" --res "$r" --seconds 10 --json)
  /usr/bin/time -f "%U %S" -o "$dir/full.cpu" "$build/precompute-transport" "$file" "$dir/shot.gather" --res "$r" \
    --keep "$k" --skip-error 0 -o "$dir/full.transport" --quiet --json > "$dir/full.json"
  /usr/bin/time -f "%U %S" -o "$dir/skip.cpu" "$build/precompute-transport" "$file" "$dir/shot.gather" --res "$r" \
    --keep "$k" ${skip:+--skip-error "$skip"} -o "$dir/skip.transport" --quiet --json > "$dir/skip.json"
  limit_after=$("$build/ray-limit" "$file" "$dir/shot.gather" --res "$r" --seconds 10 --json)
  "$build/relight" "$file" "$dir/shot.gather" "$dir/full.transport" -o "$dir/full.exr" --quiet
  "$build/relight" "$file" "$dir/shot.gather" "$dir/skip.transport" -o "$dir/skip.exr" --quiet
  "$build/inspect" --image row_source -o "$dir/row_source.exr" "$dir/skip.transport"
  local err
  err=$("$build/image-error" "$dir/skip.exr" "$dir/full.exr" --layer indirect --json)
  local skip_error
  skip_error=$("$build/inspect" --header "$dir/skip.transport" | python3 -c "import json,sys; print(json.load(sys.stdin).get('skip_error', 0))")
  python3 - "$scene" "$r" "$m" "$k" "$skip_error" "$(cat "$dir/full.json")" "$(cpu_of "$dir/full.cpu")" \
    "$(cat "$dir/skip.json")" "$(cpu_of "$dir/skip.cpu")" "$limit" "$err" "$limit_after" >> "$csv" <<'PY'
import json, sys
scene, r, m, k, e = sys.argv[1:6]
full, cpu_full, skip, cpu_skip = json.loads(sys.argv[6]), float(sys.argv[7]), json.loads(sys.argv[8]), float(sys.argv[9])
before, err, after = json.loads(sys.argv[10]), json.loads(sys.argv[11]), json.loads(sys.argv[12])
limit = {key: max(before[key], after[key]) for key in ("mrays_per_s", "mrays_per_cpu_s")}
decisions = skip.get("cluster_decisions_visible", 0) + skip.get("cluster_decisions_hidden", 0)
pairs = full["pairs"]
print(f"{scene},{r},{m},{k},{e},{full['seconds']:.2f},{cpu_full:.2f},{skip['seconds']:.2f},{cpu_skip:.2f},{full['rows']},"
      f"{skip['rows_interpolated']},{limit['mrays_per_s']:.2f},{pairs / full['seconds'] / 1e6:.2f},{pairs / skip['seconds'] / 1e6:.2f},"
      f"{limit['mrays_per_cpu_s']:.2f},{pairs / cpu_full / 1e6:.2f},{pairs / cpu_skip / 1e6:.2f},"
      f"{full['rays']},{skip['rays']},{decisions},{skip.get('cluster_probe_rays', 0)},"
      f"{err['relative_mean_difference']:.5f},{err['relative_rmse']:.5f}")
PY
  rm -f "$dir/full.transport" "$dir/skip.transport"
}
for scene in $scenes; do run_case "$scene" "$res" "$gather" "$keep"; done
if [ "${PAPER:-0}" = 1 ]; then run_case room 640x480 65536 256; fi
python3 - "$csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
print("transport skip bench: --skip-error E against --skip-error 0, same run")
print(f"  {'scene':>8} {'res':>8} {'m':>6} {'E':>5} {'wall 0':>7} {'wall E':>7} {'t_E/t_0':>7} {'cpu_E/cpu_0':>11} {'interp':>7} "
      f"{'limit':>6} {'eff 0':>6} {'eff E':>6} {'eff E/limit':>11} {'per CPU s':>9} {'rays E/0':>8} {'mean diff':>9} {'rel RMSE':>8}")
for r in rows:
    print(f"  {r['scene']:>8} {r['res']:>8} {r['gather']:>6} {r['skip_error']:>5} {float(r['seconds_full']):>7.1f} "
          f"{float(r['seconds_skip']):>7.1f} {float(r['seconds_skip']) / float(r['seconds_full']):>7.2f} "
          f"{float(r['cpu_skip']) / float(r['cpu_full']):>11.2f} {int(r['rows_interpolated']) / int(r['rows']):>7.1%} "
          f"{float(r['limit_mrays_per_s']):>6.1f} {float(r['effective_full']):>6.1f} {float(r['effective_skip']):>6.1f} "
          f"{float(r['effective_skip']) / float(r['limit_mrays_per_s']):>11.2f} "
          f"{float(r['effective_skip_cpu']) / float(r['limit_mrays_per_cpu_s']):>9.2f} "
          f"{int(r['rays_skip']) / int(r['rays_full']):>8.3f} {float(r['relative_mean_difference']):>+9.4f} "
          f"{float(r['relative_rmse']):>8.4f}")
print("  limit and eff. in M pairs (rays) per second; eff. = n*m / wall; per CPU s: the same ratio per CPU second")
print("  (user + sys, less dependent on other jobs on a shared machine); errors: relit one-bounce indirect vs E = 0")
PY
