#include "sddpg/compiler/compile.h"

#include <algorithm>
#include <map>

#include "layout.h"
#include "sddpg/loihi_model/synapse_memory.h"

namespace sddpg::compiler {
namespace {

constexpr int kWeightBits = 8;
constexpr char kCompilerName[] = "sddpgc 0.1.0";

lnet::SignMode ToLnet(loihi::SignMode mode) {
  switch (mode) {
    case loihi::SignMode::kMixed:
      return lnet::SignMode::Mixed;
    case loihi::SignMode::kExcitatory:
      return lnet::SignMode::Excitatory;
    case loihi::SignMode::kInhibitory:
      return lnet::SignMode::Inhibitory;
  }
  return lnet::SignMode::Invalid;
}

struct Endpoint {
  std::uint32_t core = 0;
  std::uint16_t chip = 0;
  std::uint32_t compartment = 0;
};

// Route: builds every core's compartments, profiles, input axons with their
// synapse lists, and (after all cores exist) every compartment's output axons.
struct Router {
  const Network& net;
  const std::vector<CoreBuild>& builds;
  ir::Program& program;
  // Per population, per neuron: where it lives.
  std::vector<std::vector<Endpoint>> where;
  // Per population, per neuron: the input axons its spikes go to, and the
  // atom each spike carries (0 unless the axon is a population axon).
  struct Fanout {
    lnet::AxonTarget target;
    std::uint16_t atom = 0;
  };
  std::vector<std::vector<std::vector<Fanout>>> fanout;

  Status Run(std::uint32_t timesteps) {
    where.resize(net.NumPopulations());
    fanout.resize(net.NumPopulations());
    for (int pop = 0; pop < net.NumPopulations(); ++pop) {
      where[pop].resize(net.PopulationSize(pop));
      fanout[pop].resize(net.PopulationSize(pop));
    }
    for (std::uint32_t id = 0; id < builds.size(); ++id) {
      const loihi::CoreLocation loc = LocationOf(id);
      for (const SliceOnCore& s : builds[id].slices) {
        for (int i = 0; i < s.count; ++i) {
          where[s.population][s.first + i] = {id, static_cast<std::uint16_t>(loc.chip),
                                              static_cast<std::uint32_t>(s.first_compartment + i)};
        }
      }
    }
    for (std::uint32_t id = 0; id < builds.size(); ++id) {
      RETURN_IF_ERROR(BuildCore(id, timesteps));
    }
    for (std::uint32_t id = 0; id < builds.size(); ++id) {
      lnet::CoreT& core = *program.cores[id];
      core.out_axon_offset.assign(core.num_compartments + 1, 0);
      std::vector<std::pair<int, int>> neuron_of(core.num_compartments, {-1, -1});
      for (const SliceOnCore& s : builds[id].slices) {
        for (int i = 0; i < s.count; ++i)
          neuron_of[s.first_compartment + i] = {s.population, s.first + i};
      }
      for (std::uint32_t c = 0; c < core.num_compartments; ++c) {
        const auto [pop, n] = neuron_of[c];
        if (pop >= 0) {
          for (const Fanout& f : fanout[pop][n]) {
            core.out_axons.push_back(f.target);
            core.out_axon_atom.push_back(f.atom);
          }
        }
        core.out_axon_offset[c + 1] = static_cast<std::uint32_t>(core.out_axons.size());
      }
      // Atoms are written only where one is not 0 (lnet: empty means all 0),
      // so a program without population spikes keeps its version-1 bytes.
      if (std::all_of(core.out_axon_atom.begin(), core.out_axon_atom.end(),
                      [](std::uint16_t a) { return a == 0; })) {
        core.out_axon_atom.clear();
      }
      if (core.out_axons.size() > static_cast<std::size_t>(loihi::kCoreLimits.output_axons)) {
        return ResourceExhaustedError("core " + std::to_string(id) + " (" + Contents(id) +
                                      "): output axons (" + std::to_string(core.out_axons.size()) +
                                      ") exceed the per-core limit of " +
                                      std::to_string(loihi::kCoreLimits.output_axons) +
                                      "; the layer's fan-out spans too many target cores");
      }
    }
    return OkStatus();
  }

  std::string Contents(std::uint32_t id) const {
    std::string out;
    for (const SliceOnCore& s : builds[id].slices) {
      if (!out.empty()) out += " ";
      out += net.PopulationName(s.population) + "[" + std::to_string(s.first) + ".." +
             std::to_string(s.first + s.count - 1) + "]";
    }
    return out;
  }

  // `delays`: per entry, extra steps (empty: all 0), stored in `delay_bits`
  // per entry. Core.synapse_delay and Core.axon_delay_bits are filled for
  // every axon and cleared at the end of BuildCore if the core has no delay.
  std::uint32_t AddAxon(lnet::CoreT& core, loihi::SignMode sign, bool dense,
                        const std::vector<std::pair<std::uint32_t, std::int32_t>>& entries,
                        std::uint64_t* bits, const std::vector<std::uint8_t>& delays = {},
                        int delay_bits = 0) {
    const std::uint32_t axon = core.num_input_axons++;
    core.axon_delay_bits.push_back(static_cast<std::uint8_t>(delay_bits));
    for (std::size_t e = 0; e < entries.size(); ++e) {
      core.synapse_delay.push_back(delays.empty() ? 0 : delays[e]);
    }
    core.axon_format.emplace_back(
        ToLnet(sign), 0, kWeightBits,
        dense ? lnet::SynapseEncoding::Dense : lnet::SynapseEncoding::Sparse);
    std::uint32_t lowest = entries.front().first, highest = lowest;
    for (const auto& [compartment, weight] : entries) {
      core.synapses.emplace_back(static_cast<std::uint16_t>(compartment),
                                 static_cast<std::int16_t>(weight));
      lowest = std::min(lowest, compartment);
      highest = std::max(highest, compartment);
    }
    core.axon_synapse_offset.push_back(static_cast<std::uint32_t>(core.synapses.size()));
    *bits += static_cast<std::uint64_t>(*loihi::SynapseListBits(
        static_cast<std::int64_t>(entries.size()), kWeightBits,
        dense ? loihi::SynapseEncoding::kDense : loihi::SynapseEncoding::kSparse,
        static_cast<int>(highest - lowest), delay_bits));
    return axon;
  }

  // A spike route into a population axon, waiting for the core's discrete
  // axon count (population axons are numbered after them).
  struct PendingSpike {
    int population = 0;
    int neuron = 0;
    std::uint32_t pop_axon = 0;  // index into Core.pop_axons
    std::uint16_t atom = 0;
  };

  // The population axons and shared tables of one slice of a shared layer.
  void AddSharedSlice(lnet::CoreT& core, const SliceOnCore& s, int layer, int source_pop,
                      std::uint64_t* bits, std::vector<PendingSpike>* pending) {
    const SharedSlice shared = net.SharedSliceOf(layer, s.first, s.count, false);
    const int atoms = net.shared_atoms[static_cast<std::size_t>(layer)];
    const int positions = net.layers[static_cast<std::size_t>(layer)].report.inputs / atoms;
    const auto first_table = static_cast<std::uint32_t>(core.pop_tables.size());
    if (core.pop_row_offset.empty()) core.pop_row_offset.push_back(0);
    for (const SharedTable& table : shared.tables) {
      const auto first_row = static_cast<std::uint32_t>(core.pop_row_offset.size() - 1);
      core.pop_tables.emplace_back(
          first_row, static_cast<std::uint32_t>(atoms),
          lnet::SynapseFormat(ToLnet(table.sign), 0, kWeightBits, lnet::SynapseEncoding::Sparse));
      for (const SharedRow& row : table.rows) {
        for (std::size_t e = 0; e < row.index.size(); ++e) {
          core.pop_synapses.emplace_back(row.index[e], static_cast<std::int16_t>(row.weight[e]));
        }
        core.pop_row_offset.push_back(static_cast<std::uint32_t>(core.pop_synapses.size()));
      }
      *bits += static_cast<std::uint64_t>(table.bits);
    }
    for (const SharedAxon& axon : shared.axons) {
      const auto pop_axon = static_cast<std::uint32_t>(core.pop_axons.size());
      core.pop_axons.emplace_back(first_table + static_cast<std::uint32_t>(axon.table),
                                  static_cast<std::uint32_t>(s.first_compartment + axon.base));
      const SharedTable& table = shared.tables[static_cast<std::size_t>(axon.table)];
      for (int a = 0; a < atoms; ++a) {
        // A spike whose row is empty would deliver nothing: the discrete
        // program has no list for it either, so it gets no route.
        if (table.rows[static_cast<std::size_t>(a)].index.empty()) continue;
        pending->push_back(
            {source_pop, a * positions + axon.position, pop_axon, static_cast<std::uint16_t>(a)});
      }
    }
  }

  Status BuildCore(std::uint32_t id, std::uint32_t timesteps) {
    const CoreBuild& build = builds[id];
    const loihi::CoreLocation loc = LocationOf(id);
    auto core = std::make_unique<lnet::CoreT>();
    core->id = id;
    core->location = std::make_unique<lnet::CoreLocation>(
        static_cast<std::uint16_t>(loc.chip), static_cast<std::uint8_t>(loc.tile_x),
        static_cast<std::uint8_t>(loc.tile_y), static_cast<std::uint8_t>(loc.core_in_tile));
    core->num_compartments = static_cast<std::uint32_t>(build.cost.compartments);
    std::map<ProfileKey, std::uint8_t> profile_index;
    // A read-out core (the partitioner gives read-outs cores of their own)
    // clips v below the read-out threshold, so its compartments never spike.
    bool readout_core = false;
    for (const SliceOnCore& s : build.slices)
      readout_core = readout_core || net.IsReadout(s.population);
    for (const ProfileKey& key : build.profiles) {
      profile_index[key] = static_cast<std::uint8_t>(core->profiles.size());
      const auto [du, dv, vth] = key;
      core->profiles.emplace_back(
          static_cast<std::uint16_t>(du), static_cast<std::uint16_t>(dv), vth, 0, 0, 1,
          readout_core ? loihi::kReadoutNegVmLimit : loihi::kNegVmLimitDefault,
          readout_core ? loihi::kReadoutPosVmLimit : loihi::kPosVmLimitMax);
    }
    core->compartment_profile.assign(core->num_compartments, 0);
    core->axon_synapse_offset.push_back(0);
    std::uint64_t bits = 0;
    std::vector<TargetList> lists;
    std::vector<std::pair<std::uint32_t, std::int32_t>> entries;
    std::vector<std::uint8_t> entry_delays;
    std::vector<PendingSpike> pending;
    for (const SliceOnCore& s : build.slices) {
      const auto keys = net.ProfilesOf(s.population, s.first, s.count);
      auto slice = std::make_unique<lnet::NeuronSliceT>();
      slice->first_compartment = static_cast<std::uint32_t>(s.first_compartment);
      slice->count = static_cast<std::uint32_t>(s.count);
      if (s.population < kFirstLayerPopulation) {
        const std::uint8_t profile = profile_index.at(*keys.begin());
        const bool relays = s.population == kRelayPopulation;
        slice->role = relays ? lnet::SliceRole::InputRelay : lnet::SliceRole::Bias;
        slice->layer = relays ? 0 : static_cast<std::uint32_t>(s.first);
        slice->first_neuron = relays ? static_cast<std::uint32_t>(s.first) : 0;
        for (int i = 0; i < s.count; ++i) {
          const auto compartment = static_cast<std::uint32_t>(s.first_compartment + i);
          core->compartment_profile[compartment] = profile;
          const std::uint32_t axon = AddAxon(*core, loihi::SignMode::kExcitatory, true,
                                             {{compartment, net.relay_weight}}, &bits);
          if (relays) {
            auto port = std::make_unique<lnet::InputPortT>();
            port->input = static_cast<std::uint32_t>(s.first + i);
            port->chip = static_cast<std::uint16_t>(loc.chip);
            port->core = id;
            port->axon = axon;
            program.input_ports.push_back(std::move(port));
          } else {
            // Bias neuron k feeds layer k; SDDPG.md 6: it fires at k+1..k+T.
            const std::uint32_t layer = static_cast<std::uint32_t>(s.first + i);
            auto train = std::make_unique<lnet::BiasSpikeTrainT>();
            train->layer = layer;
            train->chip = static_cast<std::uint16_t>(loc.chip);
            train->core = id;
            train->axon = axon;
            train->window = std::make_unique<lnet::StepWindow>(layer + 1, layer + timesteps);
            program.schedule->bias_trains.push_back(std::move(train));
          }
        }
        core->slices.push_back(std::move(slice));
        continue;
      }
      const int layer = s.population - kFirstLayerPopulation;
      const ir::QuantizedLayer& q = net.layers[layer];
      slice->role = lnet::SliceRole::Neuron;
      slice->layer = static_cast<std::uint32_t>(layer);
      slice->first_neuron = static_cast<std::uint32_t>(s.first);
      core->slices.push_back(std::move(slice));
      for (int i = 0; i < s.count; ++i) {
        core->compartment_profile[s.first_compartment + i] =
            profile_index.at({q.report.decay_u, q.report.decay_v, q.neuron_vth_mant[s.first + i]});
      }
      const int inputs = q.report.inputs;
      const int source_pop = layer == 0 ? kRelayPopulation : s.population - 1;
      // A shared layer's inputs become population axons (AddSharedSlice).
      for (int src = net.Shared(layer) ? inputs : 0; src < net.SourceCount(layer); ++src) {
        net.ListsInto(layer, src, s.first, s.count, &lists);
        for (const TargetList& list : lists) {
          const int span = list.targets.back() - list.targets.front();
          const int delay_bits = net.DelayBits(layer);
          const bool use_dense = EncodeList(static_cast<std::int64_t>(list.targets.size()), span,
                                            net.encoding, delay_bits)
                                     .dense;
          entries.clear();
          entry_delays.clear();
          if (use_dense) {
            std::size_t next = 0;
            for (int t = list.targets.front(); t <= list.targets.back(); ++t) {
              const bool present = next < list.targets.size() && list.targets[next] == t;
              entries.emplace_back(static_cast<std::uint32_t>(s.first_compartment + t),
                                   present ? list.weights[next] : 0);
              entry_delays.push_back(present ? list.delays[next] : 0);
              next += present ? 1 : 0;
            }
          } else {
            for (std::size_t e = 0; e < list.targets.size(); ++e) {
              entries.emplace_back(
                  static_cast<std::uint32_t>(s.first_compartment + list.targets[e]),
                  list.weights[e]);
              entry_delays.push_back(list.delays[e]);
            }
          }
          const std::uint32_t axon =
              AddAxon(*core, list.sign, use_dense, entries, &bits, entry_delays, delay_bits);
          const bool is_bias = src == inputs;
          const bool is_recurrent = src > inputs;
          const int pop = is_bias ? kBiasPopulation : (is_recurrent ? s.population : source_pop);
          const int neuron = is_bias ? layer : (is_recurrent ? src - inputs - 1 : src);
          fanout[pop][neuron].push_back(
              {lnet::AxonTarget(static_cast<std::uint16_t>(loc.chip), id, axon), 0});
        }
      }
      if (net.Shared(layer)) AddSharedSlice(*core, s, layer, source_pop, &bits, &pending);
    }
    // Population axons are numbered after every discrete axon of the core.
    for (const PendingSpike& p : pending) {
      fanout[p.population][p.neuron].push_back(
          {lnet::AxonTarget(static_cast<std::uint16_t>(loc.chip), id,
                            core->num_input_axons + p.pop_axon),
           p.atom});
    }
    // Delays are stored only where some list has delay bits, so a program
    // without them keeps the bytes (and schema version) it had before.
    if (std::all_of(core->axon_delay_bits.begin(), core->axon_delay_bits.end(),
                    [](std::uint8_t b) { return b == 0; })) {
      core->axon_delay_bits.clear();
      core->synapse_delay.clear();
    }
    core->synapse_bits = bits;
    if (bits != static_cast<std::uint64_t>(build.cost.synapse_bits)) {
      return InternalError("core " + std::to_string(id) + ": routed " + std::to_string(bits) +
                           " synapse bits but partition accounted " +
                           std::to_string(build.cost.synapse_bits));
    }
    program.cores.push_back(std::move(core));
    return OkStatus();
  }
};

// A recurrent layer's spikes of its last step T reach it one step later,
// after its reset, and Loihi cannot drop a message in flight. The schedule
// resets such a layer twice (after step T, and after the step that stray
// input arrives), which clears it only if that input alone cannot make a
// neuron fire from rest: u = v = q, so sum of the positive recurrent
// weights <= vth_mant (both in integer weight units, q = w * 2^6, vth =
// vth_mant * 2^6, and a spike needs v > vth).
Status CheckRecurrentLayersSettle(const Network& net) {
  for (const ir::QuantizedLayer& q : net.layers) {
    if (q.recurrent_weights.empty()) continue;
    const int n = q.report.outputs;
    for (int target = 0; target < n; ++target) {
      std::int64_t excitation = 0;
      for (int source = 0; source < n; ++source) {
        excitation +=
            std::max(0, q.recurrent_weights[static_cast<std::size_t>(target) * n + source]);
      }
      if (excitation > q.neuron_vth_mant[target]) {
        return UnimplementedError(
            q.report.name + " neuron " + std::to_string(target) +
            ": its recurrent weights add up to " + std::to_string(excitation) +
            " (integer units), above its threshold mantissa " +
            std::to_string(q.neuron_vth_mant[target]) +
            "; the layer's spikes of step T, which arrive after its reset, could make it fire "
            "again, and the next inference would not start from rest (the chip cannot drop a "
            "spike in flight). A recurrent layer needs its positive recurrent weights per neuron "
            "to sum to at most V_th, or --inference-reset host (the host resets the chip state "
            "between inferences, as loihi-emu run --events does).");
      }
    }
  }
  return OkStatus();
}

// --conv shared: which convolution layers become population axons. A layer
// stays discrete (and the report says why) when it is recurrent, has more
// channels than a population axon has atoms, or when its tables would not
// take fewer synapse bits than its discrete lists, judged on slices of one
// core's worth of neurons.
std::vector<ConvLayerReport> ChooseConvLowering(const ir::SanModel& model,
                                                const CompileOptions& options, Network* net) {
  std::vector<ConvLayerReport> reports;
  net->shared_atoms.assign(model.layers.size(), 0);
  net->source_index.resize(model.layers.size());
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    const ir::SanLayer& layer = model.layers[k];
    if (layer.input_channels <= 0) continue;
    ConvLayerReport r;
    r.name = layer.dense.name;
    r.atoms = layer.input_channels;
    r.positions = layer.dense.inputs / layer.input_channels;
    if (options.conv == ConvLowering::kDense) {
      r.reason = "--conv dense";
    } else if (layer.dense.HasDelays()) {
      r.reason = "synaptic delays (population tables are lowered without delays)";
    } else if (layer.recurrent.has_value()) {
      r.reason = "recurrent layer (population axons are lowered for feed-forward inputs only)";
    } else if (r.atoms > loihi::kMaxPopulationAtoms) {
      r.reason = std::to_string(r.atoms) + " channels, more than the " +
                 std::to_string(loihi::kMaxPopulationAtoms) + " atoms of a population axon";
    } else {
      const int size = layer.dense.outputs;
      net->source_index[k] = IndexSources(net->layers[k]);
      net->shared_atoms[k] = r.atoms;
      std::int64_t shared_bits = 0, discrete_bits = 0;
      const int chunk = loihi::kCoreLimits.compartments;
      for (int first = 0; first < size; first += chunk) {
        const SharedSlice slice =
            net->SharedSliceOf(static_cast<int>(k), first, std::min(chunk, size - first), true);
        shared_bits += slice.table_bits;
        discrete_bits += slice.discrete_bits;
      }
      if (shared_bits >= discrete_bits) {
        net->shared_atoms[k] = 0;
        net->source_index[k] = {};
        r.reason = "shared tables would take " + std::to_string(shared_bits) +
                   " synapse bits, not fewer than the discrete lists' " +
                   std::to_string(discrete_bits);
      } else {
        r.shared = true;
      }
    }
    reports.push_back(std::move(r));
  }
  if (std::none_of(net->shared_atoms.begin(), net->shared_atoms.end(),
                   [](int a) { return a > 0; })) {
    net->shared_atoms.clear();
    net->source_index.clear();
  }
  return reports;
}

// The layers' memory as placed: a shared layer's tables against the same
// slices as discrete lists, a discrete layer's routed lists.
void FillConvReports(const Network& net, const std::vector<CoreBuild>& builds,
                     const ir::SanModel& model, std::vector<ConvLayerReport>* reports) {
  std::size_t next = 0;
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    if (model.layers[k].input_channels <= 0) continue;
    ConvLayerReport& r = (*reports)[next++];
    const int pop = kFirstLayerPopulation + static_cast<int>(k);
    for (const CoreBuild& b : builds) {
      for (const SliceOnCore& s : b.slices) {
        if (s.population != pop) continue;
        if (r.shared) {
          const SharedSlice slice = net.SharedSliceOf(static_cast<int>(k), s.first, s.count, true);
          r.tables += slice.tables.size();
          r.population_axons += slice.axons.size();
          r.table_entries += static_cast<std::uint64_t>(slice.entries);
          r.synapse_bits += static_cast<std::uint64_t>(slice.table_bits);
          r.discrete_bits += static_cast<std::uint64_t>(slice.discrete_bits);
          r.discrete_axons += static_cast<std::uint64_t>(slice.discrete_axons);
        } else {
          // Everything but the bias list: the layer's inputs as placed.
          const SliceCost cost = net.CostOf(pop, s.first, s.count);
          std::vector<TargetList> lists;
          std::int64_t bias_bits = 0, bias_axons = 0;
          net.ListsInto(static_cast<int>(k), net.layers[k].report.inputs, s.first, s.count, &lists);
          for (const TargetList& list : lists) {
            bias_axons += 1;
            bias_bits += EncodeList(static_cast<std::int64_t>(list.targets.size()),
                                    list.targets.back() - list.targets.front(), net.encoding)
                             .bits;
          }
          r.synapse_bits += static_cast<std::uint64_t>(cost.synapse_bits - bias_bits);
          r.discrete_bits += static_cast<std::uint64_t>(cost.synapse_bits - bias_bits);
          r.discrete_axons += static_cast<std::uint64_t>(cost.input_axons - bias_axons);
        }
      }
    }
  }
}

std::vector<std::string> OptionStrings(const CompileOptions& o) {
  return {"timesteps=" + std::to_string(o.timesteps),
          "weight_rounding=" + std::string(loihi::WeightRoundingName(o.weight_rounding)),
          "scaling=" + std::string(ScalingName(o.scaling)),
          "threshold_profiles=" + std::to_string(o.threshold_profiles),
          "sign_mode=" + std::string(SignHandlingName(o.sign_handling)),
          "reference_decays=" + std::string(o.reference_decays ? "true" : "false"),
          "placement=" + std::string(PlacementName(o.placement)),
          "synapse_encoding=" + std::string(SynapseEncodingChoiceName(o.synapse_encoding)),
          "spread_cores=" + std::to_string(o.spread_cores),
          "chips=" + std::to_string(o.max_chips),
          "relay_weight=" + std::to_string(o.relay_weight),
          "relay_vth_mant=" + std::to_string(o.relay_vth_mant)};
}

}  // namespace

StatusOr<CompileResult> Compile(const ir::SanModel& model, const CompileOptions& options) {
  for (std::size_t k = 0; k < model.layers.size(); ++k) {
    if (!model.layers[k].neuron.reset_subtracts) continue;
    return UnimplementedError(
        "layer " + std::to_string(k) + " ('" + model.layers[k].dense.name +
        "') resets by subtraction (v -= V_th, --nir-reset subtract), which a Loihi 1 "
        "compartment cannot do: it sets v to 0 after a spike, and a self-connection of weight "
        "-V_th would act on the next step's current, not on v. Compile with --nir-reset zero to "
        "accept reset-to-zero dynamics knowingly, and measure what that costs against the "
        "trained model with `sddpgc verify PROGRAM.lnet MODEL.nir --events EVENTS.csv "
        "--nir-reset subtract`");
  }
  if (options.timesteps < 1 || options.timesteps > 100000) {
    return InvalidArgumentError("--timesteps " + std::to_string(options.timesteps) +
                                " must be in 1..100000");
  }
  if (options.max_chips < 1 || options.max_chips > 0xffff) {
    return InvalidArgumentError("--chips " + std::to_string(options.max_chips) +
                                " must be at least 1");
  }
  if (options.relay_vth_mant < 0 || options.relay_weight <= options.relay_vth_mant ||
      options.relay_weight > loihi::kWeightMax) {
    return InvalidArgumentError("relay weight " + std::to_string(options.relay_weight) +
                                " must exceed the relay threshold mantissa " +
                                std::to_string(options.relay_vth_mant) + " and be at most 255");
  }
  ir::SanModel timed = model;
  timed.timesteps = options.timesteps;

  // Quantize and Lower.
  Network net;
  net.num_inputs = model.num_inputs;
  net.sign = options.sign_handling;
  net.encoding = options.synapse_encoding;
  net.relay_weight = options.relay_weight;
  net.relay_vth_mant = options.relay_vth_mant;
  ASSIGN_OR_RETURN(net.layers, Quantize(timed, options));
  net.IndexBySource();
  if (!options.host_resets_between_inferences) RETURN_IF_ERROR(CheckRecurrentLayersSettle(net));
  std::vector<ConvLayerReport> conv_layers = ChooseConvLowering(model, options, &net);

  // Partition and Place.
  ASSIGN_OR_RETURN(const std::vector<CoreBuild> builds, Partition(net, options));

  CompileResult result;
  ir::Program& program = result.program;
  const std::uint32_t num_chips =
      static_cast<std::uint32_t>((builds.size() + loihi::kCoresPerChip - 1) / loihi::kCoresPerChip);
  program.geometry = std::make_unique<lnet::GeometryT>();
  program.geometry->num_chips = static_cast<std::uint16_t>(num_chips);
  program.geometry->tiles_x = loihi::kMeshTilesX;
  program.geometry->tiles_y = loihi::kMeshTilesY;
  program.geometry->cores_per_tile = loihi::kCoresPerTile;
  program.num_inputs = static_cast<std::uint32_t>(model.num_inputs);
  program.num_outputs = static_cast<std::uint32_t>(model.num_outputs());

  // Schedule: a host spike takes one hop to its relay, and every layer one
  // more, so the outputs lag the inputs by 1 + layers steps.
  const std::uint32_t T = static_cast<std::uint32_t>(options.timesteps);
  const std::uint32_t layers = static_cast<std::uint32_t>(model.layers.size());
  const std::uint32_t depth = 1 + layers;
  program.schedule = std::make_unique<lnet::EpochScheduleT>();
  lnet::EpochScheduleT& schedule = *program.schedule;
  schedule.timesteps = T;
  schedule.pipeline_depth = depth;
  schedule.epoch_length = T + depth;
  schedule.input_window = std::make_unique<lnet::StepWindow>(1, T);
  schedule.output_window = std::make_unique<lnet::StepWindow>(depth + 1, depth + T);

  // Route.
  Router router{net, builds, program, {}, {}};
  RETURN_IF_ERROR(router.Run(T));

  // A host spike sent at step t makes its relay spike at t+1 and layer k spike
  // at t+2+k, so layer k works at steps k+3..k+T+2. Clear it at the end of
  // its last one: nothing it still holds leaks into later steps, and it
  // starts the next epoch from zero like the float model. Relays and bias
  // neurons clear themselves (dU = dV = 4095) and need no reset.
  //
  // A recurrent layer's spike at step s reaches it at s+1, which is exactly
  // o(t-1) of its next algorithmic step; its spikes of step k+T+2 arrive at
  // k+T+3, after the reset, so it is cleared a second time at the end of
  // k+T+3 (CheckRecurrentLayersSettle guarantees it cannot fire then). For
  // the last layer that step is step 1 of the next epoch, when the layer is
  // still idle (it starts at step k+3 >= 4).
  for (std::uint32_t k = 0; k < layers; ++k) {
    const bool recurrent = !net.layers[k].recurrent_weights.empty();
    for (std::uint32_t id = 0; id < builds.size(); ++id) {
      for (const SliceOnCore& s : builds[id].slices) {
        if (s.population != kFirstLayerPopulation + static_cast<int>(k)) continue;
        for (int pass = 0; pass < (recurrent ? 2 : 1); ++pass) {
          auto reset = std::make_unique<lnet::ResetActionT>();
          reset->step = (k + T + 2 + pass - 1) % schedule.epoch_length + 1;
          reset->core = id;
          reset->first_compartment = static_cast<std::uint32_t>(s.first_compartment);
          reset->count = static_cast<std::uint32_t>(s.count);
          schedule.resets.push_back(std::move(reset));
        }
      }
    }
  }
  std::stable_sort(schedule.resets.begin(), schedule.resets.end(),
                   [](const auto& a, const auto& b) { return a->step < b->step; });
  const int out_pop = net.NumPopulations() - 1;
  for (int j = 0; j < model.num_outputs(); ++j) {
    auto port = std::make_unique<lnet::OutputPortT>();
    port->output = static_cast<std::uint32_t>(j);
    port->core = router.where[out_pop][j].core;
    port->compartment = router.where[out_pop][j].compartment;
    const ir::QuantizedLayer& last = net.layers.back();
    if (last.readout) {
      // v is in q units: a weight w_int adds w_int * 2^6 (weight_exp 0).
      port->readout_scale = last.neuron_scale[static_cast<std::size_t>(j)] *
                            static_cast<double>(std::int64_t{1} << loihi::kWeightAlignShift);
    }
    program.output_ports.push_back(std::move(port));
  }

  // Quantization metadata and provenance.
  CompileReport& report = result.report;
  report.options = options;
  FillConvReports(net, builds, model, &conv_layers);
  report.conv_layers = std::move(conv_layers);
  for (std::size_t k = 0; k < net.layers.size(); ++k) {
    const ir::QuantizedLayer& q = net.layers[k];
    auto meta = std::make_unique<lnet::LayerQuantizationT>();
    meta->name = q.report.name;
    meta->inputs = static_cast<std::uint32_t>(q.report.inputs);
    meta->outputs = static_cast<std::uint32_t>(q.report.outputs);
    meta->scale = q.report.scale;
    meta->vth_mant = q.report.vth_mant;
    meta->weight_rounding = ir::ToLnet(options.weight_rounding);
    meta->scaling = options.scaling == Scaling::kPerNeuron ? lnet::ScalingMode::PerNeuron
                                                           : lnet::ScalingMode::PerLayer;
    if (options.scaling == Scaling::kPerNeuron) {
      meta->neuron_scales.assign(q.neuron_scale.begin(), q.neuron_scale.end());
    }
    meta->decay_u = static_cast<std::uint16_t>(q.report.decay_u);
    meta->decay_v = static_cast<std::uint16_t>(q.report.decay_v);
    meta->effective_current_decay = q.report.effective_current_decay;
    meta->effective_voltage_decay = q.report.effective_voltage_decay;
    meta->weights_rounded_to_zero = q.report.weights_rounded_to_zero;
    meta->values_clipped = q.report.values_clipped;
    meta->max_abs_error = q.report.max_abs_error;
    meta->mean_abs_error = q.report.mean_abs_error;
    program.layers.push_back(std::move(meta));

    ir::LayerReport layer_report = q.report;
    for (const CoreBuild& b : builds) {
      for (const SliceOnCore& s : b.slices) {
        layer_report.cores += s.population == kFirstLayerPopulation + static_cast<int>(k);
      }
    }
    if (q.report.worst_case_q > loihi::kQMax) {
      report.warnings.push_back(
          layer_report.name + ": if every input spiked at once with the same sign, q would reach " +
          std::to_string(q.report.worst_case_q) + ", past the 21-bit accumulator's " +
          std::to_string(loihi::kQMax) + " (it would wrap)");
    }
    report.layers.push_back(std::move(layer_report));
  }
  program.provenance = std::make_unique<lnet::ProvenanceT>();
  if (options.source_provenance) {
    program.provenance->source_files = model.provenance.source_files;
    program.provenance->source_format = model.provenance.format;
    program.provenance->conversions = model.provenance.conversions;
  }
  program.provenance->conversions.push_back(
      std::string(ScalingName(options.scaling)) + " rescaling to 8-bit weights (" +
      std::string(loihi::WeightRoundingName(options.weight_rounding)) + ", " +
      std::string(SignHandlingName(options.sign_handling)) + " sign groups)");
  program.provenance->compiler = kCompilerName;
  program.provenance->compiler_options = OptionStrings(options);
  // Only a model with convolution layers records how they were stored, so a
  // program without any keeps the option list it always had.
  if (std::any_of(model.layers.begin(), model.layers.end(),
                  [](const ir::SanLayer& l) { return l.input_channels > 0; })) {
    program.provenance->compiler_options.push_back(
        options.conv == ConvLowering::kShared ? "conv=shared" : "conv=dense");
  }
  if (options.host_resets_between_inferences) {
    program.provenance->compiler_options.push_back(kHostResetOption);
  }

  report.source.clear();
  for (std::size_t i = 0; i < model.provenance.source_files.size(); ++i) {
    report.source += (i ? " + " : "") + model.provenance.source_files[i];
  }
  report.source += " (" + model.provenance.format + ")";
  report.chips = static_cast<int>(num_chips);
  report.epoch_length = schedule.epoch_length;
  report.pipeline_depth = depth;
  for (std::uint32_t id = 0; id < builds.size(); ++id) {
    const lnet::CoreT& core = *program.cores[id];
    CoreReport c;
    c.id = id;
    c.chip = core.location->chip();
    c.tile_x = core.location->tile_x();
    c.tile_y = core.location->tile_y();
    c.core_in_tile = core.location->core_in_tile();
    c.contents = router.Contents(id);
    c.compartments = core.num_compartments;
    // Axon-config slots: a population axon takes two.
    c.input_axons = core.num_input_axons +
                    static_cast<std::uint32_t>(loihi::kPop32AxonSlots * core.pop_axons.size());
    c.output_axons = static_cast<std::uint32_t>(core.out_axons.size());
    c.synapses = core.synapses.size() + core.pop_synapses.size();
    c.synapse_bits = core.synapse_bits;
    c.profiles = static_cast<std::uint32_t>(core.profiles.size());
    c.delays = ir::DelaysOf(core);
    report.cores.push_back(std::move(c));
  }

  // Validate: the checks every reader applies, so what we write will load.
  Status valid = ir::ValidateProgram(program);
  if (!valid.ok()) return InternalError("compiled program fails validation: " + valid.message());
  return result;
}

}  // namespace sddpg::compiler
