// A transport's load against reading its bytes once, interleaved in the same run (median of --repeat):
//   read       read(2) of the whole file into a 1 MiB buffer (what `cat FILE > /dev/null` does)
//   open       Container::open: the mapping populated, every checksum verified
//   load       open + read_transport_file(TransportRead::Packed): what relight does (packed rows borrowed)
//   decode     open + read_transport_file(TransportRead::Everything): rows decoded to float (apply-edit)
// Usage: transport_load FILE.transport [--repeat N] [--no-decode] [--cold]. Prints one JSON object.
// How fast the mapping is touched depends on the page cache's folios, so the output says what share of the
// loaded mapping was mapped in 2 MiB pages (pmd_mapped_share, from /proc/self/smaps' FilePmdMapped). --cold
// first drops the file from the page cache (posix_fadvise DONTNEED: it is then read from disk by the first
// load, into the folios a cold read gets); without it the file is timed as the page cache holds it.
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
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

// Bytes of the mapping that holds `address` mapped in 2 MiB pages, or -1 if /proc/self/smaps does not say.
long long pmd_mapped_bytes(const void* address) {
  std::ifstream smaps("/proc/self/smaps");
  auto at = reinterpret_cast<unsigned long>(address);
  std::string line;
  bool in = false;
  while (std::getline(smaps, line)) {
    unsigned long begin = 0, end = 0;
    char dash = 0;
    std::istringstream range(line);
    if (line.find(':') > 20 && (range >> std::hex >> begin >> dash >> end) && dash == '-') in = begin <= at && at < end;
    else if (in && line.rfind("FilePmdMapped:", 0) == 0) {
      long long kib = 0;
      std::istringstream(line.substr(14)) >> kib;
      return kib * 1024;
    }
  }
  return -1;
}

void drop_from_page_cache(const std::string& path) {
  int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw std::runtime_error("cannot open " + path);
  ::posix_fadvise(fd, 0, 0, POSIX_FADV_DONTNEED);
  ::close(fd);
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
  bool decode = true, cold = false;
  for (int a = 2; a < argc; ++a) {
    if (!std::strcmp(argv[a], "--repeat") && a + 1 < argc) repeat = std::max(1, std::atoi(argv[++a]));
    else if (!std::strcmp(argv[a], "--no-decode")) decode = false;
    else if (!std::strcmp(argv[a], "--cold")) cold = true;
  }
  std::vector<double> reads, opens, loads, decodes;
  std::uint64_t bytes = 0, coefficients = 0;
  std::string encoding;
  double pmd_share = -1;
  double cold_load = 0;
  if (cold) {
    drop_from_page_cache(path);
    double start = now();
    Container c = Container::open(path, "transport");
    cold_load = now() - start;
  }
  read_once(path);  // into the page cache (if not already), as every measurement below finds it
  for (int r = 0; r < repeat; ++r) {
    reads.push_back(read_once(path));
    // Each timed up to the data being ready; the unmapping and freeing after it are not part of a load.
    {
      double start = now();
      Container c = Container::open(path, "transport");
      bytes = c.file_size();
      opens.push_back(now() - start);
      const SectionInfo* largest = &c.sections().front();
      for (auto& section : c.sections())
        if (section.stored_size > largest->stored_size) largest = &section;
      long long pmd = pmd_mapped_bytes(c.bytes(*largest).data());
      pmd_share = pmd < 0 ? -1 : double(pmd) / double(bytes);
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
              "\"decode_seconds\": %.4f, \"load_over_read\": %.3f, \"decode_over_read\": %.3f, \"pmd_mapped_share\": %.3f, "
              "\"cold_load_seconds\": %.4f, \"repeat\": %d}\n",
              path.c_str(), encoding.c_str(), (unsigned long long)bytes, (unsigned long long)coefficients,
              coefficients ? double(bytes) / double(coefficients) : 0.0, read, median(opens), median(loads),
              decode ? median(decodes) : 0.0, median(loads) / read, decode ? median(decodes) / read : 0.0, pmd_share,
              cold_load, repeat);
  return 0;
}
