// Reading a checkpoint as the spiking actor that `sddpgc compile`, `sddpgc
// verify`, `sddpgc export-nir` and the Python module compile: one
// implementation for all of them.
#ifndef SDDPG_COMPILER_LOAD_MODEL_H_
#define SDDPG_COMPILER_LOAD_MODEL_H_

#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/san_model.h"

namespace sddpg::compiler {

// The checkpoint (WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir) as a spiking
// actor, its format detected from content unless `format` ("sddpg", "torch"
// or "nir") is given; a NIR file is read with `nir_dt_s` seconds per step.
StatusOr<formats::SanModel> LoadSpikingModel(const std::vector<std::string>& paths,
                                             const std::string& format, int timesteps,
                                             double nir_dt_s);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_LOAD_MODEL_H_
