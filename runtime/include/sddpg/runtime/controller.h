// The embedding API: what a robot controller calls every control step.
//
//   auto controller = Controller::FromFile("sddpg_t5.lnet", {});
//   ActResult result;
//   if (controller->Act(probabilities, &result) == ControllerStatus::kOk) {
//     drive(result.command.left_mps, result.command.right_mps);
//   }
//
// Like TFLite Micro's MicroInterpreter, Create prepares and validates
// everything once (the program, the engine, the epoch plan, every buffer);
// Act then neither allocates nor re-checks the program, and reports with a
// plain status enum instead of exceptions. One Act is one inference: the
// embedded x86 encodes the 24 probabilities as Poisson spikes, runs the
// compiled epoch on the emulated chip, and decodes the output counts into
// wheel speeds (SDDPG.md 3), with this call's modelled energy and latency.
#ifndef SDDPG_RUNTIME_CONTROLLER_H_
#define SDDPG_RUNTIME_CONTROLLER_H_

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/counters.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/run_observer.h"
#include "sddpg/x86_host/decoder.h"
#include "sddpg/x86_host/encoder.h"
#include "sddpg/x86_host/epoch.h"
#include "sddpg/x86_host/host_model.h"

namespace sddpg::runtime {

enum class ControllerStatus {
  kOk = 0,
  kInvalidInput,  // wrong number of inputs or spikes (nothing was run)
  kInternal,      // the emulator refused an action it prepared itself (our bug)
};

enum class TimingMode {
  kFunctional,  // counters and energy only
  kCycle,       // plus the cycle-level timing model's chip time per call
};
std::string_view TimingModeName(TimingMode mode);
StatusOr<TimingMode> ParseTimingMode(std::string_view name);

struct ControllerConfig {
  std::uint64_t seed = 1;  // Poisson encoder; the same seed gives the same spikes
  std::uint64_t noise_seed = 2;
  x86_host::RateQuantization rates = x86_host::RateQuantization::kHundredths;
  x86_host::ResetPolicy reset = x86_host::ResetPolicy::kStaggered;
  x86_host::DecoderConfig decoder;  // wheel speeds and action noise (default 0)
  // davies2018 by default: with the calibrated host it lands within 9 % of
  // the paper's measured energy at every T, sanafe 42-48 % above (README,
  // docs/FIDELITY.md "Host calibration").
  std::string energy_profile = "davies2018";
  std::string board = "kapoho_bay";
  EngineOptions engine;
  TimingMode timing = TimingMode::kCycle;
};

struct ActResult {
  x86_host::WheelCommand command;
  int counts[2] = {0, 0};  // output spike counts over the output window (left, right)
  int inputs_clamped = 0;  // inputs that were NaN, infinite or outside [0, 1]
  // Per this call: chip dynamic energy modelled from the event counters and
  // the energy profile; host energy and time calibrated (the host model).
  double chip_energy_uj = 0;
  double host_energy_uj = 0;
  double host_time_us = 0;
  // Modelled by the cycle-level timing model (chip_time_modelled) with
  // TimingMode::kCycle; with kFunctional not modelled: 0 and
  // chip_time_modelled false (`loihi-emu run` prints "not modelled").
  double chip_time_us = 0;
  bool chip_time_modelled = false;
  std::uint64_t synaptic_ops = 0;
  std::uint64_t spikes = 0;
};

// What Act does to its inputs first: each value NaN -> 0, else clamped to
// [0, 1], into out (in.size() values). Returns how many changed.
int ClampProbabilities(std::span<const float> in, std::span<float> out);

class Controller {
 public:
  static StatusOr<Controller> Create(const ir::Program& program,
                                     const ControllerConfig& config = {});
  static StatusOr<Controller> FromFile(const std::string& lnet_path,
                                       const ControllerConfig& config = {});
  Controller(Controller&&) noexcept;
  Controller& operator=(Controller&&) noexcept;
  ~Controller();

  // One inference on input probabilities (num_inputs() values). Values that
  // are NaN, infinite or outside [0, 1] are clamped (NaN -> 0) and counted in
  // result->inputs_clamped, never passed through silently.
  ControllerStatus Act(std::span<const float> probabilities, ActResult* result);
  // One inference on explicit input spikes: T x num_inputs() values, 0 or 1.
  ControllerStatus ActOnSpikes(std::span<const std::uint8_t> spikes, ActResult* result);

  int num_inputs() const;
  int num_outputs() const;
  int timesteps() const;
  const Engine& engine() const;
  Engine& mutable_engine();
  const loihi::EnergyProfile& energy_profile() const;
  const loihi::BoardProfile& board() const;
  const x86_host::HostModel& host_model() const;
  // Everything the host did since Create (for reports).
  const x86_host::HostWork& host_work() const;
  const ControllerConfig& config() const;

  // Optional, not owned, null by default (then a step costs one branch):
  // told about every inference and step from now on (run_observer.h).
  void set_observer(RunObserver* observer);

 private:
  struct State;
  explicit Controller(std::unique_ptr<State> state);
  std::unique_ptr<State> state_;
};

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_CONTROLLER_H_
