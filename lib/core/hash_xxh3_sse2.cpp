// XXH3-64 for sse2 (see hash_xxh3_impl.h).
#define ICHEAT_XXH3_NAME xxh3_sse2
#include "core/hash_xxh3_impl.h"
