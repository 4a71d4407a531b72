// Runs one hand-worked inference through the installed runtime library.
#include <cstdio>
#include <vector>

#include "sddpg/runtime/float_reference.h"

int main() {
  sddpg::formats::SanModel model;
  model.num_inputs = 1;
  model.timesteps = 4;
  sddpg::formats::SanLayer layer;
  layer.dense = {"layer0", 1, 1, {0.3f}, {0.1f}};
  model.layers.push_back(layer);
  auto executor = sddpg::runtime::FloatReferenceExecutor::Create(model);
  if (!executor.ok()) {
    std::fprintf(stderr, "%s\n", executor.status().ToString().c_str());
    return 1;
  }
  sddpg::runtime::FloatInference result;
  if (!executor->Run(std::vector<std::uint8_t>{1, 1, 1, 1}, 4, &result).ok()) return 1;
  // By hand: v = 0.4, 0.9, 0.7, 0.75 against V_th 0.5 -> 3 spikes.
  std::printf("output spikes: %d\n", result.output_counts()[0]);
  return result.output_counts()[0] == 3 ? 0 : 1;
}
