// What `inspect` shows of a container: typed views of sections or rows, value statistics,
// text and JSON summaries, value dumps and CSV. No image I/O here, so the fuzzer links it alone.
#pragma once

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "io/container.h"

namespace icheat {

// A section of a verified container, or one index along its first axis ("row").
struct ArrayView {
  std::string file;     // the container's path, for error messages
  std::string section;  // the section's name
  std::optional<std::uint64_t> row;
  DType dtype = DType::U8;
  std::vector<std::uint64_t> shape;  // of the view: a row drops the first axis
  std::span<const std::byte> bytes;

  std::uint64_t count() const;
  // "section 'x'" or "row 3 of section 'x'", for messages.
  std::string label() const;
};

// Throws InputError (naming file and section) if the section is missing, UsageError if
// `row` is given for a 1D section or is out of range.
ArrayView section_view(const Container& container, std::string_view name, std::optional<std::uint64_t> row = {});

bool dtype_is_float(DType dtype);
// Element i as a double (f16 and f32 widen exactly; 64-bit integers above 2^53 round).
double value_as_double(const ArrayView& view, std::uint64_t i);
// Element i as the shortest text that reads back to the same value ("nan", "inf", "-inf").
std::string value_text(const ArrayView& view, std::uint64_t i);
// Element i as JSON: an integer, a number, or null for NaN and ±Inf.
nlohmann::json value_json(const ArrayView& view, std::uint64_t i);

struct ValueStats {
  std::uint64_t count = 0;   // all elements
  std::uint64_t finite = 0;  // those min/max/mean are over
  std::uint64_t nan = 0, inf = 0, zeros = 0;
  double min = 0, max = 0, mean = 0;  // meaningful only when finite > 0
};
// One sequential pass in index order, so the mean is the same bytes on every run.
ValueStats compute_stats(const ArrayView& view);

// The summary of one file: path, kind, version, size, JSON header, sections with stats.
nlohmann::json summary_json(const Container& container);
void print_summary(std::ostream& out, const Container& container);

// Values as text: a 1D view one value per line; otherwise one line per innermost run,
// prefixed by its leading indices ("[2,0] 0.5 0.25 1"). At most `limit` values (0 = all),
// then a "# N more values omitted" line.
void print_values(std::ostream& out, const ArrayView& view, std::uint64_t limit);
// {"file", "section", "row"?, "dtype", "shape", "values": [flat, C order], "omitted"}.
nlohmann::json values_json(const ArrayView& view, std::uint64_t limit);
// CSV: one line per index of the first axis, the remaining axes flattened in C order;
// nothing for a view without values.
void write_csv(std::ostream& out, const ArrayView& view);

}  // namespace icheat
