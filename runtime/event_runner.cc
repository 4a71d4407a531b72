#include "sddpg/runtime/event_runner.h"

#include <algorithm>
#include <cstdio>
#include <map>
#include <optional>
#include <span>
#include <utility>

#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/event_lanes.h"
#include "sddpg/x86_host/epoch.h"

namespace sddpg::runtime {
namespace {

// The chip as x86_host::EpochPlan drives it, recording each step's output
// spikes and feeding the timing model; the buffers are sized before the run,
// so a step does not allocate.
class RecordingChip {
 public:
  // `probes` (empty, or one per output): the (core, compartment) whose
  // voltage is read after every step, for read-out outputs.
  RecordingChip(Engine& engine, TimingModel* timing, std::uint32_t outputs, std::uint32_t steps,
                std::vector<std::pair<std::uint32_t, std::uint32_t>> probes)
      : engine_(engine), timing_(timing), outputs_(outputs), probes_(std::move(probes)) {
    per_step_.resize(static_cast<std::size_t>(outputs) * steps);
    voltages_.resize(probes_.empty() ? 0 : per_step_.size());
  }
  Status SendInput(std::uint32_t i) { return engine_.SendInput(i); }
  Status SendToAxon(std::uint32_t chip, std::uint32_t core, std::uint32_t axon) {
    return engine_.SendToAxon(chip, core, axon);
  }
  void Step() {
    engine_.Step();
    if (timing_ != nullptr) timing_status_ = timing_->Observe(engine_);
    const auto spikes = engine_.last_step_output_spikes();
    const std::size_t at = static_cast<std::size_t>(engine_.current_step() - 1) * outputs_;
    if (at + outputs_ <= per_step_.size()) {
      std::copy(spikes.begin(), spikes.end(), per_step_.begin() + static_cast<std::ptrdiff_t>(at));
      // The voltage probe: v after this step's update, before any reset the
      // schedule applies at its end.
      for (std::size_t j = 0; j < probes_.size(); ++j) {
        const auto state = engine_.compartment_state(probes_[j].first, probes_[j].second);
        voltages_[at + j] = state.ok() ? state->v : 0;
        if (!state.ok() && probe_status_.ok()) probe_status_ = state.status();
      }
    }
  }
  std::span<const std::uint8_t> last_step_output_spikes() const {
    return engine_.last_step_output_spikes();
  }
  Status ResetCompartments(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine_.ResetCompartments(core, first, count);
  }
  // Output spikes of chip step `step` (1-based).
  std::span<const std::uint8_t> Outputs(std::uint32_t step) const {
    return std::span<const std::uint8_t>(per_step_).subspan(
        static_cast<std::size_t>(step - 1) * outputs_, outputs_);
  }
  // Probed voltages (q units) of chip step `step` (1-based), one per output.
  std::span<const std::int32_t> Voltages(std::uint32_t step) const {
    return std::span<const std::int32_t>(voltages_).subspan(
        static_cast<std::size_t>(step - 1) * outputs_, outputs_);
  }
  const Status& timing_status() const { return timing_status_; }
  const Status& probe_status() const { return probe_status_; }

 private:
  Engine& engine_;
  TimingModel* timing_;
  std::uint32_t outputs_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> probes_;
  std::vector<std::uint8_t> per_step_;
  std::vector<std::int32_t> voltages_;
  Status timing_status_;
  Status probe_status_;
};

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", digits, v);
  return buf;
}

// RunEvents' samples in the lanes of a batched engine (EventRunOptions.batch),
// the host resetting the chip before each, into `result` (counts, trace,
// read-outs, counters, layer spikes). False, `result` untouched, when the
// batched engine does not step the program (Unimplemented: synaptic
// delays); the caller then runs the samples one at a time.
StatusOr<bool> RunEventsInLanes(const ir::Program& program, const ir::EventStreams& events,
                                const std::map<int, x86_host::EpochPlan>& plans,
                                std::span<const ReadoutProbe> probes,
                                const EventRunOptions& options, EventRunResult& result) {
  const auto samples = static_cast<std::size_t>(events.num_samples);
  const auto lanes = static_cast<std::uint32_t>(
      std::min<std::size_t>({samples, options.batch, std::size_t{BatchEngine::kMaxLanes}}));
  auto made = EventLanes::Create(program, lanes);
  if (!made.ok()) {
    if (made.status().code() == StatusCode::kUnimplemented) return false;
    return made.status();
  }
  const std::size_t outputs = program.num_outputs;
  std::vector<std::span<const std::uint8_t>> inputs(samples);
  std::vector<int> lengths(samples);
  std::vector<std::size_t> row_start(options.keep_trace ? samples : 0);
  for (std::size_t n = 0; n < samples; ++n) {
    inputs[n] = events.Sample(static_cast<int>(n));
    lengths[n] = events.Timesteps(static_cast<int>(n));
    if (options.keep_trace) row_start[n] = events.FirstRow(static_cast<int>(n));
  }
  std::vector<int> counts(samples * outputs);
  // The trace's spikes as the lanes record them (0/1), widened after the run.
  std::vector<std::uint8_t> trace(options.keep_trace ? result.trace.values.size() : 0);
  EventLaneInput in;
  in.samples = inputs;
  in.lengths = lengths;
  in.plans = &plans;
  in.probes = probes;
  in.start = SampleStart::kChipReset;
  EventLaneOutput out;
  out.counts = counts;
  out.row_start = row_start;
  out.trace = trace;
  out.readout_trace = result.trace.readout_values;
  out.readout = result.counts.readout_values;
  const Status ran = made->Run(in, out);
  if (ran.code() == StatusCode::kUnimplemented) return false;
  RETURN_IF_ERROR(ran);
  std::copy(counts.begin(), counts.end(), result.counts.counts.begin());
  std::copy(trace.begin(), trace.end(), result.trace.values.begin());
  result.counters = std::move(out.counters);
  result.layer_spikes = std::move(out.layer_spikes);
  result.lanes = lanes;
  return true;
}

}  // namespace

StatusOr<EventRunResult> RunEvents(const ir::Program& program, const ir::EventStreams& events,
                                   const EventRunOptions& options) {
  if (events.num_inputs != static_cast<int>(program.num_inputs)) {
    return InvalidArgumentError("the events have " + std::to_string(events.num_inputs) +
                                " inputs, the program " + std::to_string(program.num_inputs));
  }
  ASSIGN_OR_RETURN(x86_host::EpochPlan plan,
                   x86_host::EpochPlan::FromProgram(program, x86_host::ResetPolicy::kStaggered));
  // The program's T (--timesteps) is the longest sample it runs; a shorter
  // sample runs the same schedule cut to its T_s steps (EpochPlan), one
  // plan per distinct T_s, all made before the first step.
  std::map<int, x86_host::EpochPlan> plans;
  for (int s = 0; s < events.num_samples; ++s) {
    const int t = events.Timesteps(s);
    if (t > static_cast<int>(plan.timesteps())) {
      return InvalidArgumentError(
          "sample " + std::to_string(s) + " of the events has T = " + std::to_string(t) +
          " steps, the program was compiled for at most T = " + std::to_string(plan.timesteps()) +
          "; compile with --timesteps " + std::to_string(events.timesteps));
    }
    if (t < 1) {
      return InvalidArgumentError("sample " + std::to_string(s) + " of the events has no steps");
    }
    if (plans.count(t) != 0) continue;
    ASSIGN_OR_RETURN(x86_host::EpochPlan cut,
                     x86_host::EpochPlan::FromProgram(program, x86_host::ResetPolicy::kStaggered,
                                                      static_cast<std::uint32_t>(t)));
    plans.emplace(t, std::move(cut));
  }
  ASSIGN_OR_RETURN(const loihi::EnergyProfile* profile,
                   loihi::FindEnergyProfile(options.energy_profile));
  ASSIGN_OR_RETURN(const loihi::BoardProfile* board, loihi::FindBoardProfile(options.board));
  ASSIGN_OR_RETURN(Engine engine, Engine::Create(program));
  std::optional<TimingModel> timing;
  if (options.cycle_timing) {
    TimingOptions timing_options;
    timing_options.profile = *profile;
    timing_options.board = *board;
    ASSIGN_OR_RETURN(TimingModel model, TimingModel::Create(program, timing_options));
    timing.emplace(std::move(model));
  }

  const std::uint32_t outputs = program.num_outputs;
  const std::uint32_t depth = program.schedule->pipeline_depth;
  const std::uint32_t first_output = program.schedule->output_window->first();
  EventRunResult result;
  result.pipeline_depth = depth;
  result.epoch_length = plans.empty() ? plan.epoch_length() : plans.rbegin()->second.epoch_length();
  result.min_timesteps = plans.empty() ? 0 : plans.begin()->first;
  result.max_timesteps = plans.empty() ? 0 : plans.rbegin()->first;
  result.counts.num_outputs = static_cast<int>(outputs);
  result.counts.num_samples = events.num_samples;
  result.counts.counts.assign(static_cast<std::size_t>(events.num_samples) * outputs, 0);
  if (options.keep_trace) {
    result.trace.num_outputs = static_cast<int>(outputs);
    result.trace.CopyStepsFrom(events);
    result.trace.values.assign(result.trace.TotalRows() * outputs, 0);
  }
  result.counters.assign(engine.num_cores(), CoreCounters{});
  for (std::size_t k = 0; k < program.cores.size() && k < result.counters.size(); ++k) {
    result.counters[k].core_id = program.cores[k]->id;
  }
  result.layer_spikes.assign(engine.num_layers(), 0);
  // Read-out outputs (OutputPort.readout_scale > 0; the compiler makes all
  // outputs of a program read-outs or none): probe their voltage.
  ASSIGN_OR_RETURN(const std::vector<ReadoutProbe> probes, ReadoutProbes(program));
  const bool readout = !probes.empty();
  if (readout) {
    result.counts.readout = true;
    result.counts.readout_values.assign(static_cast<std::size_t>(events.num_samples) * outputs,
                                        0.0);
    if (options.keep_trace) {
      result.trace.readout = true;
      result.trace.readout_values.assign(result.trace.values.size(), 0.0);
    }
  }
  if (!options.cycle_timing && options.batch > 1 && events.num_samples > 1) {
    ASSIGN_OR_RETURN(const bool batched,
                     RunEventsInLanes(program, events, plans, probes, options, result));
    if (batched) {
      result.energy = ComputeEnergyReport(result.counters, *profile, *board);
      return result;
    }
  }
  std::vector<std::pair<std::uint32_t, std::uint32_t>> probed;
  for (const ReadoutProbe& probe : probes) probed.emplace_back(probe.core, probe.compartment);
  RecordingChip chip(engine, timing ? &*timing : nullptr, outputs, plan.epoch_length(),
                     std::move(probed));
  std::vector<int> counts(outputs, 0);
  x86_host::HostWork work;
  for (int s = 0; s < events.num_samples; ++s) {
    // The host resets the whole chip between samples: nothing in flight
    // from the last one reaches this one (as the float model starts at 0).
    engine.ResetState();
    const int steps = events.Timesteps(s);
    RETURN_IF_ERROR(plans.at(steps).Run(chip, events.Sample(s), counts, &work));
    RETURN_IF_ERROR(chip.timing_status());
    RETURN_IF_ERROR(chip.probe_status());
    for (std::uint32_t j = 0; j < outputs; ++j) {
      result.counts.counts[static_cast<std::size_t>(s) * outputs + j] = counts[j];
    }
    if (readout) {
      // The final read-out: v at output step T_s, in float units.
      const auto last = chip.Voltages(first_output + static_cast<std::uint32_t>(steps) - 1);
      for (std::uint32_t j = 0; j < outputs; ++j) {
        result.counts.readout_values[static_cast<std::size_t>(s) * outputs + j] =
            last[j] / probes[j].scale;
      }
    }
    if (options.keep_trace) {
      for (int t = 1; t <= steps; ++t) {
        const std::size_t at = result.trace.Index(s, t);
        const auto row = chip.Outputs(first_output + static_cast<std::uint32_t>(t) - 1);
        for (std::uint32_t j = 0; j < outputs; ++j) result.trace.values[at + j] = row[j];
        if (!readout) continue;
        const auto v = chip.Voltages(first_output + static_cast<std::uint32_t>(t) - 1);
        for (std::uint32_t j = 0; j < outputs; ++j) {
          result.trace.readout_values[at + j] = v[j] / probes[j].scale;
        }
      }
    }
    const auto c = engine.counters();
    for (std::size_t k = 0; k < c.size(); ++k) result.counters[k] += c[k];
    const auto layers = engine.layer_spike_counts();
    for (std::size_t k = 0; k < layers.size(); ++k) result.layer_spikes[k] += layers[k];
  }
  result.energy = ComputeEnergyReport(result.counters, *profile, *board);
  if (timing) {
    result.timed = true;
    result.timing = timing->totals();
  }
  return result;
}

int PredictedClass(std::span<const std::int64_t> counts) {
  int best = 0;
  for (std::size_t j = 1; j < counts.size(); ++j) {
    if (counts[j] > counts[static_cast<std::size_t>(best)]) best = static_cast<int>(j);
  }
  return best;
}

int PredictedClass(std::span<const double> readout_values) {
  int best = 0;
  for (std::size_t j = 1; j < readout_values.size(); ++j) {
    if (readout_values[j] > readout_values[static_cast<std::size_t>(best)]) {
      best = static_cast<int>(j);
    }
  }
  return best;
}

std::string FormatEventRunSummary(const EventRunResult& r, const ir::Program& program) {
  const int samples = r.counts.num_samples;
  const double per = samples > 0 ? 1.0 / samples : 0.0;
  const std::string sample_steps =
      r.counts.num_samples > 0 && r.min_timesteps != r.max_timesteps
          ? "T = " + std::to_string(r.min_timesteps) + ".." + std::to_string(r.max_timesteps) +
                " steps (per sample; the program allows up to " +
                std::to_string(program.schedule->timesteps) + "), up to "
          : "T = " +
                std::to_string(r.max_timesteps > 0
                                   ? r.max_timesteps
                                   : static_cast<int>(program.schedule->timesteps)) +
                " steps, ";
  std::string out = std::to_string(samples) + " samples of " + sample_steps +
                    std::to_string(r.epoch_length) + " chip steps each (pipeline depth " +
                    std::to_string(r.pipeline_depth) +
                    ": output step t is chip step depth + t; traces are aligned to t), " +
                    std::to_string(program.cores.size()) + " cores; chip state reset between " +
                    "samples by the host\n";
  out += "dynamic energy per sample: " + Fixed(ToMicrojoules(r.energy.total.total_pj()) * per, 3) +
         " uJ (synaptic ops " + Fixed(ToMicrojoules(r.energy.total.synaptic_ops_pj) * per, 3) +
         ", compartment updates " +
         Fixed(ToMicrojoules(r.energy.total.compartment_updates_pj) * per, 3) + ", spike routing " +
         Fixed(ToMicrojoules(r.energy.total.spike_routing_pj) * per, 3) + ", barrier " +
         Fixed(ToMicrojoules(r.energy.total.barrier_pj) * per, 3) + "), " + r.energy.basis + "\n";
  if (r.timed && samples > 0) {
    const double us = r.timing.latency_ns.value * 1e-3 * per;
    const double steps = static_cast<double>(r.timing.steps) * per;
    out += "chip time per sample: " + Fixed(us, 2) + " us over " + Fixed(steps, 0) + " steps (" +
           Fixed(steps > 0 && us > 0 ? steps / (us * 1e-6) : 0.0, 0) +
           " chip steps/s), modelled (cycle-level timing, profile " + r.energy.profile_name + ")\n";
  } else {
    out += "chip time: not modelled (--timing functional)\n";
  }
  return out;
}

}  // namespace sddpg::runtime
