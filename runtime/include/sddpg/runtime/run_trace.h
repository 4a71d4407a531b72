// RunTrace: the RunObserver behind `loihi-emu run --html` and `nav-eval
// --html`. Over every observed inference it sums the per-core counters and
// the per-inference energy and time (so a run spread over several
// Controllers, one per nav-eval episode, still gets one report); for the
// first `max_inferences` it also keeps, step by step,
//  - which compartments spiked, as raster rows (input relays, then each
//    layer's neurons; bias and padding compartments are not drawn),
//  - the host's input spikes and the output ports' spikes,
//  - with cycle timing, the step's critical path (CriticalPathOf).
//
// Every buffer is sized in Create from the program and the options, so the
// observer callbacks never allocate; once the spike buffer is full, no
// further inference is recorded (the totals go on) and truncated() says so.
#ifndef SDDPG_RUNTIME_RUN_TRACE_H_
#define SDDPG_RUNTIME_RUN_TRACE_H_

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/run_observer.h"
#include "sddpg/runtime/timing_model.h"

namespace sddpg::runtime {

// What set a step's active time (timing_model.h, stages A, B, C and the
// network): the stage of the busiest core that took longest, or the network
// when a message still travelled after every core had finished.
enum class CriticalPhase : std::uint8_t { kInput, kUpdate, kOutput, kNetwork };
std::string_view CriticalPhaseName(CriticalPhase phase);

struct StepCriticalPath {
  double latency_ns = 0;  // active + barrier
  double active_ns = 0;
  double barrier_ns = 0;
  std::uint32_t core_id = 0;  // the busiest core (largest input + update + output)
  CriticalPhase phase = CriticalPhase::kInput;
  double input_ns = 0, update_ns = 0, output_ns = 0;  // that core's stages
  double network_ns = 0;  // active - that core's busy time (>= 0): delivery after it finished
};
// The critical path of one timed step. A step with no core (an empty
// program) is all barrier, with core_id 0 and phase kInput.
StepCriticalPath CriticalPathOf(const StepTiming& step);

// A run of raster rows: the input relays (layer -1) or one layer's neurons.
struct RasterGroup {
  std::string name;  // "input relay", or the layer's name
  int layer = -1;    // Program.layers index, -1 for the relays
  std::uint32_t first_row = 0;
  std::uint32_t rows = 0;
};

// What one recorded inference returned.
struct RecordedResult {
  int counts[2] = {0, 0};
  double left_mps = 0, right_mps = 0;
  double chip_energy_uj = 0, chip_time_us = 0;
};

struct RunTraceOptions {
  int max_inferences = 100;           // inferences recorded step by step
  std::size_t max_spikes = 1u << 20;  // compartment spikes kept over those
};

class RunTrace final : public RunObserver {
 public:
  // `engine` is one made from `program` (its flattening maps compartments to
  // raster rows). InvalidArgument when the two disagree or an option is out
  // of range (max_inferences 0..100000).
  static StatusOr<RunTrace> Create(const ir::Program& program, const Engine& engine,
                                   const RunTraceOptions& options = {});

  void BeginInference(const Engine& engine, std::span<const std::uint8_t> input_spikes) override;
  void AfterStep(const Engine& engine, const StepTiming* timing) override;
  void EndInference(const Engine& engine, const ActResult& result) override;

  // ------------------------------------------ totals over every inference
  int inferences() const { return inferences_; }
  // Per core (Program.cores order), summed over the observed inferences.
  std::span<const CoreCounters> counters() const { return totals_; }
  double chip_energy_uj() const { return chip_energy_uj_; }
  double chip_time_us() const { return chip_time_us_; }
  double host_energy_uj() const { return host_energy_uj_; }
  double host_time_us() const { return host_time_us_; }

  // --------------------------------------------- the recorded inferences
  int recorded_inferences() const { return recorded_; }
  int steps_per_inference() const { return epoch_steps_; }
  int timesteps() const { return timesteps_; }
  int num_inputs() const { return num_inputs_; }
  int num_outputs() const { return num_outputs_; }
  std::uint32_t raster_rows() const { return raster_rows_; }
  std::span<const RasterGroup> raster_groups() const { return groups_; }
  // Raster rows that spiked at `step` (1..steps_per_inference) of recorded
  // inference `n`, ascending.
  std::span<const std::uint32_t> Spikes(int n, int step) const;
  // T x num_inputs host input spikes (step-major) of recorded inference n.
  std::span<const std::uint8_t> InputSpikes(int n) const;
  // steps_per_inference x num_outputs output spikes of recorded inference n.
  std::span<const std::uint8_t> OutputSpikes(int n) const;
  // Meaningful only when has_timing().
  const StepCriticalPath& CriticalPath(int n, int step) const;
  const RecordedResult& Result(int n) const;
  // Whether the recorded inferences were timed (TimingMode::kCycle).
  bool has_timing() const { return has_timing_; }
  // True when inferences beyond recorded_inferences() were not recorded
  // because the spike buffer was full (not merely past max_inferences).
  bool truncated() const { return truncated_; }

 private:
  RunTrace() = default;
  std::size_t StepIndex(int n, int step) const {
    return static_cast<std::size_t>(n) * epoch_steps_ + (step - 1);
  }

  int max_inferences_ = 0;
  int epoch_steps_ = 0, timesteps_ = 0, num_inputs_ = 0, num_outputs_ = 0;
  std::uint32_t raster_rows_ = 0;
  std::vector<RasterGroup> groups_;
  std::vector<std::int32_t> row_of_compartment_;  // global compartment -> row, -1: not drawn

  // Per recorded step (max_inferences x epoch_steps), the spikes of step k
  // are spikes_[step_begin_[k] .. step_begin_[k] + step_count_[k]).
  std::vector<std::uint32_t> spikes_;
  std::size_t spikes_used_ = 0;
  std::vector<std::size_t> step_begin_;
  std::vector<std::uint32_t> step_count_;
  std::vector<std::uint8_t> input_spikes_, output_spikes_;
  std::vector<StepCriticalPath> critical_;
  std::vector<RecordedResult> results_;

  // The inference in progress.
  bool recording_ = false;  // this inference is being recorded
  bool overflowed_ = false;
  int step_ = 0;

  int recorded_ = 0;
  bool truncated_ = false;
  bool has_timing_ = false;
  bool timing_seen_ = false;
  int inferences_ = 0;
  std::vector<CoreCounters> before_, totals_;
  double chip_energy_uj_ = 0, chip_time_us_ = 0, host_energy_uj_ = 0, host_time_us_ = 0;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_RUN_TRACE_H_
