// Runs inferences through the installed runtime library alone, as a robot
// controller that embeds it would: a program built in memory (no file
// reader), the Controller API, explicit input spikes.
#include <cstdio>
#include <vector>

#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/synthetic_program.h"

int main() {
  // One input relay, a layer of 2 output neurons, every weight 254 (the
  // largest even mixed-sign weight) and threshold mantissa 1: one relay
  // spike puts 254 * 64 into each output's current, far above vth = 64.
  sddpg::runtime::SyntheticProgramSpec spec;
  spec.num_inputs = 1;
  spec.layer_sizes = {2};
  spec.weight_min = spec.weight_max = 254;
  spec.vth_mant = 1;
  auto program = sddpg::runtime::MakeSyntheticProgram(spec);
  if (!program.ok()) {
    std::fprintf(stderr, "%s\n", program.status().ToString().c_str());
    return 1;
  }
  auto controller = sddpg::runtime::Controller::Create(*program);
  if (!controller.ok()) {
    std::fprintf(stderr, "%s\n", controller.status().ToString().c_str());
    return 1;
  }
  const int t = controller->timesteps();
  sddpg::runtime::ActResult silent, driven;
  // No input spike: nothing can fire, and both wheels get the minimum speed
  // (action 0 -> 0.05 m/s, SDDPG.md 1).
  if (controller->ActOnSpikes(std::vector<std::uint8_t>(t, 0), &silent) !=
      sddpg::runtime::ControllerStatus::kOk) {
    return 1;
  }
  // An input spike at every step: both outputs fire.
  if (controller->ActOnSpikes(std::vector<std::uint8_t>(t, 1), &driven) !=
      sddpg::runtime::ControllerStatus::kOk) {
    return 1;
  }
  std::printf("silent: %d %d spikes, left %.3f m/s; driven: %d %d spikes\n", silent.counts[0],
              silent.counts[1], silent.command.left_mps, driven.counts[0], driven.counts[1]);
  const bool ok = silent.counts[0] == 0 && silent.counts[1] == 0 &&
                  silent.command.left_mps > 0.0499 && silent.command.left_mps < 0.0501 &&
                  driven.counts[0] > 0 && driven.counts[1] > 0;
  std::printf(ok ? "install consumer: ok\n" : "install consumer: FAILED\n");
  return ok ? 0 : 1;
}
