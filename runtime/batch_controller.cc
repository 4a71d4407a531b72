#include "sddpg/runtime/batch_controller.h"

#include <algorithm>
#include <vector>

#include "sddpg/base/text_format.h"
#include "sddpg/runtime/batch_engine.h"
#include "sddpg/runtime/energy_report.h"
#include "sddpg/x86_host/decoder.h"
#include "sddpg/x86_host/encoder.h"
#include "sddpg/x86_host/host_model.h"

namespace sddpg::runtime {

std::string BatchIneligibility(const ControllerConfig& config) {
  if (config.timing == TimingMode::kCycle) {
    return "cycle timing follows one engine step by step";
  }
  if (config.reset == x86_host::ResetPolicy::kNone) {
    return "reset policy none: an inference starts from the state the previous one left";
  }
  if (config.engine.threads != 1 || config.engine.context != nullptr) {
    return "the batched engine runs on one thread and rank";
  }
  return "";
}

StatusOr<BatchedRun> RunControllerBatched(const ir::Program& program,
                                          const ControllerConfig& config,
                                          std::span<const float> probabilities,
                                          std::span<const std::uint8_t> spikes,
                                          const BatchRunOptions& options) {
  if (const std::string why = BatchIneligibility(config); !why.empty()) {
    return UnimplementedError("not batched: " + why);
  }
  if (program.num_outputs < 2) {
    return InvalidArgumentError("the controller drives two wheels: the program has " +
                                std::to_string(program.num_outputs) + " outputs, expected 2");
  }
  ASSIGN_OR_RETURN(const loihi::EnergyProfile* profile,
                   loihi::FindEnergyProfile(config.energy_profile));
  ASSIGN_OR_RETURN(const loihi::BoardProfile* board, loihi::FindBoardProfile(config.board));
  ASSIGN_OR_RETURN(const x86_host::EpochPlan plan,
                   x86_host::EpochPlan::FromProgram(program, config.reset));
  const std::size_t inputs = plan.num_inputs();
  const std::size_t outputs = plan.num_outputs();
  const int timesteps = static_cast<int>(plan.timesteps());
  const std::size_t window = inputs * plan.timesteps();
  const bool from_rates = !probabilities.empty();
  if (inputs == 0 || (from_rates ? probabilities.size() % inputs : spikes.size() % window) != 0) {
    return InvalidArgumentError(
        Cat("batched run: ", from_rates ? probabilities.size() : spikes.size(),
            " input values are not whole inferences of ", from_rates ? inputs : window));
  }
  const std::size_t inferences =
      from_rates ? probabilities.size() / inputs : spikes.size() / window;
  const auto lanes = static_cast<std::uint32_t>(
      std::clamp<std::size_t>(inferences, 1, std::max<std::uint32_t>(options.lanes, 1)));
  ASSIGN_OR_RETURN(BatchEngine engine, BatchEngine::Create(program, lanes, config.engine));
  const x86_host::HostModel& host = x86_host::CalibratedKapohoBayHost(profile->name);
  x86_host::PoissonEncoder encoder(config.seed, config.rates);
  x86_host::RateDecoder decoder(config.decoder, config.noise_seed);

  BatchedRun run;
  run.results.resize(inferences);
  run.counters.resize(engine.num_cores());
  const std::size_t layers = engine.num_layers();
  if (options.layer_spikes) run.layer_spikes.assign(inferences * layers, 0);
  std::vector<std::uint8_t> lane_spikes(std::size_t{lanes} * window);
  std::vector<int> counts(std::size_t{lanes} * outputs);
  std::vector<x86_host::HostWork> work(lanes);
  std::vector<float> clamped(inputs);
  std::vector<int> inputs_clamped(lanes);
  const std::vector<CoreCounters> zero(engine.num_cores());
  std::vector<CoreCounters> lane_counters(engine.num_cores());
  engine.LaneCounters(0, lane_counters);  // the core ids

  for (std::size_t first = 0; first < inferences; first += lanes) {
    const auto n = static_cast<std::uint32_t>(std::min<std::size_t>(lanes, inferences - first));
    engine.ResetState();
    for (std::uint32_t b = 0; b < n; ++b) {
      const std::span<std::uint8_t> dst(lane_spikes.data() + b * window, window);
      if (from_rates) {
        inputs_clamped[b] =
            ClampProbabilities(probabilities.subspan((first + b) * inputs, inputs), clamped);
        encoder.EncodeWindow(clamped, timesteps, dst);
      } else {
        inputs_clamped[b] = 0;
        std::copy_n(spikes.begin() + static_cast<std::ptrdiff_t>((first + b) * window), window,
                    dst.begin());
      }
      work[b] = {};
    }
    if (!plan.RunLanes(engine, n, std::span<const std::uint8_t>(lane_spikes.data(), n * window),
                       std::span<int>(counts.data(), n * outputs), work)
             .ok()) {
      return InternalError(Cat("inferences ", first, "..", first + n - 1, " failed"));
    }
    for (std::uint32_t b = 0; b < n; ++b) {
      if (first + b + 1 < inferences && !engine.LaneAtRest(b)) {
        return UnimplementedError(Cat("not batched: inference ", first + b,
                                      " did not end at rest, so the next one depends on it"));
      }
      engine.LaneCounters(b, lane_counters);
      const CounterInterval interval = ComputeIntervalEnergy(zero, lane_counters, *profile, *board);
      ActResult& r = run.results[first + b];
      const int* c = counts.data() + std::size_t{b} * outputs;
      r.counts[0] = c[0];
      r.counts[1] = c[1];
      r.command = decoder.Decode(std::span<const int>(c, outputs), timesteps);
      r.inputs_clamped = inputs_clamped[b];
      r.synaptic_ops = interval.synaptic_ops;
      r.spikes = interval.spikes;
      r.chip_energy_uj = ToMicrojoules(interval.energy);
      const x86_host::HostCost cost = x86_host::HostCostPerInference(host, work[b], 1);
      r.host_energy_uj = cost.energy_uj;
      r.host_time_us = cost.time_us;
      for (std::size_t k = 0; k < lane_counters.size(); ++k) run.counters[k] += lane_counters[k];
      run.host_work += work[b];
      if (options.layer_spikes) {
        const auto l = engine.layer_spike_counts(b);
        std::copy(l.begin(), l.end(), run.layer_spikes.begin() + (first + b) * layers);
      }
    }
  }
  for (std::size_t k = 0; k < run.counters.size(); ++k) {
    run.counters[k].core_id = lane_counters[k].core_id;
  }
  return run;
}

}  // namespace sddpg::runtime
