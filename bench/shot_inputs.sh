# Sourced by the bench scripts (not run on its own). shot_inputs makes a scene's gather set and transport for a bench
# once and keeps them: a file already there is reused, so a re-run of a bench skips the precomputation.
# Usage: shot_inputs BUILD_DIR SCENE.gltf GATHER_COUNT RES KEEP PREFIX   (writes PREFIX.gather and PREFIX.transport)
# TRANSPORT_ARGS (e.g. "--near-field 2") are passed to the transport's precompute-transport; the caller names PREFIX
# after them, so transports made with other arguments are not reused.
shot_inputs() {
  local build=$1 file=$2 gather=$3 res=$4 keep=$5 prefix=$6
  [ -f "$prefix.gather" ] || "$build/precompute-transport" --make-gather "$file" --gather "$gather" -o "$prefix.gather" --quiet
  # shellcheck disable=SC2086  # TRANSPORT_ARGS is a list of arguments
  [ -f "$prefix.transport" ] || "$build/precompute-transport" "$file" "$prefix.gather" --res "$res" --keep "$keep" \
    ${TRANSPORT_ARGS:-} -o "$prefix.transport" --quiet
}
