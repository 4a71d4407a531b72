// Wall-clock latency of runtime::Controller::Act on the reference SAN (T = 5),
// as a 10 Hz control loop sees it: median, p99 and maximum over 100 000 calls.
//   controller_bench [CALLS] [STATES.csv]
// Results: docs/PERFORMANCE.md.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <random>
#include <vector>

#include "sddpg/compiler/compile.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/formats/traces.h"
#include "sddpg/runtime/controller.h"

int main(int argc, char** argv) {
  const int calls = argc > 1 ? std::atoi(argv[1]) : 100000;
  const char* env = std::getenv("SDDPG_REFERENCE_DIR");
  const std::filesystem::path dir = env ? env : SDDPG_REFERENCE_DIR;
  auto model = sddpg::formats::ReadSddpgCheckpoint((dir / "sddpg_bw_5_weights.p").string(),
                                                   (dir / "sddpg_bw_5_bias.p").string());
  if (!model.ok()) {
    std::fprintf(stderr, "%s\n", model.status().ToString().c_str());
    return 1;
  }
  auto compiled = sddpg::compiler::Compile(*model, {});
  if (!compiled.ok()) return 1;
  for (const auto timing :
       {sddpg::runtime::TimingMode::kFunctional, sddpg::runtime::TimingMode::kCycle}) {
    sddpg::runtime::ControllerConfig config;
    config.timing = timing;
    auto controller = sddpg::runtime::Controller::Create(compiled->program, config);
    if (!controller.ok()) return 1;
    // Inputs: the rows of STATES.csv when given (e.g. nav-eval
    // --record-states), else uniform random probabilities (busier than a
    // robot's: about 60 input spikes per inference instead of about 19).
    std::vector<std::vector<float>> inputs;
    if (argc > 2) {
      auto states = sddpg::formats::ReadStatesCsv(argv[2], 24);
      if (!states.ok()) {
        std::fprintf(stderr, "%s\n", states.status().ToString().c_str());
        return 1;
      }
      for (int r = 0; r < states->num_rows(); ++r) {
        inputs.emplace_back(states->Row(r).begin(), states->Row(r).end());
      }
    } else {
      std::mt19937 rng(1);
      std::uniform_real_distribution<float> u(0.0f, 1.0f);
      inputs.assign(64, std::vector<float>(24));
      for (auto& p : inputs) {
        for (float& x : p) x = u(rng);
        p[1] = 0.0f;
      }
    }
    std::vector<double> us(calls);
    sddpg::runtime::ActResult result;
    for (int i = 0; i < calls; ++i) {
      const auto start = std::chrono::steady_clock::now();
      controller->Act(inputs[i % inputs.size()], &result);
      us[i] = std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start)
                  .count();
    }
    std::sort(us.begin(), us.end());
    std::printf(
        "Controller::Act, reference SAN T=5, %s inputs, timing %s, %d calls (measured wall "
        "clock): median %.1f us, p99 %.1f us, max %.1f us\n",
        argc > 2 ? argv[2] : "random", std::string(sddpg::runtime::TimingModeName(timing)).c_str(),
        calls, us[calls / 2], us[static_cast<std::size_t>(calls * 0.99)], us.back());
  }
  return 0;
}
