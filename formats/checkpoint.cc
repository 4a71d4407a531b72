#include "sddpg/formats/checkpoint.h"

#include <cstdio>
#include <cstring>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/nir.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/formats/torch_pt.h"

namespace sddpg::formats {

std::string_view FileFormatName(FileFormat format) {
  switch (format) {
    case FileFormat::kUnknown:
      return "unknown";
    case FileFormat::kPickle:
      return "sddpg-pickle";
    case FileFormat::kTorchLegacy:
      return "torch-legacy";
    case FileFormat::kTorchZip:
      return "torch-zip";
    case FileFormat::kNirHdf5:
      return "nir-hdf5";
    case FileFormat::kLnet:
      return "lnet";
  }
  return "unknown";
}

StatusOr<FileFormat> ParseFileFormatName(std::string_view name) {
  if (name == "sddpg" || name == "pickle") return FileFormat::kPickle;
  if (name == "torch" || name == "pt") return FileFormat::kTorchZip;  // both layouts accepted
  if (name == "nir") return FileFormat::kNirHdf5;
  if (name == "lnet") return FileFormat::kLnet;
  return InvalidArgumentError("unknown format '" + std::string(name) +
                              "', expected sddpg, torch, nir or lnet");
}

FileFormat DetectFormat(std::span<const std::uint8_t> head) {
  static constexpr std::uint8_t kHdf5Magic[] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  if (LooksLikeTorchLegacy(head)) return FileFormat::kTorchLegacy;
  if (LooksLikeZip(head)) return FileFormat::kTorchZip;
  if (head.size() >= sizeof(kHdf5Magic) &&
      std::memcmp(head.data(), kHdf5Magic, sizeof(kHdf5Magic)) == 0) {
    return FileFormat::kNirHdf5;
  }
  // flatbuffers put the 4-byte file identifier right after the root offset.
  if (head.size() >= 8 && std::memcmp(head.data() + 4, "LNET", 4) == 0) return FileFormat::kLnet;
  // Protocol 2+ pickles open with PROTO n; protocol 0/1 list pickles with '(' or ']'.
  if (head.size() >= 2 && head[0] == 0x80 && head[1] >= 2 && head[1] <= 5) {
    return FileFormat::kPickle;
  }
  return FileFormat::kUnknown;
}

StatusOr<FileFormat> DetectFileFormat(const std::string& path) {
  std::FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) return NotFoundError(path + ": cannot open");
  std::uint8_t head[64];
  const std::size_t n = std::fread(head, 1, sizeof(head), file);
  std::fclose(file);
  return DetectFormat(std::span<const std::uint8_t>(head, n));
}

StatusOr<ActorModel> LoadActorCheckpoint(const std::vector<std::string>& paths,
                                         const CheckpointOptions& options) {
  if (paths.empty()) return InvalidArgumentError("no checkpoint file given");
  FileFormat format = options.format;
  if (format == FileFormat::kUnknown) {
    ASSIGN_OR_RETURN(format, DetectFileFormat(paths[0]));
  }
  switch (format) {
    case FileFormat::kPickle: {
      if (paths.size() != 2) {
        return InvalidArgumentError(paths[0] +
                                    ": an SDDPG checkpoint is a pair of pickles, give both: "
                                    "WEIGHTS.p BIAS.p");
      }
      ASSIGN_OR_RETURN(ir::SanModel model,
                       ReadSddpgCheckpoint(paths[0], paths[1], options.timesteps));
      return ActorModel(std::move(model));
    }
    case FileFormat::kTorchLegacy:
    case FileFormat::kTorchZip: {
      if (paths.size() != 1) {
        return InvalidArgumentError(paths[1] + ": a PyTorch checkpoint is one file; got " +
                                    std::to_string(paths.size()) + " files");
      }
      ASSIGN_OR_RETURN(const TorchStateDict state, ReadTorchStateDict(paths[0]));
      if (options.torch_is_spiking) {
        ASSIGN_OR_RETURN(ir::SanModel model,
                         StateDictToSanModel(state, paths[0], options.timesteps));
        return ActorModel(std::move(model));
      }
      ASSIGN_OR_RETURN(ir::AnnModel model, StateDictToAnnModel(state, paths[0]));
      return ActorModel(std::move(model));
    }
    case FileFormat::kNirHdf5: {
      if (paths.size() != 1) {
        return InvalidArgumentError(paths[1] + ": a NIR model is one file; got " +
                                    std::to_string(paths.size()) + " files");
      }
      NirImportOptions nir = options.nir;
      nir.timesteps = options.timesteps;
      ASSIGN_OR_RETURN(ir::SanModel model, ReadNirModel(paths[0], nir));
      return ActorModel(std::move(model));
    }
    case FileFormat::kLnet:
      return InvalidArgumentError(paths[0] + ": is a compiled program (lnet), not a checkpoint");
    case FileFormat::kUnknown:
      break;
  }
  return InvalidArgumentError(paths[0] +
                              ": unrecognised file format; expected an SDDPG pickle pair, a "
                              "PyTorch .pt or a NIR .nir file (use --format to say which)");
}

}  // namespace sddpg::formats
