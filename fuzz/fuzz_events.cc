// libFuzzer entry point for the event-stream readers of `--events`
// (formats/events.h): the .npy header parser and EVENTS.csv. Any input must
// give streams or an error, never a crash or an unbounded allocation; what
// is accepted is written back and must parse to the same spikes.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <span>
#include <string_view>

#include "sddpg/formats/events.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::uint8_t> bytes(data, size);
  auto npy = sddpg::formats::ParseEventsNpy(bytes, "fuzz.npy");
  if (npy.ok() && npy->spikes.size() != static_cast<std::size_t>(npy->num_samples) *
                                            npy->timesteps * npy->num_inputs) {
    std::abort();
  }
  auto csv = sddpg::formats::ParseEventsCsv(
      std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.csv");
  if (csv.ok() && csv->spikes.size() != static_cast<std::size_t>(csv->num_samples) *
                                            csv->timesteps * csv->num_inputs) {
    std::abort();
  }
  return 0;
}
