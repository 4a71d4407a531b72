#include "sddpg/formats/nir.h"

#include <hdf5.h>

#include <algorithm>
#include <cctype>
#include <cfloat>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <utility>

#include "sddpg/base/file_util.h"

namespace sddpg::formats {
namespace {

// Bounds on what an untrusted file may make us allocate or walk.
constexpr std::size_t kMaxNameLength = 256;
constexpr std::size_t kMaxStringLength = 4096;
constexpr std::int64_t kMaxElementsPerDataset = std::int64_t{1} << 24;
constexpr std::int64_t kMaxElementsTotal = std::int64_t{1} << 25;
constexpr std::int64_t kMaxStrings = std::int64_t{1} << 16;
constexpr int kMaxRank = 4;
constexpr int kMaxNodesTotal = 4096;
constexpr int kMaxDepth = 8;
constexpr std::size_t kMaxEdges = 1 << 16;
constexpr std::uint64_t kMaxNirFileBytes = std::uint64_t{1} << 30;
constexpr char kWrittenVersion[] = "1.0.0";
constexpr char kExporter[] = "sddpgc 0.1.0";

// double -> float without the undefined behaviour of an out-of-range cast.
float ToFloat(double v) {
  if (v > FLT_MAX) return INFINITY;
  if (v < -FLT_MAX) return -INFINITY;
  return static_cast<float>(v);
}

std::string Num(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.9g", v);
  return buf;
}

// HDF5 reports errors on a stack instead of printing them (once, for the
// process); this turns the innermost entry into text and clears the stack.
void SilenceHdf5() {
  static const bool silenced = [] {
    H5open();
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    return true;
  }();
  (void)silenced;
}

std::string Hdf5Error() {
  std::string out;
  H5Ewalk2(
      H5E_DEFAULT, H5E_WALK_UPWARD,
      [](unsigned n, const H5E_error2_t* e, void* data) -> herr_t {
        if (n == 0 && e != nullptr && e->desc != nullptr) {
          *static_cast<std::string*>(data) = std::string(e->desc).substr(0, 200);
        }
        return 0;
      },
      &out);
  H5Eclear2(H5E_DEFAULT);
  return out.empty() ? "HDF5 error" : "HDF5: " + out;
}

// An HDF5 identifier closed with the function that matches its kind.
class Hid {
 public:
  Hid() = default;
  Hid(hid_t id, herr_t (*close)(hid_t)) : id_(id), close_(close) {}
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  Hid(Hid&& o) noexcept : id_(std::exchange(o.id_, H5I_INVALID_HID)), close_(o.close_) {}
  Hid& operator=(Hid&& o) noexcept {
    if (this != &o) {
      Reset();
      id_ = std::exchange(o.id_, H5I_INVALID_HID);
      close_ = o.close_;
    }
    return *this;
  }
  ~Hid() { Reset(); }
  hid_t get() const { return id_; }
  bool ok() const { return id_ >= 0; }

 private:
  void Reset() {
    if (id_ >= 0 && close_ != nullptr) close_(id_);
    id_ = H5I_INVALID_HID;
  }
  hid_t id_ = H5I_INVALID_HID;
  herr_t (*close_)(hid_t) = nullptr;
};

// ------------------------------------------------------------------ reading

struct Array {
  std::vector<std::int64_t> shape;
  std::vector<double> values;
  bool float32 = false;  // stored as IEEE float32: values are exact floats
  std::int64_t size() const { return static_cast<std::int64_t>(values.size()); }
};

std::string ShapeText(const std::vector<std::int64_t>& shape) {
  std::string out = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    out += (i ? ", " : "") + std::to_string(shape[i]);
  }
  return out + (shape.size() == 1 ? ",)" : ")");
}

class Reader {
 public:
  explicit Reader(std::string file) : file_(std::move(file)) {}

  Status Error(const std::string& where, const std::string& what) const {
    return InvalidArgumentError(file_ + ": " + where + ": " + what);
  }

  // The object `name` in `parent`, which must be of `kind` (H5I_GROUP or
  // H5I_DATASET). Absent: an empty Hid (not an error here).
  StatusOr<Hid> Open(hid_t parent, const std::string& name, const std::string& where,
                     H5I_type_t kind) const {
    const htri_t exists = H5Lexists(parent, name.c_str(), H5P_DEFAULT);
    if (exists < 0) return Error(where, "cannot look up '" + name + "' (" + Hdf5Error() + ")");
    if (exists == 0) return Hid();
    // Soft and external links could point anywhere; NIR writes hard links only.
    H5L_info_t link;
    if (H5Lget_info(parent, name.c_str(), &link, H5P_DEFAULT) < 0) {
      return Error(where, "cannot read link '" + name + "' (" + Hdf5Error() + ")");
    }
    if (link.type != H5L_TYPE_HARD) {
      return Error(where, "'" + name + "' is a soft or external link; expected a group or dataset");
    }
    Hid object(H5Oopen(parent, name.c_str(), H5P_DEFAULT), H5Oclose);
    if (!object.ok()) return Error(where, "cannot open '" + name + "' (" + Hdf5Error() + ")");
    const H5I_type_t type = H5Iget_type(object.get());
    if (type != kind) {
      return Error(where + "/" + name,
                   std::string("is a ") +
                       (type == H5I_GROUP ? "group" : "dataset or other object") + ", expected a " +
                       (kind == H5I_GROUP ? "group" : "dataset"));
    }
    return object;
  }

  StatusOr<Hid> Require(hid_t parent, const std::string& name, const std::string& where,
                        H5I_type_t kind) const {
    ASSIGN_OR_RETURN(Hid object, Open(parent, name, where, kind));
    if (!object.ok()) {
      return Error(where, std::string("missing ") + (kind == H5I_GROUP ? "group" : "dataset") +
                              " '" + name + "'");
    }
    return object;
  }

  // Dims of a dataset's dataspace (empty for a scalar), bounded.
  StatusOr<std::vector<std::int64_t>> Dims(hid_t dataset, const std::string& where,
                                           std::int64_t max_elements) const {
    Hid space(H5Dget_space(dataset), H5Sclose);
    if (!space.ok()) return Error(where, "cannot read the dataspace (" + Hdf5Error() + ")");
    const H5S_class_t cls = H5Sget_simple_extent_type(space.get());
    if (cls == H5S_SCALAR) return std::vector<std::int64_t>{};
    if (cls != H5S_SIMPLE) return Error(where, "has an empty (null) dataspace, expected data");
    const int rank = H5Sget_simple_extent_ndims(space.get());
    if (rank < 0 || rank > kMaxRank) {
      return Error(where, "has rank " + std::to_string(rank) + ", expected at most " +
                              std::to_string(kMaxRank));
    }
    hsize_t dims[kMaxRank] = {};
    if (H5Sget_simple_extent_dims(space.get(), dims, nullptr) != rank) {
      return Error(where, "cannot read the dimensions (" + Hdf5Error() + ")");
    }
    std::vector<std::int64_t> shape;
    std::int64_t n = 1;
    for (int i = 0; i < rank; ++i) {
      if (dims[i] > static_cast<hsize_t>(max_elements)) {
        return Error(where, "dimension " + std::to_string(i) + " is " + std::to_string(dims[i]) +
                                ", over the limit of " + std::to_string(max_elements) +
                                " elements");
      }
      shape.push_back(static_cast<std::int64_t>(dims[i]));
      n *= static_cast<std::int64_t>(dims[i]);
      if (n > max_elements) {
        return Error(where,
                     "holds more than " + std::to_string(max_elements) + " elements (the limit)");
      }
    }
    return shape;
  }

  // A numeric dataset (integer or float) converted to double.
  StatusOr<Array> Numeric(hid_t dataset, const std::string& where) {
    Hid type(H5Dget_type(dataset), H5Tclose);
    if (!type.ok()) return Error(where, "cannot read the datatype (" + Hdf5Error() + ")");
    const H5T_class_t cls = H5Tget_class(type.get());
    if (cls != H5T_FLOAT && cls != H5T_INTEGER) {
      return Error(where, "is not numeric (HDF5 type class " + std::to_string(cls) +
                              "), expected integers or floats");
    }
    const std::size_t bytes = H5Tget_size(type.get());
    if (bytes == 0 || bytes > 8) {
      return Error(where, "has " + std::to_string(bytes) + "-byte elements, expected 1..8");
    }
    Array out;
    out.float32 =
        H5Tequal(type.get(), H5T_IEEE_F32LE) > 0 || H5Tequal(type.get(), H5T_IEEE_F32BE) > 0;
    ASSIGN_OR_RETURN(out.shape, Dims(dataset, where, kMaxElementsPerDataset));
    std::int64_t n = 1;
    for (std::int64_t d : out.shape) n *= d;
    if (elements_read_ + n > kMaxElementsTotal) {
      return ResourceExhaustedError(file_ + ": " + where + ": the file holds more than " +
                                    std::to_string(kMaxElementsTotal) +
                                    " numbers in total (the limit)");
    }
    elements_read_ += n;
    out.values.resize(static_cast<std::size_t>(n));
    if (n > 0 &&
        H5Dread(dataset, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, out.values.data()) < 0) {
      return DataLossError(file_ + ": " + where + ": cannot read the data (" + Hdf5Error() + ")");
    }
    return out;
  }

  StatusOr<std::optional<Array>> OptionalNumeric(hid_t group, const std::string& name,
                                                 const std::string& where) {
    ASSIGN_OR_RETURN(Hid dataset, Open(group, name, where, H5I_DATASET));
    if (!dataset.ok()) return std::optional<Array>();
    ASSIGN_OR_RETURN(Array a, Numeric(dataset.get(), where + "/" + name));
    return std::optional<Array>(std::move(a));
  }

  StatusOr<Array> RequireNumeric(hid_t group, const std::string& name, const std::string& where) {
    ASSIGN_OR_RETURN(Hid dataset, Require(group, name, where, H5I_DATASET));
    return Numeric(dataset.get(), where + "/" + name);
  }

  // A string dataset of any shape (variable or fixed length, ASCII or UTF-8).
  StatusOr<std::vector<std::string>> Strings(hid_t dataset, const std::string& where,
                                             std::vector<std::int64_t>* shape_out) const {
    Hid type(H5Dget_type(dataset), H5Tclose);
    if (!type.ok()) return Error(where, "cannot read the datatype (" + Hdf5Error() + ")");
    if (H5Tget_class(type.get()) != H5T_STRING) return Error(where, "is not a string dataset");
    ASSIGN_OR_RETURN(std::vector<std::int64_t> shape, Dims(dataset, where, kMaxStrings));
    std::int64_t n = 1;
    for (std::int64_t d : shape) n *= d;
    if (shape_out != nullptr) *shape_out = shape;
    std::vector<std::string> out;
    if (n == 0) return out;
    const H5T_cset_t cset = H5Tget_cset(type.get());
    if (cset != H5T_CSET_ASCII && cset != H5T_CSET_UTF8) {
      return Error(where, "has an unknown character set");
    }
    Hid memtype(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!memtype.ok() || H5Tset_cset(memtype.get(), cset) < 0) {
      return Error(where, "cannot make a string type (" + Hdf5Error() + ")");
    }
    const htri_t variable = H5Tis_variable_str(type.get());
    if (variable < 0) return Error(where, "cannot read the string type (" + Hdf5Error() + ")");
    if (variable > 0) {
      if (H5Tset_size(memtype.get(), H5T_VARIABLE) < 0) {
        return Error(where, "cannot make a string type (" + Hdf5Error() + ")");
      }
      std::vector<char*> pointers(static_cast<std::size_t>(n), nullptr);
      const herr_t read =
          H5Dread(dataset, memtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, pointers.data());
      Status status = read < 0 ? DataLossError(file_ + ": " + where +
                                               ": cannot read the strings (" + Hdf5Error() + ")")
                               : OkStatus();
      for (std::size_t i = 0; status.ok() && i < pointers.size(); ++i) {
        if (pointers[i] == nullptr) {
          out.emplace_back();
          continue;
        }
        const std::size_t len = strnlen(pointers[i], kMaxStringLength + 1);
        if (len > kMaxStringLength) {
          status = Error(where, "string " + std::to_string(i) + " is longer than " +
                                    std::to_string(kMaxStringLength) + " bytes");
          break;
        }
        out.emplace_back(pointers[i], len);
      }
      Hid space(H5Dget_space(dataset), H5Sclose);
      if (space.ok()) H5Dvlen_reclaim(memtype.get(), space.get(), H5P_DEFAULT, pointers.data());
      H5Eclear2(H5E_DEFAULT);
      RETURN_IF_ERROR(status);
      return out;
    }
    const std::size_t size = H5Tget_size(type.get());
    if (size == 0 || size > kMaxStringLength) {
      return Error(where, "has fixed-length strings of " + std::to_string(size) +
                              " bytes, expected 1.." + std::to_string(kMaxStringLength));
    }
    if (static_cast<std::uint64_t>(n) * size > static_cast<std::uint64_t>(kMaxElementsPerDataset)) {
      return Error(where, "holds too many string bytes");
    }
    if (H5Tset_size(memtype.get(), size) < 0 || H5Tset_strpad(memtype.get(), H5T_STR_NULLPAD) < 0) {
      return Error(where, "cannot make a string type (" + Hdf5Error() + ")");
    }
    const bool space_padded = H5Tget_strpad(type.get()) == H5T_STR_SPACEPAD;
    std::vector<char> buffer(static_cast<std::size_t>(n) * size, '\0');
    if (H5Dread(dataset, memtype.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, buffer.data()) < 0) {
      return DataLossError(file_ + ": " + where + ": cannot read the strings (" + Hdf5Error() +
                           ")");
    }
    for (std::int64_t i = 0; i < n; ++i) {
      const char* s = buffer.data() + static_cast<std::size_t>(i) * size;
      std::string text(s, strnlen(s, size));
      if (space_padded) {
        while (!text.empty() && text.back() == ' ') text.pop_back();
      }
      out.push_back(std::move(text));
    }
    return out;
  }

  // A scalar string (a 1-element array is accepted too).
  StatusOr<std::string> ScalarString(hid_t group, const std::string& name,
                                     const std::string& where) const {
    ASSIGN_OR_RETURN(Hid dataset, Require(group, name, where, H5I_DATASET));
    std::vector<std::int64_t> shape;
    ASSIGN_OR_RETURN(std::vector<std::string> strings,
                     Strings(dataset.get(), where + "/" + name, &shape));
    if (strings.size() != 1) {
      return Error(where + "/" + name,
                   "holds " + std::to_string(strings.size()) + " strings, expected one");
    }
    return strings[0];
  }

  // Names of a group's members in name order, bounded.
  StatusOr<std::vector<std::string>> Members(hid_t group, const std::string& where,
                                             int budget) const {
    H5G_info_t info;
    if (H5Gget_info(group, &info) < 0) {
      return Error(where, "cannot list the group (" + Hdf5Error() + ")");
    }
    if (info.nlinks > static_cast<hsize_t>(budget)) {
      return ResourceExhaustedError(file_ + ": " + where + ": holds " +
                                    std::to_string(info.nlinks) + " members, over the limit of " +
                                    std::to_string(budget) + " nodes");
    }
    std::vector<std::string> names;
    for (hsize_t i = 0; i < info.nlinks; ++i) {
      const ssize_t len =
          H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, nullptr, 0, H5P_DEFAULT);
      if (len < 0)
        return Error(where, "cannot read member " + std::to_string(i) + " (" + Hdf5Error() + ")");
      if (len == 0 || static_cast<std::size_t>(len) > kMaxNameLength) {
        return Error(where, "member " + std::to_string(i) + " has a name of " +
                                std::to_string(len) + " bytes, expected 1.." +
                                std::to_string(kMaxNameLength));
      }
      std::string name(static_cast<std::size_t>(len) + 1, '\0');
      if (H5Lget_name_by_idx(group, ".", H5_INDEX_NAME, H5_ITER_INC, i, name.data(), name.size(),
                             H5P_DEFAULT) < 0) {
        return Error(where, "cannot read member " + std::to_string(i) + " (" + Hdf5Error() + ")");
      }
      name.resize(static_cast<std::size_t>(len));
      if (name.find('\0') != std::string::npos) return Error(where, "a member name holds a NUL");
      names.push_back(std::move(name));
    }
    return names;
  }

  const std::string& file() const { return file_; }

 private:
  std::string file_;
  std::int64_t elements_read_ = 0;
};

// A node as read, before the graph is resolved.
struct RawGraph;
struct RawNode {
  std::string name;
  std::string path;  // HDF5 path, for messages
  std::string type;
  std::map<std::string, Array> params;
  std::unique_ptr<RawGraph> graph;  // type NIRGraph
};
struct RawGraph {
  std::vector<RawNode> nodes;
  std::vector<std::pair<std::string, std::string>> edges;
  const RawNode* Find(const std::string& name) const {
    for (const RawNode& n : nodes) {
      if (n.name == name) return &n;
    }
    return nullptr;
  }
};

bool IsNeuronType(const std::string& t) { return t == "CubaLIF" || t == "LIF" || t == "IF"; }

std::string Lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

class GraphReader {
 public:
  explicit GraphReader(Reader& reader) : r_(reader) {}

  Status ReadNode(hid_t group, RawNode* node, int depth) {
    const std::string& where = node->path;
    ASSIGN_OR_RETURN(node->type, r_.ScalarString(group, "type", where));
    const std::string& type = node->type;
    if (type == "NIRGraph") {
      if (depth >= kMaxDepth) {
        return r_.Error(where,
                        "subgraphs nest deeper than " + std::to_string(kMaxDepth) + " levels");
      }
      node->graph = std::make_unique<RawGraph>();
      return ReadGraph(group, where, node->graph.get(), depth + 1);
    }
    auto numeric = [&](const char* name) -> Status {
      ASSIGN_OR_RETURN(Array a, r_.RequireNumeric(group, name, where));
      node->params[name] = std::move(a);
      return OkStatus();
    };
    auto optional = [&](const char* name) -> Status {
      ASSIGN_OR_RETURN(std::optional<Array> a, r_.OptionalNumeric(group, name, where));
      if (a.has_value()) node->params[name] = std::move(*a);
      return OkStatus();
    };
    if (type == "Input" || type == "Output") {
      // NIR writes `shape`; `input_type/input` (`output_type/output`) holds
      // the same and is the fallback.
      RETURN_IF_ERROR(optional("shape"));
      if (node->params.count("shape") == 0) {
        const std::string sub = type == "Input" ? "input_type" : "output_type";
        ASSIGN_OR_RETURN(Hid types, r_.Open(group, sub, where, H5I_GROUP));
        if (types.ok()) {
          ASSIGN_OR_RETURN(std::optional<Array> a,
                           r_.OptionalNumeric(types.get(), type == "Input" ? "input" : "output",
                                              where + "/" + sub));
          if (a.has_value()) node->params["shape"] = std::move(*a);
        }
      }
      if (type == "Input" && node->params.count("shape") == 0) {
        return r_.Error(where, "Input node has no 'shape' dataset");
      }
      return OkStatus();
    }
    if (type == "Affine") {
      RETURN_IF_ERROR(numeric("weight"));
      return numeric("bias");
    }
    if (type == "Linear") return numeric("weight");
    if (type == "Scale") return numeric("scale");
    if (IsNeuronType(type)) {
      if (type == "CubaLIF") {
        for (const char* p : {"tau_syn", "tau_mem", "r", "v_leak", "v_threshold"}) {
          RETURN_IF_ERROR(numeric(p));
        }
        RETURN_IF_ERROR(optional("w_in"));
      } else if (type == "LIF") {
        for (const char* p : {"tau", "r", "v_leak", "v_threshold"}) RETURN_IF_ERROR(numeric(p));
      } else {
        for (const char* p : {"r", "v_threshold"}) RETURN_IF_ERROR(numeric(p));
      }
      RETURN_IF_ERROR(optional("v_reset"));
      return CheckResetMechanism(group, *node);
    }
    return UnimplementedError(r_.file() + ": node '" + node->name + "' (" + where + ") has type '" +
                              type.substr(0, 64) +
                              "', which has no counterpart in the SDDPG network; supported: " +
                              std::string(NirSupportedNodeTypes()));
  }

 private:
  // NIR's neurons reset to v_reset; an exporter that reset by subtraction can
  // only say so in an extra string field or in metadata. Read both places.
  Status CheckResetMechanism(hid_t group, const RawNode& node) {
    for (const char* container : {"", "metadata"}) {
      Hid sub;
      hid_t where_id = group;
      std::string where = node.path;
      if (*container != '\0') {
        ASSIGN_OR_RETURN(sub, r_.Open(group, container, node.path, H5I_GROUP));
        if (!sub.ok()) continue;
        where_id = sub.get();
        where += std::string("/") + container;
      }
      for (const char* key : {"reset_mechanism", "reset_method", "reset"}) {
        ASSIGN_OR_RETURN(Hid dataset, r_.Open(where_id, key, where, H5I_DATASET));
        if (!dataset.ok()) continue;
        Hid type(H5Dget_type(dataset.get()), H5Tclose);
        if (!type.ok() || H5Tget_class(type.get()) != H5T_STRING) continue;
        ASSIGN_OR_RETURN(std::vector<std::string> values,
                         r_.Strings(dataset.get(), where + "/" + key, nullptr));
        for (const std::string& v : values) {
          const std::string lower = Lower(v);
          if (lower.find("sub") != std::string::npos || lower == "soft") {
            return UnimplementedError(
                r_.file() + ": node '" + node.name + "' (" + node.type + "): " + where + "/" + key +
                " = '" + v.substr(0, 64) +
                "': reset by subtraction is not representable; the SDDPG neuron resets v to 0 "
                "after a spike (hard reset)");
          }
        }
      }
    }
    return OkStatus();
  }

  Status ReadGraph(hid_t group, const std::string& where, RawGraph* graph, int depth) {
    ASSIGN_OR_RETURN(Hid nodes, r_.Require(group, "nodes", where, H5I_GROUP));
    ASSIGN_OR_RETURN(const std::vector<std::string> names,
                     r_.Members(nodes.get(), where + "/nodes", kMaxNodesTotal - nodes_seen_));
    for (const std::string& name : names) {
      if (++nodes_seen_ > kMaxNodesTotal) {
        return ResourceExhaustedError(r_.file() + ": more than " + std::to_string(kMaxNodesTotal) +
                                      " nodes (the limit)");
      }
      RawNode node;
      node.name = name;
      node.path = where + "/nodes/" + name;
      ASSIGN_OR_RETURN(Hid child, r_.Require(nodes.get(), name, where + "/nodes", H5I_GROUP));
      RETURN_IF_ERROR(ReadNode(child.get(), &node, depth));
      graph->nodes.push_back(std::move(node));
    }
    ASSIGN_OR_RETURN(Hid edges, r_.Require(group, "edges", where, H5I_DATASET));
    Hid type(H5Dget_type(edges.get()), H5Tclose);
    if (type.ok() && H5Tget_class(type.get()) != H5T_STRING) {
      // h5py stores an empty edge list as an empty float array.
      ASSIGN_OR_RETURN(const Array empty, r_.Numeric(edges.get(), where + "/edges"));
      if (empty.size() == 0) return OkStatus();
      return r_.Error(where + "/edges", "is numeric, expected (source, target) strings");
    }
    std::vector<std::int64_t> shape;
    ASSIGN_OR_RETURN(const std::vector<std::string> ends,
                     r_.Strings(edges.get(), where + "/edges", &shape));
    if (ends.empty()) return OkStatus();
    if (shape.size() != 2 || shape[1] != 2) {
      return r_.Error(where + "/edges", "has shape " + ShapeText(shape) +
                                            ", expected (E, 2) rows of (source, target)");
    }
    if (ends.size() / 2 > kMaxEdges) return r_.Error(where + "/edges", "holds too many edges");
    for (std::size_t e = 0; e < ends.size(); e += 2) {
      graph->edges.emplace_back(ends[e], ends[e + 1]);
    }
    return OkStatus();
  }

  Reader& r_;
  int nodes_seen_ = 0;
};

// ------------------------------------------------- graph -> layer chain

enum class Kind { kInput, kOutput, kPass, kSynapse, kNeuron };

struct FlatNode {
  std::string name;  // qualified: "lif1.w_rec"
  Kind kind = Kind::kPass;
  const RawNode* raw = nullptr;
};

class Flattener {
 public:
  explicit Flattener(const std::string& file) : file_(file) {}

  Status Error(const std::string& what) const { return InvalidArgumentError(file_ + ": " + what); }

  Status Add(const RawGraph& graph, const std::string& prefix, bool top) {
    for (const RawNode& node : graph.nodes) {
      const std::string qualified = prefix + node.name;
      if (node.graph != nullptr) {
        RETURN_IF_ERROR(Add(*node.graph, qualified + ".", false));
        continue;
      }
      if (index_.count(qualified) != 0) {
        return Error("two nodes are both named '" + qualified.substr(0, 64) +
                     "' once subgraph names are prefixed");
      }
      FlatNode flat;
      flat.name = qualified;
      flat.raw = &node;
      if (node.type == "Input") {
        flat.kind = top ? Kind::kInput : Kind::kPass;
      } else if (node.type == "Output") {
        flat.kind = top ? Kind::kOutput : Kind::kPass;
      } else {
        flat.kind = IsNeuronType(node.type) ? Kind::kNeuron : Kind::kSynapse;
      }
      index_[qualified] = static_cast<int>(nodes.size());
      nodes.push_back(std::move(flat));
    }
    for (const auto& [from, to] : graph.edges) {
      const std::string edge =
          "edge (" + from.substr(0, 64) + " -> " + to.substr(0, 64) + ")" +
          (prefix.empty() ? "" : " of subgraph '" + prefix.substr(0, prefix.size() - 1) + "'");
      ASSIGN_OR_RETURN(const int a, Resolve(graph, prefix, from, true, edge));
      ASSIGN_OR_RETURN(const int b, Resolve(graph, prefix, to, false, edge));
      if (edges.size() >= kMaxEdges)
        return Error("more than " + std::to_string(kMaxEdges) + " edges");
      edges.emplace_back(a, b);
    }
    return OkStatus();
  }

  std::vector<FlatNode> nodes;
  std::vector<std::pair<int, int>> edges;

 private:
  // A subgraph used as an edge end stands for its single Input (as a
  // target) or its single Output (as a source); "sub.node" names a node
  // inside it.
  StatusOr<int> Resolve(const RawGraph& graph, const std::string& prefix, const std::string& name,
                        bool as_source, const std::string& edge) const {
    const RawNode* node = graph.Find(name);
    if (node != nullptr) {
      if (node->graph == nullptr) return index_.at(prefix + name);
      const char* io = as_source ? "Output" : "Input";
      const RawNode* port = nullptr;
      int count = 0;
      for (const RawNode& n : node->graph->nodes) {
        if (n.type == io) {
          port = &n;
          ++count;
        }
      }
      if (count != 1) {
        return Error(edge + ": subgraph '" + prefix + name + "' has " + std::to_string(count) +
                     " " + io + " nodes, expected exactly one to connect through");
      }
      return index_.at(prefix + name + "." + port->name);
    }
    const std::size_t dot = name.find('.');
    if (dot != std::string::npos) {
      const RawNode* sub = graph.Find(name.substr(0, dot));
      if (sub != nullptr && sub->graph != nullptr) {
        return Resolve(*sub->graph, prefix + name.substr(0, dot + 1), name.substr(dot + 1),
                       as_source, edge);
      }
    }
    return Error(edge + ": there is no node named '" + name.substr(0, 64) + "'");
  }

  std::string file_;
  std::map<std::string, int> index_;
};

// One weighted connection into a neuron node: source (a neuron node or the
// Input) through a chain of synapse nodes.
struct Connection {
  int source = -1;
  std::vector<int> chain;  // synapse nodes, source side first
  int rows = 0, cols = 0;
  std::vector<double> matrix;  // rows x cols
  std::vector<double> bias;    // rows
  bool float32 = true;         // every value came from float32 data unchanged
  std::string Describe(const std::vector<FlatNode>& nodes) const {
    std::string out = "'" + nodes[source].name + "'";
    for (int c : chain) out += " -> '" + nodes[c].name + "'";
    return out;
  }
};

std::int64_t ShapeProduct(const Array& shape) {
  std::int64_t n = 1;
  for (double d : shape.values) {
    if (!(d >= 1 && d <= static_cast<double>(kMaxElementsPerDataset))) return -1;
    n *= static_cast<std::int64_t>(d);
    if (n > kMaxElementsPerDataset) return -1;
  }
  return n;
}

class ChainBuilder {
 public:
  ChainBuilder(const std::string& file, const NirImportOptions& options, Flattener& flat)
      : file_(file), options_(options), nodes_(flat.nodes), edges_(flat.edges) {}

  StatusOr<ir::SanModel> Build(const std::string& version) {
    RETURN_IF_ERROR(EliminatePassNodes());
    const int n = static_cast<int>(nodes_.size());
    preds_.assign(n, {});
    succs_.assign(n, {});
    for (const auto& [a, b] : edges_) {
      succs_[a].push_back(b);
      preds_[b].push_back(a);
    }
    int input = -1, output = -1;
    std::vector<int> neurons;
    for (int i = 0; i < n; ++i) {
      if (!alive_[i]) continue;
      switch (nodes_[i].kind) {
        case Kind::kInput:
          if (input >= 0) {
            return Unsupported("the graph has several Input nodes ('" + nodes_[input].name +
                               "', '" + nodes_[i].name +
                               "'); the SDDPG network reads one input vector");
          }
          input = i;
          break;
        case Kind::kOutput:
          if (output >= 0) {
            return Unsupported("the graph has several Output nodes ('" + nodes_[output].name +
                               "', '" + nodes_[i].name +
                               "'); the SDDPG network has one output layer");
          }
          output = i;
          break;
        case Kind::kNeuron:
          neurons.push_back(i);
          break;
        default:
          break;
      }
    }
    if (input < 0) return Invalid("the graph has no Input node");
    if (output < 0) return Invalid("the graph has no Output node");
    if (neurons.empty()) {
      return Unsupported("the graph has no neuron node (CubaLIF, LIF or IF)");
    }
    if (!preds_[input].empty())
      return Invalid("Input node '" + nodes_[input].name + "' has an incoming edge");
    if (!succs_[output].empty())
      return Invalid("Output node '" + nodes_[output].name + "' has an outgoing edge");
    for (int i = 0; i < n; ++i) {
      if (!alive_[i] || nodes_[i].kind != Kind::kSynapse) continue;
      if (preds_[i].size() != 1) {
        return Unsupported("node '" + nodes_[i].name + "' (" + nodes_[i].raw->type + ") has " +
                           std::to_string(preds_[i].size()) +
                           " inputs; a synapse node must read exactly one node");
      }
      if (succs_[i].empty()) {
        return Invalid("node '" + nodes_[i].name + "' (" + nodes_[i].raw->type + ") feeds nothing");
      }
    }
    const Array& input_shape = nodes_[input].raw->params.at("shape");
    const std::int64_t num_inputs = ShapeProduct(input_shape);
    if (num_inputs < 1) {
      return Invalid("Input node '" + nodes_[input].name + "' has shape values that are not " +
                     "positive integers within the limit");
    }
    sizes_.assign(n, 0);
    sizes_[input] = num_inputs;
    for (int i : neurons) {
      ASSIGN_OR_RETURN(sizes_[i], NeuronSize(i));
    }

    // Every connection into every neuron node.
    std::map<int, std::vector<Connection>> into;
    for (int neuron : neurons) {
      for (int p : preds_[neuron]) {
        ASSIGN_OR_RETURN(Connection c, Trace(p, neuron));
        into[neuron].push_back(std::move(c));
      }
    }

    // The chain: Input -> N0 -> N1 -> ...
    std::vector<int> order;
    std::set<int> placed;
    int previous = input;
    for (;;) {
      std::vector<int> next;
      for (int neuron : neurons) {
        if (neuron == previous) continue;
        for (const Connection& c : into[neuron]) {
          if (c.source == previous) {
            next.push_back(neuron);
            break;
          }
        }
      }
      if (next.empty()) break;
      if (next.size() > 1) {
        // A layer that also reads other layers (a skip connection) is not
        // the next one; it gets its own error when its turn comes.
        std::vector<int> plain;
        for (int candidate : next) {
          bool only_previous = true;
          for (const Connection& c : into[candidate]) {
            only_previous = only_previous && (c.source == previous || c.source == candidate);
          }
          if (only_previous) plain.push_back(candidate);
        }
        if (plain.size() == 1) next = plain;
      }
      if (next.size() > 1) {
        return Unsupported("node '" + nodes_[previous].name + "' feeds " +
                           std::to_string(next.size()) + " layers ('" + nodes_[next[0]].name +
                           "', '" + nodes_[next[1]].name +
                           "'); sddpgc maps a chain of layers, each read by the next");
      }
      if (placed.count(next[0]) != 0) {
        return Unsupported("layer '" + nodes_[previous].name + "' feeds the earlier layer '" +
                           nodes_[next[0]].name + "'; only a layer's own recurrence can feed back");
      }
      placed.insert(next[0]);
      order.push_back(next[0]);
      previous = next[0];
    }
    if (order.empty()) {
      return Unsupported("no neuron node reads the Input '" + nodes_[input].name +
                         "' (through synapse nodes)");
    }
    for (int neuron : neurons) {
      if (placed.count(neuron) == 0) {
        return Unsupported("node '" + nodes_[neuron].name + "' (" + nodes_[neuron].raw->type +
                           ") is not on the chain of layers from the Input '" + nodes_[input].name +
                           "'");
      }
    }
    if (preds_[output].size() != 1) {
      return Invalid("Output node '" + nodes_[output].name + "' has " +
                     std::to_string(preds_[output].size()) + " inputs, expected one");
    }
    const int last = order.back();
    const int feeds_output = preds_[output][0];
    if (feeds_output != last) {
      const FlatNode& f = nodes_[feeds_output];
      return Unsupported("Output node '" + nodes_[output].name + "' reads '" + f.name + "' (" +
                         (f.raw != nullptr ? f.raw->type : "Input") +
                         "), expected the last layer '" + nodes_[last].name +
                         "'; the SDDPG network's outputs are the spike counts of its last layer");
    }

    ir::SanModel model;
    model.timesteps = options_.timesteps;
    model.num_inputs = static_cast<int>(num_inputs);
    model.provenance.format = "nir-hdf5";
    model.provenance.source_files = {file_};
    model.provenance.conversions.push_back(
        "NIR " + version.substr(0, 32) + " graph discretised with dt = " + Num(options_.dt_s) +
        " s (--nir-dt; NIR stores no time step), forward Euler, current before voltage");
    if (deduplicated_ > 0) {
      model.provenance.conversions.push_back("dropped " + std::to_string(deduplicated_) +
                                             " duplicate edge(s)");
    }
    int prev = input;
    for (std::size_t k = 0; k < order.size(); ++k) {
      const int neuron = order[k];
      const Connection* forward = nullptr;
      const Connection* recurrent = nullptr;
      for (const Connection& c : into[neuron]) {
        if (c.source == prev) {
          if (forward != nullptr) {
            return Unsupported("node '" + nodes_[neuron].name + "' reads '" + nodes_[prev].name +
                               "' through two paths (" + forward->Describe(nodes_) + " and " +
                               c.Describe(nodes_) + "); expected one");
          }
          forward = &c;
        } else if (c.source == neuron) {
          if (recurrent != nullptr) {
            return Unsupported("node '" + nodes_[neuron].name +
                               "' has two recurrent paths; expected at most one");
          }
          recurrent = &c;
        } else {
          return Unsupported("node '" + nodes_[neuron].name + "' receives input from '" +
                             nodes_[c.source].name + "' (" + c.Describe(nodes_) +
                             "); only the previous layer '" + nodes_[prev].name +
                             "' and the layer itself (recurrence) can feed a layer");
        }
      }
      ASSIGN_OR_RETURN(ir::SanLayer layer,
                       MakeLayer(k, neuron, *forward, recurrent, &model.provenance));
      model.layers.push_back(std::move(layer));
      prev = neuron;
    }
    Status valid = model.Validate();
    if (!valid.ok()) return valid.WithContext(file_);
    return model;
  }

 private:
  Status Invalid(const std::string& what) const {
    return InvalidArgumentError(file_ + ": " + what);
  }
  Status Unsupported(const std::string& what) const {
    return UnimplementedError(file_ + ": " + what);
  }

  // Subgraph Input/Output nodes are identities: a -> pass -> b becomes a -> b.
  Status EliminatePassNodes() {
    const int n = static_cast<int>(nodes_.size());
    alive_.assign(n, true);
    std::set<std::pair<int, int>> set(edges_.begin(), edges_.end());
    deduplicated_ = static_cast<int>(edges_.size() - set.size());
    for (int p = 0; p < n; ++p) {
      if (nodes_[p].kind != Kind::kPass) continue;
      std::vector<int> in, out;
      for (const auto& [a, b] : set) {
        if (b == p && a != p) in.push_back(a);
        if (a == p && b != p) out.push_back(b);
      }
      for (auto it = set.begin(); it != set.end();) {
        it = (it->first == p || it->second == p) ? set.erase(it) : std::next(it);
      }
      for (int a : in) {
        for (int b : out) {
          set.insert({a, b});
          if (set.size() > kMaxEdges)
            return Invalid("more than " + std::to_string(kMaxEdges) + " edges");
        }
      }
      alive_[p] = false;
    }
    edges_.assign(set.begin(), set.end());
    return OkStatus();
  }

  const Array& Param(int node, const std::string& name) const {
    return nodes_[node].raw->params.at(name);
  }

  // The neuron count: the length of v_threshold, which every parameter of
  // the node must share.
  StatusOr<std::int64_t> NeuronSize(int node) const {
    const RawNode& raw = *nodes_[node].raw;
    const Array& vth = raw.params.at("v_threshold");
    if (vth.shape.size() > 1) {
      return Invalid("node '" + nodes_[node].name + "': v_threshold has shape " +
                     ShapeText(vth.shape) + ", expected one value per neuron (N,)");
    }
    const std::int64_t size = vth.size();
    if (size < 1) return Invalid("node '" + nodes_[node].name + "': v_threshold is empty");
    for (const auto& [name, a] : raw.params) {
      if (a.shape.size() > 1 || a.size() != size) {
        return Invalid("node '" + nodes_[node].name + "' (" + raw.type + "): " + name +
                       " has shape " + ShapeText(a.shape) + " but v_threshold has " +
                       ShapeText(vth.shape) + "; every parameter must have one value per neuron");
      }
    }
    return size;
  }

  // Walks back from `first` (a predecessor of `neuron`) through synapse
  // nodes to a neuron node or the Input, composing the synapses.
  StatusOr<Connection> Trace(int first, int neuron) const {
    Connection c;
    int cur = first;
    for (std::size_t steps = 0; nodes_[cur].kind == Kind::kSynapse; ++steps) {
      if (steps > nodes_.size()) {
        return Unsupported("the synapse nodes before '" + nodes_[neuron].name +
                           "' form a cycle without a neuron");
      }
      c.chain.push_back(cur);
      cur = preds_[cur][0];
    }
    if (nodes_[cur].kind == Kind::kOutput) {
      return Invalid("Output node '" + nodes_[cur].name + "' feeds '" + nodes_[neuron].name + "'");
    }
    std::reverse(c.chain.begin(), c.chain.end());
    c.source = cur;
    // Compose: an optional column scale (Scale nodes before the matrix), one
    // Affine or Linear, then row scales (Scale nodes after it).
    std::int64_t dim = sizes_[cur];
    std::string feeding = nodes_[cur].name;
    std::vector<double> col_scale(static_cast<std::size_t>(dim), 1.0);
    bool have_matrix = false;
    std::string matrix_node;
    for (int s : c.chain) {
      const RawNode& raw = *nodes_[s].raw;
      const std::string who = "node '" + nodes_[s].name + "' (" + raw.type + ")";
      if (raw.type == "Scale") {
        const Array& scale = raw.params.at("scale");
        if (scale.shape.size() > 1 || scale.size() != dim) {
          return Invalid(who + ": scale has shape " + ShapeText(scale.shape) +
                         " but its input has " + std::to_string(dim) + " values");
        }
        c.float32 = c.float32 && scale.float32;
        for (std::int64_t i = 0; i < dim; ++i) {
          const double s_i = scale.values[static_cast<std::size_t>(i)];
          if (!have_matrix) {
            col_scale[static_cast<std::size_t>(i)] *= s_i;
          } else {
            for (int j = 0; j < c.cols; ++j)
              c.matrix[static_cast<std::size_t>(i) * c.cols + j] *= s_i;
            c.bias[static_cast<std::size_t>(i)] *= s_i;
          }
          if (s_i != 1.0) c.float32 = false;
        }
        feeding = nodes_[s].name;
        continue;
      }
      if (have_matrix) {
        return Unsupported(who + " follows '" + matrix_node + "' on the path into '" +
                           nodes_[neuron].name +
                           "'; sddpgc maps one Affine or Linear per connection");
      }
      const Array& weight = raw.params.at("weight");
      if (weight.shape.size() != 2) {
        return Invalid(who + ": weight has shape " + ShapeText(weight.shape) +
                       ", expected (out, in)");
      }
      if (weight.shape[1] != dim) {
        return Invalid(who + ": weight has shape " + ShapeText(weight.shape) + ", so it takes " +
                       std::to_string(weight.shape[1]) + " inputs, but '" + feeding + "' gives " +
                       std::to_string(dim));
      }
      c.rows = static_cast<int>(weight.shape[0]);
      c.cols = static_cast<int>(dim);
      c.matrix = weight.values;
      c.float32 = c.float32 && weight.float32;
      for (int i = 0; i < c.rows; ++i) {
        for (int j = 0; j < c.cols; ++j) {
          if (col_scale[static_cast<std::size_t>(j)] != 1.0) {
            c.matrix[static_cast<std::size_t>(i) * c.cols + j] *=
                col_scale[static_cast<std::size_t>(j)];
          }
        }
      }
      c.bias.assign(static_cast<std::size_t>(c.rows), 0.0);
      if (raw.type == "Affine") {
        const Array& bias = raw.params.at("bias");
        if (bias.shape.size() != 1 || bias.size() != c.rows) {
          return Invalid(who + ": bias has shape " + ShapeText(bias.shape) + ", expected (" +
                         std::to_string(c.rows) + ",) to match weight " + ShapeText(weight.shape));
        }
        c.bias = bias.values;
        c.float32 = c.float32 && bias.float32;
      }
      have_matrix = true;
      matrix_node = nodes_[s].name;
      dim = c.rows;
      feeding = nodes_[s].name;
    }
    if (!have_matrix) {
      // Spikes straight into the neurons: the identity, times any scales.
      if (dim * dim > kMaxElementsPerDataset) {
        return Unsupported("'" + feeding + "' feeds '" + nodes_[neuron].name +
                           "' without a weight matrix, and its identity matrix of " +
                           std::to_string(dim) + " x " + std::to_string(dim) +
                           " is over the limit of " + std::to_string(kMaxElementsPerDataset) +
                           " weights");
      }
      c.rows = c.cols = static_cast<int>(dim);
      c.matrix.assign(static_cast<std::size_t>(dim * dim), 0.0);
      for (std::int64_t i = 0; i < dim; ++i) {
        c.matrix[static_cast<std::size_t>(i * dim + i)] = col_scale[static_cast<std::size_t>(i)];
      }
      c.bias.assign(static_cast<std::size_t>(dim), 0.0);
    }
    if (c.rows != sizes_[neuron]) {
      return Invalid("'" + (c.chain.empty() ? nodes_[cur].name : nodes_[c.chain.back()].name) +
                     "' gives " + std::to_string(c.rows) + " values but '" + nodes_[neuron].name +
                     "' has " + std::to_string(sizes_[neuron]) + " neurons");
    }
    return c;
  }

  // One value shared by every neuron of the node, or an error naming both.
  StatusOr<double> Uniform(int node, const std::string& name) const {
    const Array& a = Param(node, name);
    const double first = a.values[0];
    for (std::size_t i = 1; i < a.values.size(); ++i) {
      if (!(a.values[i] == first)) {
        return Unsupported("node '" + nodes_[node].name + "' (" + nodes_[node].raw->type +
                           "): " + name + " differs across neurons (" + Num(first) +
                           " at neuron 0, " + Num(a.values[i]) + " at neuron " + std::to_string(i) +
                           "); an SDDPG layer shares one value");
      }
    }
    return first;
  }

  Status RequireZero(int node, const std::string& name, const std::string& why) const {
    const auto it = nodes_[node].raw->params.find(name);
    if (it == nodes_[node].raw->params.end()) return OkStatus();
    for (std::size_t i = 0; i < it->second.values.size(); ++i) {
      if (it->second.values[i] != 0.0) {
        return Unsupported("node '" + nodes_[node].name + "' (" + nodes_[node].raw->type +
                           "): " + name + " = " + Num(it->second.values[i]) + " at neuron " +
                           std::to_string(i) + "; only " + name + " = 0 is supported (" + why +
                           ")");
      }
    }
    return OkStatus();
  }

  // 1 - dt / tau, which must be a decay in [0, 1].
  StatusOr<double> Decay(int node, const std::string& tau_name) const {
    ASSIGN_OR_RETURN(const double tau, Uniform(node, tau_name));
    if (!(tau > 0)) {
      return Unsupported("node '" + nodes_[node].name + "': " + tau_name + " = " + Num(tau) +
                         ", expected a time constant > 0 s");
    }
    const double d = 1.0 - options_.dt_s / tau;
    if (!(d >= 0.0 && d <= 1.0)) {
      return Unsupported("node '" + nodes_[node].name + "': " + tau_name + " = " + Num(tau) +
                         " s is shorter than dt = " + Num(options_.dt_s) +
                         " s, so the decay 1 - dt/" + tau_name + " = " + Num(d) +
                         " is outside [0, 1]; pass the exporter's time step with --nir-dt");
    }
    return d;
  }

  StatusOr<ir::SanLayer> MakeLayer(std::size_t k, int neuron, const Connection& forward,
                                   const Connection* recurrent, ir::Provenance* provenance) const {
    const std::string& type = nodes_[neuron].raw->type;
    const int size = static_cast<int>(sizes_[neuron]);
    ir::SanLayer layer;
    double d_c = 0, d_v = 1;
    std::vector<double> gain(static_cast<std::size_t>(size), 1.0);
    const double dt = options_.dt_s;
    RETURN_IF_ERROR(RequireZero(neuron, "v_reset", "the SDDPG neuron resets v to 0 after a spike"));
    if (type != "IF") {
      RETURN_IF_ERROR(RequireZero(neuron, "v_leak", "the SDDPG neuron decays towards 0"));
    }
    const Array& r = Param(neuron, "r");
    std::string gain_formula;
    if (type == "CubaLIF") {
      ASSIGN_OR_RETURN(d_c, Decay(neuron, "tau_syn"));
      ASSIGN_OR_RETURN(d_v, Decay(neuron, "tau_mem"));
      const double tau_syn = Param(neuron, "tau_syn").values[0];
      const double tau_mem = Param(neuron, "tau_mem").values[0];
      const auto w_in = nodes_[neuron].raw->params.find("w_in");
      for (int n = 0; n < size; ++n) {
        const double w = w_in == nodes_[neuron].raw->params.end() ? 1.0 : w_in->second.values[n];
        gain[n] = (r.values[n] * dt / tau_mem) * (w * dt / tau_syn);
      }
      gain_formula = "(r dt/tau_mem)(w_in dt/tau_syn)";
    } else if (type == "LIF") {
      d_c = 0;
      ASSIGN_OR_RETURN(d_v, Decay(neuron, "tau"));
      const double tau = Param(neuron, "tau").values[0];
      for (int n = 0; n < size; ++n) gain[n] = r.values[n] * dt / tau;
      gain_formula = "r dt/tau";
    } else {  // IF
      d_c = 0;
      d_v = 1;
      for (int n = 0; n < size; ++n) gain[n] = r.values[n];
      gain_formula = "r";
    }
    ASSIGN_OR_RETURN(const double threshold, Uniform(neuron, "v_threshold"));
    if (!(threshold > 0 && std::isfinite(threshold))) {
      return Unsupported("node '" + nodes_[neuron].name + "': v_threshold = " + Num(threshold) +
                         ", expected a finite value > 0");
    }
    bool unit = true;
    double gain_min = gain[0], gain_max = gain[0];
    for (double& g : gain) {
      if (!std::isfinite(g)) {
        return Unsupported("node '" + nodes_[neuron].name + "': the input gain " + gain_formula +
                           " is not finite");
      }
      if (std::fabs(g - 1.0) <= kNirUnitGainTolerance) g = 1.0;
      unit = unit && g == 1.0;
      gain_min = std::min(gain_min, g);
      gain_max = std::max(gain_max, g);
    }

    const std::string last_synapse =
        forward.chain.empty() ? nodes_[neuron].name : nodes_[forward.chain.back()].name;
    layer.dense.name = last_synapse;
    layer.dense.inputs = forward.cols;
    layer.dense.outputs = size;
    layer.dense.weights.resize(static_cast<std::size_t>(size) * forward.cols);
    layer.dense.bias.resize(static_cast<std::size_t>(size));
    for (int n = 0; n < size; ++n) {
      for (int j = 0; j < forward.cols; ++j) {
        const std::size_t at = static_cast<std::size_t>(n) * forward.cols + j;
        layer.dense.weights[at] = ToFloat(gain[n] * forward.matrix[at]);
      }
      double b = forward.bias[n];
      if (recurrent != nullptr) b += recurrent->bias[n];
      layer.dense.bias[n] = ToFloat(gain[n] * b);
    }
    if (recurrent != nullptr) {
      ir::DenseLayer rec;
      rec.name = nodes_[recurrent->chain.empty() ? neuron : recurrent->chain.back()].name;
      rec.inputs = rec.outputs = size;
      rec.weights.resize(static_cast<std::size_t>(size) * size);
      for (int n = 0; n < size; ++n) {
        for (int j = 0; j < size; ++j) {
          const std::size_t at = static_cast<std::size_t>(n) * size + j;
          rec.weights[at] = ToFloat(gain[n] * recurrent->matrix[at]);
        }
      }
      layer.recurrent = std::move(rec);
    }
    layer.neuron.threshold = ToFloat(threshold);
    layer.neuron.current_decay = ToFloat(d_c);
    layer.neuron.voltage_decay = ToFloat(d_v);

    std::string note = "layer " + std::to_string(k) + " ('" + last_synapse + "' -> '" +
                       nodes_[neuron].name + "', " + type + "): d_c = " + Num(d_c) +
                       ", d_v = " + Num(d_v) + ", V_th = " + Num(threshold) + ", input gain " +
                       gain_formula + " = ";
    if (unit) {
      note += "1 (weights and bias unchanged)";
    } else {
      note += (gain_min == gain_max ? Num(gain_min) : Num(gain_min) + ".." + Num(gain_max)) +
              " folded into the weights and bias";
    }
    if (recurrent != nullptr) {
      note += "; recurrent weights from " + recurrent->Describe(nodes_);
      if (!recurrent->chain.empty() && nodes_[recurrent->chain.back()].raw->type == "Affine") {
        note += " (their bias added to the layer's)";
      }
    }
    if (!forward.float32 || (recurrent != nullptr && !recurrent->float32)) {
      note += "; weights rounded to float32";
    }
    provenance->conversions.push_back(std::move(note));
    return layer;
  }

  std::string file_;
  const NirImportOptions& options_;
  std::vector<FlatNode>& nodes_;
  std::vector<std::pair<int, int>>& edges_;
  std::vector<bool> alive_;
  std::vector<std::vector<int>> preds_, succs_;
  std::vector<std::int64_t> sizes_;
  int deduplicated_ = 0;
};

// "0.2.0" -> true; NIR before 0.2 used another layout.
bool VersionAtLeast02(const std::string& version) {
  int major = -1, minor = -1;
  if (std::sscanf(version.c_str(), "%d.%d", &major, &minor) != 2) return false;
  return major > 0 || (major == 0 && minor >= 2);
}

// ------------------------------------------------------------------ writing

class Writer {
 public:
  Status Fail(const std::string& what) const {
    return InternalError("writing NIR: " + what + " (" + Hdf5Error() + ")");
  }

  StatusOr<Hid> Group(hid_t parent, const std::string& name) const {
    Hid g(H5Gcreate2(parent, name.c_str(), H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    if (!g.ok()) return Fail("cannot create group " + name);
    return g;
  }

  // Variable-length UTF-8 strings, as h5py.string_dtype() writes them.
  Status Strings(hid_t parent, const std::string& name, const std::vector<std::string>& values,
                 const std::vector<hsize_t>& dims) const {
    Hid type(H5Tcopy(H5T_C_S1), H5Tclose);
    if (!type.ok() || H5Tset_size(type.get(), H5T_VARIABLE) < 0 ||
        H5Tset_cset(type.get(), H5T_CSET_UTF8) < 0) {
      return Fail("cannot make a string type");
    }
    Hid space(dims.empty() ? H5Screate(H5S_SCALAR)
                           : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
              H5Sclose);
    if (!space.ok()) return Fail("cannot make a dataspace for " + name);
    Hid dataset(H5Dcreate2(parent, name.c_str(), type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT,
                           H5P_DEFAULT),
                H5Dclose);
    if (!dataset.ok()) return Fail("cannot create dataset " + name);
    std::vector<const char*> pointers;
    for (const std::string& v : values) pointers.push_back(v.c_str());
    if (!pointers.empty() &&
        H5Dwrite(dataset.get(), type.get(), H5S_ALL, H5S_ALL, H5P_DEFAULT, pointers.data()) < 0) {
      return Fail("cannot write dataset " + name);
    }
    return OkStatus();
  }

  Status String(hid_t parent, const std::string& name, const std::string& value) const {
    return Strings(parent, name, {value}, {});
  }

  // A numeric array, gzip-compressed as nir.write does by default.
  template <typename T>
  Status Numbers(hid_t parent, const std::string& name, const std::vector<T>& values,
                 const std::vector<hsize_t>& dims, hid_t file_type, hid_t mem_type) const {
    Hid space(dims.empty() ? H5Screate(H5S_SCALAR)
                           : H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr),
              H5Sclose);
    if (!space.ok()) return Fail("cannot make a dataspace for " + name);
    Hid create(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
    if (!create.ok()) return Fail("cannot make dataset properties");
    if (!dims.empty() && !values.empty()) {
      if (H5Pset_chunk(create.get(), static_cast<int>(dims.size()), dims.data()) < 0 ||
          H5Pset_deflate(create.get(), 4) < 0) {
        return Fail("cannot set gzip compression for " + name);
      }
    }
    Hid dataset(H5Dcreate2(parent, name.c_str(), file_type, space.get(), H5P_DEFAULT, create.get(),
                           H5P_DEFAULT),
                H5Dclose);
    if (!dataset.ok()) return Fail("cannot create dataset " + name);
    if (!values.empty() &&
        H5Dwrite(dataset.get(), mem_type, H5S_ALL, H5S_ALL, H5P_DEFAULT, values.data()) < 0) {
      return Fail("cannot write dataset " + name);
    }
    return OkStatus();
  }

  Status Floats(hid_t parent, const std::string& name, const std::vector<float>& v,
                const std::vector<hsize_t>& dims) const {
    return Numbers(parent, name, v, dims, H5T_IEEE_F32LE, H5T_NATIVE_FLOAT);
  }
  Status Doubles(hid_t parent, const std::string& name, const std::vector<double>& v,
                 const std::vector<hsize_t>& dims) const {
    return Numbers(parent, name, v, dims, H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE);
  }
  Status Shape(hid_t parent, const std::string& name, std::int64_t n) const {
    return Numbers(parent, name, std::vector<std::int64_t>{n}, {1}, H5T_STD_I64LE,
                   H5T_NATIVE_INT64);
  }

  // input_type/input and output_type/output, which nir.read's type check needs.
  Status Types(hid_t node, std::int64_t in, std::int64_t out, const char* in_key = "input",
               const char* out_key = "output") const {
    if (in > 0) {
      ASSIGN_OR_RETURN(Hid g, Group(node, "input_type"));
      RETURN_IF_ERROR(Shape(g.get(), in_key, in));
    }
    if (out > 0) {
      ASSIGN_OR_RETURN(Hid g, Group(node, "output_type"));
      RETURN_IF_ERROR(Shape(g.get(), out_key, out));
    }
    return OkStatus();
  }

  Status InputNode(hid_t nodes, const std::string& name, std::int64_t n) const {
    ASSIGN_OR_RETURN(Hid g, Group(nodes, name));
    RETURN_IF_ERROR(String(g.get(), "type", "Input"));
    RETURN_IF_ERROR(Shape(g.get(), "shape", n));
    return Types(g.get(), n, 0);
  }
  Status OutputNode(hid_t nodes, const std::string& name, std::int64_t n) const {
    ASSIGN_OR_RETURN(Hid g, Group(nodes, name));
    RETURN_IF_ERROR(String(g.get(), "type", "Output"));
    RETURN_IF_ERROR(Shape(g.get(), "shape", n));
    return Types(g.get(), 0, n);
  }

  Status Edges(hid_t graph, const std::vector<std::pair<std::string, std::string>>& edges) const {
    std::vector<std::string> flat;
    for (const auto& [a, b] : edges) {
      flat.push_back(a);
      flat.push_back(b);
    }
    return Strings(graph, "edges", flat, {static_cast<hsize_t>(edges.size()), 2});
  }

  // snnTorch's Synaptic export: tau = dt / (1 - d), r = tau_mem / dt,
  // w_in = tau_syn / dt, v_leak = v_reset = 0.
  Status CubaLif(hid_t nodes, const std::string& name, const ir::SanLayer& layer, double dt) const {
    const int n = layer.dense.outputs;
    const double tau_syn = dt / (1.0 - static_cast<double>(layer.neuron.current_decay));
    const double tau_mem = dt / (1.0 - static_cast<double>(layer.neuron.voltage_decay));
    const std::vector<hsize_t> dims = {static_cast<hsize_t>(n)};
    auto fill = [n](double v) { return std::vector<double>(static_cast<std::size_t>(n), v); };
    ASSIGN_OR_RETURN(Hid g, Group(nodes, name));
    RETURN_IF_ERROR(String(g.get(), "type", "CubaLIF"));
    RETURN_IF_ERROR(Doubles(g.get(), "tau_syn", fill(tau_syn), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "tau_mem", fill(tau_mem), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "r", fill(tau_mem / dt), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "v_leak", fill(0.0), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "v_threshold", fill(layer.neuron.threshold), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "v_reset", fill(0.0), dims));
    RETURN_IF_ERROR(Doubles(g.get(), "w_in", fill(tau_syn / dt), dims));
    return Types(g.get(), n, n);
  }

  Status Matrix(hid_t nodes, const std::string& name, const ir::DenseLayer& dense,
                bool with_bias) const {
    ASSIGN_OR_RETURN(Hid g, Group(nodes, name));
    RETURN_IF_ERROR(String(g.get(), "type", with_bias ? "Affine" : "Linear"));
    RETURN_IF_ERROR(
        Floats(g.get(), "weight", dense.weights,
               {static_cast<hsize_t>(dense.outputs), static_cast<hsize_t>(dense.inputs)}));
    if (with_bias) {
      RETURN_IF_ERROR(Floats(g.get(), "bias", dense.bias, {static_cast<hsize_t>(dense.outputs)}));
    }
    return Types(g.get(), dense.inputs, dense.outputs);
  }
};

bool SafeNodeName(const std::string& s) {
  if (s.empty() || s.size() > 64) return false;
  for (char c : s) {
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-')) return false;
  }
  return true;
}

}  // namespace

std::string_view NirSupportedNodeTypes() {
  return "Input, Output, Affine, Linear, Scale, CubaLIF, LIF, IF, NIRGraph (subgraphs)";
}

StatusOr<ir::SanModel> ParseNirModel(std::span<const std::uint8_t> file_bytes,
                                     const std::string& name, const NirImportOptions& options) {
  if (!(options.dt_s > 0 && std::isfinite(options.dt_s))) {
    return InvalidArgumentError("--nir-dt " + Num(options.dt_s) + " must be a time step > 0 s");
  }
  if (options.timesteps < 1) {
    return InvalidArgumentError("timesteps T = " + std::to_string(options.timesteps) +
                                ", expected at least 1");
  }
  static constexpr std::uint8_t kMagic[] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
  if (file_bytes.size() < sizeof(kMagic) ||
      std::memcmp(file_bytes.data(), kMagic, sizeof(kMagic)) != 0) {
    return InvalidArgumentError(name + ": not an HDF5 file (no HDF5 signature at offset 0)");
  }
  SilenceHdf5();
  Hid access(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  // The core driver reads from our buffer, never from disk; HDF5 copies it.
  if (!access.ok() || H5Pset_fapl_core(access.get(), 1 << 16, 0) < 0 ||
      H5Pset_file_image(access.get(), const_cast<std::uint8_t*>(file_bytes.data()),
                        file_bytes.size()) < 0) {
    return InternalError(name + ": cannot set up an in-memory HDF5 file (" + Hdf5Error() + ")");
  }
  Hid file(H5Fopen("nir-image", H5F_ACC_RDONLY, access.get()), H5Fclose);
  if (!file.ok()) {
    return InvalidArgumentError(name + ": cannot open as HDF5 (" + Hdf5Error() + ")");
  }
  Reader reader(name);
  ASSIGN_OR_RETURN(Hid version_set, reader.Open(file.get(), "version", "/", H5I_DATASET));
  if (!version_set.ok()) {
    return InvalidArgumentError(name +
                                ": HDF5 file without a root 'version' dataset; not a NIR file");
  }
  ASSIGN_OR_RETURN(const std::string version, reader.ScalarString(file.get(), "version", "/"));
  if (!VersionAtLeast02(version)) {
    return UnimplementedError(name + ": NIR version '" + version.substr(0, 32) +
                              "'; sddpgc reads the NIR 0.2+ layout (/node with nodes and edges)");
  }
  ASSIGN_OR_RETURN(Hid root, reader.Require(file.get(), "node", "/", H5I_GROUP));
  RawNode top;
  top.name = "node";
  top.path = "/node";
  GraphReader graphs(reader);
  RETURN_IF_ERROR(graphs.ReadNode(root.get(), &top, 0));
  if (top.graph == nullptr) {
    return InvalidArgumentError(name + ": /node has type '" + top.type.substr(0, 64) +
                                "', expected 'NIRGraph'");
  }
  Flattener flat(name);
  RETURN_IF_ERROR(flat.Add(*top.graph, "", true));
  ChainBuilder chain(name, options, flat);
  return chain.Build(version);
}

StatusOr<ir::SanModel> ReadNirModel(const std::string& path, const NirImportOptions& options) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, ReadFileBytes(path, kMaxNirFileBytes));
  return options.isolate ? ParseNirModelIsolated(bytes, path, options)
                         : ParseNirModel(bytes, path, options);
}

StatusOr<std::vector<std::uint8_t>> SerializeNirModel(const ir::SanModel& model,
                                                      const NirExportOptions& options) {
  RETURN_IF_ERROR(model.Validate());
  if (!(options.dt_s > 0 && std::isfinite(options.dt_s))) {
    return InvalidArgumentError("--nir-dt " + Num(options.dt_s) + " must be a time step > 0 s");
  }
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    const ir::LifParams& n = model.layers[k].neuron;
    if (n.current_decay >= 1.0f || n.voltage_decay >= 1.0f) {
      return InvalidArgumentError(
          "layer " + std::to_string(k) + ": decay d_c = " + Num(n.current_decay) +
          ", d_v = " + Num(n.voltage_decay) + "; a decay of 1 needs an infinite NIR time constant");
    }
  }
  SilenceHdf5();
  Hid access(H5Pcreate(H5P_FILE_ACCESS), H5Pclose);
  if (!access.ok() || H5Pset_fapl_core(access.get(), 1 << 20, 0) < 0) {
    return InternalError("writing NIR: cannot set up an in-memory HDF5 file (" + Hdf5Error() + ")");
  }
  Hid file(H5Fcreate("nir-export", H5F_ACC_TRUNC, H5P_DEFAULT, access.get()), H5Fclose);
  if (!file.ok()) return InternalError("writing NIR: cannot create the file (" + Hdf5Error() + ")");
  Writer w;
  RETURN_IF_ERROR(w.String(file.get(), "version", kWrittenVersion));
  ASSIGN_OR_RETURN(Hid root, w.Group(file.get(), "node"));
  RETURN_IF_ERROR(w.String(root.get(), "type", "NIRGraph"));
  ASSIGN_OR_RETURN(Hid nodes, w.Group(root.get(), "nodes"));

  // Node names: each Affine after its layer (SDDPG "layer0" ...), each
  // neuron node "lif<k>", made unique.
  std::set<std::string> used = {"input", "output"};
  auto unique = [&used](std::string base) {
    while (used.count(base) != 0) base += "_";
    used.insert(base);
    return base;
  };
  std::vector<std::pair<std::string, std::string>> edges;
  std::string previous = "input";
  RETURN_IF_ERROR(w.InputNode(nodes.get(), "input", model.num_inputs));
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    const ir::SanLayer& layer = model.layers[k];
    const std::string affine =
        unique(SafeNodeName(layer.dense.name) ? layer.dense.name : "fc" + std::to_string(k));
    const std::string lif = unique("lif" + std::to_string(k));
    RETURN_IF_ERROR(w.Matrix(nodes.get(), affine, layer.dense, true));
    const std::int64_t n = layer.dense.outputs;
    if (!layer.recurrent.has_value()) {
      RETURN_IF_ERROR(w.CubaLif(nodes.get(), lif, layer, options.dt_s));
    } else {
      // snnTorch's RSynaptic subgraph.
      ASSIGN_OR_RETURN(Hid sub, w.Group(nodes.get(), lif));
      RETURN_IF_ERROR(w.String(sub.get(), "type", "NIRGraph"));
      ASSIGN_OR_RETURN(Hid inner, w.Group(sub.get(), "nodes"));
      RETURN_IF_ERROR(w.InputNode(inner.get(), "input", n));
      RETURN_IF_ERROR(w.CubaLif(inner.get(), "lif", layer, options.dt_s));
      RETURN_IF_ERROR(w.Matrix(inner.get(), "w_rec", *layer.recurrent, false));
      RETURN_IF_ERROR(w.OutputNode(inner.get(), "output", n));
      RETURN_IF_ERROR(w.Edges(
          sub.get(), {{"input", "lif"}, {"lif", "w_rec"}, {"w_rec", "lif"}, {"lif", "output"}}));
      RETURN_IF_ERROR(w.Types(sub.get(), n, n, "input", "output"));
    }
    edges.emplace_back(previous, affine);
    edges.emplace_back(affine, lif);
    previous = lif;
  }
  edges.emplace_back(previous, "output");
  RETURN_IF_ERROR(w.OutputNode(nodes.get(), "output", model.num_outputs()));
  RETURN_IF_ERROR(w.Edges(root.get(), edges));
  RETURN_IF_ERROR(w.Types(root.get(), model.num_inputs, model.num_outputs()));
  {
    ASSIGN_OR_RETURN(Hid meta, w.Group(root.get(), "metadata"));
    RETURN_IF_ERROR(w.String(meta.get(), "exporter", kExporter));
    RETURN_IF_ERROR(w.Doubles(meta.get(), "dt", {options.dt_s}, {}));
    RETURN_IF_ERROR(w.Numbers(meta.get(), "timesteps", std::vector<std::int64_t>{model.timesteps},
                              {}, H5T_STD_I64LE, H5T_NATIVE_INT64));
  }
  nodes = Hid();
  root = Hid();
  if (H5Fflush(file.get(), H5F_SCOPE_GLOBAL) < 0) {
    return InternalError("writing NIR: cannot flush (" + Hdf5Error() + ")");
  }
  const ssize_t size = H5Fget_file_image(file.get(), nullptr, 0);
  if (size <= 0) return InternalError("writing NIR: cannot size the image (" + Hdf5Error() + ")");
  std::vector<std::uint8_t> bytes(static_cast<std::size_t>(size));
  if (H5Fget_file_image(file.get(), bytes.data(), bytes.size()) != size) {
    return InternalError("writing NIR: cannot copy the image (" + Hdf5Error() + ")");
  }
  return bytes;
}

Status WriteNirModel(const ir::SanModel& model, const std::string& path,
                     const NirExportOptions& options) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, SerializeNirModel(model, options));
  return WriteFileAtomically(path, bytes);
}

}  // namespace sddpg::formats
