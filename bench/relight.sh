#!/usr/bin/env bash
# relight: frames per second of a light sweep (per frame: shadow rays to the swept light at view and gather
# samples, W(B), the sparse products), coefficients per row, the product's achieved bandwidth against STREAM
# (~40 GB/s, DESIGN §9) and the edit's matrix-update rate, at 320x240 with m = 16384 and 640x480 with m = 65536.
# Targets (issue 6): >= 30 FPS and >= 5 FPS. Usage: bench/relight.sh BUILD_DIR OUT_DIR (from the repository root).
# Environment: SCENE (room), LIGHT (sun), FRAMES (30), KEEPS (transport coefficients per row: "256 1024", 1024 being
# precompute-transport's default; each is its own transport), FORMAT (relight --row-format: compact),
# CONFIGS ("320x240:16384"; BIG=1 adds 640x480:65536, whose 2e10-pair transport took 7 min 41 s at --keep 256 on
# 2 cores), EDIT_SPEC (scenes/$SCENE/edits/*.json, the first; needs apply-edit and compress-edits in BUILD_DIR; the
# edit is measured on the first configuration only unless EDIT_ALL=1: apply-edit holds the raw edit in memory, ~11 GB
# at 320x240 for the room's fig. 1 edit). Inputs are cached in OUT_DIR and reused.
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scene=${SCENE:-room}
light=${LIGHT:-sun}
frames=${FRAMES:-30}
keeps=${KEEPS:-"256 1024"}
format=${FORMAT:-compact}
configs=${CONFIGS:-"320x240:16384"}
if [ "${BIG:-0}" = 1 ]; then configs="$configs 640x480:65536"; fi
first=1
spec=${EDIT_SPEC:-$(ls scenes/"$scene"/edits/*.json 2>/dev/null | head -1 || true)}
file=scenes/$scene/$scene.gltf
csv="$out/relight.csv"
# This machine's memory bandwidth, measured now: the product's GB/s is reported against it (and against DESIGN §9's 40).
stream=$("$build/bench/stream_triad")
echo "STREAM triad: $stream" >&2
echo "$stream" > "$out/stream.json"
echo "scene,resolution,gather,keep,format,view_samples,precompute_seconds,coefficients_per_row,relight_ms,sweep_fps,bandwidth_gb_s,stream_fraction,edit_rows,edit_coefficients_per_row,edit_update_seconds,edit_rows_per_second,edit_updates_per_second,edited_sweep_fps,edited_bandwidth_gb_s,sparse_update_seconds,dense_update_seconds,sparse_update_cpu_seconds,dense_update_cpu_seconds,update_distance,serve_seconds,one_shot_seconds,serve_frames" > "$csv"
serve_frames=${SERVE_FRAMES:-4}
for config in $configs; do
for keep in $keeps; do
  res=${config%:*}
  m=${config#*:}
  gather="$out/${scene}_${m}.gather"
  transport="$out/${scene}_${res}_${m}_k${keep}.transport"
  if [ ! -f "$gather" ]; then
    "$build/precompute-transport" --make-gather "$file" --gather "$m" -o "$gather" --quiet
  fi
  precompute_json="$transport.json"
  if [ ! -f "$transport" ]; then
    echo "precomputing $scene $res m=$m keep=$keep (once; cached in $out)" >&2
    "$build/precompute-transport" "$file" "$gather" --res "$res" --keep "$keep" -o "$transport" --quiet --json \
      > "$precompute_json"
  fi
  echo "relight $scene $res m=$m keep=$keep: sweep of $frames frames" >&2
  plain=$("$build/relight" "$file" "$gather" "$transport" --sweep "$frames" --sweep-light "$light" \
    --row-format "$format" --json --quiet)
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
      edited=$("$build/relight" "$file" "$gather" "$transport" --edit "$cedit" --sweep "$frames" \
        --sweep-light "$light" --row-format "$format" --json --quiet)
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
    echo "{\"id\": $f, \"output\": \"$frames_dir/s$f.exr\", \"light\": [\"$light:intensity=$f\"]}" >> "$requests"
  done
  echo "relight --serve: $serve_frames frames in one process, then as many one-shot runs" >&2
  t0=$(date +%s.%N)
  "$build/relight" "$file" "$gather" "$transport" --row-format "$format" --quiet --serve < "$requests" > "$frames_dir/replies.jsonl"
  t1=$(date +%s.%N)
  for f in $(seq 1 "$serve_frames"); do
    "$build/relight" "$file" "$gather" "$transport" --row-format "$format" --quiet --light "$light:intensity=$f" \
      -o "$frames_dir/s$f.exr"
  done
  t2=$(date +%s.%N)
  serve="{\"serve_seconds\": $(echo "$t1 - $t0" | bc), \"one_shot_seconds\": $(echo "$t2 - $t1" | bc), \"frames\": $serve_frames}"
  python3 - "$scene" "$res" "$m" "$keep" "$format" "$precompute_json" "$plain" "$edited" "$update" "$serve" >> "$csv" <<'PY'
import json, os, sys
scene, res, m, keep, fmt, pre_path, plain, edited, update, serve = sys.argv[1:11]
p, e, u, sv = json.loads(plain), json.loads(edited), json.loads(update), json.loads(serve)
pre = json.load(open(pre_path)) if os.path.exists(pre_path) and os.path.getsize(pre_path) else {}
s = p["sweep"]
row = [scene, res, m, keep, fmt, p["view_samples"], f"{pre.get('seconds', float('nan')):.1f}",
       f"{p['coefficients_per_row']:.1f}", f"{1e3 * p['timings']['total']:.2f}", f"{s['frames_per_second']:.2f}",
       f"{s['product']['bytes_per_second'] / 1e9:.2f}", f"{s['product']['fraction_of_stream']:.3f}"]
if "edit" in e:
    ed, es = e["edit"], e["sweep"]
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
row += [f"{sv['serve_seconds']:.2f}", f"{sv['one_shot_seconds']:.2f}", sv["frames"]]
print(",".join(str(x) for x in row))
PY
done
done
python3 - "$csv" "$out/stream.json" > "$out/summary.txt" <<'PY'
import csv, json, sys
rows = list(csv.DictReader(open(sys.argv[1])))
triad = json.load(open(sys.argv[2]))["triad_bytes_per_second_2_threads"] / 1e9
print(f"STREAM triad measured in this run, 2 threads: {triad:.1f} GB/s")
target = {"320x240": 30, "640x480": 8}
update_target = {"320x240": 100, "640x480": 10}
for r in rows:
    t = target.get(r["resolution"])
    verdict = "" if t is None else (f" (target >= {t}: {'met' if float(r['sweep_fps']) >= t else 'NOT met'})")
    print(f"{r['scene']} {r['resolution']} m={r['gather']} keep={r['keep']} ({r['format']} rows): {r['view_samples']} view samples, "
          f"{r['coefficients_per_row']} coefficients/row, precompute {r['precompute_seconds']} s")
    print(f"  sweep: {r['sweep_fps']} frames/s{verdict}; sparse product {r['bandwidth_gb_s']} GB/s = "
          f"{100 * float(r['bandwidth_gb_s']) / triad:.1f}% of the measured triad ({100 * float(r['stream_fraction']):.1f}% of "
          f"DESIGN's 40 GB/s); one full relight {r['relight_ms']} ms")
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
    sv, one = float(r["serve_seconds"]), float(r["one_shot_seconds"])
    print(f"  lighting pass of {n} frames: one relight --serve {sv:.2f} s against {n} one-shot runs {one:.2f} s = "
          f"{one / sv:.2f}x ({sv / n:.2f} against {one / n:.2f} s per frame, loading included)")
PY
cat "$out/summary.txt"
