// The gather-to-gather transfer F that carries light between gather samples for multi-bounce previews.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "relight/products.h"

#include "sampling/gather.h"
#include "scene/scene.h"
#include "transport/transport.h"

namespace icheat {

// The gather-to-gather transfer F for multi-bounce (transport's gather_transfer_rows: T with gather sample j as the
// receiver, f_r cosθ_j taken as the diffuse lobe a_j(cosθ_j)/π·cosθ_j that gather_direct_radiance uses):
//   F_c(j,l) = a_j,c(cosθ_j)/π · cosθ_j · cosθ_l · V(j,l) · ΔA_l / max(r², r_min²)
// Rows in the Haar basis, culled to `keep` (0 = every nonzero).
TransportRows compute_gather_transfer(const SceneFrame& frame, const GatherSet& gather, std::size_t keep);

// A file of F's rows, container kind "gather_transfer" (float rows, as a float transport stores them), made once and
// read by every later run. `key` names what F was made from (relight records the scene's and gather set's content
// hashes, the frame's time and the keep): read_gather_transfer_file returns the rows only when the file exists and
// its header's key equals `key`, nothing when the file does not exist or was made for another key. A damaged file
// or one of another kind is an InputError naming it.
void write_gather_transfer_file(const std::string& path, const TransportRows& transfer, const nlohmann::json& key);
std::optional<TransportRows> read_gather_transfer_file(const std::string& path, const nlohmann::json& key);

// The key relight and apply-edit make and read F's file under: F depends on the geometry at the frame's time, the
// gather set, the keep and the toolchain that computed it, not on the lights or the camera.
nlohmann::json gather_transfer_key(const std::string& scene_hash, const std::string& gather_hash, double time,
                                   std::size_t keep);

// Gather-to-gather bounces B_{k+1} = B_d + F·B_k (HPB06's v = v_d + F·(I + M)·g_d, iterated), the one iteration
// relight shades with and apply-edit derives lighting-dependent edits on, so both see the same B (DESIGN §4).
// `bounces` < 0 (kConverged) iterates until a bounce changes B by under kBounceTolerance of it: the light of
// unbounded paths, render-final's default.
inline constexpr int kConverged = -1;
inline constexpr double kBounceTolerance = 1e-4;  // Σ|B_{k+1} − B_k| over Σ|B_{k+1}|, all samples and channels
inline constexpr int kMaxBounces = 1000;          // the iteration's cap (F's gain is the largest albedo, below 1)

class GatherBounces {
 public:
  // F computed once, culled to `keep`; held as compact rows (half values) when `compact` and M allows.
  GatherBounces(const SceneFrame& frame, const GatherSet& gather, std::size_t keep, bool compact);
  // Over rows computed before (read_gather_transfer_file); seconds() is then 0.
  GatherBounces(TransportRows transfer, bool compact);
  // F read from `cache` when it was made for `key`, otherwise computed and, with a cache path, written there for the
  // next run (an empty path: computed every time).
  static GatherBounces cached(const SceneFrame& frame, const GatherSet& gather, std::size_t keep, bool compact,
                              const std::string& cache, const nlohmann::json& key);

  struct Result {
    std::vector<glm::vec3> b;
    int bounces = 0;                    // bounces run
    std::uint64_t coefficients_read = 0;  // F coefficients the products read
  };
  Result iterate(const std::vector<glm::vec3>& direct, int bounces) const;

  const TransportRows& transfer() const { return transfer_; }
  double seconds() const { return seconds_; }  // computing F

 private:
  TransportRows transfer_;
  std::optional<CompactRows> compact_;
  double seconds_ = 0.0;
};

}  // namespace icheat
