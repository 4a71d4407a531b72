// The delivery planner: Engine::Create's preparation of the flat tables
// (engine_state.h) from a validated Program. It lays out every core's
// compartments, profiles and input axons globally, turns each synapse list
// into a dense padded row or a sparse scatter (engine.h, "choices"), groups
// the rows by target range, merges a compartment's rows into one group, and
// sizes every queue and bucket to its maximum so that Step never allocates.
#include <algorithm>
#include <bit>
#include <cassert>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <map>
#include <set>
#include <tuple>
#include <utility>
#include <vector>

#include "engine_state.h"

namespace sddpg::runtime {

using engine_internal::kDelayedGroup;
using engine_internal::kMaxRowWidthPerSynapse;
using engine_internal::kNarrowList;
using engine_internal::kNoGroup;
using engine_internal::kQUnitShift;
using engine_internal::kRowPad;
using engine_internal::kWideTargetLimit;
using engine_internal::RouteTotals;

Status Engine::Impl::Build(const ir::Program& program, const EngineOptions& engine_options) {
  RETURN_IF_ERROR(ir::ValidateProgram(program));
  Impl& e = *this;
  const EngineOptions& options = engine_options;
  e.options = options;
  // nengo-loihi's update reads q modulo 2^16 only (kernels/block_add.h), so
  // its rows are summed in 16-bit lanes; Lava's int32 arithmetic needs all of q.
  const bool nengo = options.arithmetic_mode == loihi::ArithmeticMode::kNengoLoihi;
  e.block_add = nengo ? kernels::SelectBlockAdd16(options.simd_path)
                      : kernels::SelectBlockAdd(options.simd_path);
  e.block_add8 = nengo ? kernels::SelectBlockAdd8(options.simd_path) : nullptr;
  e.num_inputs = program.num_inputs;
  e.num_outputs = program.num_outputs;
  e.num_layers = static_cast<std::uint32_t>(program.layers.size());
  e.has_delays = ir::UsesSynapticDelays(program);
  if (e.has_delays && !e.delays_supported) {
    return UnimplementedError(
        "the program has synaptic delays (lnet schema 4), which the batched engine does not "
        "step; run its inferences one at a time (loihi-emu run without --batch)");
  }
  RETURN_IF_ERROR(e.PartitionShares(program));

  // Totals, checked to fit the 32-bit indices of the flat tables.
  std::uint64_t total_comp = 0;
  std::uint64_t total_axons = 0;
  std::uint64_t total_syn = 0;
  std::uint64_t total_out = 0;
  std::uint64_t total_profiles = 0;
  for (const auto& c : program.cores) {
    total_comp += c->num_compartments;
    total_axons += c->num_input_axons;
    total_syn += c->synapses.size();
    total_out += c->out_axons.size();
    total_profiles += c->profiles.size();
  }
  std::uint64_t host_cap = options.max_host_spikes_per_step;
  if (host_cap == 0) host_cap = std::max<std::uint64_t>(64, total_axons);
  constexpr std::uint64_t kMax32 = 0xFFFFFFF0u;
  if (total_comp > kMax32 || total_axons > kMax32 || total_syn > kMax32 ||
      total_out + host_cap > kMax32 || total_profiles > kMax32) {
    return ResourceExhaustedError(Cat("program too large for the engine's 32-bit tables (",
                                      total_comp, " compartments, ", total_axons, " input axons, ",
                                      total_syn, " synapses, ", total_out, " output axons)"));
  }

  if (options.weight_exp_rounding == loihi::WeightExpRounding::kPerAccumulatedSum) {
    for (const auto& c : program.cores) {
      for (const lnet::PopulationTable& t : c->pop_tables) {
        if (t.format().weight_exp() < 0) {
          return UnimplementedError(
              Cat("core ", c->id, ": a population table has weight_exp ",
                  static_cast<int>(t.format().weight_exp()),
                  " < 0 with WeightExpRounding::kPerAccumulatedSum (Lava) is not implemented; "
                  "use kPerSynapse (nengo-loihi)"));
        }
      }
      for (std::size_t a = 0; a < c->axon_format.size(); ++a) {
        if (c->axon_format[a].weight_exp() < 0) {
          return UnimplementedError(
              Cat("core ", c->id, ": input axon ", a, ": weight_exp ",
                  static_cast<int>(c->axon_format[a].weight_exp()),
                  " < 0 with WeightExpRounding::kPerAccumulatedSum (Lava) is not implemented; "
                  "use kPerSynapse (nengo-loihi)"));
        }
      }
    }
  }

  // Population axons (lnet schema 2): every (population axon, atom) that
  // some output axon names becomes one engine axon after the core's
  // discrete ones, holding that atom's row of the shared table with the
  // axon's compartment base added. Delivery then runs exactly as for a
  // discrete list (the same rows, groups and counters), so a population
  // spike costs the step nothing extra; the table's sharing is a property
  // of the chip's synapse memory (Core.synapse_bits), not of this process.
  // Key: population axon index (from 0) << 16 | atom, sorted per core.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> core_of_id;
  core_of_id.reserve(program.cores.size());
  for (std::size_t k = 0; k < program.cores.size(); ++k) {
    core_of_id.emplace_back(program.cores[k]->id, static_cast<std::uint32_t>(k));
  }
  std::sort(core_of_id.begin(), core_of_id.end());
  std::vector<std::vector<std::uint64_t>> pop_keys(program.cores.size());
  if (ir::UsesPopulationAxons(program)) {
    for (const auto& c : program.cores) {
      for (std::size_t j = 0; j < c->out_axons.size(); ++j) {
        const lnet::AxonTarget& t = c->out_axons[j];
        const auto it = std::lower_bound(core_of_id.begin(), core_of_id.end(),
                                         std::make_pair(t.core(), std::uint32_t{0}));
        const lnet::CoreT& dst = *program.cores[it->second];
        if (t.axon() < dst.num_input_axons) continue;
        const std::uint64_t atom = c->out_axon_atom.empty() ? 0 : c->out_axon_atom[j];
        pop_keys[it->second].push_back(std::uint64_t{t.axon() - dst.num_input_axons} << 16 | atom);
      }
    }
    for (auto& keys : pop_keys) {
      std::sort(keys.begin(), keys.end());
      keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
    }
  }
  std::uint64_t total_pop_axons = 0;
  for (const auto& keys : pop_keys) total_pop_axons += keys.size();
  if (total_axons + total_pop_axons > kMax32) {
    return ResourceExhaustedError(Cat("program too large for the engine's 32-bit tables (",
                                      total_axons + total_pop_axons, " input axons)"));
  }

  // Core slices and the id lookup.
  std::set<std::tuple<int, int, int>> tiles;
  std::uint32_t comp = 0;
  std::uint32_t axon = 0;
  for (std::size_t k = 0; k < program.cores.size(); ++k) {
    const lnet::CoreT& c = *program.cores[k];
    CoreSlice s;
    s.id = c.id;
    s.location = {c.location->chip(), c.location->tile_x(), c.location->tile_y(),
                  c.location->core_in_tile()};
    s.comp_begin = comp;
    s.comp_end = comp + c.num_compartments;
    s.axon_begin = axon;
    s.num_axons = c.num_input_axons;
    comp = s.comp_end;
    axon += c.num_input_axons + static_cast<std::uint32_t>(pop_keys[k].size());
    e.cores.push_back(s);
    e.id_to_index.emplace_back(c.id, static_cast<std::uint32_t>(k));
    tiles.emplace(s.location.chip, s.location.tile_x, s.location.tile_y);
  }
  std::sort(e.id_to_index.begin(), e.id_to_index.end());
  // The engine axon an output axon entry (target core index, axon, atom) delivers to.
  const auto engine_axon = [&](std::size_t dst_index, std::uint32_t dst_axon,
                               std::uint32_t atom) -> std::uint32_t {
    const CoreSlice& dst = e.cores[dst_index];
    if (dst_axon < dst.num_axons) return dst.axon_begin + dst_axon;
    const std::vector<std::uint64_t>& keys = pop_keys[dst_index];
    const std::uint64_t key = std::uint64_t{dst_axon - dst.num_axons} << 16 | atom;
    const auto it = std::lower_bound(keys.begin(), keys.end(), key);
    assert(it != keys.end() && *it == key);
    return dst.axon_begin + dst.num_axons + static_cast<std::uint32_t>(it - keys.begin());
  };
  e.tiles_in_use = static_cast<std::uint32_t>(tiles.size());

  e.u.assign(total_comp, 0);
  e.v.assign(total_comp, 0);
  e.refractory.assign(total_comp, 0);
  e.q.assign(total_comp + kRowPad, 0);
  if (e.has_delays) {
    // Each core with delays: (largest delay + 1) slots of its compartments.
    e.ring_slots.assign(program.cores.size(), 0);
    e.ring_base.assign(program.cores.size(), 0);
    e.pending_until.assign(program.cores.size(), 0);
    std::uint64_t ring = 0;
    for (std::size_t k = 0; k < program.cores.size(); ++k) {
      const lnet::CoreT& c = *program.cores[k];
      int largest = 0;
      for (std::uint8_t d : c.synapse_delay) largest = std::max<int>(largest, d);
      if (largest == 0) continue;
      e.ring_slots[k] = static_cast<std::uint32_t>(largest + 1);
      e.ring_base[k] = static_cast<std::uint32_t>(ring);
      ring += std::uint64_t{e.ring_slots[k]} * c.num_compartments;
      if (ring > kMax32) {
        return ResourceExhaustedError(
            Cat("program too large for the engine's 32-bit tables (", ring, " delay slots)"));
      }
    }
    e.delay_ring.assign(ring, 0);
  }
  e.last_spike_step.assign(total_comp, 0);
  e.emit.reserve(total_comp);
  // Slack: the emit phase's count sums read whole kCountBlock flag blocks.
  e.spiked.assign(total_comp + engine_internal::kCountBlock, 0);
  e.out_target.reserve(total_out);
  e.profiles.reserve(total_profiles);
  e.syn_offset.reserve(total_axons + total_pop_axons + 1);
  e.syn_offset.push_back(0);
  e.axon_group.reserve(total_axons + total_pop_axons);
  e.dense_row.reserve(total_axons + total_pop_axons);
  e.axon_ops.reserve(total_axons + total_pop_axons);
  e.axon_sparse_ops.reserve(total_axons + total_pop_axons);
  // (base, padded length) -> group index.
  std::map<std::pair<std::uint32_t, std::uint32_t>, std::uint32_t> group_index;
  std::vector<std::int16_t> units_scratch;
  std::vector<std::uint32_t> staged;  // compact_sparse: the sparse lists, axon by axon
  std::vector<bool> seen_scratch;
  e.axon_core.reserve(total_axons + total_pop_axons);
  // This rank's cores' lists at most (the sparse ones are kept, below); a
  // population axon's expanded lists may grow it further.
  std::uint64_t own_syn = 0;
  for (std::uint32_t k = e.rank_core_begin; k < e.rank_core_end; ++k) {
    own_syn += program.cores[k]->synapses.size();
  }
  const std::uint64_t syn_cap = std::max<std::uint64_t>(
      own_syn, e.rank_core_begin == 0 && e.rank_core_end == program.cores.size() ? total_syn : 0);
  if (e.compact_sparse) {
    staged.reserve(syn_cap);
  } else {
    e.weight.reserve(syn_cap);
    e.target.reserve(syn_cap);
  }

  for (std::size_t k = 0; k < program.cores.size(); ++k) {
    const lnet::CoreT& c = *program.cores[k];
    const CoreSlice& slice = e.cores[k];

    const auto profile_base = static_cast<std::uint32_t>(e.profiles.size());
    for (std::size_t p = 0; p < c.profiles.size(); ++p) {
      auto params =
          loihi::MakeStepParams(ir::ToModelProfile(c.profiles[p]), options.arithmetic_mode);
      if (!params.ok()) {
        return params.status().WithContext(Cat("core ", c.id, " profile ", p));
      }
      e.profiles.push_back({*params, params->bias != 0});
    }

    e.cores[k].run_begin = static_cast<std::uint32_t>(e.runs.size());
    for (std::uint32_t i = 0; i < c.num_compartments; ++i) {
      const std::uint32_t profile = profile_base + c.compartment_profile[i];
      if (i == 0 || e.runs.back().profile != profile) {
        e.runs.push_back({slice.comp_begin + i, slice.comp_begin + i, profile});
      }
      e.runs.back().end += 1;
      EmitInfo info;
      info.out_begin = static_cast<std::uint32_t>(e.out_target.size());
      info.layer_slot = e.num_layers;
      RouteTotals& r = info.route;
      for (std::uint32_t j = c.out_axon_offset[i]; j < c.out_axon_offset[i + 1]; ++j) {
        const lnet::AxonTarget& t = c.out_axons[j];
        const CoreSlice* dst = e.FindCore(t.core());
        assert(dst != nullptr);  // ValidateProgram checked every reference
        e.out_target.push_back(engine_axon(static_cast<std::size_t>(dst - e.cores.data()), t.axon(),
                                           c.out_axon_atom.empty() ? 0 : c.out_axon_atom[j]));
        const int dx = std::abs(dst->location.tile_x - slice.location.tile_x);
        const int dy = std::abs(dst->location.tile_y - slice.location.tile_y);
        if (dst->location.chip != slice.location.chip) {
          r.inter_chip += 1;
        } else if (dx == 0 && dy == 0) {
          r.within_tile += 1;
        }
        r.east_west += static_cast<std::uint32_t>(dx);
        r.north_south += static_cast<std::uint32_t>(dy);
      }
      info.out_count = static_cast<std::uint32_t>(e.out_target.size()) - info.out_begin;
      e.emit.push_back(info);
    }
    e.cores[k].run_end = static_cast<std::uint32_t>(e.runs.size());

    const std::uint32_t num_engine_axons =
        c.num_input_axons + static_cast<std::uint32_t>(pop_keys[k].size());
    for (std::uint32_t a = 0; a < num_engine_axons; ++a) {
      // a < num_input_axons: discrete axon a; else the (population axon,
      // atom) pair pop_keys[k][a - num_input_axons], as one resolved list.
      const ir::ResolvedSynapses list =
          a < c.num_input_axons
              ? ir::ResolveAxon(c, a, 0)
              : ir::ResolveAxon(
                    c,
                    c.num_input_axons +
                        static_cast<std::uint32_t>(pop_keys[k][a - c.num_input_axons] >> 16),
                    static_cast<std::uint32_t>(pop_keys[k][a - c.num_input_axons] & 0xFFFF));
      const lnet::SynapseFormat& f = *list.format;
      const lnet::Synapse* const synapses = list.begin;
      const std::uint32_t first = 0;
      const auto end = static_cast<std::uint32_t>(list.end - list.begin);
      const std::uint32_t list_base = list.compartment_base;
      bool delayed = false;
      if (list.delays != nullptr) {
        for (std::uint32_t j = first; j < end; ++j) delayed = delayed || list.delays[j] != 0;
      }
      e.axon_core.push_back(static_cast<std::uint32_t>(k));
      e.axon_ops.push_back(end - first);
      e.axon_sparse_ops.push_back(f.encoding() == lnet::SynapseEncoding::Sparse ? end - first : 0);
      // The list's weights in SynapticInput units and its target range.
      std::uint32_t lo = std::numeric_limits<std::uint32_t>::max();
      std::uint32_t hi = 0;
      units_scratch.clear();
      for (std::uint32_t j = first; j < end; ++j) {
        const lnet::Synapse& syn = synapses[j];
        const std::int32_t input = loihi::SynapticInput(syn.weight(), f.weight_exp());
        const std::int32_t units = input / (std::int32_t{1} << kQUnitShift);
        if (units * (std::int32_t{1} << kQUnitShift) != input ||
            units < std::numeric_limits<std::int16_t>::min() ||
            units > std::numeric_limits<std::int16_t>::max()) {
          return InternalError(Cat("core ", c.id, " input axon ", a, ": synaptic input ", input,
                                   " is not a 16-bit multiple of 2^", kQUnitShift));
        }
        units_scratch.push_back(static_cast<std::int16_t>(units));
        lo = std::min<std::uint32_t>(lo, list_base + syn.compartment());
        hi = std::max<std::uint32_t>(hi, list_base + syn.compartment());
      }
      // Dense rows cost one vector add per 16 targets and are summed as
      // blocks; sparse scatters cost a dependent scalar add each. So a list
      // becomes a dense row over its target slice (shared by all lists into
      // that slice, which makes them one group) unless that row would be
      // much longer than the list. Duplicate targets stay sparse (their sum
      // might not fit int16).
      bool as_row = end > first && !delayed;
      std::uint32_t row_lo = lo;
      std::uint32_t row_end = hi + 1;
      if (as_row) {
        for (const auto& sl : c.slices) {
          if (lo >= sl->first_compartment && hi < sl->first_compartment + sl->count) {
            row_lo = sl->first_compartment;
            row_end = sl->first_compartment + sl->count;
            break;
          }
        }
        if (row_end - row_lo > kMaxRowWidthPerSynapse * (end - first)) {
          row_lo = lo;
          row_end = hi + 1;
          if (row_end - row_lo > kMaxRowWidthPerSynapse * (end - first)) as_row = false;
        }
      }
      if (as_row) {
        const std::uint32_t padded = (row_end - row_lo + kRowPad - 1) / kRowPad * kRowPad;
        const std::uint32_t base = slice.comp_begin + row_lo;
        const auto [it, added] = group_index.try_emplace(
            std::make_pair(base, padded), static_cast<std::uint32_t>(e.groups.size()));
        if (added) e.groups.push_back({base, padded, static_cast<std::uint32_t>(k)});
        const auto row = static_cast<std::uint32_t>(e.dense_weight.size());
        e.dense_weight.resize(std::size_t{row} + padded, 0);
        std::vector<bool>& seen = seen_scratch;
        seen.assign(padded, false);
        for (std::uint32_t j = first; j < end && as_row; ++j) {
          const std::uint32_t col = list_base + synapses[j].compartment() - row_lo;
          if (seen[col]) as_row = false;
          seen[col] = true;
          e.dense_weight[row + col] = units_scratch[j - first];
        }
        if (as_row) {
          e.axon_group.push_back(it->second);
          e.dense_row.push_back(row);
        } else {
          e.dense_weight.resize(row);
          if (added) {
            e.groups.pop_back();
            group_index.erase(it);
          }
        }
      }
      if (!as_row && e.compact_sparse && !delayed) {
        // Staged here, laid out in delivery order once the messages are
        // known (LayOutSparseLists); dense_row holds the staged offset.
        e.axon_group.push_back(kNoGroup);
        e.dense_row.push_back(static_cast<std::uint32_t>(staged.size()));
        for (std::uint32_t j = first; j < end && e.owns_core(static_cast<std::uint32_t>(k)); ++j) {
          const std::uint32_t local = list_base + synapses[j].compartment();
          if (local > kWideTargetLimit) {
            return InternalError(Cat("core ", c.id, " input axon ", a, ": target compartment ",
                                     local, " does not fit a sparse list's 16-bit word"));
          }
          // (weight units, int16) << 16 | compartment, split by LayOutSparseLists.
          const auto units = static_cast<std::uint16_t>(units_scratch[j - first]);
          staged.push_back(std::uint32_t{units} << 16 | local);
        }
      } else if (!as_row) {
        e.axon_group.push_back(delayed ? kDelayedGroup : kNoGroup);
        e.dense_row.push_back(0);
        // Only this rank delivers into its cores: another rank's sparse
        // lists stay empty here (their lengths, axon_ops, are kept).
        for (std::uint32_t j = first; j < end && e.owns_core(static_cast<std::uint32_t>(k)); ++j) {
          e.weight.push_back(units_scratch[j - first]);
          e.target.push_back(slice.comp_begin + list_base + synapses[j].compartment());
          if (e.has_delays) e.syn_delay.push_back(delayed ? list.delays[j] : 0);
        }
      }
      e.syn_offset.push_back(static_cast<std::uint32_t>(e.weight.size()));
    }

    for (const auto& sl : c.slices) {
      if (sl->role != lnet::SliceRole::Neuron) continue;
      for (std::uint32_t i = 0; i < sl->count; ++i) {
        e.emit[slice.comp_begin + sl->first_compartment + i].layer_slot = sl->layer;
      }
    }
  }

  // Input ports, grouped by network input.
  e.input_offset.assign(std::size_t{e.num_inputs} + 1, 0);
  for (const auto& port : program.input_ports) e.input_offset[port->input + 1] += 1;
  for (std::uint32_t i = 0; i < e.num_inputs; ++i) e.input_offset[i + 1] += e.input_offset[i];
  e.input_axon.assign(program.input_ports.size(), 0);
  {
    std::vector<std::uint32_t> fill(e.input_offset.begin(), e.input_offset.end() - 1);
    for (const auto& port : program.input_ports) {
      const CoreSlice* dst = e.FindCore(port->core);
      assert(dst != nullptr);
      e.input_axon[fill[port->input]++] = dst->axon_begin + port->axon;
    }
  }
  e.output_compartment.assign(e.num_outputs, 0);
  for (const auto& port : program.output_ports) {
    const CoreSlice* src = e.FindCore(port->core);
    assert(src != nullptr);
    e.output_compartment[port->output] = src->comp_begin + port->compartment;
  }

  // Each compartment spikes at most once a step, so the messages of one step
  // are at most all output axons (PlanShares sizes the outboxes) plus the
  // host's queue.
  e.host.assign(host_cap, 0);
  e.host_pending.assign(host_cap, 0);
  e.spikes.assign(total_comp, 0);
  e.output_counts.assign(e.num_outputs, 0);
  e.last_output.assign(e.num_outputs, 0);
  e.layer_counts.assign(std::size_t{e.num_layers} + 1, 0);
  e.counters.resize(e.cores.size());
  e.quiet.assign(e.cores.size(), 0);
  e.touched.assign(e.cores.size(), 0);
  e.group_count.assign(e.groups.size(), 0);
  // Each compartment's emitted messages, merging its rows per group where
  // the sum fits int16.
  e.vm_offset.assign(total_comp + 1, 0);
  e.vms.reserve(total_out);
  for (std::uint32_t c = 0; c < total_comp; ++c) {
    const std::size_t own = e.vms.size();
    const EmitInfo& info = e.emit[c];
    for (std::uint32_t j = info.out_begin; j < info.out_begin + info.out_count; ++j) {
      const std::uint32_t a = e.out_target[j];
      const std::uint32_t g = e.axon_group[a];
      EmittedMessage* merged = nullptr;
      if (g < kDelayedGroup) {
        for (std::size_t i = own; i < e.vms.size(); ++i) {
          if (e.vms[i].group == g) merged = &e.vms[i];
        }
      }
      if (merged != nullptr) {
        const std::uint32_t len = e.groups[g].len;
        bool fits = true;
        for (std::uint32_t i = 0; i < len && fits; ++i) {
          const std::int32_t sum =
              std::int32_t{e.dense_weight[merged->row + i]} + e.dense_weight[e.dense_row[a] + i];
          fits = sum >= std::numeric_limits<std::int16_t>::min() &&
                 sum <= std::numeric_limits<std::int16_t>::max();
        }
        if (fits) {
          const auto row = static_cast<std::uint32_t>(e.dense_weight.size());
          e.dense_weight.resize(std::size_t{row} + len);
          for (std::uint32_t i = 0; i < len; ++i) {
            e.dense_weight[row + i] = static_cast<std::int16_t>(e.dense_weight[merged->row + i] +
                                                                e.dense_weight[e.dense_row[a] + i]);
          }
          merged->row = row;
          merged->ops += e.axon_ops[a];
          merged->sparse_ops += e.axon_sparse_ops[a];
          merged->messages += 1;
          continue;
        }
      }
      e.vms.push_back(
          {g, e.dense_row[a], e.axon_ops[a], 1, a, e.axon_core[a], e.axon_sparse_ops[a]});
    }
    e.vm_offset[c + 1] = static_cast<std::uint32_t>(e.vms.size());
  }
  if (e.compact_sparse) RETURN_IF_ERROR(e.LayOutSparseLists(staged));
  // Bucket sizes: the emitted messages into each group.
  e.bucket_begin.assign(e.groups.size() + 1, 0);
  for (const EmittedMessage& vm : e.vms) {
    if (vm.group < kDelayedGroup) e.bucket_begin[vm.group + 1] += 1;
  }
  for (std::size_t g = 0; g < e.groups.size(); ++g) e.bucket_begin[g + 1] += e.bucket_begin[g];
  e.bucket.assign(e.bucket_begin.back(), 0);
  for (std::size_t k = 0; k < e.cores.size(); ++k) e.counters[k].core_id = e.cores[k].id;
  e.SummarizeEmitRuns();

  RETURN_IF_ERROR(PlanShares());
  e.PlanNarrowRows();
  if (e.compact_sparse) e.PlanSparseInboxes();
  return OkStatus();
}

Status Engine::Impl::LayOutSparseLists(std::vector<std::uint32_t>& staged) {
  // Global axon indices still (TrimToOwnCores runs later). Order: the
  // sparse messages by target core, each core's in message order (which is
  // the emitting compartments' order); an axon that several messages reach
  // is laid out once, where the first one needs it; then the lists only
  // the host reaches.
  sparse_target_bits.assign(cores.size(), 1);
  for (std::size_t k = 0; k < cores.size(); ++k) {
    const std::uint32_t n = cores[k].comp_end - cores[k].comp_begin;
    sparse_target_bits[k] =
        static_cast<std::uint8_t>(std::max(1, static_cast<int>(std::bit_width(n - (n > 0)))));
  }
  constexpr std::uint32_t kUnplaced = 0xFFFFFFFFu;
  std::vector<std::uint32_t> placed(axon_group.size(), kUnplaced);
  std::vector<std::uint16_t> laid;
  laid.reserve(staged.size());
  // A list starts on a new cache line when it would otherwise span one
  // line more than it needs (a 32-word list: 1 line, not 2): that costs at
  // most a line of padding per list and saves a line of memory traffic per
  // message. Positions count from a 64-byte aligned base (below).
  constexpr std::size_t kLine = 64 / sizeof(std::uint16_t);
  auto place = [&](std::uint32_t a) {
    if (placed[a] != kUnplaced) return placed[a];
    const std::size_t len = axon_ops[a];
    const std::uint32_t* const from = staged.data() + dense_row[a];
    const int bits = sparse_target_bits[axon_core[a]];
    const std::int32_t narrow_max = bits >= 15 ? 0 : (std::int32_t{1} << (15 - bits)) - 1;
    bool narrow = bits < 15;
    for (std::size_t i = 0; i < len && narrow; ++i) {
      const std::int32_t units = static_cast<std::int16_t>(from[i] >> 16);
      narrow = units >= -narrow_max - 1 && units <= narrow_max;
    }
    const std::size_t words = narrow ? len : 2 * len;
    std::size_t at = laid.size();
    if (!narrow) at += at % 2;  // wide pairs stay 4-byte aligned
    const std::size_t lines_here = (at % kLine + words + kLine - 1) / kLine;
    if (words != 0 && lines_here > (words + kLine - 1) / kLine)
      at = (at + kLine - 1) / kLine * kLine;
    laid.resize(at, 0);
    for (std::size_t i = 0; i < len; ++i) {
      const std::uint32_t local = from[i] & 0xFFFFu;
      const std::uint32_t units = from[i] >> 16;  // the int16's bits
      if (narrow) {
        laid.push_back(static_cast<std::uint16_t>(units << bits | local));
      } else {
        laid.push_back(static_cast<std::uint16_t>(local));
        laid.push_back(static_cast<std::uint16_t>(units));
      }
    }
    placed[a] = static_cast<std::uint32_t>(at) | (narrow ? kNarrowList : 0);
    return placed[a];
  };
  std::vector<std::uint32_t> core_begin(cores.size() + 1, 0);
  for (const EmittedMessage& vm : vms) {
    if (vm.group == kNoGroup && owns_core(vm.core)) core_begin[vm.core + 1] += 1;
  }
  for (std::size_t k = 0; k < cores.size(); ++k) core_begin[k + 1] += core_begin[k];
  std::vector<std::uint32_t> by_core(core_begin.back());
  for (std::size_t i = 0; i < vms.size(); ++i) {
    const EmittedMessage& vm = vms[i];
    if (vm.group == kNoGroup && owns_core(vm.core)) {
      by_core[core_begin[vm.core]++] = static_cast<std::uint32_t>(i);
    }
  }
  for (const std::uint32_t i : by_core) vms[i].row = place(vms[i].axon);
  for (EmittedMessage& vm : vms) {
    if (vm.group == kNoGroup && !owns_core(vm.core)) vm.row = 0;
  }
  for (std::size_t a = 0; a < axon_group.size(); ++a) {
    if (axon_group[a] != kNoGroup) continue;
    dense_row[a] = owns_core(axon_core[a]) ? place(static_cast<std::uint32_t>(a)) : 0;
  }
  std::vector<std::uint32_t>().swap(staged);
  // Huge pages for a large table (huge_page_allocator.h); a small one has
  // the heap's 16-byte alignment: the base is where it is 64-byte aligned.
  sparse_synapse.assign(laid.size() + kLine, 0);
  const auto address = reinterpret_cast<std::uintptr_t>(sparse_synapse.data());
  sparse_align = (64 - address % 64) % 64 / sizeof(std::uint16_t);
  std::copy(laid.begin(), laid.end(), sparse_synapse.begin() + sparse_align);
  if (laid.size() >= kNarrowList) {
    return ResourceExhaustedError(Cat("program too large for the engine's 32-bit tables (",
                                      laid.size(), " words of sparse lists)"));
  }
  return OkStatus();
}

void Engine::Impl::PlanSparseInboxes() {
  // Each compartment spikes at most once a step, so a share receives each
  // sparse message into its cores at most once.
  for (engine_internal::WorkerState& w : workers) {
    std::size_t n = 0;
    for (const EmittedMessage& vm : vms) {
      n += vm.group == kNoGroup && vm.core >= w.core_begin && vm.core < w.core_end;
    }
    w.sparse_jobs.assign(n, {});
    w.sparse_blocked.assign(n, {});
    w.sparse_core_fill.assign(std::size_t{w.core_end - w.core_begin} + 1, 0);
  }
}

void Engine::Impl::SummarizeEmitRuns() {
  using engine_internal::EmitRun;
  const std::size_t n_cores = cores.size();
  emit_runs.clear();
  run_groups.clear();
  run_rows.clear();
  run_messages.clear();
  run_ops.clear();
  run_sparse_ops.clear();
  for (auto& table : run_emit) table.clear();
  core_run_begin.assign(n_cores + 1, 0);
  // dense(c): compartment c's messages are all dense; same(c, d): c has d's
  // layer slot and its messages go to d's groups in d's order.
  const auto dense = [&](std::uint32_t c) {
    for (std::uint32_t j = vm_offset[c]; j < vm_offset[c + 1]; ++j) {
      if (vms[j].group >= kDelayedGroup) return false;
    }
    return true;
  };
  const auto same = [&](std::uint32_t c, std::uint32_t d) {
    if (emit[c].layer_slot != emit[d].layer_slot) return false;
    const std::uint32_t n = vm_offset[c + 1] - vm_offset[c];
    if (vm_offset[d + 1] - vm_offset[d] != n) return false;
    for (std::uint32_t j = 0; j < n; ++j) {
      if (vms[vm_offset[c] + j].group != vms[vm_offset[d] + j].group) return false;
    }
    return true;
  };
  // single_sparse(k, c): c (of core k, one this rank steps) has one
  // message, an undelayed sparse list (Engine's compact lists), so its spike
  // is one SparseSpike record.
  const auto single_sparse = [&](std::size_t k, std::uint32_t c) {
    return compact_sparse && owns_core(static_cast<std::uint32_t>(k)) &&
           vm_offset[c + 1] - vm_offset[c] == 1 && emit[c].out_count == 1 &&
           vms[vm_offset[c]].group == kNoGroup;
  };
  sparse_spikes.clear();
  for (std::size_t k = 0; k < n_cores; ++k) {
    core_run_begin[k] = static_cast<std::uint32_t>(emit_runs.size());
    std::uint32_t c = cores[k].comp_begin;
    while (c < cores[k].comp_end) {
      EmitRun run;
      run.layer_slot = emit[c].layer_slot;
      if (single_sparse(k, c)) {
        std::uint32_t end = c + 1;
        while (end < cores[k].comp_end && single_sparse(k, end) &&
               emit[end].layer_slot == run.layer_slot) {
          ++end;
        }
        run.end = end;
        run.groups_count = EmitRun::kSparseSingles;
        run.groups_begin = static_cast<std::uint32_t>(sparse_spikes.size());
        for (std::uint32_t d = c; d < end; ++d) {
          const EmittedMessage& vm = vms[vm_offset[d]];
          sparse_spikes.push_back({{vm.row, vm.ops, vm.core, vm.sparse_ops}, emit[d].route});
        }
      } else if (!dense(c)) {
        // Filed message by message: one run for all such neighbours (a
        // convolution's sparse fan-out), compacted in one pass.
        std::uint32_t end = c + 1;
        while (end < cores[k].comp_end && !dense(end) && !single_sparse(k, end) &&
               emit[end].layer_slot == run.layer_slot) {
          ++end;
        }
        run.end = end;
        run.groups_count = EmitRun::kPerMessage;
      } else {
        std::uint32_t end = c + 1;
        while (end < cores[k].comp_end && dense(end) && same(end, c)) ++end;
        run.end = end;
        run.groups_begin = static_cast<std::uint32_t>(run_groups.size());
        run.groups_count = vm_offset[c + 1] - vm_offset[c];
        run.same_counts = true;
        for (std::uint32_t d = c + 1; d < end && run.same_counts; ++d) {
          for (std::uint32_t j = 0; j < run.groups_count; ++j) {
            const EmittedMessage& a = vms[vm_offset[d] + j];
            const EmittedMessage& b = vms[vm_offset[c] + j];
            run.same_counts &=
                a.messages == b.messages && a.ops == b.ops && a.sparse_ops == b.sparse_ops;
          }
        }
        run.affine_rows = true;
        for (std::uint32_t j = 0; j < run.groups_count; ++j) {
          const EmittedMessage& first = vms[vm_offset[c] + j];
          const std::uint32_t stride = end - c > 1 ? vms[vm_offset[c + 1] + j].row - first.row : 0;
          for (std::uint32_t d = c + 1; d < end && run.affine_rows; ++d) {
            run.affine_rows = vms[vm_offset[d] + j].row == first.row + (d - c) * stride;
          }
          run_groups.push_back({first.group, first.messages, first.ops, first.sparse_ops,
                                first.row - c * stride, stride});
        }
        for (std::uint32_t j = 0; j < run.groups_count; ++j) {
          engine_internal::RunGroup& rg = run_groups[run.groups_begin + j];
          if (!run.affine_rows) {
            rg.rows_at = static_cast<std::uint32_t>(run_rows.size()) - c;
            for (std::uint32_t d = c; d < end; ++d) run_rows.push_back(vms[vm_offset[d] + j].row);
          }
          if (!run.same_counts) {
            rg.counts_at = static_cast<std::uint32_t>(run_ops.size()) - c;
            std::uint64_t largest = 0;
            bool none_sparse = true;
            bool all_sparse = true;
            rg.same_messages = true;
            for (std::uint32_t d = c; d < end; ++d) {
              const EmittedMessage& vm = vms[vm_offset[d] + j];
              run_messages.push_back(vm.messages);
              run_ops.push_back(vm.ops);
              run_sparse_ops.push_back(vm.sparse_ops);
              largest = std::max<std::uint64_t>({largest, vm.messages, vm.ops, vm.sparse_ops});
              rg.same_messages = rg.same_messages && vm.messages == rg.messages;
              none_sparse = none_sparse && vm.sparse_ops == 0;
              all_sparse = all_sparse && vm.sparse_ops == vm.ops;
            }
            rg.counts_fit32 = largest * (end - c) < (std::uint64_t{1} << 32);
            rg.sparse_form = none_sparse  ? engine_internal::RunGroup::kNoneSparse
                             : all_sparse ? engine_internal::RunGroup::kAllSparse
                                          : engine_internal::RunGroup::kSparseTable;
            // Zeros to a whole kCountBlock (the dense sum reads whole blocks).
            const std::size_t padding = engine_internal::CountBlocks(end - c) - (end - c);
            run_messages.resize(run_messages.size() + padding, 0);
            run_ops.resize(run_ops.size() + padding, 0);
            run_sparse_ops.resize(run_sparse_ops.size() + padding, 0);
          }
        }
      }
      run.out_count = emit[c].out_count;
      run.route = emit[c].route;
      run.uniform_emit = true;
      for (std::uint32_t d = c + 1; d < run.end && run.uniform_emit; ++d) {
        const RouteTotals& a = emit[d].route;
        run.uniform_emit =
            emit[d].out_count == run.out_count && a.east_west == run.route.east_west &&
            a.north_south == run.route.north_south && a.inter_chip == run.route.inter_chip &&
            a.within_tile == run.route.within_tile;
      }
      if (!run.uniform_emit && run.groups_count != EmitRun::kSparseSingles) {
        run.emit_at = static_cast<std::uint32_t>(run_emit[0].size()) - c;
        std::uint64_t largest = 0;
        for (std::uint32_t d = c; d < run.end; ++d) {
          const RouteTotals& a = emit[d].route;
          const std::uint32_t fields[5] = {emit[d].out_count, a.east_west, a.north_south,
                                           a.inter_chip, a.within_tile};
          for (int f = 0; f < 5; ++f) {
            run_emit[f].push_back(fields[f]);
            largest = std::max<std::uint64_t>(largest, fields[f]);
          }
        }
        run.emit_fit32 = largest * (run.end - c) < (std::uint64_t{1} << 32);
        const std::size_t padding = engine_internal::CountBlocks(run.end - c) - (run.end - c);
        for (auto& table : run_emit) table.resize(table.size() + padding, 0);
      }
      for (const std::uint32_t o : output_compartment) {
        run.has_output = run.has_output || (o >= c && o < run.end);
      }
      emit_runs.push_back(run);
      c = run.end;
    }
  }
  core_run_begin[n_cores] = static_cast<std::uint32_t>(emit_runs.size());
  group_pending.assign(groups.size(), engine_internal::GroupCounts{});
}

// A group's rows read as int8 mantissas (kernels/block_add.h BlockAdd8)
// where the arithmetic sums modulo 2^16 (nengo-loihi) and every value of
// every row the group can be given (its messages' rows, its host axons'
// rows) is m << s with m in int8 for one s: s is the fewest trailing zeros
// of the group's values (the largest shift all of them allow; 0 if all are
// 0), and then every value >> s must fit int8. The compiler's 8-bit
// mantissas with one weight exponent per core fit this (after the sign
// groups' rows are merged their sums may not, and keep int16).
void Engine::Impl::PlanNarrowRows() {
  dense_weight8.clear();
  // Engine only (compact_sparse is its mark): the batched engine reads the
  // int16 rows.
  if (!compact_sparse || block_add8 == nullptr || groups.empty()) return;
  constexpr int kNoBits = 16;
  std::vector<int> shift(groups.size(), kNoBits);
  std::vector<std::uint8_t> fits(groups.size(), 1);
  // Visits every (group, row) pair a delivery can add.
  auto each_row = [&](auto&& visit) {
    for (const EmittedMessage& vm : vms) {
      if (vm.group < kDelayedGroup && owns_core(groups[vm.group].core)) visit(vm.group, vm.row);
    }
    for (std::size_t la = 0; la < axon_group.size(); ++la) {
      const std::uint32_t g = axon_group[la];
      if (g < kDelayedGroup && owns_core(groups[g].core)) visit(g, dense_row[la]);
    }
  };
  each_row([&](std::uint32_t g, std::uint32_t row) {
    for (std::uint32_t i = 0; i < groups[g].len; ++i) {
      const std::int16_t x = dense_weight[row + i];
      if (x != 0) {
        shift[g] = std::min(shift[g], std::countr_zero(static_cast<std::uint16_t>(x)));
      }
    }
  });
  bool any = false;
  each_row([&](std::uint32_t g, std::uint32_t row) {
    const int s = shift[g] == kNoBits ? 0 : shift[g];
    for (std::uint32_t i = 0; i < groups[g].len && fits[g]; ++i) {
      const std::int32_t m = std::int32_t{dense_weight[row + i]} >> s;
      fits[g] = m >= -128 && m <= 127;
    }
  });
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (!fits[g] || !owns_core(groups[g].core)) continue;
    groups[g].narrow_shift = static_cast<std::uint8_t>(shift[g] == kNoBits ? 0 : shift[g]);
    any = true;
  }
  if (!any) return;
  dense_weight8.assign(dense_weight.size(), 0);
  each_row([&](std::uint32_t g, std::uint32_t row) {
    if (groups[g].narrow_shift == engine_internal::DeliveryGroup::kInt16Rows) return;
    for (std::uint32_t i = 0; i < groups[g].len; ++i) {
      dense_weight8[row + i] =
          static_cast<std::int8_t>(std::int32_t{dense_weight[row + i]} >> groups[g].narrow_shift);
    }
  });
}

}  // namespace sddpg::runtime
