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
# cycles NAME EXTRA_PYTHON: renders the .blend with Cycles set as above to OUT/NAME_0001.exr.
cycles() {
  blender -b "$out/room_maps.blend" --python-expr "
import bpy
s = bpy.context.scene
$2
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
s.render.filepath = '$out/$1_'
" -E CYCLES -f 1 > "$out/$1.log" 2>&1
}
start=$(date +%s.%N)
cycles cycles ""
cycles_seconds=$(echo "$(date +%s.%N) - $start" | bc)
start=$(date +%s.%N)
"$build/render-final" "$out/room_maps.glb" --res "$res" --spp "$spp" --seed 7 -o "$out/render_final.exr" --quiet
final_seconds=$(echo "$(date +%s.%N) - $start" | bc)
echo "cycles_seconds $cycles_seconds render_final_seconds $final_seconds spp $spp res $res"
echo "as exported:"
"$build/image-error" "$out/render_final.exr" "$out/cycles_0001.exr"
# The same room with every material's specular layer off on both sides (Blender's
# Specular 0, KHR_materials_specular specularFactor 0 written into the .glb): separates
# the two models' dielectric layering from everything else (maps, lights, transport).
cycles cycles_nospec "
for m in bpy.data.materials:
    m.node_tree.nodes['Principled BSDF'].inputs['Specular'].default_value = 0.0"
python3 - "$out/room_maps.glb" "$out/room_maps_nospec.glb" <<'PY'
import json, struct, sys
b = open(sys.argv[1], "rb").read()
n = struct.unpack("<I", b[12:16])[0]
j, rest = json.loads(b[20:20 + n]), b[20 + n:]
j.setdefault("extensionsUsed", []).append("KHR_materials_specular")
for m in j["materials"]:
    m.setdefault("extensions", {})["KHR_materials_specular"] = {"specularFactor": 0.0}
js = json.dumps(j).encode()
js += b" " * ((4 - len(js) % 4) % 4)
open(sys.argv[2], "wb").write(b[:8] + struct.pack("<I", 20 + len(js) + len(rest)) + struct.pack("<I", len(js)) +
                              b"JSON" + js + rest)
PY
"$build/render-final" "$out/room_maps_nospec.glb" --res "$res" --spp "$spp" --seed 7 -o "$out/render_final_nospec.exr" --quiet
echo "specular layers off:"
"$build/image-error" "$out/render_final_nospec.exr" "$out/cycles_nospec_0001.exr"
