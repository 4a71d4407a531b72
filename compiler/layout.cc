// Lower, Partition, Place, Route and Schedule: the quantized SAN becomes
// cores of compartments, axons and synapse lists, and an epoch schedule.
#include "layout.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <tuple>

#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/loihi_model/chip.h"
#include "sddpg/loihi_model/synapse_memory.h"

namespace sddpg::compiler {
namespace {

constexpr int kWeightBits = 8;

}  // namespace

ListEncoding EncodeList(std::int64_t entries, int span, SynapseEncodingChoice choice,
                        int delay_bits) {
  // Targets of one core span at most 1024 compartments, so both encodings
  // exist (sparse indices reach 4095). Called for every weight while the
  // partitioner grows a slice, hence the unchecked forms of
  // loihi::SynapseListBits (same arithmetic; tests/synapse_memory_test).
  const std::int64_t sparse =
      loihi::ListBitsOf(entries, kWeightBits + delay_bits + loihi::IndexBitsOf(span));
  const std::int64_t dense = loihi::ListBitsOf(span + 1, kWeightBits + delay_bits);
  switch (choice) {
    case SynapseEncodingChoice::kSparse:
      return {sparse, false};
    case SynapseEncodingChoice::kDense:
      return {dense, true};
    case SynapseEncodingChoice::kAuto:
      break;
  }
  return dense <= sparse ? ListEncoding{dense, true} : ListEncoding{sparse, false};
}

int Network::SourceCount(int layer) const {
  const ir::QuantizedLayer& q = layers[layer];
  const int recurrent = q.recurrent_weights.empty() ? 0 : q.report.outputs;
  return (layer == 0 ? num_inputs : layers[layer - 1].report.outputs) + 1 + recurrent;
}

std::int32_t Network::Weight(int layer, int target, int source) const {
  const ir::QuantizedLayer& q = layers[layer];
  const int inputs = q.report.inputs;
  if (source < inputs) return q.weights[static_cast<std::size_t>(target) * inputs + source];
  if (source == inputs) return q.bias[target];
  return q.recurrent_weights[static_cast<std::size_t>(target) * q.report.outputs +
                             (source - inputs - 1)];
}

int Network::Delay(int layer, int target, int source) const {
  const ir::QuantizedLayer& q = layers[layer];
  if (q.delays.empty()) return 0;
  const int inputs = q.report.inputs;
  if (source < inputs) return q.delays[static_cast<std::size_t>(target) * inputs + source];
  if (source == inputs) return q.bias_delays[static_cast<std::size_t>(target)];
  return 0;
}

void Network::IndexBySource() {
  by_source.assign(layers.size(), {});
  for (std::size_t k = 0; k < layers.size(); ++k) {
    const int layer = static_cast<int>(k);
    const int outputs = layers[k].report.outputs;
    const int sources = SourceCount(layer);
    std::vector<std::int16_t>& column = by_source[k];
    column.resize(static_cast<std::size_t>(sources) * outputs);
    for (int t = 0; t < outputs; ++t) {
      for (int src = 0; src < sources; ++src) {
        column[static_cast<std::size_t>(src) * outputs + t] =
            static_cast<std::int16_t>(Weight(layer, t, src));
      }
    }
  }
}

std::span<const std::int16_t> Network::SourceWeights(int layer, int source) const {
  const int outputs = layers[layer].report.outputs;
  return std::span<const std::int16_t>(by_source[layer])
      .subspan(static_cast<std::size_t>(source) * outputs, outputs);
}

// The synapse lists that source `source` of layer `layer` needs on a core that
// holds targets first..first+count-1: one per sign group (split) or one
// signed list (mixed); targets with a zero weight get no entry. Reuses the
// storage of `lists` (called for every source of every slice).
void Network::ListsInto(int layer, int source, int first, int count,
                        std::vector<TargetList>* lists) const {
  const bool mixed = sign == SignHandling::kMixed;
  lists->resize(mixed ? 1 : 2);
  if (mixed) {
    (*lists)[0].sign = loihi::SignMode::kMixed;
  } else {
    (*lists)[0].sign = loihi::SignMode::kExcitatory;
    (*lists)[1].sign = loihi::SignMode::kInhibitory;
  }
  for (TargetList& list : *lists) {
    list.targets.clear();
    list.weights.clear();
    list.delays.clear();
  }
  const bool delayed = !layers[static_cast<std::size_t>(layer)].delays.empty();
  const std::span<const std::int16_t> weights = SourceWeights(layer, source).subspan(first, count);
  for (int t = 0; t < count; ++t) {
    const std::int32_t w = weights[t];
    if (w == 0) continue;
    TargetList& list = (*lists)[mixed || w > 0 ? 0 : 1];
    list.targets.push_back(t);
    list.weights.push_back(w);
    list.delays.push_back(static_cast<std::uint8_t>(delayed ? Delay(layer, first + t, source) : 0));
  }
  // Positive before negative, empty lists dropped.
  if (!mixed && (*lists)[1].targets.empty()) lists->pop_back();
  if (!lists->empty() && (*lists)[0].targets.empty()) lists->erase(lists->begin());
}

int Network::ListCount(int layer, int source, int first, int count) const {
  bool positive = false, negative = false;
  for (const std::int16_t w : SourceWeights(layer, source).subspan(first, count)) {
    positive |= w > 0;
    negative |= w < 0;
  }
  if (sign == SignHandling::kMixed) return positive || negative ? 1 : 0;
  return (positive ? 1 : 0) + (negative ? 1 : 0);
}

SliceCost Network::CostOf(int population, int first, int count) const {
  SliceCost cost;
  cost.compartments = count;
  if (population < kFirstLayerPopulation) {
    // Relays and bias neurons: one host axon each, one 1-entry dense list.
    cost.input_axons = count;
    cost.synapses = count;
    cost.synapse_bits =
        count * *loihi::SynapseListBits(1, kWeightBits, loihi::SynapseEncoding::kDense, 0);
    return cost;
  }
  const int layer = population - kFirstLayerPopulation;
  std::vector<TargetList> lists;
  int first_source = 0;
  if (Shared(layer)) {
    // The layer's inputs as population axons (two slots each) and their
    // tables; the bias (and nothing else: shared layers are feed-forward)
    // stays discrete below.
    const SharedSlice shared = SharedSliceOf(layer, first, count, false);
    cost.input_axons += loihi::kPop32AxonSlots * static_cast<std::int64_t>(shared.axons.size());
    cost.synapse_bits += shared.table_bits;
    cost.synapses += shared.entries;
    first_source = layers[layer].report.inputs;
  }
  for (int s = first_source; s < SourceCount(layer); ++s) {
    ListsInto(layer, s, first, count, &lists);
    for (const TargetList& list : lists) {
      const int span = list.targets.back() - list.targets.front();
      const ListEncoding c = EncodeList(static_cast<std::int64_t>(list.targets.size()), span,
                                        encoding, DelayBits(layer));
      cost.input_axons += 1;
      cost.synapse_bits += c.bits;
      cost.synapses += c.dense ? list.targets.back() - list.targets.front() + 1
                               : static_cast<std::int64_t>(list.targets.size());
    }
  }
  return cost;
}

SharedSlice Network::SharedSliceOf(int layer, int first, int count, bool with_discrete) const {
  return BuildSharedSlice(
      layers[static_cast<std::size_t>(layer)], source_index[static_cast<std::size_t>(layer)],
      shared_atoms[static_cast<std::size_t>(layer)], sign == SignHandling::kSplit, first, count,
      with_discrete ? &encoding : nullptr);
}

std::string Network::PopulationName(int population) const {
  if (population == kRelayPopulation) return "relays";
  if (population == kBiasPopulation) return "bias";
  return layers[population - kFirstLayerPopulation].report.name;
}

int Network::PopulationSize(int population) const {
  if (population == kRelayPopulation) return num_inputs;
  if (population == kBiasPopulation) return static_cast<int>(layers.size());
  return layers[population - kFirstLayerPopulation].report.outputs;
}

// Profiles a slice adds to its core: (dU, dV, vth) per distinct threshold.
std::set<ProfileKey> Network::ProfilesOf(int population, int first, int count) const {
  std::set<ProfileKey> keys;
  if (population < kFirstLayerPopulation) {
    keys.insert({loihi::kDecayMax, loihi::kDecayMax, relay_vth_mant});
    return keys;
  }
  const ir::QuantizedLayer& q = layers[population - kFirstLayerPopulation];
  for (int n = first; n < first + count; ++n) {
    keys.insert({q.report.decay_u, q.report.decay_v, q.neuron_vth_mant[n]});
  }
  return keys;
}

namespace {

const loihi::CoreLimits& Limits() { return loihi::kCoreLimits; }

// Whether a core's profiles fit its register files (the validator's check):
// distinct (dU, dV) pairs (every compiled profile has R = 1) and distinct
// thresholds. Per-neuron scaling's thresholds are what this usually limits.
bool FitsRegisters(const std::set<ProfileKey>& profiles) {
  std::set<std::pair<int, int>> decays;
  std::set<int> thresholds;
  for (const auto& [du, dv, vth] : profiles) {
    decays.emplace(du, dv);
    thresholds.insert(vth);
  }
  return static_cast<int>(profiles.size()) <= Limits().compartment_profiles &&
         static_cast<int>(decays.size()) <= Limits().compartment_configs &&
         static_cast<int>(thresholds.size()) <= Limits().threshold_configs;
}

bool Fits(const CoreBuild& core, const SliceCost& add, const std::set<ProfileKey>& profiles) {
  std::set<ProfileKey> merged = core.profiles;
  merged.insert(profiles.begin(), profiles.end());
  return core.cost.compartments + add.compartments <= Limits().compartments &&
         core.cost.input_axons + add.input_axons <= Limits().input_axons &&
         core.cost.synapse_bits + add.synapse_bits <= Limits().synapse_bits &&
         FitsRegisters(merged);
}

void AddSlice(CoreBuild& core, const Network& net, int population, int first, int count) {
  const SliceCost c = net.CostOf(population, first, count);
  core.slices.push_back({population, first, count, core.cost.compartments});
  core.cost.compartments += c.compartments;
  core.cost.input_axons += c.input_axons;
  core.cost.synapse_bits += c.synapse_bits;
  core.cost.synapses += c.synapses;
  const auto p = net.ProfilesOf(population, first, count);
  core.profiles.insert(p.begin(), p.end());
}

// Why one neuron of `population` fits no core on its own.
Status NoFit(const Network& net, int population, int first) {
  const SliceCost c = net.CostOf(population, first, 1);
  const std::string who =
      "layer '" + net.PopulationName(population) + "' neuron " + std::to_string(first);
  auto over = [&](const char* resource, std::int64_t need, std::int64_t limit) {
    return ResourceExhaustedError(who + " needs " + std::to_string(need) + " " + resource +
                                  " on its core, over the per-core limit of " +
                                  std::to_string(limit) +
                                  "; no placement exists. Reduce the layer's fan-in.");
  };
  if (c.input_axons > Limits().input_axons) {
    return over("input axons", c.input_axons, Limits().input_axons);
  }
  if (c.synapse_bits > Limits().synapse_bits) {
    return over("synapse bits", c.synapse_bits, Limits().synapse_bits);
  }
  return InternalError(who + " fits no empty core, for no known reason");
}

// The largest count (1..limit) of neurons from `first` that still fit `core`;
// 0 if not even one does. Grows the slice one neuron at a time, keeping each
// synapse list's entry count and target span, so the whole scan costs one
// pass over the slice's weights rather than one per candidate size.
StatusOr<int> LargestFit(const CoreBuild& core, const Network& net, int population, int first,
                         int limit) {
  if (population < kFirstLayerPopulation) {
    int count = 0;
    while (count < limit && Fits(core, net.CostOf(population, first, count + 1),
                                 net.ProfilesOf(population, first, count + 1))) {
      ++count;
    }
    return count;
  }
  const int layer = population - kFirstLayerPopulation;
  if (net.Shared(layer)) {
    // Shared tables do not grow one neuron at a time (a new neuron can make
    // two positions' tables equal or different), so search the count: the
    // cost rises with the slice, and the answer is checked to fit.
    const auto fits = [&](int n) {
      return Fits(core, net.CostOf(population, first, n), net.ProfilesOf(population, first, n));
    };
    int lo = 0, hi = limit;
    while (lo < hi) {
      const int mid = lo + (hi - lo + 1) / 2;
      if (fits(mid)) {
        lo = mid;
      } else {
        hi = mid - 1;
      }
    }
    return lo;
  }
  const ir::QuantizedLayer& q = net.layers[layer];
  const int sources = net.SourceCount(layer);
  const int lists_per_source = net.sign == SignHandling::kMixed ? 1 : 2;
  struct ListState {
    int entries = 0;
    int lo = 0;
    int hi = 0;
    std::int64_t bits = 0;
  };
  std::vector<ListState> lists(static_cast<std::size_t>(sources) * lists_per_source);
  std::set<ProfileKey> profiles = core.profiles;
  SliceCost cost = core.cost;
  int count = 0;
  for (; count < limit; ++count) {
    const int target = first + count;
    SliceCost next = cost;
    next.compartments += 1;
    for (int src = 0; src < sources; ++src) {
      const std::int32_t w = net.Weight(layer, target, src);
      if (w == 0) continue;
      const int sign_index = lists_per_source == 1 ? 0 : (w > 0 ? 0 : 1);
      ListState& l = lists[static_cast<std::size_t>(src) * lists_per_source + sign_index];
      if (l.entries == 0) {
        next.input_axons += 1;
        l.lo = count;
      }
      l.hi = count;
      l.entries += 1;
      const int span = l.hi - l.lo;
      const std::int64_t bits = EncodeList(l.entries, span, net.encoding, q.delay_bits).bits;
      next.synapse_bits += bits - l.bits;
      l.bits = bits;
    }
    profiles.insert({q.report.decay_u, q.report.decay_v, q.neuron_vth_mant[target]});
    if (next.compartments > Limits().compartments || next.input_axons > Limits().input_axons ||
        next.synapse_bits > Limits().synapse_bits || !FitsRegisters(profiles)) {
      break;
    }
    cost = next;
  }
  return count;
}

// Fewest cores: fill each core with as much of the network, in order, as
// fits, at most caps[pop] neurons of population pop per core.
StatusOr<std::vector<CoreBuild>> PartitionPack(const Network& net, const std::vector<int>& caps) {
  std::vector<CoreBuild> cores(1);
  for (int pop = 0; pop < net.NumPopulations(); ++pop) {
    const int size = net.PopulationSize(pop);
    int first = 0;
    int on_this_core = 0;
    // A read-out needs its core's voltage limits (one pair per core) below
    // its threshold, which would clip a spiking layer: it gets cores of its own.
    if (net.IsReadout(pop) && !cores.back().slices.empty()) cores.emplace_back();
    while (first < size) {
      if (on_this_core >= caps[static_cast<std::size_t>(pop)]) {
        cores.emplace_back();
        on_this_core = 0;
      }
      const int room =
          std::min(static_cast<int>(Limits().compartments - cores.back().cost.compartments),
                   caps[static_cast<std::size_t>(pop)] - on_this_core);
      ASSIGN_OR_RETURN(const int count, LargestFit(cores.back(), net, pop, first,
                                                   std::max(1, std::min(size - first, room))));
      if (count == 0) {
        if (cores.back().slices.empty()) return NoFit(net, pop, first);
        cores.emplace_back();
        on_this_core = 0;
        continue;
      }
      AddSlice(cores.back(), net, pop, first, count);
      first += count;
      on_this_core += count;
    }
    on_this_core = 0;
  }
  return cores;
}

// Output axons core `id` needs once every population is placed: one per
// synapse list its compartments send to (a list per target slice and sign
// group), as the router makes them.
std::int64_t OutputAxonsOf(const Network& net, const std::vector<CoreBuild>& cores, int id) {
  std::int64_t axons = 0;
  const int layers = static_cast<int>(net.layers.size());
  auto add = [&](int layer, int source) {
    for (const CoreBuild& target : cores) {
      for (const SliceOnCore& s : target.slices) {
        if (s.population != kFirstLayerPopulation + layer) continue;
        axons += net.ListCount(layer, source, s.first, s.count);
      }
    }
  };
  for (const SliceOnCore& s : cores[static_cast<std::size_t>(id)].slices) {
    for (int n = s.first; n < s.first + s.count; ++n) {
      if (s.population == kRelayPopulation) {
        add(0, n);
      } else if (s.population == kBiasPopulation) {
        add(n, net.layers[static_cast<std::size_t>(n)].report.inputs);
      } else {
        const int k = s.population - kFirstLayerPopulation;
        if (k + 1 < layers) add(k + 1, n);
        if (!net.layers[static_cast<std::size_t>(k)].recurrent_weights.empty()) {
          add(k, net.layers[static_cast<std::size_t>(k)].report.inputs + 1 + n);
        }
      }
    }
  }
  return axons;
}

// Packs, then lowers the per-core neuron cap of every population whose core
// would need more output axons than the limit (a wide fan-out, e.g. the
// input pixels of a convolution), and packs again.
StatusOr<std::vector<CoreBuild>> PartitionPackWithinFanOut(const Network& net) {
  std::vector<int> caps(static_cast<std::size_t>(net.NumPopulations()), Limits().compartments);
  for (int attempt = 0;; ++attempt) {
    ASSIGN_OR_RETURN(std::vector<CoreBuild> cores, PartitionPack(net, caps));
    bool over = false;
    for (int id = 0; id < static_cast<int>(cores.size()); ++id) {
      const std::int64_t axons = OutputAxonsOf(net, cores, id);
      if (axons <= Limits().output_axons) continue;
      over = true;
      for (const SliceOnCore& s : cores[static_cast<std::size_t>(id)].slices) {
        int& cap = caps[static_cast<std::size_t>(s.population)];
        const auto scaled =
            static_cast<int>(static_cast<double>(s.count) * Limits().output_axons / axons * 0.95);
        cap = std::max(1, std::min(cap, scaled));
      }
    }
    if (!over || attempt >= 8) return cores;  // the router reports what still does not fit
  }
}

// Splits `size` neurons into `parts` runs as equal as possible.
std::vector<std::pair<int, int>> EvenRuns(int size, int parts) {
  std::vector<std::pair<int, int>> runs;
  for (int p = 0; p < parts; ++p) {
    const int begin = static_cast<int>(static_cast<std::int64_t>(p) * size / parts);
    const int end = static_cast<int>(static_cast<std::int64_t>(p + 1) * size / parts);
    if (end > begin) runs.emplace_back(begin, end - begin);
  }
  return runs;
}

// Puts the runs of one population on fresh cores, one run per core, growing
// the number of runs until every run fits a core of its own.
Status PlaceRuns(const Network& net, int pop, int parts, std::vector<CoreBuild>* cores) {
  const int size = net.PopulationSize(pop);
  for (;; ++parts) {
    if (parts > size) return NoFit(net, pop, 0);
    if ((size + parts - 1) / parts > Limits().compartments) continue;
    const auto runs = EvenRuns(size, parts);
    bool all_fit = true;
    for (const auto& [first, count] : runs) {
      all_fit = all_fit &&
                Fits(CoreBuild{}, net.CostOf(pop, first, count), net.ProfilesOf(pop, first, count));
      if (!all_fit) break;
    }
    if (!all_fit) continue;
    for (const auto& [first, count] : runs) {
      CoreBuild core;
      AddSlice(core, net, pop, first, count);
      cores->push_back(std::move(core));
    }
    return OkStatus();
  }
}

// Balanced work: every population on cores of its own, each layer over a
// number of cores proportional to its synapses, so no core is the long pole.
StatusOr<std::vector<CoreBuild>> PartitionSpread(const Network& net, int spread_cores) {
  std::vector<CoreBuild> cores;
  RETURN_IF_ERROR(PlaceRuns(net, kRelayPopulation, 1, &cores));
  RETURN_IF_ERROR(PlaceRuns(net, kBiasPopulation, 1, &cores));
  const int layers = static_cast<int>(net.layers.size());
  std::vector<double> work(layers);
  double total = 0;
  for (int k = 0; k < layers; ++k) {
    work[k] = static_cast<double>(net.layers[k].report.outputs) * net.SourceCount(k);
    total += work[k];
  }
  const int budget = spread_cores > 0 ? std::max(spread_cores - 2, layers) : 0;
  for (int k = 0; k < layers; ++k) {
    const int size = net.layers[k].report.outputs;
    int parts =
        budget > 0 ? static_cast<int>(std::lround(budget * work[k] / total)) : (size + 63) / 64;
    parts = std::clamp(parts, 1, size);
    RETURN_IF_ERROR(PlaceRuns(net, kFirstLayerPopulation + k, parts, &cores));
  }
  return cores;
}

// SDDPG.md section 6: inputs core 0, bias neurons core 1, outputs core 2,
// hidden layers 128 neurons per core from core 3 on.
StatusOr<std::vector<CoreBuild>> PartitionReference(const Network& net) {
  constexpr int kHiddenPerCore = 128;
  std::vector<CoreBuild> cores(3);
  const int out_pop = net.NumPopulations() - 1;
  auto place = [&](CoreBuild& core, int pop, int first, int count) -> Status {
    if (count > Limits().compartments ||
        !Fits(core, net.CostOf(pop, first, count), net.ProfilesOf(pop, first, count))) {
      return ResourceExhaustedError("--placement reference: " + net.PopulationName(pop) + " [" +
                                    std::to_string(first) + ".." +
                                    std::to_string(first + count - 1) +
                                    "] does not fit one core; use --placement pack or spread");
    }
    AddSlice(core, net, pop, first, count);
    return OkStatus();
  };
  RETURN_IF_ERROR(place(cores[0], kRelayPopulation, 0, net.num_inputs));
  RETURN_IF_ERROR(place(cores[1], kBiasPopulation, 0, net.PopulationSize(kBiasPopulation)));
  RETURN_IF_ERROR(place(cores[2], out_pop, 0, net.PopulationSize(out_pop)));
  for (int pop = kFirstLayerPopulation; pop < out_pop; ++pop) {
    const int size = net.PopulationSize(pop);
    for (int first = 0; first < size; first += kHiddenPerCore) {
      cores.emplace_back();
      RETURN_IF_ERROR(place(cores.back(), pop, first, std::min(kHiddenPerCore, size - first)));
    }
  }
  return cores;
}

}  // namespace

StatusOr<std::vector<CoreBuild>> Partition(const Network& net, const CompileOptions& options) {
  std::vector<CoreBuild> cores;
  switch (options.placement) {
    case Placement::kPack: {
      ASSIGN_OR_RETURN(cores, PartitionPackWithinFanOut(net));
      break;
    }
    case Placement::kSpread: {
      ASSIGN_OR_RETURN(cores, PartitionSpread(net, options.spread_cores));
      break;
    }
    case Placement::kReference: {
      ASSIGN_OR_RETURN(cores, PartitionReference(net));
      break;
    }
  }
  const std::int64_t capacity = static_cast<std::int64_t>(options.max_chips) * loihi::kCoresPerChip;
  if (static_cast<std::int64_t>(cores.size()) > capacity) {
    return ResourceExhaustedError(
        "the network needs " + std::to_string(cores.size()) + " cores (--placement " +
        std::string(PlacementName(options.placement)) + "), more than " +
        std::to_string(options.max_chips) + " chip(s) x " + std::to_string(loihi::kCoresPerChip) +
        " cores = " + std::to_string(capacity) + "; raise --chips");
  }
  return cores;
}

loihi::CoreLocation LocationOf(std::uint32_t id) {
  // The reference's NxSDK mapping (SDDPG.md 6): p = id % 4, x = id / 16,
  // y = (id - 16x) / 4 + 1, where NxSDK counts mesh rows from 1; our rows
  // count from 0. Cores past one chip continue on the next chip.
  const int local = static_cast<int>(id % loihi::kCoresPerChip);
  loihi::CoreLocation loc;
  loc.chip = static_cast<int>(id / loihi::kCoresPerChip);
  loc.tile_x = local / (loihi::kCoresPerTile * loihi::kMeshTilesY);
  loc.tile_y = (local % (loihi::kCoresPerTile * loihi::kMeshTilesY)) / loihi::kCoresPerTile;
  loc.core_in_tile = local % loihi::kCoresPerTile;
  return loc;
}

}  // namespace sddpg::compiler
