#!/usr/bin/env bash
# Makefile.shots' contact sheet and movie, on a real 5-frame shot (anim 0-4, key 0) at an odd
# size, 33x19 x 256: the contact sheet holds the 5 previews in one row of 8 cells
# (8 x 33 + 7 x 2 pad = 278 by 19); the movie (made when ffmpeg is installed) is H.264,
# yuv420p, padded to even 34x20, 5 frames at 24 fps (0.2083 s), each decoded frame close to
# its preview (idiff: at most 5% of pixels off by more than 0.1), and neither leaves a
# temporary file. Exit 77 (skipped) after the contact sheet's checks when ffmpeg is absent.
# usage: movie.sh SOURCE_DIR BUILD_DIR
set -euo pipefail
src=${1:?usage: movie.sh SOURCE_DIR BUILD_DIR} build=$(cd "${2:?usage: movie.sh SOURCE_DIR BUILD_DIR}" && pwd)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
cd "$src"
fail() { echo "FAIL: $*" >&2; exit 1; }
make -s -f Makefile.shots -o build -o setup BUILD="$build" OUT="$out/shot" SCENE=anim EDIT=walk_keyed FRAMES=0-4 KEYS=0 \
  RES=33x19 GATHER=256 KEEP=64 EDIT_KEEP=32 QUIET=-q shot >/dev/null 2>"$out/log" || { cat "$out/log"; fail "the shot failed"; }
d="$out/shot/anim"
info=$(oiiotool --info "$d/contact.png")
grep -q '278 x *19, 3 channel' <<<"$info" || fail "contact sheet: $info"
[ -z "$(ls "$d" | grep -E '\.tmp|\.list$' || true)" ] || fail "temporary files left: $(ls "$d")"
if ! command -v ffmpeg >/dev/null; then
  [ ! -e "$d/shot.mp4" ] || fail "shot.mp4 made without ffmpeg"
  echo "movie: skipped, ffmpeg is not installed"; exit 77
fi
probe=$(ffprobe -v error -count_frames -select_streams v:0 \
  -show_entries stream=codec_name,width,height,pix_fmt,r_frame_rate,nb_read_frames,duration -of default=nw=1 "$d/shot.mp4")
for want in codec_name=h264 width=34 height=20 pix_fmt=yuv420p r_frame_rate=24/1 nb_read_frames=5 duration=0.208333; do
  grep -qx "$want" <<<"$probe" || fail "shot.mp4: expected $want, got: $probe"
done
mkdir "$out/frames"
ffmpeg -v error -i "$d/shot.mp4" -vf format=rgb24,crop=33:19:0:0 "$out/frames/%d.png"
for i in 1 2 3 4 5; do
  idiff -fail 0.1 -failpercent 5 -warn 0.1 -warnpercent 5 "$out/frames/$i.png" "$d/f000$((i - 1))_preview.png" >/dev/null ||
    fail "movie frame $i is not frame $((i - 1))'s preview"
done
echo "ok"
