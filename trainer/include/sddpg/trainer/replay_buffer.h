// The DDPG replay buffer: the last `capacity` transitions (critic state,
// input probabilities, action, reward, next state and probabilities, terminal
// flag), one flat array per field.
#ifndef SDDPG_TRAINER_REPLAY_BUFFER_H_
#define SDDPG_TRAINER_REPLAY_BUFFER_H_

#include <array>
#include <vector>

#include "sddpg/trainer/nav_env.h"

namespace sddpg::trainer {

class ReplayBuffer {
 public:
  explicit ReplayBuffer(int capacity);
  void Add(const std::array<float, kCriticStateDim>& state,
           const std::array<float, sim::kNetworkInputs>& probabilities,
           const std::array<float, kActionDim>& action, float reward,
           const std::array<float, kCriticStateDim>& next_state,
           const std::array<float, sim::kNetworkInputs>& next_probabilities, bool terminal);
  int size() const { return size_; }
  int capacity() const { return capacity_; }

 private:
  friend class Trainer;
  int capacity_ = 0;
  int size_ = 0;
  int head_ = 0;  // next slot to write
  std::vector<float> state_, probabilities_, action_, reward_, next_state_, next_probabilities_,
      terminal_;
};

}  // namespace sddpg::trainer

#endif  // SDDPG_TRAINER_REPLAY_BUFFER_H_
