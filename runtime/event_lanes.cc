#include "sddpg/runtime/event_lanes.h"

#include <algorithm>
#include <cstring>
#include <string>
#include <utility>

namespace sddpg::runtime {
namespace {

// The batched engine as EpochPlan::RunLanes drives it. RunLanes reads each
// lane's output spikes exactly once per output-window step, in order, so the
// k-th read of lane b is row k of its sample's window: rows below the
// sample's T_s go to the outputs, the probes read right after the step
// (before the plan's resets at its end), as RunEvents' one-engine chip
// reads them.
class LaneChip {
 public:
  LaneChip(BatchEngine& engine, std::span<const ReadoutProbe> probes, EventLaneOutput& out,
           std::uint32_t outputs)
      : engine_(engine),
        probes_(probes),
        out_(out),
        outputs_(outputs),
        sample_(engine.lanes()),
        length_(engine.lanes()),
        row_(engine.lanes()) {}

  void Begin(std::uint32_t lane, std::size_t sample, int length) {
    sample_[lane] = sample;
    length_[lane] = length;
    row_[lane] = 0;
  }

  Status SendInput(std::uint32_t lane, std::uint32_t input) {
    return engine_.SendInput(lane, input);
  }
  Status SendToAxon(std::uint32_t lane, std::uint32_t chip, std::uint32_t core,
                    std::uint32_t axon) {
    return engine_.SendToAxon(lane, chip, core, axon);
  }
  void Step() { engine_.Step(); }
  Status ResetCompartmentsAllLanes(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine_.ResetCompartmentsAllLanes(core, first, count);
  }

  std::span<const std::uint8_t> last_step_output_spikes(std::uint32_t lane) {
    const auto spikes = engine_.last_step_output_spikes(lane);
    const int row = row_[lane]++;
    if (row >= length_[lane]) return spikes;
    const std::size_t sample = sample_[lane];
    const std::size_t at =
        out_.row_start.empty() ? 0 : (out_.row_start[sample] + static_cast<std::size_t>(row));
    if (!out_.trace.empty()) {
      std::memcpy(out_.trace.data() + at * outputs_, spikes.data(), outputs_);
    }
    const bool last = row + 1 == length_[lane];
    if (probes_.empty() || (out_.readout_trace.empty() && !(last && !out_.readout.empty()))) {
      return spikes;
    }
    for (std::size_t j = 0; j < probes_.size(); ++j) {
      const auto state = engine_.compartment_state(lane, probes_[j].core, probes_[j].compartment);
      if (!state.ok() && probe_status_.ok()) probe_status_ = state.status();
      const double value = state.ok() ? state->v / probes_[j].scale : 0.0;
      if (!out_.readout_trace.empty()) out_.readout_trace[at * outputs_ + j] = value;
      if (last && !out_.readout.empty()) out_.readout[sample * outputs_ + j] = value;
    }
    return spikes;
  }

  const Status& probe_status() const { return probe_status_; }

 private:
  BatchEngine& engine_;
  std::span<const ReadoutProbe> probes_;
  EventLaneOutput& out_;
  std::uint32_t outputs_;
  std::vector<std::size_t> sample_;  // per lane: the sample it runs
  std::vector<int> length_;          // per lane: that sample's T_s
  std::vector<int> row_;             // per lane: output-window rows read so far
  Status probe_status_;
};

std::string SampleRange(std::size_t first, std::size_t last) {
  return first == last ? "events sample " + std::to_string(first)
                       : "events samples " + std::to_string(first) + ".." + std::to_string(last);
}

}  // namespace

StatusOr<std::vector<ReadoutProbe>> ReadoutProbes(const ir::Program& program) {
  std::vector<ReadoutProbe> probes(program.num_outputs);
  std::uint32_t readouts = 0;
  for (const auto& port : program.output_ports) {
    const double scale = ir::ReadoutScale(*port);
    if (scale <= 0 || port->output >= program.num_outputs) continue;
    probes[port->output] = {port->core, port->compartment, scale};
    ++readouts;
  }
  if (readouts == 0) return std::vector<ReadoutProbe>{};
  if (readouts != program.num_outputs) {
    return UnimplementedError("the program mixes read-out and spiking outputs; one kind is run");
  }
  return probes;
}

EventLanes::EventLanes(const ir::Program& program, BatchEngine engine)
    : program_(&program), engine_(std::move(engine)) {}

StatusOr<EventLanes> EventLanes::Create(const ir::Program& program, std::uint32_t lanes) {
  // Measured (docs/PERFORMANCE.md, "Event streams in lanes"): the NIR CNN
  // compiled with shared convolutions ran 1.4x to 2.4x slower in 64 lanes
  // than one sample at a time, so such programs are not batched.
  if (ir::UsesPopulationAxons(program)) {
    return UnimplementedError(
        "the program has population axons (shared convolutions, lnet schema 2), which the "
        "batched engine steps slower than one sample at a time");
  }
  ASSIGN_OR_RETURN(BatchEngine engine, BatchEngine::Create(program, lanes));
  return EventLanes(program, std::move(engine));
}

Status EventLanes::Run(const EventLaneInput& in, EventLaneOutput& out,
                       const std::function<Status()>& between_groups) {
  const std::size_t samples = in.samples.size();
  const std::uint32_t inputs = program_->num_inputs;
  const std::uint32_t outputs = program_->num_outputs;
  if (in.plans == nullptr || in.lengths.size() != samples ||
      out.counts.size() != samples * outputs ||
      (!out.readout.empty() && out.readout.size() != samples * outputs) ||
      (!in.probes.empty() && in.probes.size() != outputs)) {
    return InvalidArgumentError(
        "event lanes: the samples, lengths, plans, probes and outputs "
        "do not agree in size");
  }
  const bool rows = !out.trace.empty() || !out.readout_trace.empty();
  if (rows && out.row_start.size() != samples) {
    return InvalidArgumentError("event lanes: a trace needs the first row of every sample");
  }
  int longest = 0;
  for (std::size_t n = 0; n < samples; ++n) {
    const int steps = in.lengths[n];
    if (in.plans->count(steps) == 0 ||
        in.samples[n].size() != static_cast<std::size_t>(steps) * inputs) {
      return InvalidArgumentError(SampleRange(n, n) +
                                  ": no epoch plan for its T = " + std::to_string(steps) +
                                  " or not T x " + std::to_string(inputs) + " spikes");
    }
    const std::size_t end =
        rows ? (out.row_start[n] + static_cast<std::size_t>(steps)) * outputs : 0;
    if ((!out.trace.empty() && end > out.trace.size()) ||
        (!out.readout_trace.empty() && end > out.readout_trace.size())) {
      return InvalidArgumentError(SampleRange(n, n) + ": its rows end past the trace");
    }
    longest = std::max(longest, steps);
  }

  const std::uint32_t lanes = engine_.lanes();
  std::vector<std::uint8_t> lane_spikes(std::size_t{lanes} * longest * inputs);
  std::vector<int> lane_counts(std::size_t{lanes} * outputs);
  std::vector<x86_host::HostWork> lane_work(lanes);
  std::vector<CoreCounters> lane_counters(engine_.num_cores());
  std::vector<std::size_t> group;
  group.reserve(lanes);
  out.counters.assign(engine_.num_cores(), CoreCounters{});
  out.layer_spikes.assign(engine_.num_layers(), 0);
  out.work = {};
  LaneChip chip(engine_, in.probes, out, outputs);

  for (const auto& [steps, plan] : *in.plans) {
    const std::size_t window = static_cast<std::size_t>(steps) * inputs;
    std::size_t next = 0;  // the first sample not yet run with this T
    while (true) {
      group.clear();
      for (; next < samples && group.size() < lanes; ++next) {
        if (in.lengths[next] == steps) group.push_back(next);
      }
      if (group.empty()) break;
      const auto n = static_cast<std::uint32_t>(group.size());
      for (std::uint32_t b = 0; b < n; ++b) {
        std::copy_n(in.samples[group[b]].data(), window, lane_spikes.data() + b * window);
        lane_work[b] = {};
        chip.Begin(b, group[b], steps);
      }
      engine_.ResetState();
      Status status =
          plan.RunLanes(chip, n, std::span<const std::uint8_t>(lane_spikes.data(), n * window),
                        std::span<int>(lane_counts.data(), std::size_t{n} * outputs),
                        std::span<x86_host::HostWork>(lane_work.data(), n));
      if (status.ok()) status = chip.probe_status();
      if (!status.ok()) return status.WithContext(SampleRange(group.front(), group.back()));
      for (std::uint32_t b = 0; b < n; ++b) {
        if (in.start == SampleStart::kAfterPrevious && group[b] + 1 < samples &&
            !engine_.LaneAtRest(b)) {
          return UnimplementedError(SampleRange(group[b], group[b]) +
                                    " does not end at rest; the next sample starts from its "
                                    "state, so the samples run one at a time");
        }
      }
      for (std::uint32_t b = 0; b < n; ++b) {
        std::copy_n(lane_counts.data() + std::size_t{b} * outputs, outputs,
                    out.counts.data() + group[b] * outputs);
        out.work += lane_work[b];
        engine_.LaneCounters(b, lane_counters);
        for (std::size_t k = 0; k < lane_counters.size(); ++k) out.counters[k] += lane_counters[k];
        const auto layers = engine_.layer_spike_counts(b);
        for (std::size_t k = 0; k < layers.size(); ++k) out.layer_spikes[k] += layers[k];
      }
      if (between_groups) RETURN_IF_ERROR(between_groups());
    }
  }
  for (std::size_t k = 0; k < out.counters.size() && k < program_->cores.size(); ++k) {
    out.counters[k].core_id = program_->cores[k]->id;
  }
  return OkStatus();
}

}  // namespace sddpg::runtime
