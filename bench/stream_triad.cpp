// STREAM triad (a = b + 3c over three 512 MiB arrays) on 1 and 2 threads, best of 5: the memory-bandwidth baseline
// the relight benchmark compares its sparse product with, measured in the same run (DESIGN §9 quotes ~40 GB/s for
// its machine; machines of this workplace differ, one measured 25.6 GB/s). Counts 24 bytes per element, as STREAM
// does. Prints one JSON object.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

int main() {
  const std::size_t n = std::size_t{1} << 26;
  std::vector<double> a(n, 0.0), b(n, 1.0), c(n, 2.0);
  double best[3] = {0, 0, 0};
  for (int threads : {1, 2}) {
    for (int rep = 0; rep < 5; ++rep) {
      auto start = std::chrono::steady_clock::now();
      std::vector<std::thread> pool;
      for (int t = 0; t < threads; ++t)
        pool.emplace_back([&, t] {
          std::size_t lo = n * std::size_t(t) / std::size_t(threads), hi = n * std::size_t(t + 1) / std::size_t(threads);
          for (std::size_t i = lo; i < hi; ++i) a[i] = b[i] + 3.0 * c[i];
        });
      for (auto& p : pool) p.join();
      double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      best[threads] = std::max(best[threads], 24.0 * double(n) / seconds);
    }
  }
  std::printf("{\"triad_bytes_per_second_1_thread\": %.4g, \"triad_bytes_per_second_2_threads\": %.4g, \"check\": %g}\n",
              best[1], best[2], a[n / 2]);
  return a[n / 2] == 7.0 ? 0 : 1;
}
