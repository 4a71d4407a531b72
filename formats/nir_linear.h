// Internal to formats/: NIR's stateless linear nodes (Affine, Linear, Scale,
// Conv1d, Conv2d, SumPool2d, AvgPool2d, Flatten) composed into one linear map
// from a source population (the Input or a neuron node) to the neurons it
// feeds. Every one of these nodes is linear, so a chain of them is exactly one
// weight matrix plus a bias; composing them is how pooling, flattening and
// scaling are "folded into the weights" without any approximation.
//
// The map is kept sparse by row while it is composed (a convolution touches a
// kernel's worth of inputs per output, so a 4096 x 4096 convolution holds
// ~600 000 entries, not 16 million), and becomes the dense layer the
// SanModel stores only at the end.
#ifndef SDDPG_FORMATS_NIR_LINEAR_H_
#define SDDPG_FORMATS_NIR_LINEAR_H_

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "nir_graph.h"

namespace sddpg::formats::nir_detail {

struct LinearMap {
  // Shape of the values the map produces, per sample: (C, H, W) after a
  // convolution, (N,) after a matrix; its product is rows.size().
  std::vector<std::int64_t> shape;
  std::int64_t cols = 0;  // values of the source
  // Per output value: (source column, weight), columns ascending.
  std::vector<std::vector<std::pair<std::int32_t, double>>> rows;
  std::vector<double> bias;        // per output value
  bool has_matrix = false;         // an Affine, Linear or convolution was applied
  bool float32_sources = true;     // every parameter read was float32 data
  std::vector<std::string> notes;  // what was folded, for the provenance
  std::string source_name;         // the node whose values the map reads now, for messages

  std::int64_t size() const { return static_cast<std::int64_t>(rows.size()); }
  std::int64_t entries() const;
};

// The identity on a source of `shape`.
LinearMap IdentityMap(const std::vector<std::int64_t>& shape);

// True for the node types ApplyNode understands.
bool IsLinearType(const std::string& type);

// Applies `node` after `map` (map := node o map). `who` names the node in
// messages ("node 'x' (Conv2d)"); `file` prefixes them. InvalidArgument for
// shapes that do not fit, Unimplemented for parameters the lowering does not
// cover, ResourceExhausted past kMaxElementsPerDataset entries.
Status ApplyNode(const RawNode& node, const std::string& file, const std::string& who,
                 LinearMap* map);

// Row-major dense (rows x cols) form of the map.
std::vector<double> DenseMatrix(const LinearMap& map);

}  // namespace sddpg::formats::nir_detail

#endif  // SDDPG_FORMATS_NIR_LINEAR_H_
