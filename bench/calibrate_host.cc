// Fits the host model's constants (x86_host/host_model.h) to the SDDPG
// paper's measured Table II at T = 5 and T = 50, then predicts T = 10 and 25.
//
// The measured runs used the reference deployment: 9-core placement,
// truncated weights, dU = 2048, and no resets (its reset bug), on robot
// states recorded in closed loop. This program compiles the reference
// checkpoint that way for each T, runs the given states through the emulated
// chip (cycle timing, chip energy from the chosen profile) with an uncalibrated
// (zero) host, and solves, per quantity q in {time, energy}:
//   q_step * steps(T) + q_inference = measured(T) - chip(T),  T in {5, 50}.
//
// Only the T = 5 actor was published, so every T runs the T = 5 weights with
// a T-step window, whereas the paper measured actors trained at each T: the
// T = 10, 25 "predictions" (and the T = 50 fit) compare a network that is
// not the one the paper measured, and any figure quoted from here must say so.
//
//   calibrate_host STATES.csv [energy-profile]
#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "sddpg/compiler/compile.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/formats/traces.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/report.h"

namespace {

struct ChipCost {
  double steps = 0;
  double chip_us = 0;
  double chip_uj = 0;
};

ChipCost Measure(const sddpg::ir::SanModel& model, int timesteps,
                 const sddpg::ir::StatesTrace& states, const std::string& profile) {
  sddpg::compiler::CompileOptions options;
  options.timesteps = timesteps;
  options.placement = sddpg::compiler::Placement::kReference;
  options.weight_rounding = sddpg::loihi::WeightRounding::kTowardZero;
  options.reference_decays = true;
  auto compiled = sddpg::compiler::Compile(model, options);
  if (!compiled.ok()) {
    std::fprintf(stderr, "%s\n", compiled.status().ToString().c_str());
    std::exit(1);
  }
  sddpg::runtime::ControllerConfig config;
  config.reset = sddpg::x86_host::ResetPolicy::kNone;
  config.energy_profile = profile;
  config.timing = sddpg::runtime::TimingMode::kCycle;
  auto controller = sddpg::runtime::Controller::Create(compiled->program, config);
  if (!controller.ok()) std::exit(1);
  sddpg::runtime::RunRecorder recorder(compiled->program, *controller, config.timing);
  for (int n = 0; n < states.num_rows(); ++n) {
    sddpg::runtime::ActResult result;
    controller->Act(states.Row(n), &result);
    recorder.EndInference(result);
  }
  const sddpg::runtime::RunSummary s = recorder.Summarize("reference");
  return {static_cast<double>(s.epoch_steps), s.chip_us, s.chip_uj()};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: calibrate_host STATES.csv [davies2018|sanafe]\n");
    return 2;
  }
  const std::string profile = argc > 2 ? argv[2] : "davies2018";
  auto states = sddpg::formats::ReadStatesCsv(argv[1], 24);
  if (!states.ok()) {
    std::fprintf(stderr, "%s\n", states.status().ToString().c_str());
    return 1;
  }
  const char* env = std::getenv("SDDPG_REFERENCE_DIR");
  const std::filesystem::path dir = env ? env : SDDPG_REFERENCE_DIR;
  auto model = sddpg::formats::ReadSddpgCheckpoint((dir / "sddpg_bw_5_weights.p").string(),
                                                   (dir / "sddpg_bw_5_bias.p").string());
  if (!model.ok()) return 1;
  const int ts[] = {5, 10, 25, 50};
  ChipCost chip[4];
  for (int i = 0; i < 4; ++i) chip[i] = Measure(*model, ts[i], *states, profile);
  auto measured_us = [](int t) {
    return 1e6 / sddpg::runtime::PaperRowFor(t)->inferences_per_second;
  };
  auto measured_uj = [](int t) { return sddpg::runtime::PaperRowFor(t)->dynamic_uj_per_inference; };
  // Two equations per quantity, from T = 5 (index 0) and T = 50 (index 3).
  auto solve = [&](double m5, double c5, double m50, double c50, double* per_step,
                   double* per_inference) {
    *per_step = ((m50 - c50) - (m5 - c5)) / (chip[3].steps - chip[0].steps);
    *per_inference = (m5 - c5) - *per_step * chip[0].steps;
  };
  // Host costs cannot be negative: when the exact solution has a negative
  // constant, fit the other alone (least squares over both points), and
  // when that is negative too, the host costs nothing and the chip model
  // alone already exceeds the measurement.
  auto nonnegative = [&](double m5, double c5, double m50, double c50, double* per_step,
                         double* per_inference) {
    solve(m5, c5, m50, c50, per_step, per_inference);
    if (*per_step >= 0 && *per_inference >= 0) return;
    const double r5 = m5 - c5, r50 = m50 - c50;
    const double s0 = chip[0].steps, s3 = chip[3].steps;
    const double step_only = std::max(0.0, (s0 * r5 + s3 * r50) / (s0 * s0 + s3 * s3));
    const double inference_only = std::max(0.0, (r5 + r50) / 2);
    auto sse = [&](double a, double b) {
      return (a * s0 + b - r5) * (a * s0 + b - r5) + (a * s3 + b - r50) * (a * s3 + b - r50);
    };
    if (sse(step_only, 0) <= sse(0, inference_only)) {
      *per_step = step_only;
      *per_inference = 0;
    } else {
      *per_step = 0;
      *per_inference = inference_only;
    }
  };
  double step_us, inference_us, step_uj, inference_uj;
  nonnegative(measured_us(5), chip[0].chip_us, measured_us(50), chip[3].chip_us, &step_us,
              &inference_us);
  nonnegative(measured_uj(5), chip[0].chip_uj, measured_uj(50), chip[3].chip_uj, &step_uj,
              &inference_uj);
  std::printf(
      "states: %s (%d rows), chip profile %s, reference deployment (9 cores, truncate, "
      "dU 2048, no resets)\n"
      "note: every T runs the published T = 5 weights with a T-step window; the paper measured "
      "actors trained at each T\n",
      argv[1], states->num_rows(), profile.c_str());
  std::printf(
      "fitted: step_time_us %.4f, inference_time_us %.4f, step_energy_uj %.6f, "
      "inference_energy_uj %.6f\n",
      step_us, inference_us, step_uj, inference_uj);
  std::printf("%4s %6s %12s %12s %12s %12s %12s %12s %10s %10s\n", "T", "steps", "chip_us",
              "chip_uJ", "model_inf/s", "paper_inf/s", "model_uJ", "paper_uJ", "res_inf/s",
              "res_uJ");
  for (int i = 0; i < 4; ++i) {
    const double us = chip[i].chip_us + step_us * chip[i].steps + inference_us;
    const double uj = chip[i].chip_uj + step_uj * chip[i].steps + inference_uj;
    const double paper_rate = sddpg::runtime::PaperRowFor(ts[i])->inferences_per_second;
    std::printf("%4d %6.0f %12.2f %12.3f %12.1f %12.1f %12.3f %12.3f %9.1f%% %9.1f%%\n", ts[i],
                chip[i].steps, chip[i].chip_us, chip[i].chip_uj, 1e6 / us, paper_rate, uj,
                measured_uj(ts[i]), 100.0 * (1e6 / us - paper_rate) / paper_rate,
                100.0 * (uj - measured_uj(ts[i])) / measured_uj(ts[i]));
  }
  return 0;
}
