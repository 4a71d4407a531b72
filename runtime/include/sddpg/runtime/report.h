// The run report of loihi-emu: energy per category, time per inference,
// inferences per second and counters, per inference and per core, each
// labelled with its basis (modelled with which profile, calibrated to what,
// or measured), and, for the SDDPG actor at a T the paper measured, the
// paper's row beside it.
//
// Time per inference = chip (modelled by the cycle-level timing model; not
// modelled with --timing functional) + host (the embedded x86 and the
// channel, calibrated to SDDPG Table II). Inferences per second = 1e6 /
// that sum, so at the paper's settings it is mostly the calibrated host
// constant; with no chip time modelled there is no rate (REPORT.json: null).
#ifndef SDDPG_RUNTIME_REPORT_H_
#define SDDPG_RUNTIME_REPORT_H_

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "sddpg/ir/program.h"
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

// Whether `program` has the SDDPG actor's shape (SDDPG.md: 24 inputs, layers
// 24-256-256-256-2), the network the paper's Table II measured. Only such
// programs get the paper's row beside their figures.
bool IsSddpgActor(const ir::Program& program);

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
  bool chip_time_modelled = false;  // --timing cycle
  bool sddpg_actor = false;         // IsSddpgActor(program)
  std::string reset_policy;
  // Per inference.
  double synaptic_ops_uj = 0, compartment_updates_uj = 0, spike_routing_uj = 0, barrier_uj = 0;
  double host_uj = 0;
  double chip_us = 0, host_us = 0;
  double synaptic_ops = 0, compartment_updates = 0, spikes = 0, hops = 0;
  double static_uj = 0;  // static power x time per inference, kept apart
  std::vector<CoreCounters> per_core_total;
  std::vector<double> per_core_uj;  // dynamic chip energy per core per inference
  // Set only for the SDDPG actor at a T of Table II.
  std::optional<PaperLoihiRow> paper;

  double chip_uj() const {
    return synaptic_ops_uj + compartment_updates_uj + spike_routing_uj + barrier_uj;
  }
  double total_uj() const { return chip_uj() + host_uj; }
  double total_us() const { return chip_us + host_us; }
  // 1e6 / (modelled chip + calibrated host time); nullopt when no chip time
  // was modelled (--timing functional).
  std::optional<double> inferences_per_second() const {
    if (!chip_time_modelled || total_us() <= 0) return std::nullopt;
    return 1e6 / total_us();
  }
  // What inferences_per_second() stands on, or why there is none.
  std::string rate_basis() const;
};

// What a summary is computed from, however it was gathered: one
// Controller's counters (RunRecorder) or a RunTrace's sums over several
// (nav-eval, one Controller per episode).
struct RunTotals {
  std::string program_path;
  int inferences = 0;
  int timesteps = 0;
  int epoch_steps = 0;
  std::string reset_policy;
  TimingMode timing = TimingMode::kCycle;
  std::span<const CoreCounters> counters;  // per core, summed over the run
  double chip_us_total = 0;                // modelled chip time, summed
  x86_host::HostCost host;                 // per inference, from host_model
  const x86_host::HostModel* host_model = nullptr;
  const loihi::EnergyProfile* profile = nullptr;
  const loihi::BoardProfile* board = nullptr;
  // The program has the SDDPG actor's shape (the Table II comparison applies).
  bool sddpg_actor = false;
};
RunSummary SummarizeRun(const RunTotals& totals);

// Accumulates what a Controller did over a run.
class RunRecorder {
 public:
  RunRecorder(const ir::Program& program, const Controller& controller, TimingMode timing);
  void EndInference(const ActResult& result);
  RunSummary Summarize(const std::string& program_path) const;

 private:
  const Controller& controller_;
  TimingMode timing_;
  bool sddpg_actor_ = false;
  int timesteps_ = 0, epoch_steps_ = 0, inferences_ = 0;
  std::string reset_policy_;
  double chip_us_ = 0;
};

std::string FormatRunSummary(const RunSummary& summary);
std::string RunSummaryJson(const RunSummary& summary);
std::string RunSummarySvg(const RunSummary& summary);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_REPORT_H_
