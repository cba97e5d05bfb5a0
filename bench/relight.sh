#!/usr/bin/env bash
# relight: frames per second of a light sweep (per frame: shadow rays to the swept light at view and gather
# samples, W(B), the sparse products), coefficients per row, the product's achieved bandwidth against a STREAM triad
# measured in this run, the transport's size and load time against reading its bytes once, and the edit's
# matrix-update rate, at 320x240 with m = 16384 and 640x480 with m = 65536. Targets: >= 30 FPS and >= 8 FPS; <= 6
# bytes per kept coefficient; load <= 3x a read; >= 100 and >= 10 matrix updates/s.
# Each transport is computed once with float rows (the 16-byte encoding of container 1.2, the baseline) and converted
# to packed rows by `precompute-transport --merge --row-encoding packed` (the bytes a packed run writes), and both are
# measured side by side in the same run: packed rows streamed as stored against compact (8 B) and float (16 B) rows
# made from the float file, with the packed image's mean difference from the float one.
# Usage: bench/relight.sh BUILD_DIR OUT_DIR (from the repository root).
# Environment: BOUNCES (relight --bounces for every run), SERVE_FRAMES (4; 0 skips the lighting pass), SCENE (room), LIGHT (sun), FRAMES (30), KEEPS (transport coefficients per row: "1024", precompute-
# transport's default; each is its own transport), CONFIGS ("320x240:16384"; BIG=1 adds 640x480:65536, whose 2e10-pair
# transport took 7 min 41 s at --keep 256 on 2 cores), EDIT_SPEC (scenes/$SCENE/edits/*.json, the first, or none; needs
# apply-edit and compress-edits in BUILD_DIR; the edit is measured on the first configuration only unless EDIT_ALL=1:
# apply-edit holds the raw edit in memory, ~11 GB at 320x240 for the room's fig. 1 edit). Inputs are cached in OUT_DIR
# and reused. A scene without punctual lights (cornell) has no sweep: its frame rate is that of the per-lighting
# products of one relight (the bounces, W(B) and T·W(B)), reported as product_fps. The sweep's CPU seconds per frame
# and the load average stand beside its frame rate (the machine may be shared). The lighting pass reports the --serve
# process's first frame (which traces the emitters' direct light, kept for the others) and its later frames' median,
# against the frame-rate target of the resolution. bench/product_bench times
# T·W(B) alone for every build of the packed product, in wall and CPU seconds, checked against the double product.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scene=${SCENE:-room}
light=${LIGHT:-sun}
frames=${FRAMES:-30}
keeps=${KEEPS:-"1024"}
format=packed
configs=${CONFIGS:-"320x240:16384"}
if [ "${BIG:-0}" = 1 ]; then configs="$configs 640x480:65536"; fi
first=1
spec=${EDIT_SPEC:-$(ls scenes/"$scene"/edits/*.json 2>/dev/null | head -1 || true)}
if [ "$spec" = none ]; then spec=""; fi
# relight --bounces for every run (default: relight's own, which needs the gather-to-gather transfer F). F is computed
# by the first run of a configuration and read by the others (--bounce-cache, per scene and gather count in OUT_DIR):
# at M = 65536 it takes minutes.
bounce_args=()
if [ -n "${BOUNCES:-}" ]; then bounce_args=(--bounces "$BOUNCES"); fi
bounce_base=("${bounce_args[@]}")
file=scenes/$scene/$scene.gltf
csv="$out/relight.csv"
# This machine's memory bandwidth, measured now: the product's GB/s is reported against it.
stream=$("$build/bench/stream_triad")
echo "STREAM triad: $stream" >&2
echo "$stream" > "$out/stream.json"
echo "scene,resolution,gather,keep,format,bytes_per_coefficient_streamed,file_bytes,file_bytes_per_coefficient,read_seconds,relight_transport_load_seconds,load_seconds,load_over_read,product_fps,sweep_fps,sweep_cpu_ms_per_frame,load_average,bandwidth_gb_s,triad_fraction,indirect_mean_vs_float,row_error_mean,row_error_max,rows_by_rank" > "$out/representations.csv"
echo "scene,resolution,gather,keep,format,view_samples,precompute_seconds,coefficients_per_row,relight_ms,sweep_fps,bandwidth_gb_s,stream_fraction,edit_rows,edit_coefficients_per_row,edit_update_seconds,edit_rows_per_second,edit_updates_per_second,edited_sweep_fps,edited_bandwidth_gb_s,sparse_update_seconds,dense_update_seconds,sparse_update_cpu_seconds,dense_update_cpu_seconds,update_distance,serve_seconds,one_shot_seconds,serve_frames,serve_first_frame_seconds,serve_later_frame_seconds,serve_first_relight_seconds,serve_later_relight_seconds" > "$csv"
serve_frames=${SERVE_FRAMES:-4}
for config in $configs; do
for keep in $keeps; do
  res=${config%:*}
  m=${config#*:}
  gather="$out/${scene}_${m}.gather"
  bounce_args=("${bounce_base[@]}" --bounce-cache "$out/${scene}_${m}.gtransfer")
  transport="$out/${scene}_${res}_${m}_k${keep}.transport"
  if [ ! -f "$gather" ]; then
    "$build/precompute-transport" --make-gather "$file" --gather "$m" -o "$gather" --quiet
  fi
  precompute_json="$transport.json"
  float_transport="${transport%.transport}.float.transport"
  if [ ! -f "$float_transport" ]; then
    echo "precomputing $scene $res m=$m keep=$keep (once; cached in $out)" >&2
    "$build/precompute-transport" "$file" "$gather" --res "$res" --keep "$keep" --row-encoding float \
      -o "$float_transport" --quiet --json > "$precompute_json"
  fi
  if [ ! -f "$transport" ]; then
    "$build/precompute-transport" --merge "$float_transport" --row-encoding packed -o "$transport" --quiet
  fi
  # The representations side by side: size and load against a read of the same bytes, then the frame rate and
  # the relit image of each (packed rows as stored; compact and float rows made from the float file).
  echo "load of $transport and $float_transport against reading them" >&2
  load_packed=$("$build/bench/transport_load" "$transport" --repeat 5 --no-decode)
  load_float=$("$build/bench/transport_load" "$float_transport" --repeat 3 --no-decode)
  echo "T·W(B) over $transport: every build of the packed product against the double product" >&2
  "$build/bench/product_bench" "$transport" --repeat 5 > "$out/product_${scene}_${res}_${m}_k${keep}.json"
  has_light=$(python3 -c "import json,sys; g=json.load(open(sys.argv[1])); print(1 if any('KHR_lights_punctual' in n.get('extensions', {}) for n in g.get('nodes', [])) else 0)" "$file")
  reps="{}"
  for rep in "packed:$transport" "compact:$float_transport" "float:$float_transport"; do
    fmt=${rep%%:*}
    path=${rep#*:}
    echo "relight $scene $res m=$m keep=$keep, $fmt rows" >&2
    one=$("$build/relight" "$file" "$gather" "$path" --row-format "$fmt" "${bounce_args[@]}" -o "$out/${scene}_${res}_${fmt}.exr" \
      --json --quiet)
    sw="{}"
    if [ "$has_light" = 1 ]; then
      sw=$("$build/relight" "$file" "$gather" "$path" --row-format "$fmt" "${bounce_args[@]}" --sweep "$frames" --sweep-light "$light" \
        --json --quiet)
    fi
    reps=$(python3 -c "import json,sys; r=json.loads(sys.argv[1]); r[sys.argv[2]]={'one': json.loads(sys.argv[3]), 'sweep': json.loads(sys.argv[4])}; print(json.dumps(r))" "$reps" "$fmt" "$one" "$sw")
  done
  python3 - "$scene" "$res" "$m" "$keep" "$load_packed" "$load_float" "$reps" "$out/stream.json" >> "$out/representations.csv" <<'PY'
import json, sys
scene, res, m, keep = sys.argv[1:5]
lp, lf, reps = json.loads(sys.argv[5]), json.loads(sys.argv[6]), json.loads(sys.argv[7])
triad = json.load(open(sys.argv[8]))["triad_bytes_per_second_2_threads"]
ref = reps["float"]["one"]["means"]["indirect"]
for fmt in ("packed", "compact", "float"):
    one, sw = reps[fmt]["one"], reps[fmt]["sweep"]
    load = lp if fmt == "packed" else lf
    t = one["timings"]
    per_lighting = t["product"] + t["transform"] + t["bounces"]
    product_fps = 1 / per_lighting if per_lighting > 0 else 0
    sweep_fps = sw.get("sweep", {}).get("frames_per_second", float("nan"))
    # CPU seconds of all threads per sweep frame: beside the wall-clock rate on a machine shared with other jobs.
    cpu_ms = 1e3 * sw["sweep"]["cpu_seconds"] / sw["sweep"]["frames"] if "cpu_seconds" in sw.get("sweep", {}) else float("nan")
    load_average = open("/proc/loadavg").read().split()[0]
    bw = (sw.get("sweep", {}).get("product") or one["product"])["bytes_per_second"]
    err = one.get("packed_row_error", one.get("compact_row_error", {"mean": 0, "max": 0}))
    print(",".join(str(x) for x in [scene, res, m, keep, fmt, f"{one['coefficient_bytes']:.3f}", load["bytes"],
          f"{load['bytes_per_coefficient']:.3f}", f"{load['read_seconds']:.4f}", f"{one['transport_load_seconds']:.4f}",
          f"{load['load_seconds']:.4f}", f"{load['load_over_read']:.2f}", f"{product_fps:.1f}", f"{sweep_fps:.2f}", f"{cpu_ms:.1f}", load_average,
          f"{bw / 1e9:.2f}", f"{bw / triad:.3f}", f"{one['means']['indirect'] / ref - 1:.3e}", f"{err['mean']:.3e}",
          f"{err['max']:.3e}", json.dumps(one.get("packed_rows_by_rank", "")).replace(",", ";")]))
PY
  echo "relight $scene $res m=$m keep=$keep: sweep of $frames frames" >&2
  sweep_args=()
  if [ "$has_light" = 1 ]; then sweep_args=(--sweep "$frames" --sweep-light "$light"); else sweep_args=(-o "$out/${scene}_${res}_plain.exr"); fi
  plain=$("$build/relight" "$file" "$gather" "$transport" "${sweep_args[@]}" "${bounce_args[@]}" --row-format "$format" --json --quiet)
  edited="{}"
  update="{}"
  if [ "$first" = 1 ] || [ "${EDIT_ALL:-0}" = 1 ]; then
    if [ -n "$spec" ] && [ -x "$build/apply-edit" ] && [ -x "$build/compress-edits" ]; then
      raw="$out/${scene}_${res}_${m}_k${keep}.edit"
      cedit="$out/${scene}_${res}_${m}_k${keep}.cedit"
      if [ ! -f "$cedit" ]; then
        echo "applying and compressing $spec" >&2
        "$build/apply-edit" "$file" "$gather" "$transport" "$spec" -o "$raw" --quiet
        "$build/compress-edits" "$raw" -o "$cedit" --quiet
      fi
      echo "relight $scene $res m=$m with $cedit: matrix update, then a sweep of $frames frames" >&2
      edited=$("$build/relight" "$file" "$gather" "$transport" --edit "$cedit" "${sweep_args[@]}" "${bounce_args[@]}" \
        --row-format "$format" --json --quiet)
      if [ -x "$build/bench/edit_update_bench" ]; then
        echo "matrix update of $cedit: sparse against the dense reference" >&2
        update=$("$build/bench/edit_update_bench" "$file" "$gather" "$transport" "$cedit" --repeat 5)
      fi
    else
      echo "no edit measured (needs $build/apply-edit, $build/compress-edits and an edit spec)" >&2
    fi
  fi
  first=0
  # A lighting pass: SERVE_FRAMES light settings, through one --serve process and through one-shot runs.
  frames_dir="$out/serve_frames"
  mkdir -p "$frames_dir"
  requests="$frames_dir/requests.jsonl"
  : > "$requests"
  for f in $(seq 1 "$serve_frames"); do
    if [ "$has_light" = 1 ]; then lights="[\"$light:intensity=$f\"]"; else lights="[]"; fi
    echo "{\"id\": $f, \"output\": \"$frames_dir/s$f.exr\", \"light\": $lights}" >> "$requests"
  done
  echo "relight --serve: $serve_frames frames in one process, then as many one-shot runs" >&2
  t0=$(date +%s.%N)
  "$build/relight" "$file" "$gather" "$transport" --row-format "$format" "${bounce_args[@]}" --quiet --serve < "$requests" > "$frames_dir/replies.jsonl"
  t1=$(date +%s.%N)
  for f in $(seq 1 "$serve_frames"); do
    light_args=()
    if [ "$has_light" = 1 ]; then light_args=(--light "$light:intensity=$f"); fi
    "$build/relight" "$file" "$gather" "$transport" --row-format "$format" "${bounce_args[@]}" --quiet "${light_args[@]}" \
      -o "$frames_dir/s$f.exr"
  done
  t2=$(date +%s.%N)
  # Per frame in the --serve process, from its replies (relighting and writing the EXR): the first frame traces the
  # emitters' direct light, which later frames reuse.
  per_frame=$(python3 - "$frames_dir/replies.jsonl" <<'PY'
import json, sys, statistics as st
r = [j for j in (json.loads(l) for l in open(sys.argv[1]) if l.strip()) if j.get("ok")]
nan = float("nan")
med = lambda k: st.median(j[k] for j in r[1:]) if len(r) > 1 else nan
print(json.dumps({"first": r[0]["seconds"] if r else nan, "first_relight": r[0]["relight_seconds"] if r else nan,
                  "later": med("seconds"), "later_relight": med("relight_seconds")}))
PY
)
  serve="{\"serve_seconds\": $(python3 -c "print($t1 - $t0)"), \"one_shot_seconds\": $(python3 -c "print($t2 - $t1)"), \"frames\": $serve_frames, \"per_frame\": $per_frame}"
  python3 - "$scene" "$res" "$m" "$keep" "$format" "$precompute_json" "$plain" "$edited" "$update" "$serve" "$out/stream.json" >> "$csv" <<'PY'
import json, os, sys
scene, res, m, keep, fmt, pre_path, plain, edited, update, serve, stream = sys.argv[1:12]
triad = json.load(open(stream))["triad_bytes_per_second_2_threads"]
nosweep = lambda j: j.get("sweep") or {"frames_per_second": float("nan"), "product": j["product"]}
p, e, u, sv = json.loads(plain), json.loads(edited), json.loads(update), json.loads(serve)
pre = json.load(open(pre_path)) if os.path.exists(pre_path) and os.path.getsize(pre_path) else {}
s = nosweep(p)
row = [scene, res, m, keep, fmt, p["view_samples"], f"{pre.get('seconds', float('nan')):.1f}",
       f"{p['coefficients_per_row']:.1f}", f"{1e3 * p['timings']['total']:.2f}", f"{s['frames_per_second']:.2f}",
       f"{s['product']['bytes_per_second'] / 1e9:.2f}", f"{s['product']['bytes_per_second'] / triad:.3f}"]
if "edit" in e:
    ed, es = e["edit"], nosweep(e)
    secs = ed.get("matrix_update_seconds", 0.0)
    row += [ed["rows"], f"{ed.get('coefficients_per_row', 0):.1f}", f"{secs:.3f}",
            f"{ed.get('matrix_update_rows_per_second', 0):.0f}", f"{1 / secs if secs else 0:.2f}",
            f"{es['frames_per_second']:.2f}", f"{es['product']['bytes_per_second'] / 1e9:.2f}"]
else:
    row += [""] * 7
if "sparse_seconds" in u:
    row += [f"{u['sparse_seconds']:.4f}", f"{u['dense_seconds']:.4f}", f"{u['sparse_cpu_seconds']:.4f}",
            f"{u['dense_cpu_seconds']:.4f}", f"{u['relative_l2_distance']:.3g}"]
else:
    row += [""] * 5
row += [f"{sv['serve_seconds']:.2f}", f"{sv['one_shot_seconds']:.2f}", sv["frames"],
        f"{sv['per_frame']['first']:.4f}", f"{sv['per_frame']['later']:.4f}",
        f"{sv['per_frame']['first_relight']:.4f}", f"{sv['per_frame']['later_relight']:.4f}"]
print(",".join(str(x) for x in row))
PY
done
done
python3 - "$csv" "$out/stream.json" "$out/representations.csv" "$out" > "$out/summary.txt" <<'PY'
import csv, glob, json, os, sys
rows = list(csv.DictReader(open(sys.argv[1])))
triad = json.load(open(sys.argv[2]))["triad_bytes_per_second_2_threads"] / 1e9
print(f"STREAM triad measured in this run, 2 threads: {triad:.1f} GB/s")
fps_target = {"320x240": 30, "640x480": 8}
for r in csv.DictReader(open(sys.argv[3])):
    t = fps_target.get(r["resolution"], 0)
    fps = (r["sweep_fps"] + f" (CPU {r['sweep_cpu_ms_per_frame']} ms per frame, load average {r['load_average']})"
           if r["sweep_fps"] != "nan" else r["product_fps"] + " (bounces and products only)")
    print(f"{r['scene']} {r['resolution']} m={r['gather']} keep={r['keep']}, {r['format']} rows: "
          f"{r['bytes_per_coefficient_streamed']} B/coefficient streamed, file {int(r['file_bytes']) / 1e6:.1f} MB = "
          f"{r['file_bytes_per_coefficient']} B/coefficient (target <= 6: packed only); load {r['load_seconds']} s = "
          f"{r['load_over_read']}x a read of {r['read_seconds']} s (target <= 3); {fps} frames/s (target >= {t}) at "
          f"{r['bandwidth_gb_s']} GB/s = {100 * float(r['triad_fraction']):.1f}% of the triad; indirect mean "
          f"{r['indirect_mean_vs_float']} against float rows, row error mean {r['row_error_mean']} max "
          f"{r['row_error_max']}; rows by rank {r['rows_by_rank']}")
for path in sorted(glob.glob(os.path.join(sys.argv[4], "product_*.json"))):
    p = json.load(open(path))
    builds = ", ".join(f"{k} {1e3 * v['seconds']:.1f} ms ({1e3 * v['cpu_seconds']:.1f} CPU ms)"
                       + ("" if v.get("same_bytes", True) else " NOT the same bytes") for k, v in p["builds"].items())
    print(f"{os.path.basename(path)[8:-5]}: T·W(B) of {p['coefficients']} coefficients: {builds}; "
          f"{p['bytes_per_second'] / 1e9:.2f} GB/s = {100 * p['bytes_per_second'] / 1e9 / triad:.1f}% of the triad; "
          f"against the double product: mean {p['mean_relative_difference']:.2e}, max {p['max_relative_difference']:.2e}")
target = {"320x240": 30, "640x480": 8}
update_target = {"320x240": 100, "640x480": 10}
for r in rows:
    t = target.get(r["resolution"])
    verdict = "" if t is None else (f" (target >= {t}: {'met' if float(r['sweep_fps']) >= t else 'NOT met'})")
    print(f"{r['scene']} {r['resolution']} m={r['gather']} keep={r['keep']} ({r['format']} rows): {r['view_samples']} view samples, "
          f"{r['coefficients_per_row']} coefficients/row, precompute {r['precompute_seconds']} s")
    print(f"  sweep: {r['sweep_fps']} frames/s{verdict}; sparse product {r['bandwidth_gb_s']} GB/s = "
          f"{100 * float(r['stream_fraction']):.1f}% of the measured triad; one full relight {r['relight_ms']} ms")
    if r["edit_rows"]:
        print(f"  edit: {r['edit_rows']} edited rows, E at {r['edit_coefficients_per_row']} coefficients/row; matrix "
              f"update {r['edit_update_seconds']} s = {r['edit_rows_per_second']} rows/s = "
              f"{r['edit_updates_per_second']} updates/s (paper: 10/s on a 2008 GPU); edited sweep "
              f"{r['edited_sweep_fps']} frames/s at {r['edited_bandwidth_gb_s']} GB/s")
    if r["sparse_update_seconds"]:
        s, d = float(r["sparse_update_seconds"]), float(r["dense_update_seconds"])
        sc, dc = float(r["sparse_update_cpu_seconds"]), float(r["dense_update_cpu_seconds"])
        t = update_target.get(r["resolution"])
        verdict = "" if t is None else f" (target >= {t}/s: {'met' if 1 / s >= t else 'NOT met'})"
        print(f"  matrix update, sparse against the dense reference of the same run: {1 / s:.2f} against {1 / d:.2f} "
              f"updates/s = {d / s:.2f}x{verdict}; CPU seconds {sc:.3f} against {dc:.3f} = {dc / sc:.2f}x "
              f"({2 / sc:.1f} updates/s on 2 idle cores); relative L2 distance {r['update_distance']}")
    n = int(r["serve_frames"])
    if n == 0:
        continue
    sv, one = float(r["serve_seconds"]), float(r["one_shot_seconds"])
    print(f"  lighting pass of {n} frames: one relight --serve {sv:.2f} s against {n} one-shot runs {one:.2f} s = "
          f"{one / sv:.2f}x ({sv / n:.2f} against {one / n:.2f} s per frame, loading included)")
    later, relit = float(r["serve_later_frame_seconds"]), float(r["serve_later_relight_seconds"])
    if later == later and relit > 0:
        t = target.get(r["resolution"])
        verdict = "" if t is None else f" (target >= {t}: {'met' if 1 / relit >= t else 'NOT met'})"
        print(f"  --serve per frame: first {r['serve_first_relight_seconds']} s relighting ({r['serve_first_frame_seconds']} s "
              f"with the EXR written), later frames (median) {relit:.4f} s relighting = {1 / relit:.2f} frames/s{verdict} "
              f"({later:.4f} s = {1 / later:.2f} frames/s with the EXR written)")
PY
cat "$out/summary.txt"
