// The matrix update E = D∘T + O of a shot's edit, sparse (relight's) against the dense sample-domain reference,
// measured in the same run: updates per second (median of --repeat runs each, wall and CPU) and how far apart the two
// are. Usage: edit_update_bench SCENE SHOT.gather FRAME.transport EDIT.cedit [--keep K|inputs] [--repeat N] [--threads T]
// [--reference on|off]. Prints JSON (with the load average, as the machine may be shared).
#include <time.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "core/error.h"
#include "core/hash.h"
#include "edit/shot_inputs.h"
#include "relight/edit_update.h"
#include "transport/packed_rows.h"
#include "wavelet/haar.h"

using namespace icheat;

namespace {

// CPU seconds of every thread of the process: on a shared machine wall time also counts the waits for a core.
double cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// Relative L2 distance between two culled updates, rebuilt to the sample domain, over all rows.
double distance(const TransportRows& a, const TransportRows& b) {
  std::size_t M = a.haar_size;
  double diff = 0.0, norm = 0.0;
  std::vector<double> ca(M), cb(M), scratch(M);
  for (std::size_t r = 0; r < a.rows(); ++r)
    for (int c = 0; c < 3; ++c) {
      std::fill(ca.begin(), ca.end(), 0.0);
      std::fill(cb.begin(), cb.end(), 0.0);
      for (auto k = a.row_offset[r]; k < a.row_offset[r + 1]; ++k) ca[a.index[k]] = a.value[3 * k + std::size_t(c)];
      for (auto k = b.row_offset[r]; k < b.row_offset[r + 1]; ++k) cb[b.index[k]] = b.value[3 * k + std::size_t(c)];
      for (std::size_t k = 0; k < M; ++k) diff += (ca[k] - cb[k]) * (ca[k] - cb[k]), norm += cb[k] * cb[k];
    }
  return norm > 0 ? std::sqrt(diff / norm) : 0.0;
}

// A hash of everything an update's E holds (offsets, indices, values, per-row error and energy), so two builds'
// updates can be compared byte for byte.
std::uint64_t e_hash(const TransportRows& e) {
  auto bytes = [](const auto& v, std::uint64_t seed) { return hash_bytes(v.data(), v.size() * sizeof(v[0]), seed); };
  std::uint64_t h = bytes(e.row_offset, 0);
  h = bytes(e.index, h);
  h = bytes(e.value, h);
  h = bytes(e.row_error, h);
  return bytes(e.row_energy, h);
}

}  // namespace

// The 1-minute load average, so a reader can tell an idle machine's figures from a shared one's.
double load_average() {
  double load = -1.0;
  if (std::FILE* f = std::fopen("/proc/loadavg", "r")) {
    if (std::fscanf(f, "%lf", &load) != 1) load = -1.0;
    std::fclose(f);
  }
  return load;
}

int main(int argc, char** argv) {
  if (argc < 5) {
    std::fprintf(stderr,
                 "usage: edit_update_bench SCENE SHOT.gather FRAME.transport EDIT.cedit [--keep K|inputs] [--repeat N] "
                 "[--threads T] [--reference on|off]\n");
    return 2;
  }
  std::size_t keep = kEditKeepInputs;  // relight's default --edit-keep
  int repeat = 5, threads = 0;
  bool reference = true;  // off: the sparse update alone (for profiling it); no distance is reported
  for (int i = 5; i + 1 < argc; i += 2) {
    std::string o = argv[i];
    if (o == "--keep") keep = std::string(argv[i + 1]) == "inputs" ? kEditKeepInputs : std::stoul(argv[i + 1]);
    else if (o == "--repeat") repeat = std::stoi(argv[i + 1]);
    else if (o == "--threads") threads = std::stoi(argv[i + 1]);
    else if (o == "--reference") reference = std::string(argv[i + 1]) != "off";
  }
  std::optional<tbb::global_control> limit;
  if (threads > 0) limit.emplace(tbb::global_control::max_allowed_parallelism, std::size_t(threads));
  try {
    // Read as relight reads it: a packed file's rows stay packed, and the update decodes the edited ones (that
    // decoding is timed with it). The dense reference gets the edited rows decoded once, untimed.
    ShotInputs in = load_shot_inputs(argv[1], argv[2], argv[3], LightUnits::Spec, argv[4], TransportRead::Packed);
    const PackedRows* packed = in.transport.packed ? &*in.transport.packed : nullptr;
    TransportRows decoded;
    if (packed && reference) decoded = unpack_rows(*packed, in.edit->rows);
    const TransportRows& rows = packed ? decoded : in.transport.rows;
    std::vector<double> sparse_s, dense_s, sparse_cpu, dense_cpu;
    EditUpdate sparse, dense;
    for (int k = 0; k < repeat; ++k) {
      double c0 = cpu_seconds();
      sparse = packed ? compute_edit_update(*packed, *in.edit, keep) : compute_edit_update(in.transport.rows, *in.edit, keep);
      double c1 = cpu_seconds();
      if (reference) dense = compute_edit_update_dense(rows, *in.edit, keep);
      double c2 = cpu_seconds();
      sparse_s.push_back(sparse.seconds);
      dense_s.push_back(dense.seconds);
      sparse_cpu.push_back(c1 - c0);
      dense_cpu.push_back(c2 - c1);
    }
    double s = median(sparse_s), sc = median(sparse_cpu);
    std::string keep_text = keep == kEditKeepInputs ? "\"inputs\"" : std::to_string(keep);
    std::printf("{\"rows\": %zu, \"keep\": %s, \"row_format\": \"%s\", \"repeat\": %d, \"load_average\": %.2f, "
                "\"sparse_seconds\": %.6f, \"sparse_cpu_seconds\": %.6f, \"sparse_updates_per_second\": %.3f, "
                "\"sparse_updates_per_second_2_cores_cpu\": %.3f, \"e_coefficients\": %llu, \"e_hash\": \"%s\"",
                sparse.view_rows.size(), keep_text.c_str(), packed ? "packed" : "float", repeat, load_average(), s, sc, 1.0 / s,
                2.0 / sc, (unsigned long long)sparse.e.coefficients(), hex64(e_hash(sparse.e)).c_str());
    if (reference) {
      double d = median(dense_s), dc = median(dense_cpu);
      std::printf(", \"dense_seconds\": %.6f, \"dense_cpu_seconds\": %.6f, \"dense_updates_per_second\": %.3f, "
                  "\"dense_updates_per_second_2_cores_cpu\": %.3f, \"speedup\": %.3f, \"speedup_cpu\": %.3f, "
                  "\"relative_l2_distance\": %.3g",
                  d, dc, 1.0 / d, 2.0 / dc, d / s, dc / sc, distance(sparse.e, dense.e));
    }
    std::printf("}\n");
  } catch (const Error& e) {
    std::fprintf(stderr, "edit_update_bench: error: %s\n", e.describe().c_str());
    return int(e.code());
  }
  return 0;
}
