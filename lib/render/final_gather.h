// render-final's production integrator (DESIGN §10, "Final gathering"): final gathering at the
// camera ray's first hit x over a global photon map, with an irradiance cache for the diffuse
// part and per-pixel gathering for the glossy lobe. Direct light at x and at every gather hit y
// by next-event estimation (shading/lighting), the photon map for the light that reflected before
// reaching y. An edit acts on gather rays as on the path tracer's second vertex (DESIGN §4).
#pragma once

#include <vector>

#include "render/photon_map.h"
#include "render/render.h"
#include "sampling/gather.h"

namespace icheat {

PhotonMapOptions photon_map_options(const RenderOptions& options);

// The frame with `photons` (built from photon_map_options(options) on the same frame).
// Deterministic for any thread count: the records are placed in a fixed order over a pixel
// lattice (coarse to fine), each computed with its own random stream; the pixels then only read.
RenderResult render_final_gather(const SceneFrame& frame, const Camera& camera, int width, int height,
                                 const RenderOptions& options, const PhotonMap& photons);

// B(g_j) by final gathering's own method: the light leaving each gather sample along its normal,
// its emission excluded: next-event estimation (`samples` emitter samples) plus the photon map, the
// light a gather ray hitting it would carry (for the offset term Σ O∘B').
std::vector<glm::vec3> gather_final_gather_radiance(const SceneFrame& frame, const GatherSet& gather,
                                                    const RenderOptions& options, const PhotonMap& photons, int samples);

}  // namespace icheat
