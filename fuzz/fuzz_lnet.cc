// libFuzzer entry for the .lnet reader: any byte string must give a clean
// error or a program that passes ValidateProgram, and never crash, read out
// of bounds or allocate without bound (run with -rss_limit_mb).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>

#include "sddpg/formats/lnet.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto program =
      sddpg::formats::ParseProgram(std::span<const std::uint8_t>(data, size), "fuzz.lnet");
  if (program.ok()) {
    // A program the reader accepted must stand on its own: validating and
    // re-serializing it again must succeed.
    if (!sddpg::ir::ValidateProgram(*program).ok()) std::abort();
    if (!sddpg::formats::SerializeProgram(*program).ok()) std::abort();
  }
  return 0;
}
