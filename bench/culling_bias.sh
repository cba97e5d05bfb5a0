#!/usr/bin/env bash
# Culling bias: the default transport (precompute-transport's default skipping and packed rows, --keep K)
# against the same transport keeping every nonzero coefficient (--keep 0), relit with one indirect bounce
# (relight --bounces 0) and with relight's default bounces; and, as "default+F", the default transport at the default
# bounces against keeping every coefficient of both the transport and the gather-to-gather transfer F (relight
# --bounce-keep 0), so F's own culling (--bounce-keep, default 256) is counted too. Per scene and bounce setting: the relative
# difference of the image mean (indirect layer and the whole beauty image) and the relative RMSE of the
# indirect layer, with the two files' sizes. The keep-all transport is the same run's baseline.
# Usage: bench/culling_bias.sh BUILD_DIR OUT_DIR (from the repository root).
# Environment: SCENES ("cornell room stairs"), RES (160x120), GATHER (16384), KEEP (1024, the shot default),
# KEEP_FILES=1 keeps the transports (a keep-all one is 0.5-1 GB at 160x120 x 16384), REUSE=1 takes the
# transports and images already in OUT_DIR instead of making them again (e.g. after KEEP_FILES=1).
set -euo pipefail
build=$1
out=$2
mkdir -p "$out"
scenes=${SCENES:-"cornell room stairs"}
res=${RES:-160x120}
gather=${GATHER:-16384}
keep=${KEEP:-1024}
csv="$out/culling_bias.csv"
echo "scene,res,gather,keep,bounces,file_mib_keep,file_mib_all,coefficients_keep,coefficients_all,indirect_mean_difference,beauty_mean_difference,indirect_relative_rmse" > "$csv"
for scene in $scenes; do
  file=scenes/$scene/$scene.gltf
  dir="$out/$scene"
  mkdir -p "$dir"
  reuse() { [ "${REUSE:-0}" = 1 ] && [ -s "$1" ]; }
  reuse "$dir/shot.gather" || "$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$dir/shot.gather" --quiet
  for k in "$keep" 0; do
    echo "culling bias: $scene $res m=$gather, transport --keep $k" >&2
    reuse "$dir/k$k.transport" ||
      "$build/precompute-transport" "$file" "$dir/shot.gather" --res "$res" --keep "$k" -o "$dir/k$k.transport" --quiet
    cases="0 default"
    [ "$k" = 0 ] && cases="$cases default+F"
    for b in $cases; do
      bounce_args=()
      case $b in
        default) ;;
        default+F) bounce_args=(--bounce-keep 0) ;;
        *) bounce_args=(--bounces "$b") ;;
      esac
      reuse "$dir/k${k}_b$b.exr" ||
        "$build/relight" "$file" "$dir/shot.gather" "$dir/k$k.transport" "${bounce_args[@]}" -o "$dir/k${k}_b$b.exr" --quiet
    done
  done
  for b in 0 default default+F; do
    mine=$dir/k${keep}_b${b%+F}.exr  # the default transport's image; default+F compares it with keep-all F too
    indirect=$("$build/image-error" "$mine" "$dir/k0_b$b.exr" --layer indirect --json)
    beauty=$("$build/image-error" "$mine" "$dir/k0_b$b.exr" --json)
    python3 - "$scene" "$res" "$gather" "$keep" "$b" "$("$build/inspect" "$dir/k$keep.transport" --json)" \
      "$("$build/inspect" "$dir/k0.transport" --json)" "$indirect" "$beauty" >> "$csv" <<'PY'
import json, sys
scene, res, gather, keep, b = sys.argv[1:6]
tk, ta, ind, bea = (json.loads(a) for a in sys.argv[6:10])
tk, ta = tk["files"][0], ta["files"][0]
print(f"{scene},{res},{gather},{keep},{b},{tk['file_size'] / 2**20:.1f},{ta['file_size'] / 2**20:.1f},{tk['header']['coefficients']},"
      f"{ta['header']['coefficients']},{ind['relative_mean_difference']:.5f},{bea['relative_mean_difference']:.5f},{ind['relative_rmse']:.5f}")
PY
  done
  [ "${KEEP_FILES:-0}" = 1 ] || rm -f "$dir/k$keep.transport" "$dir/k0.transport"
done
python3 - "$csv" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
r0 = rows[0]
print(f"culling bias: K={r0['keep']} against keeping every coefficient, {r0['res']} m={r0['gather']}")
print(f"  {'scene':>8} {'bounces':>8} {'indirect mean':>14} {'beauty mean':>12} {'indirect RMSE':>14} {'MiB K':>7} {'MiB all':>8} {'coef share':>11}")
for r in rows:
    print(f"  {r['scene']:>8} {r['bounces']:>8} {100 * float(r['indirect_mean_difference']):>+13.2f}% {100 * float(r['beauty_mean_difference']):>+11.2f}% "
          f"{float(r['indirect_relative_rmse']):>14.4f} {float(r['file_mib_keep']):>7.1f} {float(r['file_mib_all']):>8.1f} "
          f"{int(r['coefficients_keep']) / int(r['coefficients_all']):>11.3f}")
print("  bound: |mean difference| <= 1% of the image mean")
PY
