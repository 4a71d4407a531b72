#include "sddpg/formats/ndarray.h"

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

namespace sddpg::formats {

std::string_view DTypeName(DType dtype) {
  switch (dtype) {
    case DType::kFloat32:
      return "f4";
    case DType::kFloat64:
      return "f8";
    case DType::kInt32:
      return "i4";
    case DType::kInt64:
      return "i8";
  }
  return "?";
}

int DTypeSize(DType dtype) {
  switch (dtype) {
    case DType::kFloat32:
    case DType::kInt32:
      return 4;
    case DType::kFloat64:
    case DType::kInt64:
      return 8;
  }
  return 0;
}

std::int64_t NdArray::NumElements() const {
  std::int64_t n = 1;
  for (std::int64_t d : shape) {
    if (d < 0 || __builtin_mul_overflow(n, d, &n)) return -1;
  }
  return n;
}

std::string NdArray::ShapeString() const {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  s += ")";
  return s;
}

double NdArray::At(std::int64_t i) const {
  const std::int64_t n = NumElements();
  const int size = DTypeSize(dtype);
  if (i < 0 || i >= n || static_cast<std::uint64_t>(i) >= data.size() / size) {
    return std::numeric_limits<double>::quiet_NaN();
  }
  const std::uint8_t* p = data.data() + static_cast<std::size_t>(i) * size;
  switch (dtype) {
    case DType::kFloat32: {
      float v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case DType::kFloat64: {
      double v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case DType::kInt32: {
      std::int32_t v;
      std::memcpy(&v, p, sizeof v);
      return v;
    }
    case DType::kInt64: {
      std::int64_t v;
      std::memcpy(&v, p, sizeof v);
      return static_cast<double>(v);
    }
  }
  return std::numeric_limits<double>::quiet_NaN();
}

StatusOr<std::vector<float>> NdArray::ToFloat32() const {
  const std::int64_t n = NumElements();
  const int size = DTypeSize(dtype);
  if (n < 0 || static_cast<std::uint64_t>(n) != data.size() / size || data.size() % size != 0) {
    return InvalidArgumentError(
        "ndarray of shape " + ShapeString() + " and dtype " + std::string(DTypeName(dtype)) +
        " holds " + std::to_string(data.size()) + " bytes of data, which does not match");
  }
  std::vector<float> out(static_cast<std::size_t>(n));
  const std::uint8_t* p = data.data();
  // Every integer of magnitude up to 2^24 is exact in float32's 24-bit significand.
  constexpr std::int64_t kMaxExactInt = std::int64_t{1} << 24;
  auto int_error = [&](std::int64_t i, std::int64_t v) {
    return InvalidArgumentError("ndarray element " + std::to_string(i) + " of shape " +
                                ShapeString() + " is the integer " + std::to_string(v) +
                                ", which float32 cannot hold exactly (magnitude above 2^24)");
  };
  for (std::int64_t i = 0; i < n; ++i, p += size) {
    switch (dtype) {
      case DType::kFloat32:
        std::memcpy(&out[i], p, sizeof(float));
        break;
      case DType::kFloat64: {
        double v;
        std::memcpy(&v, p, sizeof v);
        // The range check comes first: converting a finite double beyond
        // float range is undefined behaviour in C++.
        if (std::isfinite(v) && std::fabs(v) > std::numeric_limits<float>::max()) {
          return InvalidArgumentError("ndarray element " + std::to_string(i) + " of shape " +
                                      ShapeString() + " is " + std::to_string(v) +
                                      ", outside float32 range");
        }
        out[i] = static_cast<float>(v);
        break;
      }
      case DType::kInt32: {
        std::int32_t v;
        std::memcpy(&v, p, sizeof v);
        if (v > kMaxExactInt || v < -kMaxExactInt) return int_error(i, v);
        out[i] = static_cast<float>(v);
        break;
      }
      case DType::kInt64: {
        std::int64_t v;
        std::memcpy(&v, p, sizeof v);
        if (v > kMaxExactInt || v < -kMaxExactInt) return int_error(i, v);
        out[i] = static_cast<float>(v);
        break;
      }
    }
  }
  return out;
}

}  // namespace sddpg::formats
