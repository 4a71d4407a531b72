// Format detection by content, and one entry point that turns checkpoint
// files of any supported format into a model.
#ifndef SDDPG_FORMATS_CHECKPOINT_H_
#define SDDPG_FORMATS_CHECKPOINT_H_

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

enum class FileFormat {
  kUnknown,
  kPickle,       // a bare pickle: one half of an SDDPG weights/bias pair
  kTorchLegacy,  // PyTorch < 1.6 serialization
  kTorchZip,     // PyTorch >= 1.6 zip archive
  kNirHdf5,      // NIR graph in HDF5
  kLnet,         // our compiled program
};

std::string_view FileFormatName(FileFormat format);
// Parses "sddpg", "torch", "nir", "lnet" (the CLI's --format values).
StatusOr<FileFormat> ParseFileFormatName(std::string_view name);

FileFormat DetectFormat(std::span<const std::uint8_t> head);
// Reads just enough of the file to decide. NotFound if it cannot be opened.
StatusOr<FileFormat> DetectFileFormat(const std::string& path);

// The spiking or the plain deep actor, whichever the checkpoint holds.
using ActorModel = std::variant<ir::SanModel, ir::AnnModel>;

struct CheckpointOptions {
  int timesteps = 5;                         // T for spiking actors
  FileFormat format = FileFormat::kUnknown;  // kUnknown: detect from content
  // A PyTorch fcN state_dict does not say whether it is spiking; the DDPG
  // actors (ReLU/sigmoid) are the reference's .pt files, so that is the default.
  bool torch_is_spiking = false;
  // For a .nir file: dt, reset and the isolation limits (timesteps is
  // taken from `timesteps` above).
  NirImportOptions nir;
};

// Loads `WEIGHTS.p BIAS.p` (SDDPG pickle pair) or one `.pt` file.
StatusOr<ActorModel> LoadActorCheckpoint(const std::vector<std::string>& paths,
                                         const CheckpointOptions& options = {});

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_CHECKPOINT_H_
