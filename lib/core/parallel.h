// Deterministic parallel loops: fixed chunking, so results never depend on the thread
// count (each chunk writes only its own outputs; reductions combine chunks in order).
#pragma once

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <cstddef>
#include <utility>
#include <vector>

namespace icheat {

// body(begin, end) over [0, n) in chunks of `grain`.
template <class Body>
void parallel_chunks(std::size_t n, std::size_t grain, const Body& body) {
  if (n == 0) return;
  if (grain == 0) grain = 1;
  std::size_t chunks = (n + grain - 1) / grain;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1),
                    [&](const tbb::blocked_range<std::size_t>& r) {
                      for (std::size_t c = r.begin(); c != r.end(); ++c)
                        body(c * grain, std::min(n, (c + 1) * grain));
                    },
                    tbb::simple_partitioner());
}

// One T per worker thread, made by factory() on the thread's first local(): for scratch state that is costly to
// make (a RowCompressor's M-sized buffers) and reused by every chunk the thread runs. Which thread runs which chunk
// varies from run to run, so no result may depend on what a T holds between chunks.
template <class T>
class PerThread {
 public:
  template <class Factory>
  explicit PerThread(Factory factory) : items_(std::move(factory)) {}
  T& local() { return items_.local(); }
  // Every thread's T (for merging results that do not depend on the order they are visited).
  auto begin() { return items_.begin(); }
  auto end() { return items_.end(); }

 private:
  tbb::enumerable_thread_specific<T> items_;
};

// Ordered reduction: partial(begin, end) -> T per fixed chunk, then combined left to
// right with `combine`, so floating-point sums are the same for any thread count.
template <class T, class Partial, class Combine>
T parallel_reduce_ordered(std::size_t n, std::size_t grain, T init, const Partial& partial, const Combine& combine) {
  if (n == 0) return init;
  if (grain == 0) grain = 1;
  std::size_t chunks = (n + grain - 1) / grain;
  std::vector<T> parts(chunks, init);
  parallel_chunks(chunks, 1, [&](std::size_t c0, std::size_t c1) {
    for (std::size_t c = c0; c < c1; ++c) parts[c] = partial(c * grain, std::min(n, (c + 1) * grain));
  });
  T total = init;
  for (auto& p : parts) total = combine(total, p);
  return total;
}

}  // namespace icheat
