// The per-lighting sparse products Σ_k row_k ∘ W(B)_k over float rows and over compact (half-float) rows.
#pragma once

#include <cstddef>
#include <cstdint>
#include <glm/glm.hpp>
#include <span>
#include <vector>

#include "transport/packed_rows.h"
#include "transport/transport.h"

namespace icheat {

// W(B) laid out for the product: RGB and a zero pad per coefficient, one aligned 16-byte load each.
struct alignas(16) PackedCoefficient {
  float rgb[3];
  float pad;
};
std::vector<PackedCoefficient> pack_coefficients(std::span<const glm::dvec3> coefficients);

// Σ_k row_k ∘ w_k for every row: multiply_rows' product, streamed with SIMD loads and accumulated in float (the
// relight hot loop; multiply_rows accumulates in double and is the reference it is tested against). The same
// bytes for any thread count: each row is summed in one fixed order.
std::vector<glm::vec3> sparse_product(const TransportRows& rows, std::span<const PackedCoefficient> w);

// Rows in half the bytes for the product, which streams them from memory every frame (DESIGN §5: compact storage
// where its error is measured): per coefficient the RGB value divided by its row's largest |value| as IEEE half
// floats and a 16-bit Haar index (M ≤ 65536), 8 bytes instead of 16.
struct CompactCoefficient {
  std::uint16_t rgb[3];
  std::uint16_t index;
};
struct CompactRows {
  std::size_t haar_size = 0;
  std::vector<std::uint64_t> row_offset = {0};
  std::vector<CompactCoefficient> coefficients;
  std::vector<float> row_scale;  // the largest |value| of each row
  std::vector<float> row_error;  // per row and channel: relative L2 error of the rounding, measured (Parseval: also
                                 // in the sample domain), so |Δ(row·B)| ≤ row_error·||row||·||B||
  std::size_t rows() const { return row_offset.size() - 1; }
};
inline constexpr std::size_t kCompactMaxHaarSize = 65536;
// std::invalid_argument when haar_size exceeds kCompactMaxHaarSize.
CompactRows compact_rows(const TransportRows& rows);
// The product over compact rows (F16C conversion where the CPU has it, checked at run time).
std::vector<glm::vec3> sparse_product(const CompactRows& rows, std::span<const PackedCoefficient> w);

// The product over packed rows straight from the transport file (transport/packed_rows.h): per row the `rank`
// running sums Σ_k s_qk·w_k, then Σ_q u_q ∘ sum_q; 2 + 2·rank bytes streamed per coefficient. Built for AVX-512,
// for FMA with F16C and in scalar code (std::fma), chosen at run time (Auto: the widest the CPU has); all sum in the
// same order with the same fused roundings, so all give the same bytes, for any thread count.
enum class PackedKernel { Auto, Avx512, Fma, Scalar };
bool packed_kernel_available(PackedKernel kernel);
// std::invalid_argument for a kernel the CPU lacks.
std::vector<glm::vec3> sparse_product(const PackedRows& rows, std::span<const PackedCoefficient> w,
                                      PackedKernel kernel = PackedKernel::Auto);

}  // namespace icheat
