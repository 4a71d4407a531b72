// PyTorch state_dict files (`torch.save(model.state_dict())`), read without
// PyTorch and without executing anything: the legacy serialization of
// PyTorch < 1.6 (several pickles back to back followed by raw storages) and
// the zip format of PyTorch >= 1.6 (`<dir>/data.pkl` + `<dir>/data/<key>`).
#ifndef SDDPG_FORMATS_TORCH_PT_H_
#define SDDPG_FORMATS_TORCH_PT_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/formats/ndarray.h"
#include "sddpg/ir/san_model.h"

namespace sddpg::formats {

struct NamedTensor {
  std::string name;  // "fc1.weight"
  NdArray array;     // C-contiguous copy of the tensor's view of its storage
};

struct TorchStateDict {
  std::string format;                // "torch-legacy" or "torch-zip"
  std::vector<NamedTensor> tensors;  // in the file's order

  const NamedTensor* Find(const std::string& name) const;
};

// True when the bytes start like either PyTorch serialization.
bool LooksLikeTorchLegacy(std::span<const std::uint8_t> bytes);
bool LooksLikeZip(std::span<const std::uint8_t> bytes);

StatusOr<TorchStateDict> ParseTorchStateDict(std::span<const std::uint8_t> bytes,
                                             const std::string& source_name);
StatusOr<TorchStateDict> ReadTorchStateDict(const std::string& path);

// An `fc1.weight, fc1.bias, ..., fcN.bias` state_dict (a leading "module."
// from DataParallel is accepted) as a spiking actor with SDDPG neuron
// defaults, or as the DDPG actor (ReLU hidden layers, sigmoid output).
StatusOr<ir::SanModel> StateDictToSanModel(const TorchStateDict& state,
                                           const std::string& source_name, int timesteps = 5);
StatusOr<ir::AnnModel> StateDictToAnnModel(const TorchStateDict& state,
                                           const std::string& source_name);

}  // namespace sddpg::formats

#endif  // SDDPG_FORMATS_TORCH_PT_H_
