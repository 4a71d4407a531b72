#include "sddpg/runtime/energy_report.h"

#include <cstdio>
#include <string_view>

namespace sddpg::runtime {
namespace {

double Count(const CoreCounters& c, Counter k) { return static_cast<double>(c[k]); }

std::string Line(std::string_view label, loihi::Picojoules e, const std::string& basis) {
  char buf[160];
  std::snprintf(buf, sizeof(buf), "  %-22s %14.6f uJ  ", std::string(label).c_str(),
                ToMicrojoules(e));
  return std::string(buf) + basis + "\n";
}

}  // namespace

EnergyBreakdown ComputeCoreEnergy(const CoreCounters& c, const loihi::EnergyProfile& p,
                                  const loihi::BoardProfile& board) {
  EnergyBreakdown e;
  // synaptic_ops_sparse is the part of synaptic_ops read from sparse lists.
  const double sparse = Count(c, Counter::kSynapticOpsSparse);
  const double dense = Count(c, Counter::kSynapticOps) - sparse;
  e.synaptic_ops_pj = p.synaptic_op_pj * dense + p.synaptic_op_sparse_pj * sparse;
  e.compartment_updates_pj =
      p.compartment_active_pj * Count(c, Counter::kCompartmentUpdatesActive) +
      p.compartment_inactive_pj * Count(c, Counter::kCompartmentUpdatesInactive);
  e.spike_routing_pj = p.spike_out_pj * Count(c, Counter::kSpikesOut) +
                       p.message_out_pj * Count(c, Counter::kMessagesOut) +
                       p.message_in_pj * Count(c, Counter::kMessagesIn) +
                       p.spike_within_tile_pj * Count(c, Counter::kMessagesWithinTile) +
                       p.hop_east_west_pj * Count(c, Counter::kHopsEastWest) +
                       p.hop_north_south_pj * Count(c, Counter::kHopsNorthSouth) +
                       board.inter_chip_hop_pj * Count(c, Counter::kHopsInterChip);
  // No profile field exists for barrier energy (see energy_report.h).
  e.barrier_pj = {0.0};
  return e;
}

EnergyReport ComputeEnergyReport(std::span<const CoreCounters> counters,
                                 const loihi::EnergyProfile& profile,
                                 const loihi::BoardProfile& board) {
  EnergyReport r;
  r.profile_name = std::string(profile.name);
  r.board_name = std::string(board.name);
  r.basis = "modelled (profile " + r.profile_name + ", board " + r.board_name + ")";
  r.barrier_note =
      "barrier energy 0: profile " + r.profile_name + " publishes only the barrier latency (" +
      loihi::BarrierCurveText(profile.barrier) + "), no energy; not measured to be free";
  r.per_core.reserve(counters.size());
  std::uint64_t inter_chip = 0;
  for (const CoreCounters& c : counters) {
    const EnergyBreakdown e = ComputeCoreEnergy(c, profile, board);
    r.per_core.push_back({c.core_id, e});
    r.total.synaptic_ops_pj = r.total.synaptic_ops_pj + e.synaptic_ops_pj;
    r.total.compartment_updates_pj = r.total.compartment_updates_pj + e.compartment_updates_pj;
    r.total.spike_routing_pj = r.total.spike_routing_pj + e.spike_routing_pj;
    r.total.barrier_pj = r.total.barrier_pj + e.barrier_pj;
    inter_chip += c[Counter::kHopsInterChip];
  }
  if (inter_chip > 0) {
    r.inter_chip_note = std::to_string(inter_chip) + " inter-chip hops at " +
                        std::to_string(board.inter_chip_hop_pj.value) + " pJ each, uncalibrated (" +
                        std::string(board.source) + ")";
  }
  return r;
}

std::string FormatEnergyReport(const EnergyReport& r) {
  std::string out = "dynamic energy, " + r.basis + ":\n";
  out += Line("synaptic_ops", r.total.synaptic_ops_pj, r.basis);
  out += Line("compartment_updates", r.total.compartment_updates_pj, r.basis);
  out += Line("spike_routing", r.total.spike_routing_pj, r.basis);
  out += Line("barrier", r.total.barrier_pj, r.basis);
  out += Line("total", r.total.total_pj(), r.basis);
  out += "  note: " + r.barrier_note + "\n";
  if (!r.inter_chip_note.empty()) out += "  note: " + r.inter_chip_note + "\n";
  for (const CoreEnergy& c : r.per_core) {
    out += Line("core " + std::to_string(c.core_id) + " total", c.energy.total_pj(), r.basis);
  }
  return out;
}

CounterInterval ComputeIntervalEnergy(std::span<const CoreCounters> before,
                                      std::span<const CoreCounters> after,
                                      const loihi::EnergyProfile& profile,
                                      const loihi::BoardProfile& board) {
  CounterInterval interval;
  for (std::size_t c = 0; c < after.size(); ++c) {
    CoreCounters delta = after[c];
    for (std::size_t k = 0; k < kNumCounters; ++k) delta.value[k] -= before[c].value[k];
    interval.energy = interval.energy + ComputeCoreEnergy(delta, profile, board).total_pj();
    interval.synaptic_ops += delta[Counter::kSynapticOps];
    interval.spikes += delta[Counter::kSpikesOut];
  }
  return interval;
}

}  // namespace sddpg::runtime
