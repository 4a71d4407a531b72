// The trainer's configuration (sddpg-train --config, and the copy stored in
// every training-state file): networks, DDPG hyper-parameters, the curriculum
// and the exploration schedule of SDDPG.md 5.
#ifndef SDDPG_TRAINER_TRAINER_CONFIG_H_
#define SDDPG_TRAINER_TRAINER_CONFIG_H_

#include <array>
#include <cstdint>
#include <string_view>

#include "sddpg/base/status.h"
#include "sddpg/trainer/nav_env.h"
#include "sddpg/trainer/networks.h"

namespace sddpg::trainer {

enum class ActorKind { kSan, kDdpg };
std::string_view ActorKindName(ActorKind kind);
StatusOr<ActorKind> ParseActorKind(std::string_view name);

inline constexpr int kEnvironments = 4;

struct TrainerConfig {
  ActorKind actor = ActorKind::kSan;
  SanConfig san;         // inputs 24 (the Poisson-encoded probabilities)
  DdpgActorConfig ddpg;  // inputs 22 (the critic's state)
  CriticConfig critic;
  int batch = 256;
  int replay_capacity = 100000;
  // Transitions in the buffer before the first update.
  int warmup_transitions = 256;
  float gamma = 0.99f;
  float tau = 0.01f;
  float actor_lr = 1e-5f;
  float critic_lr = 1e-4f;
  // Curriculum (SDDPG.md 5): episodes per environment; the step cap of an
  // environment's n-th episode is min(start + n * increment, max).
  std::array<int, kEnvironments> episodes = {100, 200, 300, 400};
  std::array<int, kEnvironments> step_cap_start = {200, 300, 400, 500};
  std::array<int, kEnvironments> step_cap_increment = {1, 2, 3, 4};
  int step_cap_max = 1000;
  // Exploration a = (1 - eps) a + eps N(0, 1): eps restarts at the
  // environment's start value and is multiplied by its decay every step,
  // down to epsilon_end.
  std::array<float, kEnvironments> epsilon_start = {0.9f, 0.6f, 0.6f, 0.6f};
  std::array<float, kEnvironments> epsilon_decay = {0.999f, 0.9999f, 0.9999f, 0.9999f};
  float epsilon_end = 0.1f;
  std::uint64_t seed = 1;
  RewardConfig reward;
  double lidar_noise_sd_m = 0.01;

  // Checks every field; messages name it and the accepted range.
  Status Validate() const;
};

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_TRAINER_CONFIG_H_
