#include "sddpg/runtime/synthetic_program.h"

#include <algorithm>
#include <memory>
#include <string>
#include <utility>

#include "sddpg/loihi_model/arithmetic.h"
#include "sddpg/loihi_model/chip.h"
#include "sddpg/loihi_model/synapse_memory.h"

namespace sddpg::runtime {
namespace {

class SplitMix64 {
 public:
  explicit SplitMix64(std::uint64_t seed) : state_(seed) {}
  std::uint64_t Next() {
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  // Uniform in [0, n) up to a negligible modulo bias (n is small).
  std::uint64_t Below(std::uint64_t n) { return Next() % n; }

 private:
  std::uint64_t state_;
};

struct Population {
  // Per neuron: (core index in the program, compartment on that core).
  std::vector<std::pair<std::uint32_t, std::uint32_t>> where;
  std::vector<std::uint32_t> cores;  // core indices holding this population
};

std::unique_ptr<lnet::CoreT> NewCore(std::uint32_t k) {
  auto c = std::make_unique<lnet::CoreT>();
  c->id = k;
  const std::uint32_t tile = k / loihi::kCoresPerTile;
  c->location = std::make_unique<lnet::CoreLocation>(
      static_cast<std::uint16_t>(k / loihi::kCoresPerChip),
      static_cast<std::uint8_t>(tile % loihi::kMeshTilesX),
      static_cast<std::uint8_t>((tile / loihi::kMeshTilesX) % loihi::kMeshTilesY),
      static_cast<std::uint8_t>(k % loihi::kCoresPerTile));
  return c;
}

}  // namespace

StatusOr<ir::Program> MakeSyntheticProgram(const SyntheticProgramSpec& spec) {
  if (spec.num_inputs == 0 || spec.layer_sizes.empty() || spec.compartments_per_core == 0 ||
      spec.timesteps == 0) {
    return InvalidArgumentError(
        "synthetic program: num_inputs, layer_sizes, compartments_per_core and timesteps must "
        "be non-zero");
  }
  if (spec.num_inputs > static_cast<std::uint32_t>(loihi::kCoreLimits.compartments)) {
    return InvalidArgumentError("synthetic program: num_inputs (" +
                                std::to_string(spec.num_inputs) +
                                ") exceeded max (1024): the relays share one core");
  }
  for (std::uint32_t n : spec.layer_sizes) {
    if (n == 0) return InvalidArgumentError("synthetic program: a layer has 0 neurons");
  }
  if (spec.weight_min > spec.weight_max) {
    return InvalidArgumentError("synthetic program: weight_min > weight_max");
  }
  SplitMix64 rng(spec.seed);

  ir::Program p;
  p.geometry = std::make_unique<lnet::GeometryT>();
  p.num_inputs = spec.num_inputs;
  p.num_outputs = spec.layer_sizes.back();

  // Relay core.
  auto relay = NewCore(0);
  relay->num_compartments = spec.num_inputs;
  relay->num_input_axons = spec.num_inputs;
  relay->profiles = {lnet::CompartmentProfile(4095, 4095, 60, 0, 0, 1, loihi::kNegVmLimitDefault,
                                              loihi::kPosVmLimitMax)};
  relay->compartment_profile.assign(spec.num_inputs, 0);
  relay->axon_synapse_offset.push_back(0);
  for (std::uint32_t i = 0; i < spec.num_inputs; ++i) {
    relay->axon_format.emplace_back(lnet::SignMode::Excitatory, 0, 8, lnet::SynapseEncoding::Dense);
    relay->synapses.emplace_back(static_cast<std::uint16_t>(i),
                                 static_cast<std::int16_t>(spec.relay_weight));
    relay->axon_synapse_offset.push_back(i + 1);
    auto bits = loihi::SynapseListBits(1, 8, loihi::SynapseEncoding::kDense, 0);
    if (!bits.ok()) return bits.status();
    relay->synapse_bits += static_cast<std::uint64_t>(*bits);
    auto in = std::make_unique<lnet::InputPortT>();
    in->input = i;
    in->chip = 0;
    in->core = 0;
    in->axon = i;
    p.input_ports.push_back(std::move(in));
  }
  auto relay_slice = std::make_unique<lnet::NeuronSliceT>();
  relay_slice->role = lnet::SliceRole::InputRelay;
  relay_slice->count = spec.num_inputs;
  relay->slices.push_back(std::move(relay_slice));
  p.cores.push_back(std::move(relay));

  Population prev;
  prev.cores = {0};
  for (std::uint32_t i = 0; i < spec.num_inputs; ++i) prev.where.emplace_back(0, i);

  for (std::size_t l = 0; l < spec.layer_sizes.size(); ++l) {
    const std::uint32_t n = spec.layer_sizes[l];
    const auto fan_in = static_cast<std::uint32_t>(prev.where.size());
    auto lq = std::make_unique<lnet::LayerQuantizationT>();
    lq->name = "fc" + std::to_string(l + 1);
    lq->inputs = fan_in;
    lq->outputs = n;
    lq->scale = 1.0;
    lq->vth_mant = spec.vth_mant;
    lq->decay_u = static_cast<std::uint16_t>(spec.decay_u);
    lq->decay_v = static_cast<std::uint16_t>(spec.decay_v);
    lq->effective_current_decay = loihi::EffectiveCurrentDecay(spec.decay_u);
    lq->effective_voltage_decay = loihi::EffectiveVoltageDecay(spec.decay_v);
    p.layers.push_back(std::move(lq));

    Population cur;
    for (std::uint32_t first = 0; first < n; first += spec.compartments_per_core) {
      const std::uint32_t count = std::min(spec.compartments_per_core, n - first);
      const auto k = static_cast<std::uint32_t>(p.cores.size());
      auto c = NewCore(k);
      c->num_compartments = count;
      c->num_input_axons = fan_in;
      c->profiles = {lnet::CompartmentProfile(
          static_cast<std::uint16_t>(spec.decay_u), static_cast<std::uint16_t>(spec.decay_v),
          spec.vth_mant, static_cast<std::int16_t>(spec.bias_mant), 0, 1, loihi::kNegVmLimitDefault,
          loihi::kPosVmLimitMax)};
      c->compartment_profile.assign(count, 0);
      c->axon_synapse_offset.push_back(0);
      const bool sparse = spec.synapses_per_list > 0 && spec.synapses_per_list < count;
      auto bits = loihi::SynapseListBits(count, 8, loihi::SynapseEncoding::kDense, 0);
      if (!bits.ok()) return bits.status();
      const int lo = spec.weight_min / 2;
      const int hi = spec.weight_max / 2;
      std::vector<std::uint32_t> targets(count);
      for (std::uint32_t a = 0; a < fan_in; ++a) {
        c->axon_format.emplace_back(
            lnet::SignMode::Mixed, static_cast<std::int8_t>(spec.weight_exp), 8,
            sparse ? lnet::SynapseEncoding::Sparse : lnet::SynapseEncoding::Dense);
        std::uint32_t entries = count;
        for (std::uint32_t j = 0; j < count; ++j) targets[j] = j;
        if (sparse) {
          // A partial Fisher-Yates shuffle picks the k targets, kept in order.
          entries = spec.synapses_per_list;
          for (std::uint32_t j = 0; j < entries; ++j) {
            std::swap(targets[j], targets[j + rng.Below(count - j)]);
          }
          std::sort(targets.begin(), targets.begin() + entries);
          bits = loihi::SynapseListBits(entries, 8, loihi::SynapseEncoding::kSparse,
                                        static_cast<int>(targets[entries - 1] - targets[0]));
          if (!bits.ok()) return bits.status();
        }
        for (std::uint32_t e = 0; e < entries; ++e) {
          const int w =
              2 * (lo + static_cast<int>(rng.Below(static_cast<std::uint64_t>(hi - lo + 1))));
          c->synapses.emplace_back(static_cast<std::uint16_t>(targets[e]),
                                   static_cast<std::int16_t>(w));
        }
        c->axon_synapse_offset.push_back(static_cast<std::uint32_t>(c->synapses.size()));
        c->synapse_bits += static_cast<std::uint64_t>(*bits);
      }
      auto slice = std::make_unique<lnet::NeuronSliceT>();
      slice->role = lnet::SliceRole::Neuron;
      slice->layer = static_cast<std::uint32_t>(l);
      slice->count = count;
      slice->first_neuron = first;
      c->slices.push_back(std::move(slice));
      c->out_axon_offset.assign(std::size_t{count} + 1, 0);
      for (std::uint32_t j = 0; j < count; ++j) cur.where.emplace_back(k, j);
      cur.cores.push_back(k);
      p.cores.push_back(std::move(c));
    }

    // Source neuron i of the previous population feeds axon i of every core
    // of this layer. Sources are appended per core in compartment order, so
    // out_axon_offset is filled as a running count.
    for (std::uint32_t src_core : prev.cores) {
      lnet::CoreT& sc = *p.cores[src_core];
      sc.out_axon_offset.assign(std::size_t{sc.num_compartments} + 1, 0);
      sc.out_axons.clear();
    }
    for (std::uint32_t i = 0; i < fan_in; ++i) {
      const auto [src_core, src_comp] = prev.where[i];
      lnet::CoreT& sc = *p.cores[src_core];
      for (std::uint32_t dst : cur.cores) {
        sc.out_axons.emplace_back(p.cores[dst]->location->chip(), dst, i);
      }
      sc.out_axon_offset[src_comp + 1] = static_cast<std::uint32_t>(cur.cores.size());
    }
    for (std::uint32_t src_core : prev.cores) {
      lnet::CoreT& sc = *p.cores[src_core];
      for (std::uint32_t j = 0; j < sc.num_compartments; ++j) {
        sc.out_axon_offset[j + 1] += sc.out_axon_offset[j];
      }
    }
    prev = std::move(cur);
  }

  for (std::uint32_t o = 0; o < p.num_outputs; ++o) {
    auto out = std::make_unique<lnet::OutputPortT>();
    out->output = o;
    out->core = prev.where[o].first;
    out->compartment = prev.where[o].second;
    p.output_ports.push_back(std::move(out));
  }

  const auto cores = static_cast<std::uint32_t>(p.cores.size());
  p.geometry->num_chips =
      static_cast<std::uint16_t>((cores + loihi::kCoresPerChip - 1) / loihi::kCoresPerChip);
  p.geometry->tiles_x = loihi::kMeshTilesX;
  p.geometry->tiles_y = loihi::kMeshTilesY;
  p.geometry->cores_per_tile = loihi::kCoresPerTile;

  auto s = std::make_unique<lnet::EpochScheduleT>();
  const auto depth = static_cast<std::uint32_t>(spec.layer_sizes.size()) + 1;
  s->timesteps = spec.timesteps;
  s->pipeline_depth = depth;
  s->epoch_length = spec.timesteps + depth;
  s->input_window = std::make_unique<lnet::StepWindow>(1, spec.timesteps);
  s->output_window = std::make_unique<lnet::StepWindow>(depth + 1, spec.timesteps + depth);
  p.schedule = std::move(s);

  RETURN_IF_ERROR(ir::ValidateProgram(p).WithContext("synthetic program"));
  return p;
}

SyntheticProgramSpec MultiChipSpec(const MultiChipShape& shape) {
  SyntheticProgramSpec spec;
  const std::uint32_t cores = shape.chips * loihi::kCoresPerChip;
  spec.layer_sizes.assign(cores >= 2 ? cores - 2 : 0, shape.neurons_per_core);
  spec.layer_sizes.push_back(2);
  spec.compartments_per_core = shape.neurons_per_core;
  spec.synapses_per_list = shape.synapses_per_list;
  spec.bias_mant = shape.bias_mant;
  spec.weight_min = shape.weight_min;
  spec.weight_max = shape.weight_max;
  spec.seed = shape.seed;
  return spec;
}

}  // namespace sddpg::runtime
