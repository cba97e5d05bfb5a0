// Section views, statistics, summaries and dumps for `inspect` (see inspect.h).
#include "io/inspect.h"

#include <Imath/half.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "core/error.h"
#include "core/hash.h"

namespace icheat {
namespace {

// Stands in for the f16 element type in the dtype dispatch below.
struct Half {
  std::uint16_t bits;
};

// Calls f(T{}) with T the element type of `dtype`.
template <class F>
decltype(auto) with_element_type(DType dtype, F&& f) {
  switch (dtype) {
    case DType::U8:
      return f(std::uint8_t{});
    case DType::I8:
      return f(std::int8_t{});
    case DType::U16:
      return f(std::uint16_t{});
    case DType::I16:
      return f(std::int16_t{});
    case DType::U32:
      return f(std::uint32_t{});
    case DType::I32:
      return f(std::int32_t{});
    case DType::U64:
      return f(std::uint64_t{});
    case DType::I64:
      return f(std::int64_t{});
    case DType::F16:
      return f(Half{});
    case DType::F32:
      return f(float{});
    case DType::F64:
      return f(double{});
  }
  throw std::logic_error("unknown dtype");
}

// memcpy, not a cast: a row of a section need not be aligned for every reader's buffer.
template <class T>
T load(const ArrayView& view, std::uint64_t i) {
  T v;
  std::memcpy(&v, view.bytes.data() + i * sizeof(T), sizeof(T));
  return v;
}

float to_float(Half h) { return imath_half_to_float(h.bits); }

// The value in its natural C++ type: f16 widens to float, everything else stays.
template <class T>
auto natural(T v) {
  if constexpr (std::is_same_v<T, Half>)
    return to_float(v);
  else
    return v;
}

std::string short_number(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.6g", v);
  return text;
}

std::string integer_text(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.0f", v);
  return text;
}

// Columns padded to their widest cell; `right` columns are right-aligned (numbers).
void print_table(std::ostream& out, const std::vector<std::vector<std::string>>& rows, const std::vector<bool>& right,
                 const std::string& indent) {
  std::vector<std::size_t> width(right.size(), 0);
  for (auto& row : rows)
    for (std::size_t c = 0; c < row.size(); ++c) width[c] = std::max(width[c], row[c].size());
  for (auto& row : rows) {
    std::string line = indent;
    for (std::size_t c = 0; c < row.size(); ++c) {
      std::string pad(width[c] - row[c].size(), ' ');
      line += c ? "  " : "";
      line += right[c] ? pad + row[c] : row[c] + (c + 1 < row.size() ? pad : "");
    }
    out << line << '\n';
  }
}

}  // namespace

std::uint64_t ArrayView::count() const {
  std::uint64_t n = 1;
  for (auto extent : shape) n *= extent;
  return n;
}

std::string ArrayView::label() const {
  std::string s = "section '" + section + "'";
  return row ? "row " + std::to_string(*row) + " of " + s : s;
}

ArrayView section_view(const Container& container, std::string_view name, std::optional<std::uint64_t> row) {
  const SectionInfo& info = container.section(name);
  ArrayView view;
  view.file = container.path();
  view.section = info.name;
  view.dtype = info.dtype;
  view.shape = info.shape;
  view.bytes = container.bytes(info);
  if (!row) return view;
  if (info.shape.size() < 2)
    throw UsageError("--row needs a section of 2 or more dimensions; section '" + info.name + "' has shape " +
                     shape_text(info.shape));
  if (*row >= info.shape[0])
    throw UsageError("--row " + std::to_string(*row) + " is out of range: section '" + info.name + "' has " +
                     std::to_string(info.shape[0]) + " rows");
  view.row = row;
  view.shape.erase(view.shape.begin());
  std::size_t row_bytes = static_cast<std::size_t>(view.count() * dtype_size(info.dtype));
  view.bytes = view.bytes.subspan(static_cast<std::size_t>(*row) * row_bytes, row_bytes);
  return view;
}

bool dtype_is_float(DType dtype) { return dtype == DType::F16 || dtype == DType::F32 || dtype == DType::F64; }

double value_as_double(const ArrayView& view, std::uint64_t i) {
  return with_element_type(view.dtype,
                           [&](auto tag) { return static_cast<double>(natural(load<decltype(tag)>(view, i))); });
}

std::string value_text(const ArrayView& view, std::uint64_t i) {
  return with_element_type(view.dtype, [&](auto tag) {
    auto v = natural(load<decltype(tag)>(view, i));
    char text[64];
    // to_chars without a format is the shortest text that parses back to the same value.
    auto result = std::to_chars(text, text + sizeof text, v);
    return std::string(text, result.ptr);
  });
}

nlohmann::json value_json(const ArrayView& view, std::uint64_t i) {
  return with_element_type(view.dtype, [&](auto tag) -> nlohmann::json {
    auto v = natural(load<decltype(tag)>(view, i));
    if constexpr (std::is_floating_point_v<decltype(v)>) {
      if (!std::isfinite(v)) return nullptr;
    }
    return v;
  });
}

ValueStats compute_stats(const ArrayView& view) {
  return with_element_type(view.dtype, [&](auto tag) {
    ValueStats s;
    s.count = view.count();
    double sum = 0;
    for (std::uint64_t i = 0; i < s.count; ++i) {
      double v = static_cast<double>(natural(load<decltype(tag)>(view, i)));
      if (std::isnan(v)) {
        ++s.nan;
        continue;
      }
      if (std::isinf(v)) {
        ++s.inf;
        continue;
      }
      if (v == 0) ++s.zeros;
      s.min = s.finite ? std::min(s.min, v) : v;
      s.max = s.finite ? std::max(s.max, v) : v;
      sum += v;
      ++s.finite;
    }
    if (s.finite) s.mean = sum / static_cast<double>(s.finite);
    return s;
  });
}

nlohmann::json summary_json(const Container& container) {
  nlohmann::json sections = nlohmann::json::array();
  for (const SectionInfo& info : container.sections()) {
    ArrayView view = section_view(container, info.name);
    ValueStats st = compute_stats(view);
    nlohmann::json stats = {{"count", st.count}, {"zeros", st.zeros}};
    if (dtype_is_float(info.dtype)) {
      stats["nan"] = st.nan;
      stats["inf"] = st.inf;
    }
    bool any = st.finite > 0;
    stats["min"] = any ? nlohmann::json(st.min) : nlohmann::json(nullptr);
    stats["max"] = any ? nlohmann::json(st.max) : nlohmann::json(nullptr);
    stats["mean"] = any ? nlohmann::json(st.mean) : nlohmann::json(nullptr);
    sections.push_back({{"name", info.name},
                        {"dtype", dtype_name(info.dtype)},
                        {"shape", info.shape},
                        {"offset", info.offset},
                        {"bytes", info.size},
                        {"codec", codec_name(info.codec)},
                        {"stored_bytes", info.stored_size},
                        {"checksum", hex64(info.checksum)},
                        {"stats", stats}});
  }
  return {{"file", container.path()},
          {"kind", container.kind()},
          {"version", std::to_string(container.version_major()) + "." + std::to_string(container.version_minor())},
          {"file_size", container.file_size()},
          {"header", container.header()},
          {"sections", sections}};
}

void print_summary(std::ostream& out, const Container& container) {
  out << "file:     " << container.path() << '\n'
      << "kind:     " << container.kind() << '\n'
      << "version:  " << container.version_major() << '.' << container.version_minor() << '\n'
      << "size:     " << container.file_size() << " bytes\n"
      << "header:\n";
  std::string header = container.header().dump(2);
  std::size_t start = 0;
  while (start <= header.size()) {
    std::size_t end = header.find('\n', start);
    if (end == std::string::npos) end = header.size();
    out << "  " << std::string_view(header).substr(start, end - start) << '\n';
    start = end + 1;
  }
  out << "sections: " << container.sections().size() << '\n';
  if (container.sections().empty()) return;
  std::vector<std::vector<std::string>> rows = {
      {"name", "dtype", "shape", "offset", "bytes", "stored", "checksum", "min", "max", "mean", "nan", "inf", "zeros"}};
  for (const SectionInfo& info : container.sections()) {
    ValueStats st = compute_stats(section_view(container, info.name));
    bool is_float = dtype_is_float(info.dtype), any = st.finite > 0;
    // Integer extremes in full: an index or a count rounded to 6 digits would mislead.
    auto extreme = [&](double v) { return !any ? "-" : is_float ? short_number(v) : integer_text(v); };
    rows.push_back({info.name, dtype_name(info.dtype), shape_text(info.shape), std::to_string(info.offset),
                    std::to_string(info.size),
                    info.codec == Codec::kRaw ? "raw" : std::to_string(info.stored_size) + " " + codec_name(info.codec),
                    hex64(info.checksum), extreme(st.min), extreme(st.max),
                    any ? short_number(st.mean) : "-", is_float ? std::to_string(st.nan) : "-",
                    is_float ? std::to_string(st.inf) : "-", std::to_string(st.zeros)});
  }
  print_table(out, rows, {false, false, false, true, true, true, false, true, true, true, true, true, true}, "  ");
}

void print_values(std::ostream& out, const ArrayView& view, std::uint64_t limit) {
  std::uint64_t count = view.count();
  std::uint64_t shown = limit == 0 ? count : std::min(limit, count);
  if (view.shape.size() <= 1) {
    for (std::uint64_t i = 0; i < shown; ++i) out << value_text(view, i) << '\n';
  } else {
    std::uint64_t inner = view.shape.back();
    for (std::uint64_t i = 0; i < shown; ++i) {
      if (i % inner == 0) {
        if (i) out << '\n';
        // The leading indices of this innermost run, in mixed radix over shape[0..rank-2].
        std::vector<std::uint64_t> index(view.shape.size() - 1);
        std::uint64_t run = i / inner;
        for (std::size_t d = index.size(); d-- > 0;) {
          index[d] = run % view.shape[d];
          run /= view.shape[d];
        }
        out << shape_text(index);
      }
      out << ' ' << value_text(view, i);
    }
    if (shown) out << '\n';
  }
  if (shown < count) out << "# " << count - shown << " more values omitted (--limit 0 prints all)\n";
}

nlohmann::json values_json(const ArrayView& view, std::uint64_t limit) {
  std::uint64_t count = view.count();
  std::uint64_t shown = limit == 0 ? count : std::min(limit, count);
  nlohmann::json values = nlohmann::json::array();
  for (std::uint64_t i = 0; i < shown; ++i) values.push_back(value_json(view, i));
  nlohmann::json j = {{"file", view.file}, {"section", view.section}};
  if (view.row) j["row"] = *view.row;
  j["dtype"] = dtype_name(view.dtype);
  j["shape"] = view.shape;
  j["values"] = std::move(values);
  j["omitted"] = count - shown;
  return j;
}

void write_csv(std::ostream& out, const ArrayView& view) {
  // No values, no lines: a verified file may declare [2^40, 0], which holds no bytes, and one
  // empty line per first-axis index would never end (found by fuzz/container_fuzzer).
  if (view.count() == 0) return;
  std::uint64_t rows = view.shape.empty() ? 1 : view.shape[0];
  std::uint64_t per_row = view.count() / rows;
  for (std::uint64_t r = 0; r < rows; ++r) {
    std::string line;
    for (std::uint64_t k = 0; k < per_row; ++k) {
      if (k) line += ',';
      line += value_text(view, r * per_row + k);
    }
    out << line << '\n';
  }
}

}  // namespace icheat
