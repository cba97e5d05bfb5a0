// Rows/s of RowCompressor::compress (Haar + cull) on 1 and 2 threads, heap vs std::nth_element (DESIGN §9).
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "core/parallel.h"
#include "core/rng.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

// Transport-like rows: a smooth positive base, visibility steps and noise (the heap's work depends on how often a
// coefficient beats the current K-th, which noise makes realistic).
std::vector<double> transport_row(std::size_t m, std::uint64_t seed) {
  Rng rng(seed, 23);
  std::vector<double> row(m);
  double phase = rng.next_double() * 6.28;
  for (std::size_t i = 0; i < m; ++i) {
    double t = double(i) / double(m);
    double visible = std::sin(40 * t + phase) > -0.3 ? 1.0 : 0.0;
    row[i] = visible * (1.5 + std::cos(7 * t + phase)) + 0.05 * rng.next_double();
  }
  return row;
}

struct Config {
  std::size_t m;
  int channels;
  int threads;
  CullOptions options;
};

// A few distinct rows per channel, cycled: enough that the heap sees varied data, few enough to stay in L3 like a
// row that was just produced.
constexpr int kPool = 4;

double rows_per_second(const Config& config, const std::vector<std::vector<double>>& pool) {
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism, config.threads);
  struct Worker {
    RowCompressor compressor;
    CulledRow row;
    std::size_t kept = 0;
  };
  tbb::enumerable_thread_specific<Worker> workers([&] { return Worker{RowCompressor(config.m, config.channels), {}}; });
  auto batch = [&](std::size_t rows) {
    parallel_chunks(rows, 8, [&](std::size_t begin, std::size_t end) {
      Worker& worker = workers.local();
      for (std::size_t r = begin; r < end; ++r) {
        const double* channels[3];
        for (int c = 0; c < config.channels; ++c) channels[c] = pool[(r + c) % pool.size()].data();
        worker.compressor.compress(channels, config.options, worker.row);
        worker.kept += worker.row.index.size();
      }
    });
  };
  batch(16 * config.threads);  // warm up: thread-local buffers grown, caches filled
  using Clock = std::chrono::steady_clock;
  std::size_t rows = 0, step = 32;
  auto start = Clock::now();
  double seconds = 0;
  while (seconds < 0.8) {
    batch(step);
    rows += step;
    step = std::min<std::size_t>(step * 2, 4096);
    seconds = std::chrono::duration<double>(Clock::now() - start).count();
  }
  std::size_t kept = 0;
  for (const Worker& worker : workers) kept += worker.kept;
  if (kept == 0) std::printf("(nothing kept?)\n");
  return double(rows) / seconds;
}

// The transform alone, for the breakdown: forward transforms per second on one thread.
double transforms_per_second(const std::vector<std::vector<double>>& pool) {
  std::size_t m = pool[0].size();
  std::vector<double> coefficients(haar_size(m)), scratch(haar_size(m));
  using Clock = std::chrono::steady_clock;
  std::size_t n = 0;
  auto start = Clock::now();
  double seconds = 0, sink = 0;
  while (seconds < 0.5) {
    for (int i = 0; i < 64; ++i, ++n) {
      haar_forward_padded(pool[n % pool.size()], coefficients, scratch);
      sink += coefficients[1];
    }
    seconds = std::chrono::duration<double>(Clock::now() - start).count();
  }
  if (sink == 12345.678) std::printf(" ");
  return double(n) / seconds;
}

}  // namespace

int main() {
  std::printf("Haar + cull, K = 100, double transform; rows/s (one row = all its channels)\n");
  std::printf("%7s %3s %3s %12s %12s %7s %12s %12s\n", "M", "C", "thr", "heap", "nth_element", "ratio",
              "E=0.05", "us/row heap");
  for (std::size_t m : {std::size_t{16384}, std::size_t{65536}}) {
    std::vector<std::vector<double>> pool;
    for (int i = 0; i < kPool; ++i) pool.push_back(transport_row(m, 1000 + i));
    std::printf("  transform only, 1 thread, M = %zu: %.0f channel-rows/s\n", m, transforms_per_second(pool));
    for (int channels : {1, 3}) {
      for (int threads : {1, 2}) {
        Config config{m, channels, threads, {}};
        config.options.keep = 100;
        config.options.selection = Selection::kHeap;
        double heap = rows_per_second(config, pool);
        config.options.selection = Selection::kNthElement;
        double nth = rows_per_second(config, pool);
        config.options.max_error = 0.05;
        double bounded = rows_per_second(config, pool);
        std::printf("%7zu %3d %3d %12.0f %12.0f %6.2fx %12.0f %12.1f\n", m, channels, threads, heap, nth, heap / nth,
                    bounded, 1e6 * threads / heap);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
