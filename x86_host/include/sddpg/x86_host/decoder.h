// Output spike counts -> actions -> wheel speeds -> robot command (SDDPG.md 3).
#ifndef SDDPG_X86_HOST_DECODER_H_
#define SDDPG_X86_HOST_DECODER_H_

#include <cstdint>
#include <span>

#include "sddpg/x86_host/encoder.h"

namespace sddpg::x86_host {

struct WheelCommand {
  double left_action = 0;  // [0, 1], after noise and clipping
  double right_action = 0;
  double left_mps = 0;  // wheel speed, m/s
  double right_mps = 0;
  double linear_mps = 0;     // (left + right) / 2
  double angular_radps = 0;  // (right - left) / 0.25 m
};

struct DecoderConfig {
  double wheel_speed_min_mps = 0.05;
  double wheel_speed_max_mps = 0.5;
  double wheel_base_m = 0.25;  // SDDPG.md 3: angular = (right - left) / 0.25
  double action_noise = 0.0;   // e: a = (1 - e) a + e N(0, 1); 0.01 in evaluation
};

class RateDecoder {
 public:
  RateDecoder(const DecoderConfig& config, std::uint64_t noise_seed)
      : config_(config), noise_(noise_seed) {}

  // counts[0] is the left wheel, counts[1] the right; action = count / T.
  WheelCommand Decode(std::span<const int> counts, int timesteps);
  // The same from actions already in [0, 1] form, e.g. the DDPG actor's
  // sigmoid pair (SDDPG.md 1: decoded exactly like the SAN's action).
  WheelCommand DecodeActions(double left_action, double right_action);
  const DecoderConfig& config() const { return config_; }

 private:
  double Speed(double action) const;
  DecoderConfig config_;
  Xoshiro256 noise_;
};

}  // namespace sddpg::x86_host

#endif  // SDDPG_X86_HOST_DECODER_H_
