// Rows/s of RowCompressor::compress (Haar + cull) on 1 and 2 threads, streaming selection vs std::nth_element
// (DESIGN §9), and of compress_sparse's dense and sparse paths on edit-like rows (`wavelet_bench --sparse`: that alone).
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <string>
#include <vector>

#include "core/parallel.h"
#include "core/rng.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

// Transport-like rows: a smooth positive base, visibility steps and noise (the streaming selection's work depends on how often a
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

// A few distinct rows per channel, cycled: enough that the selection sees varied data, few enough to stay in L3 like a
// row that was just produced.
constexpr int kPool = 4;

// Rows per wall second and per CPU second (all threads): the machine is shared, so the second says what the code
// costs when the wall clock also counts other people's work.
struct Rate {
  double wall, cpu;
};

double cpu_seconds() { return double(std::clock()) / CLOCKS_PER_SEC; }

// Rows per wall second and per CPU second of batch(rows) after one warm-up batch: batches double from 16 rows up to
// max_step until min_seconds have passed.
template <class Batch>
Rate time_batches(const Batch& batch, std::size_t warmup, double min_seconds, std::size_t max_step) {
  batch(warmup);  // thread-local buffers grown, caches filled
  using Clock = std::chrono::steady_clock;
  std::size_t rows = 0, step = 16;
  auto start = Clock::now();
  double cpu_start = cpu_seconds(), seconds = 0;
  while (seconds < min_seconds) {
    batch(step);
    rows += step;
    step = std::min<std::size_t>(step * 2, max_step);
    seconds = std::chrono::duration<double>(Clock::now() - start).count();
  }
  return {double(rows) / seconds, double(rows) / (cpu_seconds() - cpu_start)};
}


Rate rows_per_second(const Config& config, const std::vector<std::vector<double>>& pool) {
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
  Rate rate = time_batches(batch, 16 * std::size_t(config.threads), 0.8, 1024);
  std::size_t kept = 0;
  for (const Worker& worker : workers) kept += worker.kept;
  if (kept == 0) std::printf("(nothing kept?)\n");
  return rate;
}

// ---- compress_sparse on edit-like rows: `density`·m nonzero samples of m, in `runs` contiguous ranges (a gather
// selection in cluster-tree order) or scattered (runs = 0); D-like values, smooth with some noise.
struct SparseRow {
  std::vector<std::uint32_t> index;
  std::vector<float> value;
};

SparseRow edit_row(std::size_t m, double density, int runs, std::uint64_t seed) {
  Rng rng(seed, 31);
  std::size_t want = std::max<std::size_t>(1, std::size_t(density * double(m) + 0.5));
  std::vector<bool> on(m, false);
  if (want >= m) {
    on.assign(m, true);
  } else if (runs == 0) {
    for (std::size_t placed = 0; placed < want;) {
      std::size_t j = rng.next_u32() % m;
      placed += !on[j];
      on[j] = true;
    }
  } else {  // runs of equal length at random places, non-overlapping: [slot·m/runs, ...) shifted within the slot
    std::size_t length = (want + runs - 1) / std::size_t(runs), slot = m / std::size_t(runs);
    for (int r = 0; r < runs; ++r) {
      std::size_t begin = std::size_t(r) * slot + (slot > length ? rng.next_u32() % (slot - length) : 0);
      for (std::size_t j = begin; j < std::min(begin + length, m); ++j) on[j] = true;
    }
  }
  SparseRow row;
  double phase = rng.next_double() * 6.28;
  for (std::size_t j = 0; j < m; ++j) {
    if (!on[j]) continue;
    row.index.push_back(std::uint32_t(j));
    double t = double(j) / double(m);
    for (int c = 0; c < 3; ++c)
      row.value.push_back(float(0.3 * std::sin(9 * t + phase + c) - 0.2 + 0.02 * rng.next_double()));
  }
  return row;
}

Rate sparse_rows_per_second(std::size_t m, int threads, const CullOptions& options, SparsePath path,
                            const std::vector<SparseRow>& pool) {
  tbb::global_control control(tbb::global_control::max_allowed_parallelism, threads);
  struct Worker {
    RowCompressor compressor;
    CulledRow row;
    std::size_t kept = 0;
  };
  tbb::enumerable_thread_specific<Worker> workers([&] { return Worker{RowCompressor(m, 3), {}}; });
  auto batch = [&](std::size_t rows) {
    parallel_chunks(rows, 8, [&](std::size_t begin, std::size_t end) {
      Worker& worker = workers.local();
      for (std::size_t r = begin; r < end; ++r) {
        const SparseRow& row = pool[r % pool.size()];
        worker.compressor.compress_sparse(row.index, row.value, options, worker.row, path);
        worker.kept += worker.row.index.size();
      }
    });
  };
  return time_batches(batch, 16 * std::size_t(threads), 0.4, 4096);
}

// Dense vs sparse path on the same rows, side by side: rows/s (rows per CPU-second), and sparse / dense per
// CPU-second. `densities` empty: the standard set.
void sparse_table(int threads, std::vector<double> densities) {
  const std::size_t m = 65536;
  if (densities.empty()) densities = {0.001, 0.01, 0.1, 0.5, 1.0};
  std::printf(
      "\ncompress_sparse, m = M = %zu, C = 3, %d thread(s): rows/s (rows per CPU-second), dense path | sparse path "
      "| sparse/dense\n",
      m, threads);
  std::printf("%8s %-10s %-7s %24s %24s %7s\n", "density", "layout", "mode", "dense", "sparse", "ratio");
  for (double density : densities) {
    for (int runs : {4, 0}) {
      if (density >= 1.0 && runs == 0) continue;  // the same row
      std::vector<SparseRow> pool;
      for (int i = 0; i < kPool; ++i) pool.push_back(edit_row(m, density, runs, 2000 + std::uint64_t(i)));
      for (double max_error : {-1.0, 0.01}) {
        CullOptions options;
        options.keep = 100;
        options.max_error = max_error;
        Rate dense = sparse_rows_per_second(m, threads, options, SparsePath::kDense, pool);
        Rate sparse = sparse_rows_per_second(m, threads, options, SparsePath::kSparse, pool);
        std::printf("%7.2f%% %-10s %-7s %10.0f (%11.0f) %10.0f (%11.0f) %6.2fx\n", 100 * density,
                    runs ? "4 runs" : "scattered", max_error < 0 ? "K=100" : "err=.01", dense.wall, dense.cpu,
                    sparse.wall, sparse.cpu, sparse.cpu / dense.cpu);
        std::fflush(stdout);
      }
    }
  }
}

// The transform alone, for the breakdown: forward transforms per CPU-second on one thread.
double transforms_per_cpu_second(const std::vector<std::vector<double>>& pool) {
  std::size_t m = pool[0].size();
  std::vector<double> coefficients(haar_size(m)), scratch(haar_size(m));
  std::size_t n = 0;
  double start = cpu_seconds(), seconds = 0, sink = 0;
  while (seconds < 0.5) {
    for (int i = 0; i < 64; ++i, ++n) {
      haar_forward_padded(pool[n % pool.size()], coefficients, scratch);
      sink += coefficients[1];
    }
    seconds = cpu_seconds() - start;
  }
  if (sink == 12345.678) std::printf(" ");
  return double(n) / seconds;
}

}  // namespace

int main(int argc, char** argv) {
  // --sparse [THREADS [DENSITY...]]: only the compress_sparse table (densities as fractions, e.g. 0.05).
  if (argc > 1 && std::string(argv[1]) == "--sparse") {
    int threads = argc > 2 ? std::atoi(argv[2]) : 1;
    std::vector<double> densities;
    for (int i = 3; i < argc; ++i) densities.push_back(std::atof(argv[i]));
    sparse_table(threads, densities);
    return 0;
  }
  std::printf(
      "RowCompressor::compress, K = 100 unless noted, double transform. rows/s (a row = all its channels);\n"
      "in parentheses rows per CPU-second, summed over threads (the machine is shared).\n");
  std::printf("%6s %2s %3s %22s %22s %6s %22s\n", "M", "C", "thr", "streaming", "nth_element", "ratio", "max_error 0.05");
  for (std::size_t m : {std::size_t{16384}, std::size_t{65536}}) {
    std::vector<std::vector<double>> pool;
    for (int i = 0; i < kPool; ++i) pool.push_back(transport_row(m, 1000 + i));
    std::printf("  transform alone, M = %zu: %.0f channel-rows per CPU-second\n", m, transforms_per_cpu_second(pool));
    for (int channels : {1, 3}) {
      for (int threads : {1, 2}) {
        Config config{m, channels, threads, {}};
        config.options.keep = 100;
        config.options.method = CullMethod::kStreaming;
        Rate heap = rows_per_second(config, pool);
        config.options.method = CullMethod::kNthElement;
        Rate nth = rows_per_second(config, pool);
        config.options.max_error = 0.05;
        Rate bounded = rows_per_second(config, pool);
        std::printf("%6zu %2d %3d %10.0f (%9.0f) %10.0f (%9.0f) %5.1fx %10.0f (%9.0f)\n", m, channels, threads,
                    heap.wall, heap.cpu, nth.wall, nth.cpu, heap.cpu / nth.cpu, bounded.wall, bounded.cpu);
        std::fflush(stdout);
      }
    }
  }
  sparse_table(1, {});
  return 0;
}
