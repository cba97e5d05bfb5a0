// XXH3-64 for avx2 (see hash_xxh3_impl.h).
#define ICHEAT_XXH3_NAME xxh3_avx2
#define ICHEAT_XXH3_PARTS_NAME xxh3_parts_avx2
#include "core/hash_xxh3_impl.h"
