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

#include <array>
#include <compare>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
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

// The end-of-timestep barrier's latency as a function of the tiles taking
// part: a few (tiles, ns) points, ascending in tiles, the first at 1 tile.
//  kLinear: straight lines between consecutive points, the last segment
//           extended beyond the last point (Davies 2018 gives a range "1..32
//           tiles: 113..465 ns" and nothing between);
//  kSteps:  the value of the largest point whose tile count is not above the
//           count (SANA-FE's loihi.yaml gives the barrier as such a table).
// Fewer than 1 tile counts as 1. See BarrierTime.
enum class BarrierShape : std::uint8_t { kLinear, kSteps };
struct BarrierPoint {
  int tiles = 1;
  Nanoseconds ns;
};
inline constexpr std::size_t kMaxBarrierPoints = 8;
struct BarrierCurve {
  BarrierShape shape = BarrierShape::kLinear;
  std::size_t count = 0;  // points used, 1..kMaxBarrierPoints
  std::array<BarrierPoint, kMaxBarrierPoints> points{};
  constexpr std::span<const BarrierPoint> used() const { return {points.data(), count}; }
};

// Per-event costs of one chip. Event definitions (what a counter counts):
//  synaptic_op           one synapse entry read and added to a dendrite, from
//                        a dense-encoded list (synaptic_op_sparse: from a
//                        sparse-encoded list, whose entries carry an index)
//  compartment_active    one compartment updated in a step in which it had
//                        input or non-zero state
//  compartment_inactive  one compartment visited with nothing to do
//  spike_out             one compartment spike generated (soma side)
//  message_out           one spike message sent by a core's output axon
//  message_in            one spike message received by a core
//  spike_within_tile     one message delivered to a core of the same tile
//  hop_east_west / hop_north_south   one mesh hop between adjacent tiles
//  barrier               the end-of-timestep barrier (see BarrierCurve)
struct EnergyProfile {
  std::string_view name;
  std::string_view source;

  Picojoules synaptic_op_pj;  // dense lists
  Nanoseconds synaptic_op_ns;
  Picojoules synaptic_op_sparse_pj;  // sparse lists
  Nanoseconds synaptic_op_sparse_ns;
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
  // Barrier latency by tile count (no energy is published for it by either
  // source).
  BarrierCurve barrier;
  // Messages one mesh link's router buffer holds while they wait for the
  // link; a message finding it full waits upstream (back pressure, see
  // runtime/timing_model.h). 0: unbounded.
  int link_buffer_messages = 0;
};

// Davies 2018 Table 2. No separate spike-generation, message-out or
// message-in costs are given (0 here): the table's "spike within a tile" and
// "tile hop" rows cover a spike's transport; learning (synaptic update,
// 120 pJ / 6.1 ns) is not used by the SAN and not listed. One synaptic-op
// cost for both list encodings (the table does not tell them apart). Barrier:
// the table's range "1..32 tiles: 113..465 ns", read as a line.
inline constexpr EnergyProfile kDavies2018Profile{
    .name = "davies2018",
    .source =
        "Davies et al., Loihi: A Neuromorphic Manycore Processor with On-Chip Learning, "
        "IEEE Micro 38(1) 2018, Table 2 (pre-silicon, 0.75 V)",
    .synaptic_op_pj = {23.6},
    .synaptic_op_ns = {3.5},
    .synaptic_op_sparse_pj = {23.6},
    .synaptic_op_sparse_ns = {3.5},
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
    .barrier = {.shape = BarrierShape::kLinear,
                .count = 2,
                .points = {{{1, {113.0}}, {32, {465.0}}}}},
    // Not in Davies 2018: SANA-FE's 16 (see kSanafeProfile), so that both
    // profiles model the same network structure.
    .link_buffer_messages = 16,
};

// SANA-FE's calibrated Loihi set. SANA-FE charges every compartment a
// "neuron access" (51.2 pJ / 6.0 ns) and an updated one also a "neuron
// update" (21.6 pJ / 3.7 ns), so inactive = access and active = access +
// update. Message in: a latency (16 ns) but no energy is given (0). Spike
// within a tile: SANA-FE's loihi.yaml charges no energy for it (its energy is
// folded into message out) and keeps Davies' 2.1 ns latency. The synaptic-op
// latency is 3.8 ns as LOIHI.md records (some versions of loihi.yaml use 4.0).
// Sparse synapse lists (loihi.yaml's loihi_sparse_synapse) cost 33.6 pJ /
// 4.7 ns per entry. Links have 16-entry buffers with back pressure. The
// barrier is loihi.yaml's step table by tile count,
// {1: 0.6, 2: 1.0, 4: 1.4, 29: 1.8 us}, as recorded in issue 19's review of
// that file (provenance of our SANA-FE figures: ../shared/reference/sanafe/
// README.md).
inline constexpr EnergyProfile kSanafeProfile{
    .name = "sanafe",
    .source =
        "SANA-FE calibrated Loihi architecture (github SLAM-Lab/SANA-FE arch/loihi.yaml; "
        "Boyle et al., IEEE TCAD 2025)",
    .synaptic_op_pj = {35.5},
    .synaptic_op_ns = {3.8},
    .synaptic_op_sparse_pj = {33.6},
    .synaptic_op_sparse_ns = {4.7},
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
    .barrier = {.shape = BarrierShape::kSteps,
                .count = 4,
                .points = {{{1, {600.0}}, {2, {1000.0}}, {4, {1400.0}}, {29, {1800.0}}}}},
    .link_buffer_messages = 16,
};

// All chip profiles, davies2018 first.
std::span<const EnergyProfile> EnergyProfiles();

// Looks a profile up by exact name. NotFound lists the known names.
StatusOr<const EnergyProfile*> FindEnergyProfile(std::string_view name);

// Barrier latency for `tiles` participating tiles under p.barrier (see
// BarrierCurve). Beyond the last point (more tiles than the source measured,
// e.g. a multi-chip system) the value is an uncalibrated estimate: the last
// step for kSteps, the last segment extended for kLinear.
constexpr Nanoseconds BarrierTime(const EnergyProfile& p, int tiles) {
  const std::span<const BarrierPoint> pts = p.barrier.used();
  if (pts.empty()) return {0.0};
  const int t = tiles < 1 ? 1 : tiles;
  if (p.barrier.shape == BarrierShape::kSteps || pts.size() == 1) {
    Nanoseconds v = pts[0].ns;
    for (const BarrierPoint& b : pts) {
      if (b.tiles <= t) v = b.ns;
    }
    return v;
  }
  // kLinear: the segment [i-1, i] holding t (the last one beyond the end).
  std::size_t i = 1;
  while (i + 1 < pts.size() && pts[i].tiles < t) ++i;
  const BarrierPoint& a = pts[i - 1];
  const BarrierPoint& b = pts[i];
  const double slope = (b.ns.value - a.ns.value) / static_cast<double>(b.tiles - a.tiles);
  return {a.ns.value + slope * static_cast<double>(t - a.tiles)};
}

// Human-readable curve, e.g. "steps {1: 600, 2: 1000, 4: 1400, 29: 1800} ns"
// or "linear 1..32 tiles: 113..465 ns" (for reports).
std::string BarrierCurveText(const BarrierCurve& curve);

// InvalidArgument unless the curve has 1..kMaxBarrierPoints points, the first
// at 1 tile, tile counts strictly ascending and latencies finite and >= 0.
Status ValidateBarrierCurve(std::string_view profile, const BarrierCurve& curve);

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
