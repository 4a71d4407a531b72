// The replay buffer: a ring of transitions stored as structure of arrays.
#include "sddpg/trainer/replay_buffer.h"

#include <algorithm>

namespace sddpg::trainer {

ReplayBuffer::ReplayBuffer(int capacity) : capacity_(capacity) {
  const std::size_t n = static_cast<std::size_t>(capacity);
  state_.resize(n * kCriticStateDim);
  probabilities_.resize(n * sim::kNetworkInputs);
  action_.resize(n * kActionDim);
  reward_.resize(n);
  next_state_.resize(n * kCriticStateDim);
  next_probabilities_.resize(n * sim::kNetworkInputs);
  terminal_.resize(n);
}

void ReplayBuffer::Add(const std::array<float, kCriticStateDim>& state,
                       const std::array<float, sim::kNetworkInputs>& probabilities,
                       const std::array<float, kActionDim>& action, float reward,
                       const std::array<float, kCriticStateDim>& next_state,
                       const std::array<float, sim::kNetworkInputs>& next_probabilities,
                       bool terminal) {
  const std::size_t i = static_cast<std::size_t>(head_);
  std::copy(state.begin(), state.end(), state_.begin() + i * kCriticStateDim);
  std::copy(probabilities.begin(), probabilities.end(),
            probabilities_.begin() + i * sim::kNetworkInputs);
  std::copy(action.begin(), action.end(), action_.begin() + i * kActionDim);
  reward_[i] = reward;
  std::copy(next_state.begin(), next_state.end(), next_state_.begin() + i * kCriticStateDim);
  std::copy(next_probabilities.begin(), next_probabilities.end(),
            next_probabilities_.begin() + i * sim::kNetworkInputs);
  terminal_[i] = terminal ? 1.0f : 0.0f;
  head_ = (head_ + 1) % capacity_;
  size_ = std::min(size_ + 1, capacity_);
}

}  // namespace sddpg::trainer
