// XXH3-64 for avx512 (see hash_xxh3_impl.h).
#define ICHEAT_XXH3_NAME xxh3_avx512
#define ICHEAT_XXH3_PARTS_NAME xxh3_parts_avx512
#include "core/hash_xxh3_impl.h"
