// Per-core event counters of the emulated chip (gem5 style: statistics belong
// to their component, the hot path only increments them, and every derived
// figure such as energy or time is a formula applied afterwards; see
// energy_report.h and, later, the timing model).
//
// A counter is an enum index into a fixed array, so the engine's hot loop is
// a plain `value[k] += n` with no lookup, and a report can iterate over all
// counters generically through kCounterInfo (name, unit, description).
//
// Which core a counter is charged to:
//  - synaptic_ops (and its sparse part), messages_in, host_spikes_in: the core that RECEIVES the
//    message (its synapse memory is read, its input port takes the message);
//  - spikes_out, messages_out, hops_*, messages_within_tile: the core that
//    SENDS (the route of a message is charged to its source, counted when the
//    spike is emitted, i.e. one step before the target counts messages_in);
//  - compartment_updates_*, compartments_reset, barrier_syncs: the core itself.
#ifndef SDDPG_RUNTIME_COUNTERS_H_
#define SDDPG_RUNTIME_COUNTERS_H_

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace sddpg::runtime {

enum class Counter : std::uint8_t {
  kSynapticOps = 0,
  kCompartmentUpdatesActive,
  kCompartmentUpdatesInactive,
  kSpikesOut,
  kMessagesOut,
  kMessagesIn,
  kHopsEastWest,
  kHopsNorthSouth,
  kHopsInterChip,
  kMessagesWithinTile,
  kBarrierSyncs,
  kHostSpikesIn,
  kCompartmentsReset,
  // Appended (reports list counters in this order; new ones go last).
  kSynapticOpsSparse,
};
inline constexpr std::size_t kNumCounters = 14;

struct CounterInfo {
  Counter counter;
  std::string_view name;  // snake_case, as in reports (REPORT.json per_core)
  std::string_view unit;  // what one count is
  std::string_view description;
};

inline constexpr std::array<CounterInfo, kNumCounters> kCounterInfo = {{
    {Counter::kSynapticOps, "synaptic_ops", "synapse_entry",
     "synapse-list entries read and added to a dendritic accumulator (receiving core)"},
    {Counter::kCompartmentUpdatesActive, "compartment_updates_active", "compartment_step",
     "compartment updates with work to do: before the update the accumulated input q, u, v, "
     "the refractory counter or the profile's bias was non-zero"},
    {Counter::kCompartmentUpdatesInactive, "compartment_updates_inactive", "compartment_step",
     "compartment updates with nothing to do (all of the above zero; the state stays zero)"},
    {Counter::kSpikesOut, "spikes_out", "spike", "compartment spikes generated"},
    {Counter::kMessagesOut, "messages_out", "message",
     "spike messages sent, one per output-axon entry of a spiking compartment"},
    {Counter::kMessagesIn, "messages_in", "message",
     "spike messages received by an input axon (from cores and from the host)"},
    {Counter::kHopsEastWest, "hops_east_west", "hop",
     "mesh hops between horizontally adjacent tiles (XY routing, sending core)"},
    {Counter::kHopsNorthSouth, "hops_north_south", "hop",
     "mesh hops between vertically adjacent tiles (XY routing, sending core)"},
    {Counter::kHopsInterChip, "hops_inter_chip", "hop",
     "messages crossing a chip-to-chip link (sending core)"},
    {Counter::kMessagesWithinTile, "messages_within_tile", "message",
     "messages whose target core is on the sender's tile (no mesh hop)"},
    {Counter::kBarrierSyncs, "barrier_syncs", "timestep",
     "end-of-timestep barrier synchronisations the core took part in"},
    {Counter::kHostSpikesIn, "host_spikes_in", "spike",
     "spikes injected by the host (embedded x86) into the core's input axons"},
    {Counter::kCompartmentsReset, "compartments_reset", "compartment",
     "compartments hard-reset by the host (u = v = 0, refractory cleared)"},
    {Counter::kSynapticOpsSparse, "synaptic_ops_sparse", "synapse_entry",
     "of synaptic_ops, the entries read from sparse-encoded synapse lists (the rest are dense)"},
}};

constexpr const CounterInfo& GetCounterInfo(Counter c) {
  return kCounterInfo[static_cast<std::size_t>(c)];
}

// All counters of one core. `core_id` is the Program's logical id (Core.id).
struct CoreCounters {
  std::uint32_t core_id = 0;
  std::array<std::uint64_t, kNumCounters> value{};

  constexpr std::uint64_t operator[](Counter c) const { return value[static_cast<std::size_t>(c)]; }
  constexpr std::uint64_t& operator[](Counter c) { return value[static_cast<std::size_t>(c)]; }

  constexpr std::uint64_t compartment_updates() const {
    return (*this)[Counter::kCompartmentUpdatesActive] +
           (*this)[Counter::kCompartmentUpdatesInactive];
  }
  constexpr std::uint64_t hops() const {
    return (*this)[Counter::kHopsEastWest] + (*this)[Counter::kHopsNorthSouth] +
           (*this)[Counter::kHopsInterChip];
  }
  constexpr CoreCounters& operator+=(const CoreCounters& o) {
    for (std::size_t k = 0; k < kNumCounters; ++k) value[k] += o.value[k];
    return *this;
  }
  friend constexpr bool operator==(const CoreCounters&, const CoreCounters&) = default;
};

// The sum over cores (core_id of the result is 0).
constexpr CoreCounters TotalCounters(std::span<const CoreCounters> cores) {
  CoreCounters total;
  for (const CoreCounters& c : cores) total += c;
  total.core_id = 0;
  return total;
}

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_COUNTERS_H_
