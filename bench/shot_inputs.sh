# Sourced by the bench scripts (not run on its own). shot_inputs makes a scene's gather set and transport for a bench
# once and keeps them: a file already there is reused, so a re-run of a bench skips the precomputation.
# Usage: shot_inputs BUILD_DIR SCENE.gltf GATHER_COUNT RES KEEP PREFIX   (writes PREFIX.gather and PREFIX.transport)
shot_inputs() {
  local build=$1 file=$2 gather=$3 res=$4 keep=$5 prefix=$6
  [ -f "$prefix.gather" ] || "$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$prefix.gather" --quiet
  [ -f "$prefix.transport" ] || "$build/precompute-transport" "$file" "$prefix.gather" --res "$res" --keep "$keep" \
    -o "$prefix.transport" --quiet
}
