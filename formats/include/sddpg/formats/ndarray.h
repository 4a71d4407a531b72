// A dense n-dimensional array as the checkpoint readers produce it.
#ifndef SDDPG_FORMATS_NDARRAY_H_
#define SDDPG_FORMATS_NDARRAY_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"

namespace sddpg::formats {

enum class DType { kFloat32, kFloat64, kInt32, kInt64 };

std::string_view DTypeName(DType dtype);  // numpy spelling: "f4", "f8", "i4", "i8"
int DTypeSize(DType dtype);

struct NdArray {
  DType dtype = DType::kFloat32;
  std::vector<std::int64_t> shape;
  // Row-major (C order), host (little-endian) byte order, exactly
  // NumElements() * DTypeSize(dtype) bytes. Readers convert Fortran order and
  // big-endian sources on load, so every consumer sees one layout.
  std::vector<std::uint8_t> data;

  // Product of the dims (1 for a scalar); -1 if a dim is negative or the
  // product overflows int64.
  std::int64_t NumElements() const;
  std::string ShapeString() const;  // "(256, 24)"; Python's "(256,)" and "()" for 1-D and scalars
  // Element i (row-major) converted to double. NaN when i is out of range or
  // `data` is shorter than the shape says (never reads out of bounds).
  double At(std::int64_t i) const;
  // All elements as float32. Float64 values outside float range and integers
  // that float32 cannot hold exactly are an InvalidArgument error. Integers
  // are accepted up to magnitude 2^24 (where every integer is exact); NaN and
  // infinities in float64 convert to their float32 counterparts.
  StatusOr<std::vector<float>> ToFloat32() const;
};

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_NDARRAY_H_
