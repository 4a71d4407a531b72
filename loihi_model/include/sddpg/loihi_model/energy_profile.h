// Energy and latency per hardware event, as data (spec/LOIHI.md "Energy and
// latency per operation"). The emulator only counts events; a report
// multiplies the counters by one of these profiles, and must name it.
//
// Two chip profiles:
//  - "davies2018": Davies et al., "Loihi: A Neuromorphic Manycore Processor
//    with On-Chip Learning", IEEE Micro 38(1), 2018, Table 2 (pre-silicon,
//    0.75 V).
//  - "sanafe": the calibrated Loihi set of SANA-FE (github SLAM-Lab/SANA-FE,
//    arch/loihi.yaml; TCAD 2025), values as collected in LOIHI.md.
// A field a source does not publish is 0 and documented on the profile: 0
// means "not charged separately by this source" (its cost, if any, is folded
// into the other fields), never "measured to be free".
//
// Board parameters (inter-chip links, static power) are a separate struct:
// static power is reported apart from dynamic energy, as the SDDPG paper does.
#ifndef SDDPG_LOIHI_MODEL_ENERGY_PROFILE_H_
#define SDDPG_LOIHI_MODEL_ENERGY_PROFILE_H_

#include <compare>
#include <span>
#include <string_view>

#include "sddpg/base/status.h"

namespace sddpg::loihi {

// Strong unit types so that energies, times and powers cannot be mixed up.
struct Picojoules {
  double value = 0.0;
  friend constexpr auto operator<=>(const Picojoules&, const Picojoules&) = default;
  friend constexpr Picojoules operator+(Picojoules a, Picojoules b) { return {a.value + b.value}; }
  friend constexpr Picojoules operator*(Picojoules a, double k) { return {a.value * k}; }
  friend constexpr Picojoules operator*(double k, Picojoules a) { return {a.value * k}; }
};
struct Nanoseconds {
  double value = 0.0;
  friend constexpr auto operator<=>(const Nanoseconds&, const Nanoseconds&) = default;
  friend constexpr Nanoseconds operator+(Nanoseconds a, Nanoseconds b) {
    return {a.value + b.value};
  }
  friend constexpr Nanoseconds operator*(Nanoseconds a, double k) { return {a.value * k}; }
  friend constexpr Nanoseconds operator*(double k, Nanoseconds a) { return {a.value * k}; }
};
struct Watts {
  double value = 0.0;
  friend constexpr auto operator<=>(const Watts&, const Watts&) = default;
};

// Per-event costs of one chip. Event definitions (what a counter counts):
//  synaptic_op           one synapse entry read and added to a dendrite
//  compartment_active    one compartment updated in a step in which it had
//                        input or non-zero state
//  compartment_inactive  one compartment visited with nothing to do
//  spike_out             one compartment spike generated (soma side)
//  message_out           one spike message sent by a core's output axon
//  message_in            one spike message received by a core
//  spike_within_tile     one message delivered to a core of the same tile
//  hop_east_west / hop_north_south   one mesh hop between adjacent tiles
//  barrier               the end-of-timestep barrier; linear in tile count
//                        (see BarrierTime)
struct EnergyProfile {
  std::string_view name;
  std::string_view source;

  Picojoules synaptic_op_pj;
  Nanoseconds synaptic_op_ns;
  Picojoules compartment_active_pj;
  Nanoseconds compartment_active_ns;
  Picojoules compartment_inactive_pj;
  Nanoseconds compartment_inactive_ns;
  Picojoules spike_out_pj;
  Nanoseconds spike_out_ns;
  Picojoules message_out_pj;
  Nanoseconds message_out_ns;
  Picojoules message_in_pj;
  Nanoseconds message_in_ns;
  Picojoules spike_within_tile_pj;
  Nanoseconds spike_within_tile_ns;
  Picojoules hop_east_west_pj;
  Nanoseconds hop_east_west_ns;
  Picojoules hop_north_south_pj;
  Nanoseconds hop_north_south_ns;
  // Barrier latency at 1 tile and at kBarrierMaxTiles tiles (no energy is
  // published for it by either source).
  Nanoseconds barrier_1_tile_ns;
  Nanoseconds barrier_32_tiles_ns;
};

inline constexpr int kBarrierMaxTiles = 32;

// Davies 2018 Table 2. No separate spike-generation, message-out or
// message-in costs are given (0 here): the table's "spike within a tile" and
// "tile hop" rows cover a spike's transport; learning (synaptic update,
// 120 pJ / 6.1 ns) is not used by the SAN and not listed.
inline constexpr EnergyProfile kDavies2018Profile{
    .name = "davies2018",
    .source =
        "Davies et al., Loihi: A Neuromorphic Manycore Processor with On-Chip Learning, "
        "IEEE Micro 38(1) 2018, Table 2 (pre-silicon, 0.75 V)",
    .synaptic_op_pj = {23.6},
    .synaptic_op_ns = {3.5},
    .compartment_active_pj = {81.0},
    .compartment_active_ns = {8.4},
    .compartment_inactive_pj = {52.0},
    .compartment_inactive_ns = {5.3},
    .spike_out_pj = {0.0},
    .spike_out_ns = {0.0},
    .message_out_pj = {0.0},
    .message_out_ns = {0.0},
    .message_in_pj = {0.0},
    .message_in_ns = {0.0},
    .spike_within_tile_pj = {1.7},
    .spike_within_tile_ns = {2.1},
    .hop_east_west_pj = {3.0},
    .hop_east_west_ns = {4.1},
    .hop_north_south_pj = {4.0},
    .hop_north_south_ns = {6.5},
    .barrier_1_tile_ns = {113.0},
    .barrier_32_tiles_ns = {465.0},
};

// SANA-FE's calibrated Loihi set. SANA-FE charges every compartment a
// "neuron access" (51.2 pJ / 6.0 ns) and an updated one also a "neuron
// update" (21.6 pJ / 3.7 ns), so inactive = access and active = access +
// update. Message in: a latency (16 ns) but no energy is given (0). Spike
// within a tile: SANA-FE's loihi.yaml charges no energy for it (its energy is
// folded into message out) and keeps Davies' 2.1 ns latency. The synaptic-op
// latency is 3.8 ns as LOIHI.md records (some versions of loihi.yaml use 4.0).
inline constexpr EnergyProfile kSanafeProfile{
    .name = "sanafe",
    .source =
        "SANA-FE calibrated Loihi architecture (github SLAM-Lab/SANA-FE arch/loihi.yaml; "
        "Boyle et al., IEEE TCAD 2025)",
    .synaptic_op_pj = {35.5},
    .synaptic_op_ns = {3.8},
    .compartment_active_pj = {51.2 + 21.6},
    .compartment_active_ns = {6.0 + 3.7},
    .compartment_inactive_pj = {51.2},
    .compartment_inactive_ns = {6.0},
    .spike_out_pj = {69.3},
    .spike_out_ns = {30.0},
    .message_out_pj = {111.0},
    .message_out_ns = {5.1},
    .message_in_pj = {0.0},
    .message_in_ns = {16.0},
    .spike_within_tile_pj = {0.0},
    .spike_within_tile_ns = {2.1},
    .hop_east_west_pj = {3.0},
    .hop_east_west_ns = {4.1},
    .hop_north_south_pj = {4.2},
    .hop_north_south_ns = {6.5},
    .barrier_1_tile_ns = {600.0},
    .barrier_32_tiles_ns = {1800.0},
};

// All chip profiles, davies2018 first.
std::span<const EnergyProfile> EnergyProfiles();

// Looks a profile up by exact name. NotFound lists the known names.
StatusOr<const EnergyProfile*> FindEnergyProfile(std::string_view name);

// Barrier latency for `tiles` participating tiles. Both sources give only the
// 1-tile and 32-tile ends; we interpolate linearly in tile count (our
// assumption: a barrier is a tree/mesh wave whose cost grows with the tiles it
// spans). Fewer than 1 tile counts as 1; more than 32 (a multi-chip system)
// extrapolates the same line, which is an uncalibrated estimate.
constexpr Nanoseconds BarrierTime(const EnergyProfile& p, int tiles) {
  const int t = tiles < 1 ? 1 : tiles;
  const double slope = (p.barrier_32_tiles_ns.value - p.barrier_1_tile_ns.value) /
                       static_cast<double>(kBarrierMaxTiles - 1);
  return {p.barrier_1_tile_ns.value + slope * static_cast<double>(t - 1)};
}

struct EventCost {
  Picojoules energy_pj;
  Nanoseconds time_ns;
  friend constexpr bool operator==(const EventCost&, const EventCost&) = default;
};

// Cost of carrying one spike message dx tiles east/west and dy tiles
// north/south under dimension-ordered routing: |dx| E-W hops plus |dy| N-S
// hops; a message that stays in its tile (dx = dy = 0) costs one
// spike-within-tile delivery instead.
constexpr EventCost MeshRouteCost(const EnergyProfile& p, int dx, int dy) {
  const int ax = dx < 0 ? -dx : dx;
  const int ay = dy < 0 ? -dy : dy;
  if (ax == 0 && ay == 0) return {p.spike_within_tile_pj, p.spike_within_tile_ns};
  return {p.hop_east_west_pj * ax + p.hop_north_south_pj * ay,
          p.hop_east_west_ns * ax + p.hop_north_south_ns * ay};
}

// ------------------------------------------------------------------ boards

// A multi-chip board. Inter-chip hop costs are NOT published for Loihi 1;
// the defaults below are our assumptions (see each profile) and any figure
// that depends on them must say it is uncalibrated.
struct BoardProfile {
  std::string_view name;
  std::string_view source;
  int chips = 1;
  // One message crossing a chip-to-chip link.
  Picojoules inter_chip_hop_pj;
  Nanoseconds inter_chip_hop_ns;
  // Idle (static) power of the whole board, kept apart from dynamic energy.
  Watts static_power_w;
};

// Kapoho Bay: 2 chips on a USB stick; static power 1.087 W measured idle by
// the SDDPG paper (Tang et al., IROS 2020, Table II). Inter-chip hop:
// ASSUMED 10x the on-chip north-south hop of Davies 2018 in energy (40 pJ)
// and 100 ns in latency, an order-of-magnitude placeholder for leaving the
// chip through its serial link; no public measurement exists.
inline constexpr BoardProfile kKapohoBayBoard{
    .name = "kapoho_bay",
    .source =
        "static power: Tang et al., IROS 2020, Table II (Kapoho Bay idle 1.087 W); "
        "inter-chip hop: assumption (no published figure)",
    .chips = 2,
    .inter_chip_hop_pj = {40.0},
    .inter_chip_hop_ns = {100.0},
    .static_power_w = {1.087},
};

// Nahuku-32: 32 chips; static power 3.34 W as reported by Frady et al. 2020.
// Inter-chip hop: the same assumption as Kapoho Bay.
inline constexpr BoardProfile kNahuku32Board{
    .name = "nahuku32",
    .source =
        "static power: Frady et al. 2020 (3.34 W static, 32 chips); "
        "inter-chip hop: assumption (no published figure)",
    .chips = 32,
    .inter_chip_hop_pj = {40.0},
    .inter_chip_hop_ns = {100.0},
    .static_power_w = {3.34},
};

std::span<const BoardProfile> BoardProfiles();
StatusOr<const BoardProfile*> FindBoardProfile(std::string_view name);

}  // namespace sddpg::loihi

#endif  // SDDPG_LOIHI_MODEL_ENERGY_PROFILE_H_
