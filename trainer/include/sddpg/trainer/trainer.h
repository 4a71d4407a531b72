// DDPG co-learning of SDDPG.md 5: a spiking (or, for the baseline, a plain
// ReLU/sigmoid) actor trained against a deep critic, with a replay buffer,
// target networks with a soft update every step, Adam, the exploration
// schedule and the curriculum over the four training environments.
//
// Determinism and exact resume. Every random draw of global step n (lidar
// noise, exploration noise, minibatch indices, the SAN's input spikes) comes
// from generators seeded by (seed, n, purpose), never from a stream that
// runs across steps, so the whole run is a function of the configuration and
// the seed, and the training-state file needs no generator state: it holds
// the networks, the target networks, both Adam states, the replay buffer, the
// robot's state mid-episode and the counters. Training from a state file
// therefore continues exactly as the uninterrupted run would have (with one
// thread; Eigen's multi-threaded products may sum in another order).
#ifndef SDDPG_TRAINER_TRAINER_H_
#define SDDPG_TRAINER_TRAINER_H_

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/sim/episodes.h"
#include "sddpg/sim/world.h"
#include "sddpg/trainer/nav_env.h"
#include "sddpg/trainer/networks.h"
#include "sddpg/trainer/replay_buffer.h"
#include "sddpg/trainer/trainer_config.h"

namespace sddpg::trainer {

// One learning-curve row per finished episode.
struct CurveRow {
  int episode = 0;
  int env = 0;
  int steps = 0;
  std::int64_t total_steps = 0;
  double reward = 0;
  StepOutcome outcome = StepOutcome::kRunning;  // kRunning = timeout
  double actor_loss = 0;  // mean over the episode's updates (0 before the first)
  double critic_loss = 0;
  double epsilon = 0;
};
std::string_view CurveOutcomeName(StepOutcome outcome);
// episode,env,steps,total_steps,reward,outcome,actor_loss,critic_loss,epsilon
std::string FormatCurveCsv(const std::vector<CurveRow>& rows);

class Trainer {
 public:
  // Builds the networks (initialised from the seed), the target copies, the
  // optimisers and the curriculum's episodes (sim::GenerateEpisodes with
  // seed-derived seeds, so they differ from nav-eval's evaluation episodes).
  static StatusOr<std::unique_ptr<Trainer>> Create(const TrainerConfig& config,
                                                   const sim::World& world);

  // One environment step (act, explore, move, store) and, once the buffer
  // holds warmup_transitions, one training update.
  Status Step();
  // One training update on a minibatch (also used alone by the benchmark).
  void Update();
  bool finished() const;

  std::int64_t global_step() const { return global_step_; }
  int episode() const { return episode_; }
  int total_episodes() const;
  int current_env() const;  // 1..4
  double epsilon() const { return epsilon_; }
  const std::vector<CurveRow>& curve() const { return curve_; }
  const TrainerConfig& config() const { return config_; }
  const ReplayBuffer& replay() const { return replay_; }

  // The actor's layers (names fc1.. as the reference), for the pickles.
  std::vector<ir::DenseLayer> ActorLayers() const;
  std::vector<ir::DenseLayer> CriticLayers() const;
  // The trained SAN as the compiler consumes it (SAN actors only).
  ir::SanModel ActorSanModel() const;
  std::span<const float> actor_params() const;

  // The training-state file: everything needed to continue exactly.
  std::vector<std::uint8_t> SerializeState() const;
  // Restores a state written by SerializeState; the configuration is the one
  // stored in the file. DataLoss (naming the field) on a damaged file.
  static StatusOr<std::unique_ptr<Trainer>> Restore(std::span<const std::uint8_t> bytes,
                                                    const std::string& source_name,
                                                    const sim::World& world);

 private:
  Trainer(const TrainerConfig& config, const sim::World& world);
  void BeginEpisode();
  void EndEpisode(StepOutcome outcome);
  int EnvOfEpisode(int episode) const;
  int EpisodeInEnv(int episode) const;
  void SampleSpikes(const Matrix& probabilities, int timesteps, Xoshiro256& rng,
                    Matrix* spikes) const;
  std::vector<float>& actor_params_mut();
  std::vector<float>& target_actor_params();

  TrainerConfig config_;
  std::array<std::vector<sim::EpisodeSpec>, kEnvironments> episodes_;
  NavTrainingEnv env_;
  ReplayBuffer replay_;
  Critic critic_, target_critic_;
  std::unique_ptr<SanActor> san_, target_san_, acting_san_;
  std::unique_ptr<DdpgActor> ddpg_, target_ddpg_, acting_ddpg_;
  Adam actor_adam_, critic_adam_;

  // Progress.
  std::int64_t global_step_ = 0;
  int episode_ = 0;
  bool episode_active_ = false;
  int episode_steps_ = 0;
  double episode_reward_ = 0;
  double episode_actor_loss_ = 0, episode_critic_loss_ = 0;
  int episode_updates_ = 0;
  double epsilon_ = 0;
  int epsilon_env_ = 0;  // the environment epsilon_ was last restarted for
  std::vector<CurveRow> curve_;

  // Minibatch workspaces.
  std::vector<int> indices_;
  Matrix states_, probabilities_, actions_, rewards_, next_states_, next_probabilities_, terminal_;
  Matrix spikes_, next_actions_, q_next_, q_, dq_, policy_actions_, dactions_;
  Matrix act_input_, act_spikes_, act_action_;
};

// Seeds of step n's generators, one per purpose.
enum class RandomStream : std::uint64_t {
  kLidar = 1,
  kExploration,
  kMinibatch,
  kSpikes,  // the minibatch's input spikes
  kActing,  // the input spikes of the step's own action
};
std::uint64_t StepSeed(std::uint64_t seed, std::int64_t step, RandomStream stream);

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_TRAINER_H_
