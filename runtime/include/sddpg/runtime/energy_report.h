// Dynamic energy of an emulated run: counters (counters.h) x per-event costs
// of a chip profile (loihi_model/energy_profile.h) and a board profile. Like
// gem5's power model it is a formula applied to the statistics after the run;
// the engine itself never computes energy.
//
// Categories (per core and in total, picojoules):
//   synaptic_ops         (synaptic_ops - synaptic_ops_sparse) x synaptic_op
//                        + synaptic_ops_sparse x synaptic_op_sparse
//   compartment_updates  active x compartment_active + inactive x compartment_inactive
//   spike_routing        spikes_out x spike_out + messages_out x message_out
//                        + messages_in x message_in + messages_within_tile x
//                        spike_within_tile + hops_east_west x hop_east_west +
//                        hops_north_south x hop_north_south + hops_inter_chip x
//                        board inter_chip_hop
//   barrier              0: neither davies2018 nor sanafe publishes a barrier
//                        ENERGY (only its latency, see loihi::BarrierTime), so it
//                        is reported as 0 with that reason, not as "free"
// host_spikes_in and compartments_reset are host (embedded x86) work and are
// charged by the host model, not here.
//
// Every figure is modelled, never measured: `basis` says "modelled (profile
// X, board Y)" and FormatEnergyReport repeats it on every line. Static power
// x time is a separate function and never part of the dynamic totals.
#ifndef SDDPG_RUNTIME_ENERGY_REPORT_H_
#define SDDPG_RUNTIME_ENERGY_REPORT_H_

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "sddpg/loihi_model/energy_profile.h"
#include "sddpg/runtime/counters.h"

namespace sddpg::runtime {

struct EnergyBreakdown {
  loihi::Picojoules synaptic_ops_pj;
  loihi::Picojoules compartment_updates_pj;
  loihi::Picojoules spike_routing_pj;
  loihi::Picojoules barrier_pj;

  constexpr loihi::Picojoules total_pj() const {
    return synaptic_ops_pj + compartment_updates_pj + spike_routing_pj + barrier_pj;
  }
};

struct CoreEnergy {
  std::uint32_t core_id = 0;
  EnergyBreakdown energy;
};

struct EnergyReport {
  std::string profile_name;  // EnergyProfile.name
  std::string board_name;    // BoardProfile.name
  std::string basis;         // "modelled (profile davies2018, board kapoho_bay)"
  std::string barrier_note;  // why barrier energy is 0
  // Set when the counters include inter-chip hops: their cost is the board's
  // assumption, and the note quotes the board's source.
  std::string inter_chip_note;
  EnergyBreakdown total;
  std::vector<CoreEnergy> per_core;  // same order as the counters
};

// Dynamic energy of the counted events. `counters` is usually
// Engine::counters() (possibly divided into per-inference figures by the
// caller, which then divides the result the same way: energy is linear).
EnergyReport ComputeEnergyReport(std::span<const CoreCounters> counters,
                                 const loihi::EnergyProfile& profile,
                                 const loihi::BoardProfile& board);

// One core's breakdown (the per-core rows of ComputeEnergyReport).
EnergyBreakdown ComputeCoreEnergy(const CoreCounters& counters, const loihi::EnergyProfile& profile,
                                  const loihi::BoardProfile& board);

// What happened on the chip between two snapshots of the per-core counters
// (Engine::counters() before and after an inference): the dynamic energy of
// the events in between and their synaptic ops and spikes, as ActResult
// reports them per inference. The two spans have one entry per core.
struct CounterInterval {
  loihi::Picojoules energy{0};
  std::uint64_t synaptic_ops = 0;
  std::uint64_t spikes = 0;
};
CounterInterval ComputeIntervalEnergy(std::span<const CoreCounters> before,
                                      std::span<const CoreCounters> after,
                                      const loihi::EnergyProfile& profile,
                                      const loihi::BoardProfile& board);

// Static energy of the board over `elapsed`: static_power x time. Reported
// separately from the dynamic figures above, as the SDDPG paper does.
constexpr loihi::Picojoules StaticEnergy(const loihi::BoardProfile& board,
                                         loihi::Nanoseconds elapsed) {
  // W x ns = 1e-9 J = 1e3 pJ.
  return {board.static_power_w.value * elapsed.value * 1e3};
}

constexpr double ToMicrojoules(loihi::Picojoules e) { return e.value * 1e-6; }

// Human-readable summary in microjoules; every line ends with the basis.
std::string FormatEnergyReport(const EnergyReport& report);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_ENERGY_REPORT_H_
