// The per-inference data the host, the emulator and the yardsticks exchange:
// input probabilities, explicit input spikes and per-inference outputs. Their
// CSV files are formats/traces.h.
#ifndef SDDPG_IR_TRACES_H_
#define SDDPG_IR_TRACES_H_

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace sddpg::ir {

// Input probabilities in [0,1], one row per inference.
struct StatesTrace {
  int num_inputs = 0;
  std::vector<float> probabilities;  // row-major, num_rows() x num_inputs

  int num_rows() const {
    return num_inputs > 0 ? static_cast<int>(probabilities.size() / num_inputs) : 0;
  }
  float At(int row, int input) const {
    return probabilities[static_cast<std::size_t>(row) * num_inputs + input];
  }
  std::span<const float> Row(int row) const {
    return std::span<const float>(probabilities)
        .subspan(static_cast<std::size_t>(row) * num_inputs, num_inputs);
  }
};

// Explicit input spikes: [inference][t-1][input], each 0 or 1.
struct SpikesTrace {
  int num_inputs = 0;
  int timesteps = 0;
  int num_inferences = 0;
  std::vector<std::uint8_t> spikes;  // [inference][t-1][input], each 0 or 1

  // `t` is 1-based, as in the file.
  bool Spike(int inference, int t, int input) const {
    return spikes[Index(inference, t) + input] != 0;
  }
  // The input spikes of one timestep (`t` 1-based).
  std::span<const std::uint8_t> Timestep(int inference, int t) const {
    return std::span<const std::uint8_t>(spikes).subspan(Index(inference, t), num_inputs);
  }

 private:
  std::size_t Index(int inference, int t) const {
    return (static_cast<std::size_t>(inference) * timesteps + (t - 1)) * num_inputs;
  }
};

// One inference's outputs: spike counts, wheel speeds, optional layer counts.
struct ActionRow {
  std::int64_t inference = 0;
  std::vector<int> counts;  // output spike counts, num_outputs entries
  double left_mps = 0.0;
  double right_mps = 0.0;
  std::vector<std::int64_t> layer_spikes;  // num_layers entries (empty without --trace-layers)
};

struct ActionsTrace {
  int num_outputs = 0;  // K >= 1
  int num_layers = 0;   // L >= 0
  std::vector<ActionRow> rows;
};

}  // namespace sddpg::ir

#endif  // SDDPG_IR_TRACES_H_
