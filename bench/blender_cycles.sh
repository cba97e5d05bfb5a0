#!/usr/bin/env bash
# The Blender-made fixture against Cycles: tests/scenes/blender/make_fixture.py builds the
# room once more (.blend and .glb), Cycles renders the .blend, render-final renders the .glb
# (spec light units, the default) at the same resolution, and image-error reports the image
# means and their relative difference. Cycles is set to what render-final computes: no
# denoising, no sample clamping, no glossy filter, bounces up to 64, black world.
# Needs Debian's blender (with python3-numpy for its glTF exporter); not a test.
#   bench/blender_cycles.sh BUILD OUT   (SPP=256 RES=160x120 by default)
set -euo pipefail
build=$1
out=$2
spp=${SPP:-256}
res=${RES:-160x120}
mkdir -p "$out"
here=$(cd "$(dirname "$0")/.." && pwd)
blender -b --factory-startup --python "$here/tests/scenes/blender/make_fixture.py" -- "$out" --blend > "$out/make_fixture.log" 2>&1
start=$(date +%s.%N)
blender -b "$out/room_maps.blend" --python-expr "
import bpy
s = bpy.context.scene
s.cycles.samples = $spp
s.cycles.use_denoising = False
s.cycles.sample_clamp_direct = 0.0
s.cycles.sample_clamp_indirect = 0.0
s.cycles.blur_glossy = 0.0
for k in ('max_bounces', 'diffuse_bounces', 'glossy_bounces', 'transmission_bounces'):
    setattr(s.cycles, k, 64)
s.cycles.seed = 7
s.render.resolution_x, s.render.resolution_y = map(int, '$res'.split('x'))
s.render.resolution_percentage = 100
s.render.image_settings.file_format = 'OPEN_EXR'
s.render.image_settings.color_depth = '32'
s.render.filepath = '$out/cycles_'
" -E CYCLES -f 1 > "$out/cycles.log" 2>&1
cycles_seconds=$(echo "$(date +%s.%N) - $start" | bc)
start=$(date +%s.%N)
"$build/render-final" "$out/room_maps.glb" --res "$res" --spp "$spp" --seed 7 -o "$out/render_final.exr" --quiet
final_seconds=$(echo "$(date +%s.%N) - $start" | bc)
echo "cycles_seconds $cycles_seconds render_final_seconds $final_seconds spp $spp res $res"
"$build/image-error" "$out/render_final.exr" "$out/cycles_0001.exr"
