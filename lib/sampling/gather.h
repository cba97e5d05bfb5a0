// The gather set (DESIGN §3, §5): m points stratified uniformly by area over every
// surface, numbered in the leaf order of a binary cluster tree (split on the longest axis
// of a position + orientation box, where the padded Haar basis splits the index), so the
// tree's Haar basis is the 1D Haar over the index.
// Made once per shot; re-evaluated at any frame from the parametric locations.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "scene/scene.h"
#include "shading/bsdf.h"

namespace icheat {

class Container;
class ContainerWriter;

// Two-sided reflection, one definition everywhere: a surface point reflects the light that
// arrives on one side back into that same side (the surface is opaque), and ShadingPoint
// turns its normals toward the side being shaded. A view sample and every path-tracer
// vertex are shaded on the side their ray arrives from. A gather sample stands for one side
// of its surface, its reflecting side: B(g) is the light arriving on that side, reflected
// (gather_direct_radiance), and T and the gather-to-gather transfer carry it only to
// receivers on that side (cosθ_j > 0 against the sample's normal, which points out of that
// side); light a gather sample receives from other samples arrives on that side too. One
// B per sample carries one side; the other side is dark.
//
// The reflecting side is the side light arrives from: the front by winding, unless the
// sample's object gets (nearly) no direct light on its front faces and some on its backs —
// an object exported with its winding flipped (an object no light reaches directly is
// judged by the light it receives from the lit surfaces it sees, on each side). It is
// chosen once, when the set is made,
// from the scene's own lights at that frame, and stored per sample, so every frame of the
// shot and every tool (transport, edits, relight, light overrides) uses the same side. A
// surface lit on both sides keeps its front; an object whose winding is mixed (some
// triangles flipped) keeps its winding.

struct GatherSet {
  // Parametric location (stable across frames).
  std::vector<std::uint32_t> triangle;  // global triangle index of the SceneAsset
  std::vector<glm::vec2> bary;          // (b1, b2)
  std::vector<float> area_at_creation;  // ΔA_j when the set was made
  std::vector<float> triangle_area;     // its triangle's area then (ΔA follows it per frame)
  std::vector<std::int8_t> side;        // the reflecting side: 1 = front by winding, -1 = back
  // Evaluated at `time`.
  std::vector<glm::vec3> position, normal;  // normal: out of the reflecting side, shading-smooth
  std::vector<float> area;                  // ΔA_j, m²
  std::vector<AlbedoTable> reflectance;     // directional albedo a(μ) of the full BRDF (texture applied)
  std::vector<glm::vec3> albedo, emission;  // hemispherical albedo of a(μ), emitted radiance
  std::vector<std::int32_t> node, material;
  double time = 0.0;
  double total_area = 0.0;
  double r_min = 0.0;  // the 1/r² clamp distance: one gather spacing, sqrt(total_area / m)
  std::uint64_t seed = 0;
  double cluster_normal_weight = 0.0;  // the orientation weight the cluster tree was built with

  std::size_t size() const { return triangle.size(); }
};

// The cluster tree splits a box over (position, w·normal) with w = this × the scene's
// bounding-box diagonal, so surfaces of different orientation (a floor and the wall
// beside it) fall into different clusters early. Measured on room 80x60, m = 16384: the
// relit indirect of K = 1024 culled rows against all coefficients is +11.4% (mean) with
// a purely spatial tree (weight 0, the first design), -0.25% at 0.25 and -1.2% at 1;
// coplanar receivers see no light from their own plane, and a spatial cluster that mixes
// the plane with its neighbour smears the neighbour's transport over it.
inline constexpr double kDefaultClusterNormalWeight = 0.25;

// Samples m points over `frame` (stratified by area), chooses their reflecting sides,
// orders them by the cluster tree.
GatherSet make_gather_set(const SceneFrame& frame, std::size_t m, std::uint64_t seed,
                          double cluster_normal_weight = kDefaultClusterNormalWeight);

// Re-evaluates positions, normals, areas and materials of `set` at another frame of the
// same scene (column j stays the same surface point).
void evaluate_gather_set(GatherSet& set, const SceneFrame& frame);

// Reorders samples in place into cluster-tree leaf order: splits over position and
// set.cluster_normal_weight-scaled normal (ties by the longest spatial axis) at the split
// points of the Haar basis padded to M = haar_size(m), so every Haar support covers exactly
// the samples of one cluster (the left child of a node of support size S takes S/2 samples;
// for m a power of two, balanced median splits).
void order_by_cluster_tree(GatherSet& set);

// Container I/O: kind "gather".
void add_gather_sections(ContainerWriter& writer, const GatherSet& set);
GatherSet read_gather_set(const Container& file);

// B(g_j): direct light reflected by each gather sample, its own emission excluded, made
// diffuse by energy (DESIGN §3): light arriving at cosθ_i leaves with radiance
// a(cosθ_i)/π per unit irradiance, so B(g) carries all the energy the full BRDF
// reflects, glossy part included, spread as a Lambertian lobe. `samples` shadow rays to
// area lights per gather sample. `punctual` false leaves the punctual lights out (the area lights alone, with the
// same random numbers: the punctual lights draw none), so the sum of the two parts is the whole, bit for bit.
std::vector<glm::vec3> gather_direct_radiance(const SceneFrame& frame, const GatherSet& set, int samples,
                                              std::uint64_t seed, bool punctual = true);

}  // namespace icheat
