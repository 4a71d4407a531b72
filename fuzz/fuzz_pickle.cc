// libFuzzer entry point for the restricted pickle reader: any input must give
// a value or an error, never a crash, a hang or an unbounded allocation.
#include <cstddef>
#include <cstdint>
#include <span>

#include "sddpg/formats/pickle.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  sddpg::formats::PickleLimits limits;
  // Small enough that the fuzzer's RSS limit is never the first thing hit.
  limits.max_total_bytes = std::size_t{64} << 20;
  limits.max_objects = 1u << 18;
  auto result = sddpg::formats::ParsePickle(std::span<const std::uint8_t>(data, size), limits);
  if (result.ok()) {
    // Touch the result so its accessors run under the sanitizers too.
    (void)result->value->KindName();
    if (const auto* a = result->value->AsNdArray()) (void)a->ToFloat32();
  }
  return 0;
}
