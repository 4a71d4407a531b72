// libFuzzer entry point for the NIR reader: any input must give a model or
// an error, never a crash, a hang or an unbounded allocation. The input is
// an HDF5 file image, opened in memory (HDF5's core driver), so no file is
// written per run. Seed it with exported models (docs/NIR.md, "Fuzzing").
#include <cstddef>
#include <cstdint>
#include <span>

#include "sddpg/formats/nir.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto model = sddpg::formats::ParseNirModel(std::span<const std::uint8_t>(data, size), "fuzz.nir");
  if (model.ok()) {
    // Touch the result so its accessors run under the sanitizers too.
    (void)model->ShapeString();
    (void)model->Validate();
    auto bytes = sddpg::formats::SerializeNirModel(*model);
    (void)bytes;
  }
  return 0;
}
