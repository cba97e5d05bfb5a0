// A transport's load against reading its bytes once, interleaved in the same run (median of --repeat):
//   read       read(2) of the whole file into a 1 MiB buffer (what `cat FILE > /dev/null` does)
//   open       Container::open: the mapping populated, every checksum verified
//   load       open + read_transport_file(TransportRead::Packed): what relight does (packed rows borrowed)
//   decode     open + read_transport_file(TransportRead::Everything): rows decoded to float (apply-edit)
// Usage: transport_load FILE.transport [--repeat N] [--no-decode]. Prints one JSON object.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "io/container.h"
#include "transport/transport.h"

using namespace icheat;

namespace {

double now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

double read_once(const std::string& path) {
  std::vector<char> buffer(1 << 20);
  double start = now();
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw std::runtime_error("cannot open " + path);
  while (::read(fd, buffer.data(), buffer.size()) > 0) {
  }
  ::close(fd);
  return now() - start;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: transport_load FILE.transport [--repeat N] [--no-decode]\n");
    return 2;
  }
  std::string path = argv[1];
  int repeat = 3;
  bool decode = true;
  for (int a = 2; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::max(1, std::atoi(argv[++a]));
    else if (!std::strcmp(argv[a], "--no-decode")) decode = false;
  }
  std::vector<double> reads, opens, loads, decodes;
  std::uint64_t bytes = 0, coefficients = 0;
  std::string encoding;
  read_once(path);  // into the page cache, as every measurement below finds it
  for (int r = 0; r < repeat; ++r) {
    reads.push_back(read_once(path));
    // Each timed up to the data being ready; the unmapping and freeing after it are not part of a load.
    {
      double start = now();
      Container c = Container::open(path, "transport");
      bytes = c.file_size();
      opens.push_back(now() - start);
    }
    {
      double start = now();
      Container c = Container::open(path, "transport");
      TransportFile t = read_transport_file(c, TransportRead::Packed);
      loads.push_back(now() - start);
      coefficients = t.rows.coefficients();
      encoding = t.packed ? kPackedEncodingName : "float";
    }
    if (decode) {
      double start = now();
      Container c = Container::open(path, "transport");
      TransportFile t = read_transport_file(c, TransportRead::Everything);
      decodes.push_back(now() - start);
    }
  }
  double read = median(reads);
  std::printf("{\"file\": \"%s\", \"encoding\": \"%s\", \"bytes\": %llu, \"coefficients\": %llu, "
              "\"bytes_per_coefficient\": %.4f, \"read_seconds\": %.4f, \"open_seconds\": %.4f, \"load_seconds\": %.4f, "
              "\"decode_seconds\": %.4f, \"load_over_read\": %.3f, \"decode_over_read\": %.3f, \"repeat\": %d}\n",
              path.c_str(), encoding.c_str(), (unsigned long long)bytes, (unsigned long long)coefficients,
              coefficients ? double(bytes) / double(coefficients) : 0.0, read, median(opens), median(loads),
              decode ? median(decodes) : 0.0, median(loads) / read, decode ? median(decodes) / read : 0.0, repeat);
  return 0;
}
