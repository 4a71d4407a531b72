// The SDDPG reference checkpoint: a pair of pickles, `*_weights.p` (a list of
// float32 arrays shaped (out, in)) and `*_bias.p` (a list of (out,) arrays).
// spec/SDDPG.md section 1.
#ifndef SDDPG_FORMATS_SDDPG_CHECKPOINT_H_
#define SDDPG_FORMATS_SDDPG_CHECKPOINT_H_

#include <cstdint>
#include <span>
#include <string>

#include "sddpg/base/status.h"
#include "sddpg/formats/ndarray.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

// Builds a SanModel from the two pickles' bytes. The names are used in
// messages and provenance. Neuron parameters and T take the SDDPG defaults;
// `timesteps` overrides T (the pickles do not record it).
StatusOr<ir::SanModel> ParseSddpgCheckpoint(std::span<const std::uint8_t> weights_bytes,
                                            const std::string& weights_name,
                                            std::span<const std::uint8_t> bias_bytes,
                                            const std::string& bias_name, int timesteps = 5);

// The same model from the arrays the pickles hold, already in memory (e.g.
// numpy arrays handed to the Python module): `weights` (out, in) and
// `biases` (out,) per layer, any NdArray dtype that converts exactly to
// float32. Every check and message of ParseSddpgCheckpoint applies; the
// provenance format is "sddpg-arrays".
StatusOr<ir::SanModel> SddpgModelFromArrays(std::span<const NdArray* const> weights,
                                            const std::string& weights_name,
                                            std::span<const NdArray* const> biases,
                                            const std::string& bias_name, int timesteps = 5);

StatusOr<ir::SanModel> ReadSddpgCheckpoint(const std::string& weights_path,
                                           const std::string& bias_path, int timesteps = 5);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_SDDPG_CHECKPOINT_H_
