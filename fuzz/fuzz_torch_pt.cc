// libFuzzer target: PyTorch .pt readers (legacy and zip) and the state_dict
// to model mapping must reject any input cleanly.
#include <cstddef>
#include <cstdint>
#include <span>

#include "sddpg/formats/torch_pt.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  auto state = sddpg::formats::ParseTorchStateDict(std::span(data, size), "fuzz.pt");
  if (state.ok()) {
    (void)sddpg::formats::StateDictToAnnModel(*state, "fuzz.pt");
    (void)sddpg::formats::StateDictToSanModel(*state, "fuzz.pt");
  }
  return 0;
}
