// The per-lighting product T·W(B) over a packed transport's rows as relight streams them, timed (median of
// --repeat) and checked against the double-accumulated reference of the decoded rows (multiply_rows), with the
// rows' bytes over the time as the achieved bandwidth, for every build of the product the CPU has (interleaved; the
// first is the one relight chooses), each checked to give the same bytes; CPU seconds beside wall seconds, for a
// machine shared with other jobs. B is a fixed pseudo-random vector in [0, 1).
// Usage: product_bench FILE.transport [--repeat N] [--threads N]. Prints one JSON object.
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "core/rng.h"
#include "core/stopwatch.h"
#include "io/container.h"
#include "relight/products.h"
#include "transport/packed_rows.h"
#include "transport/transport.h"

using namespace icheat;

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: product_bench FILE.transport [--repeat N] [--threads N]\n");
    return 2;
  }
  std::string path = argv[1];
  int repeat = 9, threads = 0;
  for (int a = 2; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::max(1, std::atoi(argv[++a]));
    else if (!std::strcmp(argv[a], "--threads") && a + 1 < argc) threads = std::max(0, std::atoi(argv[++a]));
  }
  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0) limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism, threads);
  Container c = Container::open(path, "transport");
  TransportFile t = read_transport_file(c, TransportRead::Packed);
  if (!t.packed) {
    std::fprintf(stderr, "product_bench: %s has no packed rows\n", path.c_str());
    return 3;
  }
  const PackedRows& rows = *t.packed;
  Rng rng(7, 0);
  std::vector<glm::vec3> b(rows.gather_count);
  for (auto& x : b) x = glm::vec3(rng.next_float(), rng.next_float(), rng.next_float());
  auto coefficients = gather_vector_coefficients(b, rows.haar_size);
  auto w = pack_coefficients(coefficients);
  std::vector<glm::vec3> out = sparse_product(rows, w);  // the mapping's pages touched once, as every frame finds them
  // Every build the CPU has, interleaved: its median time and whether its bytes equal the chosen build's.
  struct Build {
    const char* name;
    PackedKernel kernel;
    std::vector<double> times, cpu;
    bool same = true;
  };
  std::vector<Build> builds;
  for (auto [name, kernel] : {std::pair{"avx512", PackedKernel::Avx512}, {"fma", PackedKernel::Fma}, {"scalar", PackedKernel::Scalar}})
    if (packed_kernel_available(kernel)) builds.push_back({name, kernel, {}, {}, true});
  for (int r = 0; r < repeat; ++r)
    for (auto& b : builds) {
      double start = now(), cpu_start = process_cpu_seconds();
      auto o = sparse_product(rows, w, b.kernel);
      b.times.push_back(now() - start);
      b.cpu.push_back(process_cpu_seconds() - cpu_start);
      b.same = b.same && std::memcmp(o.data(), out.data(), out.size() * sizeof(glm::vec3)) == 0;
    }
  // The same rows as compact rows (8 bytes per coefficient, the representation before packed rows), interleaved too.
  TransportRows decoded = unpack_rows(rows);
  CompactRows compact = compact_rows(decoded);
  std::vector<double> compact_times, compact_cpu;
  sparse_product(compact, w);
  for (int r = 0; r < repeat; ++r) {
    double start = now(), cpu_start = process_cpu_seconds();
    sparse_product(compact, w);
    compact_times.push_back(now() - start);
    compact_cpu.push_back(process_cpu_seconds() - cpu_start);
  }
  std::sort(compact_times.begin(), compact_times.end());
  std::sort(compact_cpu.begin(), compact_cpu.end());
  for (auto& b : builds) {
    std::sort(b.times.begin(), b.times.end());
    std::sort(b.cpu.begin(), b.cpu.end());
  }
  const std::vector<double>& times = builds.front().times;
  double seconds = times[times.size() / 2];
  // Error against the decoded rows accumulated in double: max over rows of |Δ| / (|reference| + 1e-6 · mean).
  auto reference = multiply_rows(decoded, coefficients);
  double mean = 0;
  for (const auto& x : reference) mean += double(std::abs(x.x) + std::abs(x.y) + std::abs(x.z)) / 3.0;
  mean /= double(std::max<std::size_t>(reference.size(), 1));
  double max_relative = 0, sum_out = 0, sum_ref = 0;
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int ch = 0; ch < 3; ++ch) {
      double d = std::abs(double(out[i][ch]) - double(reference[i][ch]));
      max_relative = std::max(max_relative, d / (std::abs(double(reference[i][ch])) + 1e-6 * mean));
      sum_out += out[i][ch];
      sum_ref += reference[i][ch];
    }
  double bytes = 2.0 * double(rows.words.size());
  std::string per_build;
  for (auto& b : builds)
    per_build += std::string(per_build.empty() ? "" : ", ") + "\"" + b.name + "\": {\"seconds\": " +
                 std::to_string(b.times[b.times.size() / 2]) + ", \"cpu_seconds\": " +
                 std::to_string(b.cpu[b.cpu.size() / 2]) + ", \"same_bytes\": " + (b.same ? "true" : "false") + "}";
  per_build += ", \"compact\": {\"seconds\": " + std::to_string(compact_times[compact_times.size() / 2]) +
               ", \"cpu_seconds\": " + std::to_string(compact_cpu[compact_cpu.size() / 2]) + "}";
  std::printf("{\"rows\": %zu, \"coefficients\": %llu, \"bytes\": %.0f, \"seconds\": %.6f, \"seconds_min\": %.6f, "
              "\"coefficients_per_second\": %.4g, \"bytes_per_second\": %.4g, \"mean_relative_difference\": %.3g, "
              "\"max_relative_difference\": %.3g, \"builds\": {%s}}\n",
              rows.rows(), static_cast<unsigned long long>(rows.coefficients()), bytes, seconds, times.front(),
              double(rows.coefficients()) / seconds, bytes / seconds, sum_out / sum_ref - 1.0, max_relative, per_build.c_str());
  return 0;
}
