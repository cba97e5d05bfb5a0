// The gather-to-gather transfer F that carries light between gather samples for multi-bounce previews.
#pragma once

#include <cstddef>

#include "sampling/gather.h"
#include "scene/scene.h"
#include "transport/transport.h"

namespace icheat {

// The gather-to-gather transfer F for multi-bounce (transport's gather_transfer_rows: T with gather sample j as the
// receiver, f_r cosθ_j taken as the diffuse lobe a_j(cosθ_j)/π·cosθ_j that gather_direct_radiance uses):
//   F_c(j,l) = a_j,c(cosθ_j)/π · cosθ_j · cosθ_l · V(j,l) · ΔA_l / max(r², r_min²)
// Rows in the Haar basis, culled to `keep` (0 = every nonzero).
TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& gather, std::size_t keep);

}  // namespace icheat
