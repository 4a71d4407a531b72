#include "sddpg/formats/nir.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <optional>
#include <set>
#include <utility>

#include "nir_discretise.h"
#include "nir_graph.h"
#include "nir_hdf5.h"
#include "sddpg/base/file_util.h"
#include "sddpg/formats/nir.h"

namespace sddpg::formats {
namespace {

using namespace nir_detail;  // NOLINT: the importer's own internals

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

  StatusOr<SanModel> Build(const std::string& version) {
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

    SanModel model;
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
      ASSIGN_OR_RETURN(SanLayer layer,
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
    const double d = EulerDecay(options_.dt_s, tau);
    if (!(d >= 0.0 && d <= 1.0)) {
      return Unsupported("node '" + nodes_[node].name + "': " + tau_name + " = " + Num(tau) +
                         " s is shorter than dt = " + Num(options_.dt_s) +
                         " s, so the decay 1 - dt/" + tau_name + " = " + Num(d) +
                         " is outside [0, 1]; pass the exporter's time step with --nir-dt");
    }
    return d;
  }

  StatusOr<SanLayer> MakeLayer(std::size_t k, int neuron, const Connection& forward,
                               const Connection* recurrent, Provenance* provenance) const {
    const std::string& type = nodes_[neuron].raw->type;
    const int size = static_cast<int>(sizes_[neuron]);
    SanLayer layer;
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
        gain[n] = CubaLifGain(r.values[n], tau_mem, w, tau_syn, dt);
      }
      gain_formula = kCubaLifGainFormula;
    } else if (type == "LIF") {
      d_c = 0;
      ASSIGN_OR_RETURN(d_v, Decay(neuron, "tau"));
      const double tau = Param(neuron, "tau").values[0];
      for (int n = 0; n < size; ++n) gain[n] = LifGain(r.values[n], tau, dt);
      gain_formula = kLifGainFormula;
    } else {  // IF
      d_c = 0;
      d_v = 1;
      for (int n = 0; n < size; ++n) gain[n] = IfGain(r.values[n]);
      gain_formula = kIfGainFormula;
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
      DenseLayer rec;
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

}  // namespace

std::string_view NirSupportedNodeTypes() {
  return "Input, Output, Affine, Linear, Scale, CubaLIF, LIF, IF, NIRGraph (subgraphs)";
}

StatusOr<SanModel> ParseNirModel(std::span<const std::uint8_t> file_bytes, const std::string& name,
                                 const NirImportOptions& options) {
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
  RETURN_IF_ERROR(ReadNode(reader, root.get(), &top));
  if (top.graph == nullptr) {
    return InvalidArgumentError(name + ": /node has type '" + top.type.substr(0, 64) +
                                "', expected 'NIRGraph'");
  }
  Flattener flat(name);
  RETURN_IF_ERROR(flat.Add(*top.graph, "", true));
  ChainBuilder chain(name, options, flat);
  return chain.Build(version);
}

StatusOr<SanModel> ReadNirModel(const std::string& path, const NirImportOptions& options) {
  ASSIGN_OR_RETURN(const std::vector<std::uint8_t> bytes, ReadFileBytes(path, kMaxNirFileBytes));
  return options.isolate ? ParseNirModelIsolated(bytes, path, options)
                         : ParseNirModel(bytes, path, options);
}

}  // namespace sddpg::formats
