// Feeds arbitrary bytes to the three trace parsers. Beyond "no crash", it
// checks the format's promise: whatever parses can be written, and the
// written text parses back to bit-identical values.
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <string_view>

#include "sddpg/formats/traces.h"

namespace {

using namespace sddpg::formats;  // NOLINT: a fuzz driver, not library code
using sddpg::ir::ActionRow;

[[noreturn]] void Fail(const char* what, const sddpg::Status& status) {
  std::fprintf(stderr, "fuzz_traces: %s: %s\n", what, status.ToString().c_str());
  std::abort();
}

[[noreturn]] void Fail(const char* what) {
  std::fprintf(stderr, "fuzz_traces: %s\n", what);
  std::abort();
}

bool SameBits(const void* a, const void* b, std::size_t n) { return std::memcmp(a, b, n) == 0; }

void CheckStates(std::string_view text, int expected_inputs) {
  auto trace = ParseStatesCsv(text, "fuzz", expected_inputs);
  if (!trace.ok()) {
    if (trace.status().message().rfind("fuzz:", 0) != 0) Fail("states error lacks the source");
    return;
  }
  auto written = FormatStatesCsv(*trace);
  if (!written.ok()) Fail("parsed states do not format", written.status());
  auto back = ParseStatesCsv(*written, "rt");
  if (!back.ok()) Fail("formatted states do not parse", back.status());
  if (back->num_inputs != trace->num_inputs ||
      back->probabilities.size() != trace->probabilities.size() ||
      !SameBits(back->probabilities.data(), trace->probabilities.data(),
                trace->probabilities.size() * sizeof(float))) {
    Fail("states round trip changed values");
  }
}

void CheckSpikes(std::string_view text, int expected_inputs, int expected_timesteps) {
  auto trace = ParseSpikesCsv(text, "fuzz", expected_inputs, expected_timesteps);
  if (!trace.ok()) {
    if (trace.status().message().rfind("fuzz:", 0) != 0) Fail("spikes error lacks the source");
    return;
  }
  auto written = FormatSpikesCsv(*trace);
  if (!written.ok()) Fail("parsed spikes do not format", written.status());
  auto back = ParseSpikesCsv(*written, "rt", -1, trace->timesteps > 0 ? trace->timesteps : -1);
  if (!back.ok()) Fail("formatted spikes do not parse", back.status());
  if (back->num_inputs != trace->num_inputs || back->timesteps != trace->timesteps ||
      back->num_inferences != trace->num_inferences || back->spikes != trace->spikes) {
    Fail("spikes round trip changed values");
  }
}

void CheckActions(std::string_view text, int expected_outputs, int expected_layers) {
  auto trace = ParseActionsCsv(text, "fuzz", expected_outputs, expected_layers);
  if (!trace.ok()) {
    if (trace.status().message().rfind("fuzz:", 0) != 0) Fail("actions error lacks the source");
    return;
  }
  auto written = FormatActionsCsv(*trace);
  if (!written.ok()) Fail("parsed actions do not format", written.status());
  auto back = ParseActionsCsv(*written, "rt");
  if (!back.ok()) Fail("formatted actions do not parse", back.status());
  if (back->num_outputs != trace->num_outputs || back->num_layers != trace->num_layers ||
      back->rows.size() != trace->rows.size()) {
    Fail("actions round trip changed the shape");
  }
  for (std::size_t r = 0; r < trace->rows.size(); ++r) {
    const ActionRow& a = trace->rows[r];
    const ActionRow& b = back->rows[r];
    if (a.inference != b.inference || a.counts != b.counts || a.layer_spikes != b.layer_spikes ||
        !SameBits(&a.left_mps, &b.left_mps, sizeof(double)) ||
        !SameBits(&a.right_mps, &b.right_mps, sizeof(double))) {
      Fail("actions round trip changed values");
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  // Any shape accepted: the path the CLIs take without --timesteps.
  CheckStates(text, -1);
  CheckSpikes(text, -1, -1);
  CheckActions(text, -1, -1);
  // Small fixed expectations exercise the mismatch paths too; the first byte
  // picks them so the fuzzer can steer.
  if (size > 0) {
    const int small = 1 + data[0] % 4;
    CheckStates(text, small);
    CheckSpikes(text, small, 1 + (data[0] / 4) % 4);
    CheckActions(text, 1 + (data[0] / 16) % 3, (data[0] / 64) % 3);
  }
  return 0;
}
