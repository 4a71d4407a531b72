#include "sddpg/runtime/run_trace.h"

#include <algorithm>
#include <unordered_map>

namespace sddpg::runtime {

std::string_view CriticalPhaseName(CriticalPhase phase) {
  switch (phase) {
    case CriticalPhase::kInput:
      return "input";
    case CriticalPhase::kUpdate:
      return "update";
    case CriticalPhase::kOutput:
      return "output";
    case CriticalPhase::kNetwork:
      return "network";
  }
  return "input";
}

StepCriticalPath CriticalPathOf(const StepTiming& step) {
  StepCriticalPath path;
  path.latency_ns = step.latency_ns.value;
  path.active_ns = step.active_ns.value;
  path.barrier_ns = step.barrier_ns.value;
  const CoreStageTime* busiest = nullptr;
  for (const CoreStageTime& core : step.cores) {
    if (busiest == nullptr || core.busy_ns().value > busiest->busy_ns().value) busiest = &core;
  }
  if (busiest == nullptr) return path;
  path.core_id = busiest->core_id;
  path.input_ns = busiest->input_ns.value;
  path.update_ns = busiest->update_ns.value;
  path.output_ns = busiest->output_ns.value;
  path.network_ns = std::max(0.0, path.active_ns - busiest->busy_ns().value);
  // The longest of the four parts of the active time; ties go to the
  // earlier stage.
  path.phase = CriticalPhase::kInput;
  double longest = path.input_ns;
  if (path.update_ns > longest) {
    longest = path.update_ns;
    path.phase = CriticalPhase::kUpdate;
  }
  if (path.output_ns > longest) {
    longest = path.output_ns;
    path.phase = CriticalPhase::kOutput;
  }
  if (path.network_ns > longest) path.phase = CriticalPhase::kNetwork;
  return path;
}

StatusOr<RunTrace> RunTrace::Create(const ir::Program& program, const Engine& engine,
                                    const RunTraceOptions& options) {
  if (options.max_inferences < 0 || options.max_inferences > 100000) {
    return InvalidArgumentError("run trace: max_inferences " +
                                std::to_string(options.max_inferences) + " is outside 0..100000");
  }
  if (engine.num_cores() != program.cores.size() || program.schedule == nullptr) {
    return InvalidArgumentError("run trace: the engine has " + std::to_string(engine.num_cores()) +
                                " cores, the program " + std::to_string(program.cores.size()) +
                                " (or has no schedule): not made from this program");
  }
  RunTrace t;
  t.max_inferences_ = options.max_inferences;
  t.epoch_steps_ = static_cast<int>(program.schedule->epoch_length);
  t.timesteps_ = static_cast<int>(program.schedule->timesteps);
  t.num_inputs_ = static_cast<int>(program.num_inputs);
  t.num_outputs_ = static_cast<int>(program.num_outputs);

  // Rows: the relays by input index, then each layer's neurons in order.
  t.groups_.push_back({"input relay", -1, 0, program.num_inputs});
  std::uint32_t row = program.num_inputs;
  for (std::size_t l = 0; l < program.layers.size(); ++l) {
    const std::uint32_t rows = program.layers[l]->outputs;
    t.groups_.push_back({program.layers[l]->name, static_cast<int>(l), row, rows});
    row += rows;
  }
  t.raster_rows_ = row;
  std::unordered_map<std::uint32_t, const lnet::CoreT*> core_by_id;
  for (const auto& core : program.cores) core_by_id[core->id] = core.get();
  t.row_of_compartment_.assign(engine.num_compartments(), -1);
  for (std::uint32_t g = 0; g < engine.num_compartments(); ++g) {
    const CompartmentAddress where = engine.Address(g);
    const auto it = core_by_id.find(where.core_id);
    if (it == core_by_id.end()) {
      return InvalidArgumentError("run trace: the engine's core " + std::to_string(where.core_id) +
                                  " is not in the program");
    }
    for (const auto& slice : it->second->slices) {
      if (where.compartment < slice->first_compartment ||
          where.compartment >= slice->first_compartment + slice->count) {
        continue;
      }
      const std::uint32_t offset = where.compartment - slice->first_compartment;
      if (slice->role == lnet::SliceRole::InputRelay) {
        const std::uint32_t input = slice->first_neuron + offset;
        if (input < program.num_inputs) t.row_of_compartment_[g] = static_cast<std::int32_t>(input);
      } else if (slice->role == lnet::SliceRole::Neuron && slice->layer < program.layers.size()) {
        const RasterGroup& group = t.groups_[slice->layer + 1];
        const std::uint32_t neuron = slice->first_neuron + offset;
        if (neuron < group.rows) {
          t.row_of_compartment_[g] = static_cast<std::int32_t>(group.first_row + neuron);
        }
      }
      break;
    }
  }

  const std::size_t steps = static_cast<std::size_t>(t.max_inferences_) * t.epoch_steps_;
  t.spikes_.resize(options.max_spikes);
  t.step_begin_.resize(steps);
  t.step_count_.resize(steps);
  t.input_spikes_.resize(static_cast<std::size_t>(t.max_inferences_) * t.timesteps_ *
                         t.num_inputs_);
  t.output_spikes_.resize(steps * t.num_outputs_);
  t.critical_.resize(steps);
  t.results_.resize(t.max_inferences_);
  t.before_.resize(engine.num_cores());
  t.totals_.assign(engine.counters().begin(), engine.counters().end());
  for (CoreCounters& c : t.totals_) c.value.fill(0);
  return t;
}

void RunTrace::BeginInference(const Engine& engine, std::span<const std::uint8_t> input_spikes) {
  const auto now = engine.counters();
  std::copy(now.begin(), now.end(), before_.begin());
  step_ = 0;
  overflowed_ = false;
  timing_seen_ = false;
  recording_ = recorded_ < max_inferences_ && !truncated_;
  if (!recording_) return;
  const std::size_t per_inference = static_cast<std::size_t>(timesteps_) * num_inputs_;
  const std::size_t n = std::min(per_inference, input_spikes.size());
  auto out = input_spikes_.begin() + static_cast<std::ptrdiff_t>(recorded_ * per_inference);
  std::copy_n(input_spikes.begin(), n, out);
  std::fill(out + static_cast<std::ptrdiff_t>(n), out + static_cast<std::ptrdiff_t>(per_inference),
            std::uint8_t{0});
}

void RunTrace::AfterStep(const Engine& engine, const StepTiming* timing) {
  ++step_;
  if (!recording_ || step_ > epoch_steps_) return;
  const std::size_t k = StepIndex(recorded_, step_);
  step_begin_[k] = spikes_used_;
  std::uint32_t count = 0;
  for (const std::uint32_t g : engine.last_step_spikes()) {
    const std::int32_t row = g < row_of_compartment_.size() ? row_of_compartment_[g] : -1;
    if (row < 0) continue;
    if (spikes_used_ == spikes_.size()) {
      overflowed_ = true;
      break;
    }
    spikes_[spikes_used_++] = static_cast<std::uint32_t>(row);
    ++count;
  }
  step_count_[k] = count;
  const auto outputs = engine.last_step_output_spikes();
  std::copy_n(outputs.begin(), std::min<std::size_t>(outputs.size(), num_outputs_),
              output_spikes_.begin() + static_cast<std::ptrdiff_t>(k * num_outputs_));
  if (timing != nullptr) {
    critical_[k] = CriticalPathOf(*timing);
    timing_seen_ = true;
  }
}

void RunTrace::EndInference(const Engine& engine, const ActResult& result) {
  ++inferences_;
  const auto now = engine.counters();
  for (std::size_t c = 0; c < now.size() && c < totals_.size(); ++c) {
    for (std::size_t k = 0; k < kNumCounters; ++k) {
      totals_[c].value[k] += now[c].value[k] - before_[c].value[k];
    }
  }
  chip_energy_uj_ += result.chip_energy_uj;
  chip_time_us_ += result.chip_time_us;
  host_energy_uj_ += result.host_energy_uj;
  host_time_us_ += result.host_time_us;
  if (!recording_) return;
  recording_ = false;
  if (overflowed_) {
    // The partial inference is dropped; nothing after it is recorded.
    spikes_used_ = step_begin_[StepIndex(recorded_, 1)];
    truncated_ = true;
    return;
  }
  // Steps the epoch did not run (never expected) stay empty.
  for (int s = step_ + 1; s <= epoch_steps_; ++s) {
    step_begin_[StepIndex(recorded_, s)] = spikes_used_;
    step_count_[StepIndex(recorded_, s)] = 0;
  }
  RecordedResult& r = results_[recorded_];
  r.counts[0] = result.counts[0];
  r.counts[1] = result.counts[1];
  r.left_mps = result.command.left_mps;
  r.right_mps = result.command.right_mps;
  r.chip_energy_uj = result.chip_energy_uj;
  r.chip_time_us = result.chip_time_us;
  has_timing_ = recorded_ == 0 ? timing_seen_ : has_timing_ && timing_seen_;
  ++recorded_;
}

std::span<const std::uint32_t> RunTrace::Spikes(int n, int step) const {
  const std::size_t k = StepIndex(n, step);
  return std::span(spikes_).subspan(step_begin_[k], step_count_[k]);
}

std::span<const std::uint8_t> RunTrace::InputSpikes(int n) const {
  const std::size_t per = static_cast<std::size_t>(timesteps_) * num_inputs_;
  return std::span(input_spikes_).subspan(n * per, per);
}

std::span<const std::uint8_t> RunTrace::OutputSpikes(int n) const {
  const std::size_t per = static_cast<std::size_t>(epoch_steps_) * num_outputs_;
  return std::span(output_spikes_).subspan(n * per, per);
}

const StepCriticalPath& RunTrace::CriticalPath(int n, int step) const {
  return critical_[StepIndex(n, step)];
}

const RecordedResult& RunTrace::Result(int n) const { return results_[n]; }

}  // namespace sddpg::runtime
