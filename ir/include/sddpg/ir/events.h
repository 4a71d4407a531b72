// The generic per-step input and output of any spiking program (the NIR
// graphs' event streams), beside the SDDPG robot's traces (ir/traces.h):
// what the emulator (runtime/event_runner.h), the float reference and
// verify exchange. Their CSV and .npy files are formats/events.h.
#ifndef SDDPG_IR_EVENTS_H_
#define SDDPG_IR_EVENTS_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace sddpg::ir {

// Input spikes of `num_samples` samples of `timesteps` steps each.
struct EventStreams {
  int num_inputs = 0;
  int timesteps = 0;  // T, the same for every sample
  int num_samples = 0;
  std::vector<std::uint8_t> spikes;  // [sample][t-1][input], each 0 or 1

  std::span<const std::uint8_t> Sample(int sample) const {
    const std::size_t n = static_cast<std::size_t>(timesteps) * num_inputs;
    return std::span<const std::uint8_t>(spikes).subspan(static_cast<std::size_t>(sample) * n, n);
  }
};

// Output spike counts per sample (S x M). For a program whose outputs are
// non-spiking read-outs (NIR LI / CubaLI) `readout` is set, `counts` stays
// all zero and `readout_values` holds each sample's final read-out voltage
// in float units.
struct OutputCounts {
  int num_outputs = 0;
  int num_samples = 0;
  std::vector<std::int64_t> counts;  // [sample][output]
  bool readout = false;
  std::vector<double> readout_values;  // [sample][output], when readout
};

// Per-step output spikes (S x T x M); for read-outs (`readout` set) the
// per-step voltages in float units in `readout_values` instead.
struct OutputTrace {
  int num_outputs = 0;
  int num_samples = 0;
  int timesteps = 0;
  std::vector<std::int64_t> values;  // [sample][t-1][output]
  bool readout = false;
  std::vector<double> readout_values;  // [sample][t-1][output], when readout
};

}  // namespace sddpg::ir

#endif  // SDDPG_IR_EVENTS_H_
