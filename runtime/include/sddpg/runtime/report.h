// The run report of loihi-emu: energy per category, time per inference,
// inferences per second and counters, per inference and per core, each
// labelled with its basis (modelled with which profile, calibrated to what,
// or measured), and the paper's measured row for the same T beside it.
#ifndef SDDPG_RUNTIME_REPORT_H_
#define SDDPG_RUNTIME_REPORT_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sddpg/formats/lnet.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/counters.h"

namespace sddpg::runtime {

// SDDPG paper Table II, Loihi rows (SDDPG.md 7): measured on Kapoho Bay.
struct PaperLoihiRow {
  int timesteps;
  double inferences_per_second;
  double dynamic_uj_per_inference;
};
std::optional<PaperLoihiRow> PaperRowFor(int timesteps);

struct RunSummary {
  std::string program;
  int inferences = 0;
  int timesteps = 0;
  int epoch_steps = 0;
  std::string energy_profile;
  std::string energy_basis;  // "modelled (profile sanafe, board kapoho_bay)"
  std::string host_basis;    // "calibrated (...)"
  std::string timing_basis;  // "modelled (cycle-level ...)" or "not modelled (--timing functional)"
  std::string timing_mode;
  std::string reset_policy;
  // Per inference.
  double synaptic_ops_uj = 0, compartment_updates_uj = 0, spike_routing_uj = 0, barrier_uj = 0;
  double host_uj = 0;
  double chip_us = 0, host_us = 0;
  double synaptic_ops = 0, compartment_updates = 0, spikes = 0, hops = 0;
  double static_uj = 0;  // static power x time per inference, kept apart
  std::vector<CoreCounters> per_core_total;
  std::vector<double> per_core_uj;  // dynamic chip energy per core per inference
  std::optional<PaperLoihiRow> paper;

  double chip_uj() const {
    return synaptic_ops_uj + compartment_updates_uj + spike_routing_uj + barrier_uj;
  }
  double total_uj() const { return chip_uj() + host_uj; }
  double total_us() const { return chip_us + host_us; }
  double inferences_per_second() const { return total_us() > 0 ? 1e6 / total_us() : 0; }
};

// Everything a RunSummary is computed from. RunRecorder fills it from a
// Controller; the Python module's Emulator from the engine it drives.
struct RunTotals {
  int inferences = 0;
  int timesteps = 0;    // T, the input window
  int epoch_steps = 0;  // chip steps per inference
  TimingMode timing = TimingMode::kCycle;
  x86_host::ResetPolicy reset = x86_host::ResetPolicy::kStaggered;
  double chip_us = 0;                      // modelled chip time summed over inferences
  std::span<const CoreCounters> counters;  // per core, summed over inferences
  const loihi::EnergyProfile* energy_profile = nullptr;
  const loihi::BoardProfile* board = nullptr;
  const x86_host::HostModel* host_model = nullptr;
  x86_host::HostWork host_work;  // summed over inferences
};
RunSummary SummarizeRun(const RunTotals& totals, const std::string& program_path);

// Accumulates what a Controller did over a run.
class RunRecorder {
 public:
  RunRecorder(const formats::Program& program, const Controller& controller, TimingMode timing);
  void EndInference(const ActResult& result);
  RunSummary Summarize(const std::string& program_path) const;

 private:
  const Controller& controller_;
  TimingMode timing_;
  int timesteps_ = 0, epoch_steps_ = 0, inferences_ = 0;
  double chip_us_ = 0;
};

std::string FormatRunSummary(const RunSummary& summary);
std::string RunSummaryJson(const RunSummary& summary);
std::string RunSummarySvg(const RunSummary& summary);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_REPORT_H_
