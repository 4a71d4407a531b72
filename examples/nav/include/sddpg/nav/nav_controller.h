// The robot controller: the SAN as a velocity controller, shaped like a
// ros2_control controller (configure once, update every control period,
// reset between runs) so that it drops into a ROS 2 node without this
// library needing ROS to build. Inside a nav2 controller plugin it would sit
// like this:
//
//   geometry_msgs::msg::TwistStamped SddpgController::computeVelocityCommands(
//       const geometry_msgs::msg::PoseStamped& pose,
//       const geometry_msgs::msg::Twist& velocity, nav2_core::GoalChecker*) {
//     sddpg::sim::Observation obs;
//     obs.pose = {pose.pose.position.x, pose.pose.position.y, tf2::getYaw(pose.pose.orientation)};
//     obs.goal = {goal_.pose.position.x, goal_.pose.position.y};  // from setPlan()
//     obs.linear_mps = velocity.linear.x;
//     obs.angular_radps = velocity.angular.z;
//     obs.scan_m = sddpg::sim::FrontChunks(sddpg::sim::ChunkMedians(latest_scan_));
//     sddpg::nav::NavCommand cmd;
//     if (controller_.update(obs, 0.1, &cmd) != sddpg::nav::ControllerReturn::kOk) {
//       throw nav2_core::PlannerException("SAN controller failed");
//     }
//     geometry_msgs::msg::TwistStamped twist;
//     twist.header = pose.header;
//     twist.twist.linear.x = cmd.linear_mps;
//     twist.twist.angular.z = cmd.angular_radps;
//     return twist;
//   }
//
// with `controller_.configure(MakeEmulatorBackend(...))` in the plugin's
// configure() and `controller_.reset(seed)` in activate().
#ifndef SDDPG_NAV_NAV_CONTROLLER_H_
#define SDDPG_NAV_NAV_CONTROLLER_H_

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/runtime/controller.h"
#include "sddpg/sim/observation.h"
#include "sddpg/sim/simulator.h"
#include "sddpg/x86_host/decoder.h"

namespace sddpg::nav {

// emulator: the compiled SAN on the emulated chip; float: the SAN checkpoint
// in float32; ddpg: the deep (non-spiking) DDPG actor, the paper's baseline.
enum class BackendKind { kEmulator, kFloat, kDdpg };
std::string_view BackendName(BackendKind kind);
StatusOr<BackendKind> ParseBackendName(std::string_view name);

// One inference: 24 probabilities in, wheel command out.
class ActorBackend {
 public:
  virtual ~ActorBackend() = default;
  virtual BackendKind kind() const = 0;
  // Restarts the Poisson and action-noise streams from `seed`.
  virtual Status Reseed(std::uint64_t seed) = 0;
  // Fills the command; `energy_uj` is the modelled energy of this inference
  // (0 where the backend has no energy model).
  virtual Status Act(std::span<const float> probabilities, x86_host::WheelCommand* command,
                     double* energy_uj) = 0;
  virtual bool models_energy() const = 0;
};

struct BackendOptions {
  std::uint64_t seed = 1;
  double action_noise = 0.01;  // SDDPG.md 3: e = 0.01 in evaluation
  x86_host::RateQuantization rates = x86_host::RateQuantization::kHundredths;
  // Emulator only. Functional timing: the energy counters are the same, and
  // a closed-loop run does not need the chip's cycle timing.
  std::string energy_profile = "davies2018";
  runtime::TimingMode timing = runtime::TimingMode::kFunctional;
  // Emulator only, optional and not owned: observes every inference of
  // every Controller the backend makes (nav-eval --html).
  runtime::RunObserver* observer = nullptr;
};

// The compiled program on the emulated chip (runtime::Controller). Takes
// ownership of the program so the backend can recreate the controller on
// Reseed.
StatusOr<std::unique_ptr<ActorBackend>> MakeEmulatorBackend(ir::Program program,
                                                            const BackendOptions& options);
// The float model: the same Poisson encoder and rate decoder around
// fidelity::FloatReferenceExecutor.
StatusOr<std::unique_ptr<ActorBackend>> MakeFloatBackend(const ir::SanModel& model,
                                                         const BackendOptions& options);

// The deep DDPG actor (ReLU hidden layers, sigmoid output) on
// fidelity::AnnExecutor, its sigmoid pair decoded like the SAN's action. A
// 22-input actor (ddpg.pt) sees ProbabilitiesToDdpgState of the observation;
// a 24-input one (ddpg_poisson.pt, SDDPG.md 1) sees each probability replaced
// by its Poisson spike count over `kDdpgPoissonDraws` draws of the encoder,
// divided by that count. No energy model (the paper measured CPU/GPU power).
inline constexpr int kDdpgPoissonDraws = 50;
StatusOr<std::unique_ptr<ActorBackend>> MakeDdpgBackend(const ir::AnnModel& model,
                                                        const BackendOptions& options);

struct NavCommand {
  double left_mps = 0;
  double right_mps = 0;
  double linear_mps = 0;
  double angular_radps = 0;
  double energy_uj = 0;  // modelled energy of this update's inference
};

// ros2_control's controller_interface::return_type.
enum class ControllerReturn { kOk, kError };

// Also a sim::Driver, so sim::Simulator drives the robot through update().
class SanNavController : public sim::Driver {
 public:
  // Takes the backend; InvalidArgument if it is null.
  Status configure(std::unique_ptr<ActorBackend> backend);
  // One control step. `period_s` is the time since the last update; the SAN
  // was trained at 10 Hz and does not use it, but a period far from 0.1 s is
  // counted in off_period_updates() so a caller can see the mismatch.
  ControllerReturn update(const sim::Observation& observation, double period_s,
                          NavCommand* command);
  // Between episodes: new noise streams, counters cleared.
  Status reset(std::uint64_t seed);

  // sim::Driver.
  Status Reset(std::uint64_t seed) override { return reset(seed); }
  Status Drive(const sim::Observation& observation, double period_s,
               sim::DriveCommand* command) override;
  std::span<const float> last_inputs() const override { return last_; }

  bool configured() const { return backend_ != nullptr; }
  const ActorBackend* backend() const { return backend_.get(); }
  // The probabilities of the last update (what the network saw).
  const std::array<float, sim::kNetworkInputs>& last_probabilities() const { return last_; }
  const Status& last_error() const { return last_error_; }
  std::int64_t updates() const { return updates_; }
  std::int64_t off_period_updates() const { return off_period_; }

 private:
  std::unique_ptr<ActorBackend> backend_;
  std::array<float, sim::kNetworkInputs> last_{};
  Status last_error_;
  std::int64_t updates_ = 0;
  std::int64_t off_period_ = 0;
};

}  // namespace sddpg::nav

#endif  // SDDPG_NAV_NAV_CONTROLLER_H_
