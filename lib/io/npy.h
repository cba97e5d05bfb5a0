// NumPy .npy (format 1.0) export of a typed, shaped array, so any step's data loads with numpy.load.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "io/container.h"

namespace icheat {

// The .npy dtype descriptor of `dtype`: '<f4', '<u2', '|u1', ...; F16 is '<f2'.
std::string npy_descr(DType dtype);

// The complete .npy image of C-order `data` of `dtype` and `shape` (an empty shape is a
// scalar). Throws std::logic_error if the byte count does not match the shape.
std::vector<std::byte> npy_bytes(DType dtype, std::span<const std::uint64_t> shape, std::span<const std::byte> data);

// Writes npy_bytes(...) to `path` atomically (core/atomic_file.h).
void write_npy(const std::string& path, DType dtype, std::span<const std::uint64_t> shape,
               std::span<const std::byte> data);

}  // namespace icheat
