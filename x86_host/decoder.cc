#include "sddpg/x86_host/decoder.h"

#include <algorithm>
#include <cassert>

namespace sddpg::x86_host {

double RateDecoder::Speed(double action) const {
  return action * (config_.wheel_speed_max_mps - config_.wheel_speed_min_mps) +
         config_.wheel_speed_min_mps;
}

WheelCommand RateDecoder::Decode(std::span<const int> counts, int timesteps) {
  assert(counts.size() >= 2 && timesteps > 0);
  return DecodeActions(static_cast<double>(counts[0]) / timesteps,
                       static_cast<double>(counts[1]) / timesteps);
}

WheelCommand RateDecoder::DecodeActions(double left_action, double right_action) {
  WheelCommand c;
  double action[2] = {left_action, right_action};
  for (int j = 0; j < 2; ++j) {
    double a = action[j];
    if (config_.action_noise > 0) {
      a = (1.0 - config_.action_noise) * a + config_.action_noise * noise_.NextGaussian();
    }
    action[j] = std::clamp(a, 0.0, 1.0);
  }
  c.left_action = action[0];
  c.right_action = action[1];
  c.left_mps = Speed(action[0]);
  c.right_mps = Speed(action[1]);
  c.linear_mps = (c.left_mps + c.right_mps) / 2.0;
  c.angular_radps = (c.right_mps - c.left_mps) / config_.wheel_base_m;
  return c;
}

}  // namespace sddpg::x86_host
