// Internal to the compiler: a convolution stored the way Loihi stores it
// (LOIHI.md "Axon kinds"; nengo-loihi's Conv2D lowering). The sources of a
// layer with SanLayer::input_channels = A are A channels of P positions
// (source s = a * P + p). On one core, every position p that reaches the
// core's slice of the layer gets one population axon per sign group; a
// spike of source a * P + p carries atom a, which picks row a of the axon's
// shared table, and the axon adds its compartment base to every index of the
// row. Positions whose rows are equal up to that base (translation
// invariance: every interior pixel of a convolution) share one table, so
// the core's synapse memory grows with the kernel, not with the image.
//
// Nothing here assumes a convolution: the tables are the discrete lists
// themselves, deduplicated, so the delivered weights equal the folded dense
// program's by construction; the geometry only decides how much is shared.
#ifndef SDDPG_COMPILER_POPULATION_AXONS_H_
#define SDDPG_COMPILER_POPULATION_AXONS_H_

#include <cstdint>
#include <vector>

#include "sddpg/compiler/compile.h"
#include "sddpg/ir/quantized_layer.h"
#include "sddpg/loihi_model/arithmetic.h"

namespace sddpg::compiler {

// Per source of one layer: its non-zero weights, targets ascending (CSR).
struct SourceIndex {
  std::vector<std::uint32_t> offset;  // inputs + 1
  std::vector<std::int32_t> target;
  std::vector<std::int32_t> weight;
};
SourceIndex IndexSources(const ir::QuantizedLayer& layer);

struct SharedRow {
  std::vector<std::uint16_t> index;  // relative to the axon's compartment base, ascending
  std::vector<std::int32_t> weight;
};

struct SharedTable {
  loihi::SignMode sign = loihi::SignMode::kExcitatory;
  std::vector<SharedRow> rows;  // one per atom (channel); empty rows deliver nothing
  std::int64_t bits = 0;        // stored once per core (loihi::PopulationTableBits)
};

struct SharedAxon {
  int table = 0;     // into SharedSlice::tables
  int position = 0;  // p: sources a * positions + p, a = 0..atoms-1
  int base = 0;      // compartment base, relative to the slice's first neuron
};

// The population axons and tables of targets first..first+count-1 of a layer.
struct SharedSlice {
  std::vector<SharedTable> tables;
  std::vector<SharedAxon> axons;
  std::int64_t table_bits = 0;     // the tables, once each
  std::int64_t entries = 0;        // synapses stored in the tables
  std::int64_t discrete_bits = 0;  // the same targets as discrete lists (the folded program)
  std::int64_t discrete_axons = 0;
};

// `sign_split`: an excitatory and an inhibitory table per position (as the
// discrete lists are split), else one Mixed table. Rows are Sparse: their
// indices are relative to the axon's base, which a dense row cannot express.
// With `discrete_encoding`, also costs the same targets as discrete lists
// (discrete_bits, discrete_axons), as the folded program would store them.
SharedSlice BuildSharedSlice(const ir::QuantizedLayer& layer, const SourceIndex& index, int atoms,
                             bool sign_split, int first, int count,
                             const SynapseEncodingChoice* discrete_encoding);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_POPULATION_AXONS_H_
