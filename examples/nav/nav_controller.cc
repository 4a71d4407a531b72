#include "sddpg/nav/nav_controller.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <vector>

#include "sddpg/fidelity/ann_executor.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/x86_host/encoder.h"

namespace sddpg::nav {
namespace {

// The two streams must differ for the same seed; the constant is arbitrary.
constexpr std::uint64_t kNoiseSeedMix = 0x5eed5eed5eedull;

class EmulatorBackend final : public ActorBackend {
 public:
  EmulatorBackend(ir::Program program, const BackendOptions& options)
      : program_(std::move(program)), options_(options) {}

  BackendKind kind() const override { return BackendKind::kEmulator; }
  bool models_energy() const override { return true; }

  Status Reseed(std::uint64_t seed) override {
    runtime::ControllerConfig config;
    config.seed = seed;
    config.noise_seed = seed ^ kNoiseSeedMix;
    config.rates = options_.rates;
    config.decoder.action_noise = options_.action_noise;
    config.energy_profile = options_.energy_profile;
    config.timing = options_.timing;
    ASSIGN_OR_RETURN(runtime::Controller c, runtime::Controller::Create(program_, config));
    controller_.emplace(std::move(c));
    controller_->set_observer(options_.observer);
    return OkStatus();
  }

  Status Act(std::span<const float> p, x86_host::WheelCommand* command,
             double* energy_uj) override {
    runtime::ActResult result;
    if (controller_->Act(p, &result) != runtime::ControllerStatus::kOk) {
      return InternalError("emulator: inference failed on " + std::to_string(p.size()) +
                           " inputs (program expects " + std::to_string(controller_->num_inputs()) +
                           ")");
    }
    *command = result.command;
    // What loihi-emu reports as the total: modelled chip + calibrated host
    // (the paper's measured energy covers both).
    *energy_uj = result.chip_energy_uj + result.host_energy_uj;
    return OkStatus();
  }

 private:
  ir::Program program_;
  BackendOptions options_;
  std::optional<runtime::Controller> controller_;
};

// What the float and DDPG backends share: the host-side Poisson encoder and
// rate decoder, restarted together on Reseed.
class HostSideBackend : public ActorBackend {
 public:
  explicit HostSideBackend(const BackendOptions& options)
      : options_(options),
        encoder_(options.seed, options.rates),
        decoder_(DecoderConfigFor(options), options.seed ^ kNoiseSeedMix) {}

  bool models_energy() const override { return false; }

  Status Reseed(std::uint64_t seed) override {
    encoder_ = x86_host::PoissonEncoder(seed, options_.rates);
    decoder_ = x86_host::RateDecoder(DecoderConfigFor(options_), seed ^ kNoiseSeedMix);
    return OkStatus();
  }

 protected:
  static x86_host::DecoderConfig DecoderConfigFor(const BackendOptions& options) {
    x86_host::DecoderConfig c;
    c.action_noise = options.action_noise;
    return c;
  }
  BackendOptions options_;
  x86_host::PoissonEncoder encoder_;
  x86_host::RateDecoder decoder_;
};

class FloatBackend final : public HostSideBackend {
 public:
  FloatBackend(fidelity::FloatReferenceExecutor executor, int timesteps,
               const BackendOptions& options)
      : HostSideBackend(options),
        executor_(std::move(executor)),
        timesteps_(timesteps),
        spikes_(static_cast<std::size_t>(timesteps) * executor_.num_inputs()) {}

  BackendKind kind() const override { return BackendKind::kFloat; }

  Status Act(std::span<const float> p, x86_host::WheelCommand* command,
             double* energy_uj) override {
    const int n = executor_.num_inputs();
    if (static_cast<int>(p.size()) != n) {
      return InvalidArgumentError("float backend: " + std::to_string(p.size()) +
                                  " inputs, the model has " + std::to_string(n));
    }
    encoder_.EncodeWindow(p, timesteps_, spikes_);
    RETURN_IF_ERROR(executor_.Run(spikes_, timesteps_, &inference_));
    *command = decoder_.Decode(inference_.output_counts(), timesteps_);
    *energy_uj = 0;
    return OkStatus();
  }

 private:
  fidelity::FloatReferenceExecutor executor_;
  int timesteps_;
  std::vector<std::uint8_t> spikes_;
  fidelity::FloatInference inference_;
};

class DdpgBackend final : public HostSideBackend {
 public:
  DdpgBackend(fidelity::AnnExecutor executor, const BackendOptions& options)
      : HostSideBackend(options),
        executor_(std::move(executor)),
        input_(executor_.num_inputs()),
        spikes_(sim::kNetworkInputs) {}

  BackendKind kind() const override { return BackendKind::kDdpg; }

  Status Act(std::span<const float> p, x86_host::WheelCommand* command,
             double* energy_uj) override {
    if (p.size() != sim::kNetworkInputs) {
      return InvalidArgumentError("ddpg backend: " + std::to_string(p.size()) +
                                  " probabilities, expected " +
                                  std::to_string(sim::kNetworkInputs));
    }
    if (executor_.num_inputs() == sim::kDdpgStateInputs) {
      const auto state = sim::ProbabilitiesToDdpgState(p);
      std::copy(state.begin(), state.end(), input_.begin());
    } else {
      std::fill(input_.begin(), input_.end(), 0.0f);
      for (int draw = 0; draw < kDdpgPoissonDraws; ++draw) {
        encoder_.Encode(p, spikes_);
        for (int i = 0; i < sim::kNetworkInputs; ++i) input_[i] += spikes_[i];
      }
      for (float& v : input_) v /= kDdpgPoissonDraws;
    }
    RETURN_IF_ERROR(executor_.Run(input_, output_));
    *command = decoder_.DecodeActions(output_[0], output_[1]);
    *energy_uj = 0;
    return OkStatus();
  }

 private:
  fidelity::AnnExecutor executor_;
  std::vector<float> input_;
  std::vector<std::uint8_t> spikes_;
  std::array<float, 2> output_{};
};

Status CheckOptions(const BackendOptions& options) {
  if (!(options.action_noise >= 0 && options.action_noise <= 1)) {
    return InvalidArgumentError("action noise " + std::to_string(options.action_noise) +
                                " is outside [0, 1]");
  }
  return OkStatus();
}

}  // namespace

std::string_view BackendName(BackendKind kind) {
  switch (kind) {
    case BackendKind::kEmulator:
      return "emulator";
    case BackendKind::kFloat:
      return "float";
    case BackendKind::kDdpg:
      return "ddpg";
  }
  return "unknown";
}

StatusOr<BackendKind> ParseBackendName(std::string_view name) {
  if (name == "emulator") return BackendKind::kEmulator;
  if (name == "float") return BackendKind::kFloat;
  if (name == "ddpg") return BackendKind::kDdpg;
  return InvalidArgumentError("unknown backend \"" + std::string(name.substr(0, 32)) +
                              "\" (expected emulator, float or ddpg)");
}

StatusOr<std::unique_ptr<ActorBackend>> MakeEmulatorBackend(ir::Program program,
                                                            const BackendOptions& options) {
  RETURN_IF_ERROR(CheckOptions(options));
  if (program.num_inputs != sim::kNetworkInputs) {
    return InvalidArgumentError("program has " + std::to_string(program.num_inputs) +
                                " inputs; the navigation observation has " +
                                std::to_string(sim::kNetworkInputs));
  }
  auto backend = std::make_unique<EmulatorBackend>(std::move(program), options);
  RETURN_IF_ERROR(backend->Reseed(options.seed));
  return std::unique_ptr<ActorBackend>(std::move(backend));
}

StatusOr<std::unique_ptr<ActorBackend>> MakeFloatBackend(const ir::SanModel& model,
                                                         const BackendOptions& options) {
  RETURN_IF_ERROR(CheckOptions(options));
  if (model.num_inputs != sim::kNetworkInputs || model.num_outputs() != 2) {
    return InvalidArgumentError("model is " + model.ShapeString() +
                                "; the navigation controller needs 24 inputs and 2 outputs");
  }
  ASSIGN_OR_RETURN(fidelity::FloatReferenceExecutor executor,
                   fidelity::FloatReferenceExecutor::Create(model));
  return std::unique_ptr<ActorBackend>(
      std::make_unique<FloatBackend>(std::move(executor), model.timesteps, options));
}

StatusOr<std::unique_ptr<ActorBackend>> MakeDdpgBackend(const ir::AnnModel& model,
                                                        const BackendOptions& options) {
  RETURN_IF_ERROR(CheckOptions(options));
  if ((model.num_inputs != sim::kDdpgStateInputs && model.num_inputs != sim::kNetworkInputs) ||
      model.num_outputs() != 2) {
    return InvalidArgumentError("DDPG actor is " + model.ShapeString() +
                                "; the navigation controller needs 22 inputs (the state form, "
                                "ddpg.pt) or 24 (Poisson rates, ddpg_poisson.pt) and 2 outputs");
  }
  if (model.layers.back().activation != ir::Activation::kSigmoid) {
    return InvalidArgumentError("DDPG actor's output layer is " +
                                std::string(ir::ActivationName(model.layers.back().activation)) +
                                "; wheel actions need a sigmoid in [0, 1]");
  }
  ASSIGN_OR_RETURN(fidelity::AnnExecutor executor, fidelity::AnnExecutor::Create(model));
  return std::unique_ptr<ActorBackend>(std::make_unique<DdpgBackend>(std::move(executor), options));
}

Status SanNavController::configure(std::unique_ptr<ActorBackend> backend) {
  if (backend == nullptr) return InvalidArgumentError("configure: no backend");
  backend_ = std::move(backend);
  updates_ = off_period_ = 0;
  return OkStatus();
}

Status SanNavController::reset(std::uint64_t seed) {
  if (backend_ == nullptr) return InvalidArgumentError("reset: controller is not configured");
  updates_ = off_period_ = 0;
  last_error_ = OkStatus();
  return backend_->Reseed(seed);
}

ControllerReturn SanNavController::update(const sim::Observation& observation, double period_s,
                                          NavCommand* command) {
  if (backend_ == nullptr) {
    last_error_ = InvalidArgumentError("update: controller is not configured");
    return ControllerReturn::kError;
  }
  ++updates_;
  if (!(std::abs(period_s - 0.1) <= 0.01)) ++off_period_;
  last_ = sim::ObservationToProbabilities(observation);
  x86_host::WheelCommand wheels;
  double energy = 0;
  if (Status s = backend_->Act(last_, &wheels, &energy); !s.ok()) {
    last_error_ = std::move(s);
    return ControllerReturn::kError;
  }
  *command = {wheels.left_mps, wheels.right_mps, wheels.linear_mps, wheels.angular_radps, energy};
  return ControllerReturn::kOk;
}

Status SanNavController::Drive(const sim::Observation& observation, double period_s,
                               sim::DriveCommand* command) {
  NavCommand nav_command;
  if (update(observation, period_s, &nav_command) != ControllerReturn::kOk) return last_error_;
  *command = {nav_command.left_mps, nav_command.right_mps, nav_command.energy_uj};
  return OkStatus();
}

}  // namespace sddpg::nav
