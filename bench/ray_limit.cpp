// ray-limit: the visibility limit precompute-transport is measured against (DESIGN §9): Embree's rtcOccluded16 on
// tiles of 4×4 neighbouring view samples to one gather sample, every pair traced (no facing test, no BRDF), on all
// threads. Traces a spread subset of the tiles against every gather sample for about --seconds and reports Mrays/s.
#include <sys/resource.h>

#include <chrono>
#include <array>
#include <cmath>
#include <cstdio>

#include "core/cli.h"
#include "core/error.h"
#include "core/parallel.h"
#include "io/container.h"
#include "sampling/gather.h"
#include "sampling/view_samples.h"
#include "scene/scene.h"
#include "scene/shot_options.h"

using namespace icheat;

int main(int argc, char** argv) {
  Tool tool("ray-limit", "Embree's 16-wide tile limit (Mrays/s) for SCENE's view samples against SHOT.gather.");
  std::vector<std::string> inputs;
  ShotOptions shot;
  double seconds = 5.0;
  tool.add_inputs(inputs, "SCENE SHOT.gather");
  add_shot_options(tool.app(), shot);
  tool.app().add_option("--seconds", seconds, "about how long to trace")->capture_default_str();
  return tool.run(argc, argv, [&] {
    if (inputs.size() != 2) throw UsageError("expected SCENE SHOT.gather");
    validate_shot_options(shot);
    SceneAsset asset = SceneAsset::load(inputs[0]);
    GatherSet gather = read_gather_set(Container::open(inputs[1], "gather"));
    SceneFrame frame(asset, shot.time());
    evaluate_gather_set(gather, frame);
    ViewSet views = trace_view_samples(frame, resolve_camera(asset, frame, shot), shot.width(), shot.height());
    // Full 4×4 tiles of the image, as precompute-transport traces them.
    std::vector<std::array<std::size_t, 16>> tiles;
    for (int ty = 0; ty + 4 <= views.height; ty += 4)
      for (int tx = 0; tx + 4 <= views.width; tx += 4) {
        std::array<std::size_t, 16> t{};
        bool full = true;
        for (int a = 0; a < 16 && full; ++a) {
          std::int32_t s = views.pixel_sample[std::size_t(ty + a / 4) * std::size_t(views.width) + std::size_t(tx + a % 4)];
          full = s >= 0;
          t[std::size_t(a)] = std::size_t(s);
        }
        if (full) tiles.push_back(t);
      }
    if (tiles.empty()) throw InputError(inputs[0], "no full 4x4 tile of view samples at this resolution");
    const float eps = 1e-5f * frame.scene_scale;
    auto trace = [&](std::size_t count) {
      // `count` tiles spread over the image (every k-th), each against every gather sample.
      std::size_t stride = std::max<std::size_t>(1, tiles.size() / count);
      parallel_chunks(count, 1, [&](std::size_t c0, std::size_t c1) {
        for (std::size_t c = c0; c < c1; ++c) {
          const auto& t = tiles[(c * stride) % tiles.size()];
          ShadowPacket16 packet;
          for (std::size_t j = 0; j < gather.size(); ++j) {
            glm::vec3 b = gather.position[j] + gather.normal[j] * eps;
            for (int a = 0; a < 16; ++a) {
              const ViewSample& v = views.samples[t[std::size_t(a)]];
              glm::vec3 ng = v.surface.geometric_normal;
              if (glm::dot(ng, v.wo) < 0.0f) ng = -ng;  // the side it is seen from, as the transport offsets it
              glm::vec3 o = v.surface.position + ng * eps, d = b - o;
              float len = glm::length(d);
              packet.ox[a] = o.x, packet.oy[a] = o.y, packet.oz[a] = o.z;
              d /= std::max(len, 1e-30f);
              packet.dx[a] = d.x, packet.dy[a] = d.y, packet.dz[a] = d.z;
              packet.tmax[a] = std::max(len - eps, 0.0f);
              packet.valid[a] = -1;
            }
            frame.occluded16(packet);
          }
        }
      });
    };
    using Clock = std::chrono::steady_clock;
    // Calibrate on a few tiles, then run for about `seconds`.
    std::size_t count = 8;
    auto start = Clock::now();
    trace(count);
    double probe = std::chrono::duration<double>(Clock::now() - start).count();
    count = std::max<std::size_t>(8, std::size_t(double(count) * seconds / std::max(probe, 1e-3)));
    // CPU seconds too: on a shared machine the wall time depends on the other jobs, the work per CPU second less so.
    auto cpu = [] {
      rusage u{};
      getrusage(RUSAGE_SELF, &u);
      return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
    };
    double cpu_start = cpu();
    start = Clock::now();
    trace(count);
    double elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    double cpu_seconds = cpu() - cpu_start;
    double rays = double(count) * 16.0 * double(gather.size());
    double mrays = rays / elapsed / 1e6;
    if (!tool.json()) std::printf("ray-limit %.2f Mrays/s (%.0f rays, %.2f s)\n", mrays, rays, elapsed);
    tool.emit_json({{"mrays_per_s", mrays},
                    {"mrays_per_cpu_s", rays / std::max(cpu_seconds, 1e-9) / 1e6},
                    {"rays", rays},
                    {"seconds", elapsed},
                    {"cpu_seconds", cpu_seconds},
                    {"tiles", count}});
  });
}
