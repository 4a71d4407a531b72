#include "sddpg/formats/load_model.h"

#include <variant>

#include "sddpg/formats/checkpoint.h"
#include "sddpg/formats/nir.h"

namespace sddpg::formats {

StatusOr<ir::SanModel> LoadSpikingModel(const std::vector<std::string>& paths,
                                        const std::string& format, int timesteps,
                                        const NirImportOptions& nir_options) {
  if (paths.empty()) return InvalidArgumentError("no checkpoint file given");
  formats::CheckpointOptions load;
  load.timesteps = timesteps;
  load.torch_is_spiking = true;  // a spiking actor is what is compiled or exported
  if (!format.empty()) {
    ASSIGN_OR_RETURN(load.format, formats::ParseFileFormatName(format));
  }
  formats::FileFormat detected = load.format;
  if (detected == formats::FileFormat::kUnknown) {
    ASSIGN_OR_RETURN(detected, formats::DetectFileFormat(paths[0]));
  }
  if (detected == formats::FileFormat::kNirHdf5) {
    if (paths.size() != 1) {
      return InvalidArgumentError(paths[1] + ": a NIR model is one file; got " +
                                  std::to_string(paths.size()) + " files");
    }
    formats::NirImportOptions nir = nir_options;
    nir.timesteps = timesteps;
    return formats::ReadNirModel(paths[0], nir);
  }
  ASSIGN_OR_RETURN(formats::ActorModel actor, formats::LoadActorCheckpoint(paths, load));
  auto* model = std::get_if<ir::SanModel>(&actor);
  if (model == nullptr) return InternalError(paths[0] + ": did not load as a spiking actor");
  if (model->provenance.format.rfind("torch", 0) == 0) {
    model->provenance.conversions.push_back(
        "PyTorch fcN state_dict read as a spiking actor with SDDPG neuron defaults");
  }
  return std::move(*model);
}

}  // namespace sddpg::formats
