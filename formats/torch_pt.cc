#include "sddpg/formats/torch_pt.h"

#include <zip.h>

#include <algorithm>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "sddpg/base/file_util.h"
#include "sddpg/formats/pickle.h"

namespace sddpg::formats {
namespace {

// torch.serialization's MAGIC_NUMBER 0x1950a86a20f9469cfc6c, pickled with
// protocol 2 as LONG1 (10 little-endian bytes) and STOP. Comparing the raw
// bytes identifies the legacy format without interpreting anything.
constexpr std::uint8_t kLegacyMagicPickle[] = {0x80, 0x02, 0x8a, 0x0a, 0x6c, 0xfc, 0x9c, 0x46,
                                               0xf9, 0x20, 0x6a, 0xa8, 0x50, 0x19, 0x2e};
constexpr std::int64_t kLegacyProtocolVersion = 1001;
// Tensors in a state_dict this size or larger are certainly not an actor.
constexpr std::int64_t kMaxTensorElements = std::int64_t{1} << 31;

void ByteSwapInPlace(std::vector<std::uint8_t>& data, int elem_size) {
  for (std::size_t i = 0; i + elem_size <= data.size(); i += elem_size) {
    std::reverse(data.begin() + static_cast<std::ptrdiff_t>(i),
                 data.begin() + static_cast<std::ptrdiff_t>(i + elem_size));
  }
}

// Copies the strided view `ref` out of `storage` (raw elements) into a
// C-contiguous array, refusing any view that reaches outside the storage.
StatusOr<NdArray> MaterializeTensor(const TorchTensorRef& ref,
                                    std::span<const std::uint8_t> storage,
                                    const std::string& what) {
  const int elem = DTypeSize(ref.dtype);
  const std::int64_t storage_elems = static_cast<std::int64_t>(storage.size()) / elem;
  if (ref.shape.size() != ref.stride.size()) {
    return DataLossError(what + ": tensor has " + std::to_string(ref.shape.size()) + " sizes but " +
                         std::to_string(ref.stride.size()) + " strides");
  }
  NdArray out;
  out.dtype = ref.dtype;
  out.shape = ref.shape;
  std::int64_t numel = 1;
  std::int64_t max_offset = ref.storage_offset;
  for (std::size_t d = 0; d < ref.shape.size(); ++d) {
    if (ref.shape[d] < 0 || ref.stride[d] < 0) {
      return DataLossError(what + ": negative size or stride in dimension " + std::to_string(d));
    }
    if (ref.shape[d] != 0 && numel > kMaxTensorElements / ref.shape[d]) {
      return ResourceExhaustedError(what + ": tensor has more than 2^31 elements");
    }
    numel *= ref.shape[d];
    if (ref.shape[d] > 0) {
      if (ref.stride[d] > kMaxTensorElements) {
        return DataLossError(what + ": stride " + std::to_string(ref.stride[d]) + " is too large");
      }
      max_offset += (ref.shape[d] - 1) * ref.stride[d];
    }
  }
  if (ref.storage_offset < 0) return DataLossError(what + ": negative storage offset");
  if (numel > 0 && max_offset >= storage_elems) {
    return DataLossError(what + ": tensor view " + out.ShapeString() + " at offset " +
                         std::to_string(ref.storage_offset) + " reaches element " +
                         std::to_string(max_offset) + " of a storage with only " +
                         std::to_string(storage_elems) + " elements");
  }
  out.data.resize(static_cast<std::size_t>(numel) * elem);
  std::vector<std::int64_t> index(ref.shape.size(), 0);
  for (std::int64_t i = 0; i < numel; ++i) {
    std::int64_t source = ref.storage_offset;
    for (std::size_t d = 0; d < index.size(); ++d) source += index[d] * ref.stride[d];
    std::memcpy(out.data.data() + i * elem, storage.data() + source * elem, elem);
    for (std::size_t d = index.size(); d-- > 0;) {
      if (++index[d] < ref.shape[d]) break;
      index[d] = 0;
    }
  }
  return out;
}

// The state_dict pickle: a dict (usually OrderedDict) of name -> tensor.
StatusOr<std::vector<std::pair<std::string, TorchTensorRef>>> TensorRefs(const PyObject& root,
                                                                         const std::string& what) {
  const PyDict* dict = root.AsDict();
  if (dict == nullptr) {
    return InvalidArgumentError(what + ": expected a state_dict (a dict of tensors), found a " +
                                root.KindName() +
                                "; save the model with torch.save(model.state_dict(), path)");
  }
  std::vector<std::pair<std::string, TorchTensorRef>> refs;
  for (const auto& [key, value] : dict->items) {
    const std::string* name = key ? key->AsString() : nullptr;
    if (name == nullptr) {
      return InvalidArgumentError(what + ": state_dict key is a " +
                                  (key ? key->KindName() : std::string("null")) +
                                  ", expected a string");
    }
    const TorchTensorRef* tensor = value ? value->AsTorchTensor() : nullptr;
    if (tensor == nullptr) {
      return InvalidArgumentError(what + ": state_dict entry '" + *name + "' is a " +
                                  (value ? value->KindName() : std::string("null")) +
                                  ", expected a tensor");
    }
    refs.emplace_back(*name, *tensor);
  }
  return refs;
}

StatusOr<TorchStateDict> ParseLegacy(std::span<const std::uint8_t> bytes, const std::string& what) {
  std::size_t offset = sizeof(kLegacyMagicPickle);
  auto next_pickle = [&](const char* role) -> StatusOr<PyRef> {
    auto parsed = ParsePickle(bytes.subspan(offset));
    if (!parsed.ok()) {
      return parsed.status().WithContext(what + ": " + role + " pickle at byte " +
                                         std::to_string(offset));
    }
    offset += parsed->bytes_consumed;
    return parsed->value;
  };
  ASSIGN_OR_RETURN(const PyRef protocol, next_pickle("protocol version"));
  const std::int64_t* protocol_value = protocol->AsInt();
  if (protocol_value == nullptr || *protocol_value != kLegacyProtocolVersion) {
    return UnimplementedError(
        what + ": legacy torch protocol version " +
        (protocol_value ? std::to_string(*protocol_value) : protocol->KindName()) + ", expected " +
        std::to_string(kLegacyProtocolVersion));
  }
  ASSIGN_OR_RETURN(const PyRef sys_info, next_pickle("system info"));
  if (const PyDict* info = sys_info->AsDict()) {
    for (const auto& [key, value] : info->items) {
      const std::string* name = key ? key->AsString() : nullptr;
      if (name != nullptr && *name == "little_endian" && value &&
          std::holds_alternative<bool>(value->value) && !std::get<bool>(value->value)) {
        return UnimplementedError(what + ": saved on a big-endian machine, which is not supported");
      }
    }
  }
  ASSIGN_OR_RETURN(const PyRef state, next_pickle("state_dict"));
  ASSIGN_OR_RETURN(const PyRef keys_object, next_pickle("storage key list"));
  const PyList* keys = keys_object->AsList();
  if (keys == nullptr) {
    return DataLossError(what + ": storage key list is a " + keys_object->KindName() +
                         ", expected a list of strings");
  }
  ASSIGN_OR_RETURN(auto refs, TensorRefs(*state, what));

  // The storages follow in key-list order, each an int64 element count and
  // the raw elements; only the tensors that use a storage give its dtype.
  std::map<std::string, DType> storage_dtype;
  for (const auto& [name, ref] : refs) storage_dtype.emplace(ref.storage_key, ref.dtype);
  std::map<std::string, std::span<const std::uint8_t>> storages;
  for (const PyRef& key_object : *keys) {
    const std::string* key = key_object ? key_object->AsString() : nullptr;
    if (key == nullptr) return DataLossError(what + ": a storage key is not a string");
    const auto dtype = storage_dtype.find(*key);
    if (dtype == storage_dtype.end()) {
      return DataLossError(what + ": storage '" + *key +
                           "' is used by no tensor, so its element size is unknown");
    }
    if (bytes.size() - offset < 8) {
      return OutOfRangeError(what + ": truncated at byte " + std::to_string(offset) +
                             " reading the size of storage '" + *key + "'");
    }
    std::uint64_t count = 0;
    for (int b = 7; b >= 0; --b) count = (count << 8) | bytes[offset + b];
    offset += 8;
    const std::uint64_t elem = static_cast<std::uint64_t>(DTypeSize(dtype->second));
    if (count > (bytes.size() - offset) / elem) {
      return OutOfRangeError(what + ": storage '" + *key + "' declares " + std::to_string(count) +
                             " elements but only " + std::to_string(bytes.size() - offset) +
                             " bytes remain");
    }
    storages[*key] = bytes.subspan(offset, count * elem);
    offset += count * elem;
  }

  TorchStateDict out;
  out.format = "torch-legacy";
  for (const auto& [name, ref] : refs) {
    const auto storage = storages.find(ref.storage_key);
    if (storage == storages.end()) {
      return DataLossError(what + ": tensor '" + name + "' uses storage '" + ref.storage_key +
                           "', which the file does not contain");
    }
    ASSIGN_OR_RETURN(NdArray array,
                     MaterializeTensor(ref, storage->second, what + ": tensor '" + name + "'"));
    out.tensors.push_back({name, std::move(array)});
  }
  return out;
}

struct ZipCloser {
  void operator()(zip_t* archive) const { zip_discard(archive); }
};

// Reads one archive member whose uncompressed size must be `expected_size`
// (checked before inflating, so a lying header cannot make us allocate).
StatusOr<std::vector<std::uint8_t>> ReadZipEntry(zip_t* archive, const std::string& name,
                                                 std::optional<std::uint64_t> expected_size,
                                                 std::uint64_t max_size, const std::string& what) {
  zip_stat_t stat;
  zip_stat_init(&stat);
  if (zip_stat(archive, name.c_str(), 0, &stat) != 0 || !(stat.valid & ZIP_STAT_SIZE)) {
    return NotFoundError(what + ": archive has no member '" + name + "'");
  }
  if (expected_size && stat.size != *expected_size) {
    return DataLossError(what + ": member '" + name + "' holds " + std::to_string(stat.size) +
                         " bytes, expected " + std::to_string(*expected_size));
  }
  if (stat.size > max_size) {
    return ResourceExhaustedError(what + ": member '" + name + "' is " + std::to_string(stat.size) +
                                  " bytes, over the limit");
  }
  zip_file_t* file = zip_fopen(archive, name.c_str(), 0);
  if (file == nullptr) {
    return DataLossError(what + ": cannot open member '" + name + "': " + zip_strerror(archive));
  }
  std::vector<std::uint8_t> data(stat.size);
  std::uint64_t got = 0;
  while (got < stat.size) {
    const zip_int64_t n = zip_fread(file, data.data() + got, stat.size - got);
    if (n <= 0) break;
    got += static_cast<std::uint64_t>(n);
  }
  // One extra read must find the end: a member longer than its header says is corrupt.
  std::uint8_t probe;
  const zip_int64_t extra = zip_fread(file, &probe, 1);
  const int close_error = zip_fclose(file);
  if (got != stat.size || extra != 0 || close_error != 0) {
    return DataLossError(what + ": member '" + name + "' is corrupt (read " + std::to_string(got) +
                         " of " + std::to_string(stat.size) + " bytes)");
  }
  return data;
}

StatusOr<TorchStateDict> ParseZip(std::span<const std::uint8_t> bytes, const std::string& what) {
  zip_error_t error;
  zip_error_init(&error);
  zip_source_t* source = zip_source_buffer_create(bytes.data(), bytes.size(), 0, &error);
  if (source == nullptr) {
    const std::string message = zip_error_strerror(&error);
    zip_error_fini(&error);
    return DataLossError(what + ": cannot read zip archive: " + message);
  }
  std::unique_ptr<zip_t, ZipCloser> archive(zip_open_from_source(source, ZIP_RDONLY, &error));
  if (!archive) {
    zip_source_free(source);
    const std::string message = zip_error_strerror(&error);
    zip_error_fini(&error);
    return DataLossError(what + ": not a readable zip archive: " + message);
  }
  zip_error_fini(&error);

  // PyTorch names the top folder after the file ("archive/" by default).
  std::string prefix;
  bool found = false;
  const zip_int64_t entries = zip_get_num_entries(archive.get(), 0);
  for (zip_int64_t i = 0; i < entries; ++i) {
    const char* entry = zip_get_name(archive.get(), static_cast<zip_uint64_t>(i), 0);
    if (entry == nullptr) continue;
    const std::string name = entry;
    const std::string suffix = "data.pkl";
    if (name.size() >= suffix.size() &&
        name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      const std::string dir = name.substr(0, name.size() - suffix.size());
      if (dir.empty() || (dir.back() == '/' && dir.find('/') == dir.size() - 1)) {
        prefix = dir;
        found = true;
        break;
      }
    }
  }
  if (!found) {
    return InvalidArgumentError(what +
                                ": zip archive has no <dir>/data.pkl, so it is not a "
                                "PyTorch checkpoint");
  }
  const std::uint64_t max_member = bytes.size() * std::uint64_t{1032} + (1u << 20);
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> pickle_bytes,
                   ReadZipEntry(archive.get(), prefix + "data.pkl", std::nullopt,
                                std::min<std::uint64_t>(max_member, kMaxInputFileBytes), what));
  auto parsed = ParsePickle(pickle_bytes);
  if (!parsed.ok()) return parsed.status().WithContext(what + ": " + prefix + "data.pkl");
  ASSIGN_OR_RETURN(auto refs, TensorRefs(*parsed->value, what));

  bool big_endian = false;
  auto byteorder = ReadZipEntry(archive.get(), prefix + "byteorder", std::nullopt, 16, what);
  if (byteorder.ok()) {
    const std::string order(byteorder->begin(), byteorder->end());
    if (order == "big") {
      big_endian = true;
    } else if (order != "little") {
      return DataLossError(what + ": byteorder member says '" + order +
                           "', expected 'little' or 'big'");
    }
  }

  std::map<std::string, std::vector<std::uint8_t>> storages;
  TorchStateDict out;
  out.format = "torch-zip";
  for (const auto& [name, ref] : refs) {
    auto storage = storages.find(ref.storage_key);
    if (storage == storages.end()) {
      const int elem = DTypeSize(ref.dtype);
      if (ref.storage_numel < 0 || ref.storage_numel > kMaxTensorElements) {
        return DataLossError(what + ": storage '" + ref.storage_key + "' declares " +
                             std::to_string(ref.storage_numel) + " elements");
      }
      ASSIGN_OR_RETURN(std::vector<std::uint8_t> data,
                       ReadZipEntry(archive.get(), prefix + "data/" + ref.storage_key,
                                    static_cast<std::uint64_t>(ref.storage_numel) * elem,
                                    std::min<std::uint64_t>(max_member, kMaxInputFileBytes), what));
      if (big_endian) ByteSwapInPlace(data, elem);
      storage = storages.emplace(ref.storage_key, std::move(data)).first;
    }
    ASSIGN_OR_RETURN(NdArray array,
                     MaterializeTensor(ref, storage->second, what + ": tensor '" + name + "'"));
    out.tensors.push_back({name, std::move(array)});
  }
  return out;
}

// fcN.weight / fcN.bias for N = 1, 2, ... in order, as float32 dense layers.
StatusOr<std::vector<ir::DenseLayer>> FcChain(const TorchStateDict& state,
                                              const std::string& what) {
  std::map<int, std::pair<const NdArray*, const NdArray*>> layers;
  for (const NamedTensor& tensor : state.tensors) {
    std::string name = tensor.name;
    if (name.rfind("module.", 0) == 0) name = name.substr(7);
    int index = 0;
    char kind[8] = {0};
    int consumed = 0;
    if (std::sscanf(name.c_str(), "fc%d.%7[a-z]%n", &index, kind, &consumed) != 2 ||
        consumed != static_cast<int>(name.size()) || index < 1 ||
        (std::strcmp(kind, "weight") != 0 && std::strcmp(kind, "bias") != 0)) {
      return InvalidArgumentError(what + ": unexpected state_dict key '" + tensor.name +
                                  "', expected fc1.weight, fc1.bias, ..., fcN.bias");
    }
    auto& slot = layers[index];
    (std::strcmp(kind, "weight") == 0 ? slot.first : slot.second) = &tensor.array;
  }
  if (layers.empty()) return InvalidArgumentError(what + ": state_dict holds no tensors");
  std::vector<ir::DenseLayer> chain;
  int expected = 1;
  for (const auto& [index, arrays] : layers) {
    const std::string layer = "fc" + std::to_string(index);
    if (index != expected) {
      return InvalidArgumentError(what + ": " + layer + " follows fc" +
                                  std::to_string(expected - 1) + ", expected fc" +
                                  std::to_string(expected));
    }
    ++expected;
    if (arrays.first == nullptr)
      return InvalidArgumentError(what + ": " + layer + ".weight is missing");
    if (arrays.second == nullptr)
      return InvalidArgumentError(what + ": " + layer + ".bias is missing");
    if (arrays.first->shape.size() != 2) {
      return InvalidArgumentError(what + ": " + layer + ".weight has shape " +
                                  arrays.first->ShapeString() + ", expected (out, in)");
    }
    if (arrays.second->shape.size() != 1) {
      return InvalidArgumentError(what + ": " + layer + ".bias has shape " +
                                  arrays.second->ShapeString() + ", expected (out,)");
    }
    ir::DenseLayer dense;
    dense.name = layer;
    dense.outputs = static_cast<int>(arrays.first->shape[0]);
    dense.inputs = static_cast<int>(arrays.first->shape[1]);
    auto weights = arrays.first->ToFloat32();
    if (!weights.ok()) return weights.status().WithContext(what + ": " + layer + ".weight");
    auto bias = arrays.second->ToFloat32();
    if (!bias.ok()) return bias.status().WithContext(what + ": " + layer + ".bias");
    dense.weights = std::move(*weights);
    dense.bias = std::move(*bias);
    chain.push_back(std::move(dense));
  }
  return chain;
}

}  // namespace

const NamedTensor* TorchStateDict::Find(const std::string& name) const {
  for (const NamedTensor& tensor : tensors) {
    if (tensor.name == name) return &tensor;
  }
  return nullptr;
}

bool LooksLikeTorchLegacy(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= sizeof(kLegacyMagicPickle) &&
         std::memcmp(bytes.data(), kLegacyMagicPickle, sizeof(kLegacyMagicPickle)) == 0;
}

bool LooksLikeZip(std::span<const std::uint8_t> bytes) {
  return bytes.size() >= 4 && bytes[0] == 'P' && bytes[1] == 'K' && bytes[2] == 3 && bytes[3] == 4;
}

StatusOr<TorchStateDict> ParseTorchStateDict(std::span<const std::uint8_t> bytes,
                                             const std::string& source_name) {
  if (LooksLikeTorchLegacy(bytes)) return ParseLegacy(bytes, source_name);
  if (LooksLikeZip(bytes)) return ParseZip(bytes, source_name);
  return InvalidArgumentError(source_name +
                              ": not a PyTorch checkpoint (neither the legacy magic number nor a "
                              "zip archive)");
}

StatusOr<TorchStateDict> ReadTorchStateDict(const std::string& path) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, ReadFileBytes(path));
  return ParseTorchStateDict(bytes, path);
}

StatusOr<ir::SanModel> StateDictToSanModel(const TorchStateDict& state,
                                           const std::string& source_name, int timesteps) {
  ASSIGN_OR_RETURN(std::vector<ir::DenseLayer> chain, FcChain(state, source_name));
  ir::SanModel model;
  model.timesteps = timesteps;
  model.num_inputs = chain.front().inputs;
  model.provenance.source_files = {source_name};
  model.provenance.format = state.format;
  for (ir::DenseLayer& dense : chain) model.layers.push_back({std::move(dense), ir::LifParams{}});
  Status valid = model.Validate();
  if (!valid.ok()) return valid.WithContext(source_name);
  return model;
}

StatusOr<ir::AnnModel> StateDictToAnnModel(const TorchStateDict& state,
                                           const std::string& source_name) {
  ASSIGN_OR_RETURN(std::vector<ir::DenseLayer> chain, FcChain(state, source_name));
  ir::AnnModel model;
  model.num_inputs = chain.front().inputs;
  model.provenance.source_files = {source_name};
  model.provenance.format = state.format;
  for (std::size_t k = 0; k < chain.size(); ++k) {
    const ir::Activation activation =
        k + 1 == chain.size() ? ir::Activation::kSigmoid : ir::Activation::kRelu;
    model.layers.push_back({std::move(chain[k]), activation});
  }
  Status valid = model.Validate();
  if (!valid.ok()) return valid.WithContext(source_name);
  return model;
}

}  // namespace sddpg::formats
