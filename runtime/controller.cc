#include "sddpg/runtime/controller.h"

#include <cmath>
#include <optional>
#include <vector>

#include "sddpg/formats/lnet.h"
#include "sddpg/runtime/energy_report.h"
#include "sddpg/runtime/timing_model.h"

namespace sddpg::runtime {

std::string_view TimingModeName(TimingMode mode) {
  return mode == TimingMode::kCycle ? "cycle" : "functional";
}

StatusOr<TimingMode> ParseTimingMode(std::string_view name) {
  if (name == "cycle") return TimingMode::kCycle;
  if (name == "functional") return TimingMode::kFunctional;
  return InvalidArgumentError("unknown timing mode '" + std::string(name) +
                              "', expected functional or cycle");
}

int ClampProbabilities(std::span<const float> in, std::span<float> out) {
  int clamped = 0;
  for (std::size_t i = 0; i < in.size(); ++i) {
    const float p = in[i];
    const float safe = std::isnan(p) ? 0.0f : std::fmin(std::fmax(p, 0.0f), 1.0f);
    clamped += (safe != p || std::isnan(p)) ? 1 : 0;
    out[i] = safe;
  }
  return clamped;
}

// The chip as the host's epoch loop sees it: the engine, with the timing
// model observing every step when cycle timing is on.
struct TimedChip {
  Engine& engine;
  TimingModel* timing;
  RunObserver* observer;
  bool timing_failed = false;

  Status SendInput(std::uint32_t input) { return engine.SendInput(input); }
  Status SendToAxon(std::uint32_t chip, std::uint32_t core, std::uint32_t axon) {
    return engine.SendToAxon(chip, core, axon);
  }
  void Step() {
    engine.Step();
    if (timing != nullptr && !timing->Observe(engine).ok()) timing_failed = true;
    if (observer != nullptr) observer->AfterStep(engine, timing ? &timing->last_step() : nullptr);
  }
  std::span<const std::uint8_t> last_step_output_spikes() const {
    return engine.last_step_output_spikes();
  }
  Status ResetCompartments(std::uint32_t core, std::uint32_t first, std::uint32_t count) {
    return engine.ResetCompartments(core, first, count);
  }
};

struct Controller::State {
  ControllerConfig config;
  Engine engine;
  std::optional<TimingModel> timing;
  x86_host::EpochPlan plan;
  x86_host::PoissonEncoder encoder;
  x86_host::RateDecoder decoder;
  const loihi::EnergyProfile* profile;
  const loihi::BoardProfile* board;
  const x86_host::HostModel* host;
  x86_host::HostWork work;
  // Buffers sized at Create so Act never allocates.
  std::vector<float> clamped;
  std::vector<std::uint8_t> spikes;
  std::vector<int> counts;
  std::vector<CoreCounters> before;
  RunObserver* observer = nullptr;
};

StatusOr<Controller> Controller::Create(const ir::Program& program,
                                        const ControllerConfig& config) {
  if (program.num_outputs < 2) {
    return InvalidArgumentError("the controller drives two wheels: the program has " +
                                std::to_string(program.num_outputs) + " outputs, expected 2");
  }
  ASSIGN_OR_RETURN(const loihi::EnergyProfile* profile,
                   loihi::FindEnergyProfile(config.energy_profile));
  ASSIGN_OR_RETURN(const loihi::BoardProfile* board, loihi::FindBoardProfile(config.board));
  ASSIGN_OR_RETURN(Engine engine, Engine::Create(program, config.engine));
  ASSIGN_OR_RETURN(x86_host::EpochPlan plan,
                   x86_host::EpochPlan::FromProgram(program, config.reset));
  auto state =
      std::unique_ptr<State>(new State{config,
                                       std::move(engine),
                                       std::nullopt,
                                       std::move(plan),
                                       x86_host::PoissonEncoder(config.seed, config.rates),
                                       x86_host::RateDecoder(config.decoder, config.noise_seed),
                                       profile,
                                       board,
                                       &x86_host::CalibratedKapohoBayHost(profile->name),
                                       {},
                                       {},
                                       {},
                                       {},
                                       {}});
  if (config.timing == TimingMode::kCycle) {
    TimingOptions timing;
    timing.profile = *profile;
    timing.board = *board;
    ASSIGN_OR_RETURN(TimingModel model, TimingModel::Create(program, timing));
    state->timing.emplace(std::move(model));
  }
  state->clamped.resize(program.num_inputs);
  state->spikes.resize(static_cast<std::size_t>(state->plan.timesteps()) * program.num_inputs);
  state->counts.resize(program.num_outputs);
  state->before.resize(state->engine.num_cores());
  return Controller(std::move(state));
}

StatusOr<Controller> Controller::FromFile(const std::string& lnet_path,
                                          const ControllerConfig& config) {
  ASSIGN_OR_RETURN(const ir::Program program, formats::ReadProgramFile(lnet_path));
  return Create(program, config);
}

Controller::Controller(std::unique_ptr<State> state) : state_(std::move(state)) {}
Controller::Controller(Controller&&) noexcept = default;
Controller& Controller::operator=(Controller&&) noexcept = default;
Controller::~Controller() = default;

ControllerStatus Controller::Act(std::span<const float> probabilities, ActResult* result) {
  State& s = *state_;
  if (probabilities.size() != s.clamped.size()) return ControllerStatus::kInvalidInput;
  const int clamped = ClampProbabilities(probabilities, s.clamped);
  s.encoder.EncodeWindow(s.clamped, static_cast<int>(s.plan.timesteps()), s.spikes);
  const ControllerStatus status = ActOnSpikes(s.spikes, result);
  result->inputs_clamped = clamped;
  return status;
}

ControllerStatus Controller::ActOnSpikes(std::span<const std::uint8_t> spikes, ActResult* result) {
  State& s = *state_;
  if (spikes.size() != s.spikes.size()) return ControllerStatus::kInvalidInput;
  const auto counters = s.engine.counters();
  std::copy(counters.begin(), counters.end(), s.before.begin());
  x86_host::HostWork work;
  if (s.observer != nullptr) s.observer->BeginInference(s.engine, spikes);
  TimedChip chip{s.engine, s.timing ? &*s.timing : nullptr, s.observer};
  const double chip_ns_before = s.timing ? s.timing->totals().latency_ns.value : 0.0;
  if (!s.plan.Run(chip, spikes, s.counts, &work).ok() || chip.timing_failed) {
    return ControllerStatus::kInternal;
  }
  s.work += work;

  *result = ActResult{};
  result->counts[0] = s.counts[0];
  result->counts[1] = s.counts[1];
  result->command = s.decoder.Decode(s.counts, static_cast<int>(s.plan.timesteps()));
  const CounterInterval interval =
      ComputeIntervalEnergy(s.before, s.engine.counters(), *s.profile, *s.board);
  result->synaptic_ops = interval.synaptic_ops;
  result->spikes = interval.spikes;
  result->chip_energy_uj = ToMicrojoules(interval.energy);
  if (s.timing) {
    result->chip_time_us = (s.timing->totals().latency_ns.value - chip_ns_before) * 1e-3;
    result->chip_time_modelled = true;
  }
  const x86_host::HostCost host = x86_host::HostCostPerInference(*s.host, work, 1);
  result->host_energy_uj = host.energy_uj;
  result->host_time_us = host.time_us;
  if (s.observer != nullptr) s.observer->EndInference(s.engine, *result);
  return ControllerStatus::kOk;
}

int Controller::num_inputs() const { return static_cast<int>(state_->plan.num_inputs()); }
int Controller::num_outputs() const { return static_cast<int>(state_->plan.num_outputs()); }
int Controller::timesteps() const { return static_cast<int>(state_->plan.timesteps()); }
const Engine& Controller::engine() const { return state_->engine; }
Engine& Controller::mutable_engine() { return state_->engine; }
const loihi::EnergyProfile& Controller::energy_profile() const { return *state_->profile; }
const loihi::BoardProfile& Controller::board() const { return *state_->board; }
const x86_host::HostModel& Controller::host_model() const { return *state_->host; }
const x86_host::HostWork& Controller::host_work() const { return state_->work; }
const ControllerConfig& Controller::config() const { return state_->config; }
void Controller::set_observer(RunObserver* observer) { state_->observer = observer; }

}  // namespace sddpg::runtime
