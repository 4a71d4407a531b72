// Internal to formats/: a NIR graph as read from HDF5 (nodes with their
// numeric parameters, subgraphs, edges), and its flattening into one node
// list with qualified names ("lif1.w_rec") and resolved edges.
#ifndef SDDPG_FORMATS_NIR_GRAPH_H_
#define SDDPG_FORMATS_NIR_GRAPH_H_

#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "nir_hdf5.h"

namespace sddpg::formats::nir_detail {

// A node as read, before the graph is resolved.
struct RawGraph;
struct RawNode {
  std::string name;
  std::string path;  // HDF5 path, for messages
  std::string type;
  std::map<std::string, Array> params;
  std::unique_ptr<RawGraph> graph;  // type NIRGraph
  // Where the file says this neuron resets by subtraction ("<path>/metadata/
  // reset_mechanism = 'subtract'", as snnTorch-style exporters write it);
  // empty when it says nothing of the kind.
  std::string reset_subtract_recorded;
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

bool IsNeuronType(const std::string& t);

// Reads the node in `group` (its type, its parameters, a subgraph's nodes
// and edges) into `node`, whose name and path the caller set.
Status ReadNode(Reader& reader, hid_t group, RawNode* node);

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

  // Adds the nodes of `graph` (recursively its subgraphs) with `prefix` and
  // resolves its edges; `top` marks the graph whose Input/Output are the
  // network's.
  Status Add(const RawGraph& graph, const std::string& prefix, bool top);

  std::vector<FlatNode> nodes;
  std::vector<std::pair<int, int>> edges;

 private:
  // A subgraph used as an edge end stands for its single Input (as a
  // target) or its single Output (as a source); "sub.node" names a node
  // inside it.
  StatusOr<int> Resolve(const RawGraph& graph, const std::string& prefix, const std::string& name,
                        bool as_source, const std::string& edge) const;

  std::string file_;
  std::map<std::string, int> index_;
};

}  // namespace sddpg::formats::nir_detail

#endif  // SDDPG_FORMATS_NIR_GRAPH_H_
