// One clone of a hot kernel per vector width, chosen once at load time by the CPU (machines
// of this workplace differ: some have AVX-512, some only AVX2; the build assumes SSE2 only).
// The clones must do the same IEEE operations in the same order: with -ffp-contract=off
// (no fused multiply-add) every clone then gives identical bytes.
#pragma once

#define ICHEAT_VECTOR_CLONES __attribute__((target_clones("avx512f", "avx2", "default")))
