#!/bin/sh
# Builds fuzz/ with clang (libFuzzer + ASan + UBSan) and fuzzes the container reader for
# SECONDS seconds, seeded with tests/fixtures/broken/; prints the number of executions.
#   fuzz/run.sh SECONDS
# Build and corpus go to $ICHEAT_FUZZ_BUILD_DIR (default build/fuzz); $ICHEAT_FUZZ_CXX picks
# the compiler (default clang++). Exit 0: no crash; 1: a crash, reproducer in the build
# dir's artifacts/ (rerun: container_fuzzer FILE); 77: no clang with libFuzzer (ctest: skip).
set -eu

seconds=${1:?usage: fuzz/run.sh SECONDS}
here=$(cd "$(dirname "$0")" && pwd)
repo=$(dirname "$here")
build=${ICHEAT_FUZZ_BUILD_DIR:-$repo/build/fuzz}
cxx=${ICHEAT_FUZZ_CXX:-clang++}
mkdir -p "$build/corpus" "$build/artifacts"

# A clang without the libFuzzer runtime (libclang-rt-dev) is "no fuzzer here", not a failure.
probe="$build/probe"
printf '#include <cstddef>\n#include <cstdint>\nextern "C" int LLVMFuzzerTestOneInput(const uint8_t*, size_t) { return 0; }\n' \
  > "$probe.cpp"
if ! command -v "$cxx" >/dev/null 2>&1 || ! "$cxx" -fsanitize=fuzzer "$probe.cpp" -o "$probe" 2>/dev/null; then
  echo "fuzz/run.sh: $cxx with -fsanitize=fuzzer is not available; skipping" >&2
  exit 77
fi

generator=
command -v ninja >/dev/null 2>&1 && generator="-G Ninja"
# shellcheck disable=SC2086
cmake -S "$here" -B "$build" $generator -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
cmake --build "$build" -j 2 >/dev/null

# New inputs go to the first directory (kept between runs); the fixtures are only read.
status=0
"$build/container_fuzzer" -max_total_time="$seconds" -max_len=4096 -timeout=10 -print_final_stats=1 \
  -error_exitcode=1 -timeout_exitcode=1 -artifact_prefix="$build/artifacts/" \
  "$build/corpus" "$repo/tests/fixtures/broken" >"$build/fuzz.log" 2>&1 || status=$?

executions=$(sed -n 's/^stat::number_of_executed_units: *//p' "$build/fuzz.log" | tail -n 1)
echo "container_fuzzer: ${executions:-?} executions in ${seconds} s (log: $build/fuzz.log)"
if [ "$status" -ne 0 ]; then
  tail -n 40 "$build/fuzz.log" >&2
  echo "container_fuzzer: crash or timeout; reproducers in $build/artifacts/" >&2
  exit 1
fi
