// Tangent frames for normal mapping, generated the way glTF asks when a file carries none:
// MikkTSpace's construction (per-corner tangents from the texture-coordinate gradients,
// projected onto the vertex normal's plane, angle-weighted over the corners a vertex shares,
// one frame per vertex and handedness), in glTF's convention that the bitangent
// cross(normal, tangent.xyz)·tangent.w points toward the image's top (−v).
#pragma once

#include "scene/scene.h"

namespace icheat {

// Fills prim.tangents from its positions, normals and TEXCOORD_`texcoord` set. A vertex whose
// corners disagree in handedness is split into one vertex per handedness (indices renumbered,
// attributes copied). Returns false, leaving the primitive unchanged, when the set is absent.
bool generate_tangents(MeshPrimitive& prim, int texcoord);

}  // namespace icheat
