#include "sddpg/formats/sddpg_checkpoint.h"

#include <string>
#include <vector>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/pickle.h"

namespace sddpg::formats {
namespace {

// The pickle must hold a list (or tuple) of arrays.
StatusOr<std::vector<const NdArray*>> ArrayList(const PyObject& root, const std::string& name) {
  const std::vector<PyRef>* items = nullptr;
  if (const PyList* list = root.AsList()) {
    items = list;
  } else if (const PyTuple* tuple = root.AsTuple()) {
    items = &tuple->items;
  } else {
    return InvalidArgumentError(name + ": expected a list of numpy arrays, found a " +
                                root.KindName());
  }
  std::vector<const NdArray*> arrays;
  for (std::size_t k = 0; k < items->size(); ++k) {
    const NdArray* array = (*items)[k] ? (*items)[k]->AsNdArray() : nullptr;
    if (array == nullptr) {
      return InvalidArgumentError(name + ": item " + std::to_string(k) + " is a " +
                                  ((*items)[k] ? (*items)[k]->KindName() : "null") +
                                  ", expected a numpy array");
    }
    arrays.push_back(array);
  }
  return arrays;
}

Status CheckRanks(std::span<const NdArray* const> arrays, const std::string& name,
                  std::size_t rank) {
  if (arrays.empty()) return InvalidArgumentError(name + ": the list of layers is empty");
  for (std::size_t k = 0; k < arrays.size(); ++k) {
    if (arrays[k]->shape.size() != rank) {
      return InvalidArgumentError(name + ": layer " + std::to_string(k) + " has shape " +
                                  arrays[k]->ShapeString() + ", expected " + std::to_string(rank) +
                                  "-D");
    }
  }
  return OkStatus();
}

}  // namespace

StatusOr<ir::SanModel> ParseSddpgCheckpoint(std::span<const std::uint8_t> weights_bytes,
                                            const std::string& weights_name,
                                            std::span<const std::uint8_t> bias_bytes,
                                            const std::string& bias_name, int timesteps) {
  auto weights_pickle = ParsePickle(weights_bytes);
  if (!weights_pickle.ok()) return weights_pickle.status().WithContext(weights_name);
  auto bias_pickle = ParsePickle(bias_bytes);
  if (!bias_pickle.ok()) return bias_pickle.status().WithContext(bias_name);

  ASSIGN_OR_RETURN(const std::vector<const NdArray*> weights,
                   ArrayList(*weights_pickle->value, weights_name));
  ASSIGN_OR_RETURN(const std::vector<const NdArray*> biases,
                   ArrayList(*bias_pickle->value, bias_name));
  ir::SanModel model;
  ASSIGN_OR_RETURN(model,
                   SddpgModelFromArrays(weights, weights_name, biases, bias_name, timesteps));
  model.provenance.format = "sddpg-pickle";
  return model;
}

StatusOr<ir::SanModel> SddpgModelFromArrays(std::span<const NdArray* const> weights,
                                            const std::string& weights_name,
                                            std::span<const NdArray* const> biases,
                                            const std::string& bias_name, int timesteps) {
  RETURN_IF_ERROR(CheckRanks(weights, weights_name, 2));
  RETURN_IF_ERROR(CheckRanks(biases, bias_name, 1));
  if (weights.size() != biases.size()) {
    return InvalidArgumentError(weights_name + " holds " + std::to_string(weights.size()) +
                                " layers but " + bias_name + " holds " +
                                std::to_string(biases.size()));
  }

  ir::SanModel model;
  model.timesteps = timesteps;
  model.num_inputs = static_cast<int>(weights[0]->shape[1]);
  model.provenance.source_files = {weights_name, bias_name};
  model.provenance.format = "sddpg-arrays";
  for (std::size_t k = 0; k < weights.size(); ++k) {
    const std::string layer_what = "layer " + std::to_string(k);
    ir::SanLayer layer;
    layer.dense.name = "layer" + std::to_string(k);
    constexpr std::int64_t kMaxDim = 1 << 24;
    if (weights[k]->shape[0] > kMaxDim || weights[k]->shape[1] > kMaxDim) {
      return InvalidArgumentError(weights_name + ": " + layer_what + " shape " +
                                  weights[k]->ShapeString() + " is implausibly large");
    }
    layer.dense.outputs = static_cast<int>(weights[k]->shape[0]);
    layer.dense.inputs = static_cast<int>(weights[k]->shape[1]);
    auto w = weights[k]->ToFloat32();
    if (!w.ok()) return w.status().WithContext(weights_name + ": " + layer_what);
    layer.dense.weights = std::move(*w);
    if (biases[k]->shape[0] != weights[k]->shape[0]) {
      return InvalidArgumentError(bias_name + ": " + layer_what + " bias has length " +
                                  std::to_string(biases[k]->shape[0]) + " but " + weights_name +
                                  " gives that layer " + std::to_string(weights[k]->shape[0]) +
                                  " outputs");
    }
    auto b = biases[k]->ToFloat32();
    if (!b.ok()) return b.status().WithContext(bias_name + ": " + layer_what);
    layer.dense.bias = std::move(*b);
    if (weights[k]->dtype != DType::kFloat32 || biases[k]->dtype != DType::kFloat32) {
      model.provenance.conversions.push_back(
          layer_what + ": converted " + std::string(DTypeName(weights[k]->dtype)) + "/" +
          std::string(DTypeName(biases[k]->dtype)) + " to float32");
    }
    model.layers.push_back(std::move(layer));
  }
  Status valid = model.Validate();
  if (!valid.ok()) return valid.WithContext(weights_name + " + " + bias_name);
  return model;
}

StatusOr<ir::SanModel> ReadSddpgCheckpoint(const std::string& weights_path,
                                           const std::string& bias_path, int timesteps) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> weights, ReadFileBytes(weights_path));
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bias, ReadFileBytes(bias_path));
  return ParseSddpgCheckpoint(weights, weights_path, bias, bias_path, timesteps);
}

}  // namespace sddpg::formats
