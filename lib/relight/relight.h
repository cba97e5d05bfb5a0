// The relight preview engine's public parts, for the tools that use all of them.
#pragma once

#include "relight/edit_update.h"
#include "relight/engine.h"
#include "relight/gather_transfer.h"
#include "relight/haar_synthesis.h"
#include "relight/light_overrides.h"
#include "relight/products.h"
#include "relight/sweep.h"
