// Reading a checkpoint as the spiking actor that `sddpgc compile`, `sddpgc
// verify`, `sddpgc export-nir` and the Python module compile: one
// implementation for all of them.
#ifndef SDDPG_FORMATS_LOAD_MODEL_H_
#define SDDPG_FORMATS_LOAD_MODEL_H_

#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

// The checkpoint (WEIGHTS.p BIAS.p, MODEL.pt or MODEL.nir) as a spiking
// actor, its format detected from content unless `format` ("sddpg", "torch"
// or "nir") is given; a NIR file is read with `nir` (its dt, reset and
// limits; T is `timesteps`).
StatusOr<ir::SanModel> LoadSpikingModel(const std::vector<std::string>& paths,
                                        const std::string& format, int timesteps,
                                        const NirImportOptions& nir);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_LOAD_MODEL_H_
