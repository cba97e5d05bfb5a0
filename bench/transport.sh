#!/usr/bin/env bash
# precompute-transport: rays traced after skipping, traced and effective Mrays/s (effective
# = n·m pairs decided per second, skipped pairs included: the issue's measure), time split
# (tracing / transform+culling), peak memory and file size, and the relit one-bounce
# image's error against K, all against the largest K of the same run. DESIGN §9's limit
# for coherent 16-ray packets on 2 threads is 52.6 Mrays/s. CSV, summary and a gnuplot
# plot of error against file size and time.
# Defaults: room at 320x240 with m = 16384 (the issue's configuration); RES, GATHER,
# SCENE and KS override.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scene=${SCENE:-room}
res=${RES:-320x240}
gather=${GATHER:-16384}
ks=${KS:-"32 64 128 256 1024"}
file=scenes/$scene/$scene.gltf
"$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$out/shot.gather" --quiet
csv="$out/transport.csv"
echo "scene,res,gather,keep,seconds,thread_s_rows,thread_s_compress,rays,pairs,visible,mrays_per_s,effective_mrays_per_s,peak_mib,file_mib,relative_rmse,relative_mean_difference" > "$csv"
reference_k=$(echo $ks | tr ' ' '\n' | sort -n | tail -1)
for k in $(echo $ks | tr ' ' '\n' | sort -rn); do
  t="$out/k$k.transport"
  json=$("$build/precompute-transport" "$file" "$out/shot.gather" --res "$res" --keep "$k" -o "$t" --quiet --json)
  "$build/relight" "$file" "$out/shot.gather" "$t" -o "$out/k$k.exr" --quiet
  err=$("$build/image-error" "$out/k$k.exr" "$out/k$reference_k.exr" --layer indirect --json)
  size=$(stat -c %s "$t")
  python3 - "$scene" "$res" "$gather" "$k" "$json" "$err" "$size" >> "$csv" <<'PY'
import json, sys
scene, res, gather, k, j, e, size = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[4], json.loads(sys.argv[5]), json.loads(sys.argv[6]), int(sys.argv[7])
print(f"{scene},{res},{gather},{k},{j['seconds']:.2f},{j['thread_seconds_rows']:.2f},{j['thread_seconds_compress']:.2f},"
      f"{j['rays']},{j['pairs']},{j['visible']},{j['rays'] / j['seconds'] / 1e6:.2f},{j['pairs'] / j['seconds'] / 1e6:.2f},{j['peak_memory_mib']:.0f},"
      f"{size / 2**20:.1f},{e['relative_rmse']:.5f},{e['relative_mean_difference']:.5f}")
PY
  rm -f "$t"
done
python3 - "$csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
ref = max(rows, key=lambda r: int(r["keep"]))
print(f"transport bench: {ref['scene']} {ref['res']} m={ref['gather']}")
r0 = rows[0]
print(f"  rays traced after skipping: {int(r0['rays']) / int(r0['pairs']):.1%} of n*m; visible {int(r0['visible']) / int(r0['rays']):.1%} of traced")
print(f"  {'K':>6} {'wall s':>8} {'t/t_ref':>8} {'Mrays/s':>8} {'eff.':>6} {'trace%':>7} {'cull%':>6} {'MiB file':>9} {'peak MiB':>9} {'rel RMSE':>9} {'mean diff':>10}")
for r in sorted(rows, key=lambda r: int(r["keep"])):
    busy = float(r["thread_s_rows"]) + float(r["thread_s_compress"])
    print(f"  {r['keep']:>6} {float(r['seconds']):>8.1f} {float(r['seconds']) / float(ref['seconds']):>8.2f} {float(r['mrays_per_s']):>8.2f} {float(r['effective_mrays_per_s']):>6.1f} "
          f"{100 * float(r['thread_s_rows']) / busy:>6.1f}% {100 * float(r['thread_s_compress']) / busy:>5.1f}% {float(r['file_mib']):>9.1f} "
          f"{float(r['peak_mib']):>9.0f} {float(r['relative_rmse']):>9.4f} {float(r['relative_mean_difference']):>+10.4f}")
print(f"  error is the relit one-bounce indirect against K={ref['keep']} of the same run;")
print(f"  Mrays/s traced, eff. = n*m pairs per second; DESIGN section 9 limit (16-ray packets, 2 threads): 52.6")
PY
if command -v gnuplot >/dev/null; then
  gnuplot <<GP
set terminal pngcairo size 1200,500
set output "$out/transport_error.png"
set datafile separator ","
set multiplot layout 1,2
set logscale xy
set ylabel "relative RMSE of the relit indirect vs the largest K"
set xlabel "file size (MiB)"
plot "< tail -n +2 $csv | grep -v ',0.00000,'" using 14:15 with linespoints pt 7 title "$scene $res m=$gather"
set xlabel "wall time (s)"
plot "< tail -n +2 $csv | grep -v ',0.00000,'" using 5:15 with linespoints pt 7 title "$scene $res m=$gather"
unset multiplot
GP
  echo "plot: $out/transport_error.png"
fi
