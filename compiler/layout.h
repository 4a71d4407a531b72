// Internal to the compiler: the lowered network and the partition into cores.
#ifndef SDDPG_COMPILER_LAYOUT_H_
#define SDDPG_COMPILER_LAYOUT_H_

#include <cstdint>
#include <set>
#include <span>
#include <string>
#include <tuple>
#include <vector>

#include "population_axons.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/loihi_model/chip.h"

namespace sddpg::compiler {

// Populations in network order: the input relays, the bias neurons (one per
// layer), then each weighted layer's LIF neurons.
inline constexpr int kRelayPopulation = 0;
inline constexpr int kBiasPopulation = 1;
inline constexpr int kFirstLayerPopulation = 2;

// (dU, dV, vth_mant): what distinguishes one compartment profile from another.
using ProfileKey = std::tuple<int, int, int>;

// One synapse list: the targets (relative to the first target of the slice,
// ascending) of one source on one core, with one sign mode.
struct TargetList {
  loihi::SignMode sign = loihi::SignMode::kExcitatory;
  std::vector<int> targets;
  std::vector<std::int32_t> weights;
  std::vector<std::uint8_t> delays;  // per target, extra steps (all 0 without delays)
};

// The bits of one list of `entries` non-zero targets spanning
// first..first+span, and whether it is stored dense, under `choice`.
struct ListEncoding {
  std::int64_t bits = 0;
  bool dense = false;
};
// delay_bits: stored per entry (QuantizedLayer::delay_bits).
ListEncoding EncodeList(std::int64_t entries, int span, SynapseEncodingChoice choice,
                        int delay_bits = 0);

struct SliceCost {
  std::int64_t compartments = 0;
  std::int64_t input_axons = 0;
  std::int64_t synapse_bits = 0;
  std::int64_t synapses = 0;  // entries stored, including dense zero fill
};

// The quantized network after lowering. Layer k's sources are the previous
// population's neurons (the relays for k = 0), then bias neuron k, then (for
// a recurrent layer) layer k's own neurons.
struct Network {
  int num_inputs = 0;
  std::vector<ir::QuantizedLayer> layers;
  SignHandling sign = SignHandling::kSplit;
  SynapseEncodingChoice encoding = SynapseEncodingChoice::kAuto;
  int relay_weight = 120;
  int relay_vth_mant = 60;
  // Per layer: its input channels when its sources are stored as population
  // axons with shared tables (population_axons.h), else 0 (discrete lists).
  std::vector<int> shared_atoms;
  std::vector<SourceIndex> source_index;  // per layer, filled for shared layers

  bool Shared(int layer) const {
    return !shared_atoms.empty() && shared_atoms[static_cast<std::size_t>(layer)] > 0;
  }
  SharedSlice SharedSliceOf(int layer, int first, int count, bool with_discrete) const;

  int NumPopulations() const { return kFirstLayerPopulation + static_cast<int>(layers.size()); }
  int PopulationSize(int population) const;
  // Whether `population` is a non-spiking read-out layer (QuantizedLayer::readout).
  bool IsReadout(int population) const {
    return population >= kFirstLayerPopulation &&
           layers[static_cast<std::size_t>(population - kFirstLayerPopulation)].readout;
  }
  std::string PopulationName(int population) const;
  int SourceCount(int layer) const;
  // Integer weight from source `source` (a previous-layer neuron, the bias
  // neuron at index `inputs`, or a neuron of the layer itself after it) to
  // neuron `target` of `layer`.
  std::int32_t Weight(int layer, int target, int source) const;
  // Its synaptic delay in extra steps (0 for a recurrent source).
  int Delay(int layer, int target, int source) const;
  int DelayBits(int layer) const { return layers[static_cast<std::size_t>(layer)].delay_bits; }
  void ListsInto(int layer, int source, int first, int count, std::vector<TargetList>* lists) const;
  // How many lists ListsInto would give, without building them.
  int ListCount(int layer, int source, int first, int count) const;
  // Builds by_source from layers; call once after quantizing, before
  // ListsInto, ListCount or SourceWeights.
  void IndexBySource();
  // Source `source`'s integer weights to every neuron of `layer`, in target
  // order (Weight(layer, t, source) for t = 0..outputs-1).
  std::span<const std::int16_t> SourceWeights(int layer, int source) const;

  // Per layer, the weights source-major (source * outputs + target): the
  // router and the partitioner walk one source's targets at a time, which
  // the target-major QuantizedLayer would make a strided walk. Integer
  // weights are at most 255 in magnitude.
  std::vector<std::vector<std::int16_t>> by_source;
  // Core resources a slice of `count` neurons from `first` needs on its own.
  SliceCost CostOf(int population, int first, int count) const;
  std::set<ProfileKey> ProfilesOf(int population, int first, int count) const;
};

struct SliceOnCore {
  int population = 0;
  int first = 0;  // first neuron of the population
  int count = 0;
  std::int64_t first_compartment = 0;
};

struct CoreBuild {
  std::vector<SliceOnCore> slices;
  SliceCost cost;
  std::set<ProfileKey> profiles;
};

// Partition: compartments onto cores (logical ids 0..N-1 in vector order).
StatusOr<std::vector<CoreBuild>> Partition(const Network& net, const CompileOptions& options);

// Place: logical core id -> chip, tile and core in tile.
loihi::CoreLocation LocationOf(std::uint32_t id);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_LAYOUT_H_
