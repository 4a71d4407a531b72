// Runs any compiled program on explicit event streams (ir/events.h),
// one sample per epoch, with the chip state reset by the host between
// samples: the generic counterpart of the SDDPG Controller, for programs
// with any number of inputs and outputs (the NIR graphs). No wheel decoding.
//
// Time alignment: the program's schedule sends input step t (1-based) at
// chip step t; output step t is chip step pipeline_depth + t (one hop per
// layer plus the input relay), so OutputTrace row t is the output the
// float model gives at its step t. The pipeline offset is therefore removed
// here, and stated in the summary. Sample s's trace rows are t = 1..T_s.
#ifndef SDDPG_RUNTIME_EVENT_RUNNER_H_
#define SDDPG_RUNTIME_EVENT_RUNNER_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/events.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/energy_report.h"
#include "sddpg/runtime/timing_model.h"

namespace sddpg::runtime {

struct EventRunOptions {
  std::string energy_profile = "davies2018";
  std::string board = "kapoho_bay";
  bool cycle_timing = true;  // run the cycle-level timing model (chip time)
  bool keep_trace = true;    // fill EventRunResult::trace
  // Without cycle timing: samples run together in up to this many lanes of
  // the batched engine (runtime/event_lanes.h), every result identical to
  // the one-at-a-time run; a program the batched engine does not step
  // (synaptic delays) or steps slower (population axons: EventLanes::Create)
  // runs one sample at a time. 1: one at a time. The
  // timing model follows one engine, so cycle timing always runs one at a
  // time.
  std::uint32_t batch = 1;
};

struct EventRunResult {
  ir::OutputCounts counts;
  ir::OutputTrace trace;             // empty unless keep_trace
  std::uint32_t pipeline_depth = 0;  // chip steps between input step t and output step t
  std::uint32_t epoch_length = 0;    // chip steps per sample (of the longest sample: T_s + depth)
  int min_timesteps = 0;             // the shortest and longest sample's T (0 without samples)
  int max_timesteps = 0;
  std::vector<CoreCounters> counters;       // summed over all samples, per core
  std::vector<std::uint64_t> layer_spikes;  // summed, per Program.layers
  EnergyReport energy;  // dynamic energy of all samples (divide by samples for per sample)
  bool timed = false;
  TimingTotals timing;      // all samples
  std::uint32_t lanes = 1;  // lanes of the batched engine the samples ran in (1: one at a time)
};

// Each sample runs its own T_s steps (EventStreams may be ragged) plus the
// pipeline drain, the chip reset by the host before it. The program's T
// (sddpgc compile --timesteps) is the longest sample it can run: a longer
// sample, or a different input count, is InvalidArgument naming the sample.
StatusOr<EventRunResult> RunEvents(const ir::Program& program, const ir::EventStreams& events,
                                   const EventRunOptions& options = {});

// Arg-max of one sample's counts (the first maximum).
int PredictedClass(std::span<const std::int64_t> counts);
// Arg-max of one sample's final read-out voltages (the first maximum).
int PredictedClass(std::span<const double> readout_values);

// Human-readable summary: samples, steps, energy and time per sample, each
// figure with its unit and basis.
std::string FormatEventRunSummary(const EventRunResult& result, const ir::Program& program);

// The run's dynamic energy per sample by layer (html_report.h's
// ComputeLayerEnergy: a core's energy split by compartments among the layers
// it holds), one line a layer, modelled with the run's profiles.
StatusOr<std::string> FormatEventLayerEnergy(const EventRunResult& result,
                                             const ir::Program& program);

// REPORT.json of an event run (`loihi-emu run --events --report`): per sample
// the energy by category, the chip time and steps per second; per core the
// energy by category and the counters; per layer the energy by category and
// whether it was apportioned. Every figure modelled, the basis stated.
StatusOr<std::string> EventRunJson(const EventRunResult& result, const ir::Program& program,
                                   const std::string& program_path);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_EVENT_RUNNER_H_
