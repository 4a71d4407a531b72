// Cycle-level timing model tests. Every expected time is worked out by hand
// in the comments from the latencies of loihi_model/energy_profile.h:
//
//   sanafe:     synaptic_op 3.8, message_in 16.0, compartment active 9.7
//               (6.0 access + 3.7 update), inactive 6.0, spike_out 30.0,
//               message_out 5.1, within tile 2.1, hop E-W 4.1, N-S 6.5,
//               barrier steps {1: 600, 2: 1000, 4: 1400, 29: 1800} ns
//   davies2018: synaptic_op 3.5, active 8.4, inactive 5.3, spike_out /
//               message_out / message_in 0, hop E-W 4.1, barrier 113 .. 465 ns
//   kapoho_bay: inter-chip hop 100 ns
//
// sanafe's barrier is SANA-FE's step table (the value of the largest key not
// above the tile count): 2 tiles and 3 tiles both take the 2-tile step,
// 1000 ns. davies2018's is the line 113 (1 tile) .. 465 ns (32 tiles).
//
// The relay compartment (dU = dV = 4095, vth_mant 60, weight 120) fed by a
// host spike sent while the engine is at step s-1 receives it at step s+1
// (engine.h): q = 120 * 64 = 7680, u = 7680, v = 7680 > 60 * 64 = 3840, so
// it spikes in that step. Its update is "active" (q != 0), and again in the
// next step (u = 7680 != 0 before the update).
#include "sddpg/runtime/timing_model.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "sddpg/loihi_model/synapse_memory.h"
#include "sddpg/runtime/synthetic_program.h"
#include "status_matchers.h"

namespace sddpg::runtime {
namespace {

using lnet::AxonTarget;
using lnet::CompartmentProfile;
using lnet::SignMode;
using lnet::Synapse;
using lnet::SynapseEncoding;

constexpr double kEps = 1e-9;
constexpr double kSanafeBarrier2 = 1000.0;
constexpr double kSanafeBarrier3 = 1000.0;

using ::sddpg::testing::HasSubstr;

// ------------------------------------------------------------ builder

CompartmentProfile Prof(int du, int dv, int vth) {
  return CompartmentProfile(static_cast<std::uint16_t>(du), static_cast<std::uint16_t>(dv), vth, 0,
                            0, 1, 23, 7);
}
const CompartmentProfile kRelay = Prof(4095, 4095, 60);
// Integrates but never reaches its threshold in these tests.
const CompartmentProfile kSink = Prof(4095, 4095, 100000);

// A small program builder: cores with one profile each, excitatory dense
// one-synapse axons, explicit output axons.
class Builder {
 public:
  explicit Builder(std::uint16_t chips = 1) {
    p_.geometry = std::make_unique<lnet::GeometryT>();
    p_.geometry->num_chips = chips;
    p_.geometry->tiles_x = 8;
    p_.geometry->tiles_y = 4;
    p_.geometry->cores_per_tile = 4;
    auto s = std::make_unique<lnet::EpochScheduleT>();
    s->timesteps = 5;
    s->pipeline_depth = 5;
    s->epoch_length = 10;
    s->input_window = std::make_unique<lnet::StepWindow>(1, 5);
    s->output_window = std::make_unique<lnet::StepWindow>(6, 10);
    p_.schedule = std::move(s);
  }

  // A core of `compartments` compartments (all with `profile`).
  lnet::CoreT& Core(std::uint32_t id, std::uint16_t chip, int x, int y, int in_tile,
                    std::uint32_t compartments, CompartmentProfile profile) {
    auto c = std::make_unique<lnet::CoreT>();
    c->id = id;
    c->location = std::make_unique<lnet::CoreLocation>(chip, static_cast<std::uint8_t>(x),
                                                       static_cast<std::uint8_t>(y),
                                                       static_cast<std::uint8_t>(in_tile));
    c->num_compartments = compartments;
    c->profiles = {profile};
    c->compartment_profile.assign(compartments, 0);
    c->axon_synapse_offset = {0};
    c->out_axon_offset.assign(std::size_t{compartments} + 1, 0);
    p_.cores.push_back(std::move(c));
    return *p_.cores.back();
  }

  // Input axon with one synapse of weight 120 to `compartment`.
  static void Axon(lnet::CoreT& c, std::uint16_t compartment) {
    c.axon_format.emplace_back(SignMode::Excitatory, 0, 8, SynapseEncoding::Dense);
    c.synapses.emplace_back(compartment, 120);
    c.axon_synapse_offset.push_back(static_cast<std::uint32_t>(c.synapses.size()));
    c.num_input_axons += 1;
    c.synapse_bits += static_cast<std::uint64_t>(
        loihi::SynapseListBits(1, 8, loihi::SynapseEncoding::kDense, 0).value());
  }

  // Output axons of `comp` (call in compartment order).
  static void Out(lnet::CoreT& c, std::uint32_t comp, std::vector<AxonTarget> targets) {
    for (const AxonTarget& t : targets) c.out_axons.push_back(t);
    for (std::uint32_t j = comp + 1; j < c.out_axon_offset.size(); ++j) {
      c.out_axon_offset[j] = static_cast<std::uint32_t>(c.out_axons.size());
    }
  }

  ir::Program Take() { return std::move(p_); }

 private:
  ir::Program p_;
};

Engine MakeEngine(const ir::Program& p) {
  auto e = Engine::Create(p);
  EXPECT_TRUE(e.ok()) << e.status().ToString();
  return std::move(e).value();
}

TimingOptions Sanafe() {
  TimingOptions o;
  o.profile = loihi::kSanafeProfile;
  return o;
}

TimingModel MakeTiming(const ir::Program& p, const TimingOptions& o) {
  auto t = TimingModel::Create(p, o);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  return std::move(t).value();
}

void StepAndObserve(Engine& e, TimingModel& t) {
  e.Step();
  const Status s = t.Observe(e);
  ASSERT_TRUE(s.ok()) << s.ToString();
}

// Relay core 0 on tile (0,0) sends to sink core 1 on tile (1,0).
ir::Program OneHopProgram() {
  Builder b;
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(src, 0);
  Builder::Out(src, 0, {AxonTarget(0, 1, 0)});
  lnet::CoreT& dst = b.Core(1, 0, 1, 0, 0, 1, kSink);
  Builder::Axon(dst, 0);
  return b.Take();
}

// ------------------------------------------------------------ tests

TEST(TimingModelTest, OneSpikeOverOneHop) {
  const ir::Program p = OneHopProgram();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_EQ(t.links().size(), 1u);
  EXPECT_EQ(t.links()[0].kind, LinkKind::kEast);
  EXPECT_EQ(t.links()[0].tile_x, 0);
  EXPECT_DOUBLE_EQ(t.links()[0].occupancy_ns.value, 4.1);

  ASSERT_OK(e.SendHostSpike(0, 0));  // sent at step 1, delivered at step 2
  StepAndObserve(e, t);
  // Step 1: both compartments idle: one inactive update each (6.0); the host
  // spike is not a network message. 2 tiles in use.
  {
    const StepTiming& s = t.last_step();
    EXPECT_EQ(s.step, 1u);
    EXPECT_NEAR(s.cores[0].update_ns.value, 6.0, kEps);
    EXPECT_NEAR(s.cores[0].input_ns.value, 0.0, kEps);
    EXPECT_NEAR(s.active_ns.value, 6.0, kEps);
    EXPECT_NEAR(s.barrier_ns.value, kSanafeBarrier2, kEps);
    EXPECT_NEAR(s.latency_ns.value, 6.0 + kSanafeBarrier2, kEps);
    EXPECT_EQ(s.messages, 0u);
    EXPECT_EQ(s.busiest_link, -1);
  }

  StepAndObserve(e, t);
  // Step 2, core 0: input 16 + 1 x 3.8 = 19.8; update 9.7 (active);
  // output 30 + 5.1 = 35.1; the message leaves at 19.8 + 9.7 + 35.1 = 64.6
  // and crosses one E-W link: arrives at 64.6 + 4.1 = 68.7. Core 1: 6.0.
  // Latency 68.7 + 638.709677...
  {
    const StepTiming& s = t.last_step();
    EXPECT_EQ(s.step, 2u);
    EXPECT_EQ(s.cores[0].core_id, 0u);
    EXPECT_NEAR(s.cores[0].input_ns.value, 19.8, kEps);
    EXPECT_NEAR(s.cores[0].update_ns.value, 9.7, kEps);
    EXPECT_NEAR(s.cores[0].output_ns.value, 35.1, kEps);
    EXPECT_NEAR(s.cores[0].busy_ns().value, 64.6, kEps);
    EXPECT_NEAR(s.cores[1].update_ns.value, 6.0, kEps);
    EXPECT_NEAR(s.cores[1].output_ns.value, 0.0, kEps);
    EXPECT_NEAR(s.active_ns.value, 68.7, kEps);
    EXPECT_NEAR(s.latency_ns.value, 68.7 + kSanafeBarrier2, kEps);
    EXPECT_EQ(s.messages, 1u);
    EXPECT_EQ(s.messages_within_tile, 0u);
    EXPECT_EQ(s.hops_east_west, 1u);
    EXPECT_EQ(s.hops_north_south, 0u);
    EXPECT_EQ(s.hops(), 1u);
    EXPECT_NEAR(s.queueing_delay_ns.value, 0.0, kEps);
    EXPECT_EQ(s.busiest_link, 0);
    EXPECT_NEAR(s.max_link_utilisation, 4.1 / (68.7 + kSanafeBarrier2), kEps);
  }

  StepAndObserve(e, t);
  // Step 3: core 1 takes the message: 16 + 3.8 = 19.8, then an active
  // update 9.7 (no spike: 7680 < 100000 * 64): busy 29.5. Core 0's update
  // is active again (u = 7680 before it): 9.7.
  {
    const StepTiming& s = t.last_step();
    EXPECT_NEAR(s.cores[1].input_ns.value, 19.8, kEps);
    EXPECT_NEAR(s.cores[1].update_ns.value, 9.7, kEps);
    EXPECT_NEAR(s.cores[0].update_ns.value, 9.7, kEps);
    EXPECT_NEAR(s.active_ns.value, 29.5, kEps);
    EXPECT_EQ(s.messages, 0u);
  }

  // Totals: 3 steps, latencies 644.7097 + 707.4097 + 668.2097.
  const TimingTotals& tot = t.totals();
  EXPECT_EQ(tot.steps, 3u);
  EXPECT_NEAR(tot.latency_ns.value, 6.0 + 68.7 + 29.5 + 3 * kSanafeBarrier2, 1e-8);
  EXPECT_NEAR(tot.barrier_ns.value, 3 * kSanafeBarrier2, 1e-8);
  EXPECT_EQ(tot.messages, 1u);
  // Core 0 over the three steps: input 19.8, update 6.0 + 9.7 + 9.7, output 35.1.
  EXPECT_NEAR(tot.cores[0].input_ns.value, 19.8, kEps);
  EXPECT_NEAR(tot.cores[0].update_ns.value, 25.4, kEps);
  EXPECT_NEAR(tot.cores[0].output_ns.value, 35.1, kEps);
}

TEST(TimingModelTest, DaviesProfileHasNoMessageCosts) {
  // davies2018 charges no spike-out / message-out / message-in: core 0 at
  // step 2 is busy 3.5 (one synapse) + 8.4 (active) = 11.9, the message
  // leaves at 11.9 and arrives at 11.9 + 4.1 = 16.0. Barrier at 2 tiles:
  // 113 + 352/31.
  const ir::Program p = OneHopProgram();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, TimingOptions{});
  ASSERT_OK(e.SendHostSpike(0, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_NEAR(s.cores[0].input_ns.value, 3.5, kEps);
  EXPECT_NEAR(s.cores[0].update_ns.value, 8.4, kEps);
  EXPECT_NEAR(s.cores[0].output_ns.value, 0.0, kEps);
  EXPECT_NEAR(s.active_ns.value, 16.0, kEps);
  EXPECT_NEAR(s.latency_ns.value, 16.0 + 113.0 + 352.0 / 31.0, kEps);
}

TEST(TimingModelTest, WithinTileMessageTakesTileLatency) {
  // Relay core 0 and sink core 1 on the same tile (0,0): the message leaves
  // at 64.6 (as above) and arrives 2.1 later: 66.7; no hop, no link. One tile.
  Builder b;
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(src, 0);
  Builder::Out(src, 0, {AxonTarget(0, 1, 0)});
  lnet::CoreT& dst = b.Core(1, 0, 0, 0, 1, 1, kSink);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  EXPECT_TRUE(t.links().empty());
  ASSERT_OK(e.SendHostSpike(0, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_EQ(s.messages, 1u);
  EXPECT_EQ(s.messages_within_tile, 1u);
  EXPECT_EQ(s.hops(), 0u);
  EXPECT_NEAR(s.active_ns.value, 66.7, kEps);
  EXPECT_NEAR(s.latency_ns.value, 66.7 + 600.0, kEps);
  EXPECT_DOUBLE_EQ(s.max_link_utilisation, 0.0);
}

TEST(TimingModelTest, TwoCoresSharingALinkOneWaits) {
  // Relays on cores 0 and 1, both on tile (0,0), send at the same time
  // (64.6 each, as in OneSpikeOverOneHop) to sink core 2 on tile (1,0). Both
  // need link (0,0)->east. Core 0's message (first in injection order) holds
  // it 64.6..68.7; core 1's waits the first message's occupancy, 4.1 ns, and
  // crosses 68.7..72.8.
  Builder b;
  for (std::uint32_t k = 0; k < 2; ++k) {
    lnet::CoreT& src = b.Core(k, 0, 0, 0, static_cast<int>(k), 1, kRelay);
    Builder::Axon(src, 0);
    Builder::Out(src, 0, {AxonTarget(0, 2, k)});
  }
  lnet::CoreT& dst = b.Core(2, 0, 1, 0, 0, 1, kSink);
  Builder::Axon(dst, 0);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_OK(e.SendHostSpike(0, 0));
  ASSERT_OK(e.SendHostSpike(1, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  {
    const StepTiming& s = t.last_step();
    EXPECT_EQ(s.messages, 2u);
    EXPECT_EQ(s.hops_east_west, 2u);
    EXPECT_NEAR(s.queueing_delay_ns.value, 4.1, kEps);
    EXPECT_NEAR(s.max_queueing_delay_ns.value, 4.1, kEps);
    EXPECT_NEAR(s.active_ns.value, 72.8, kEps);
    EXPECT_NEAR(s.latency_ns.value, 72.8 + kSanafeBarrier2, kEps);
    // The link was busy 2 x 4.1 = 8.2 ns of the step.
    EXPECT_NEAR(s.max_link_utilisation, 8.2 / (72.8 + kSanafeBarrier2), kEps);
  }
  StepAndObserve(e, t);
  // Step 3: core 2 takes both messages: 2 x (16 + 3.8) = 39.6.
  EXPECT_NEAR(t.last_step().cores[2].input_ns.value, 39.6, kEps);
}

TEST(TimingModelTest, OneCoresMessagesQueueBehindEachOther) {
  // davies2018 (no spike-out / message-out cost): core 0 on tile (0,0) has
  // two relays, each with two output axons to core 1 on tile (1,0). At step
  // 2 core 0 takes 2 messages (2 x 0) with one synapse each (2 x 3.5 = 7.0)
  // and updates two active compartments (2 x 8.4 = 16.8), so all four
  // messages leave at 23.8. The (0,0)->east link serves them one by one:
  // arrivals 27.9, 32.0, 36.1, 40.2; waits 0 + 4.1 + 8.2 + 12.3 = 24.6.
  Builder b;
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 2, kRelay);
  Builder::Axon(src, 0);
  Builder::Axon(src, 1);
  Builder::Out(src, 0, {AxonTarget(0, 1, 0), AxonTarget(0, 1, 1)});
  Builder::Out(src, 1, {AxonTarget(0, 1, 2), AxonTarget(0, 1, 3)});
  lnet::CoreT& dst = b.Core(1, 0, 1, 0, 0, 1, kSink);
  for (int a = 0; a < 4; ++a) Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, TimingOptions{});
  ASSERT_OK(e.SendHostSpike(0, 0));
  ASSERT_OK(e.SendHostSpike(0, 1));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_NEAR(s.cores[0].input_ns.value, 7.0, kEps);
  EXPECT_NEAR(s.cores[0].update_ns.value, 16.8, kEps);
  EXPECT_EQ(s.messages, 4u);
  EXPECT_EQ(s.hops_east_west, 4u);
  EXPECT_NEAR(s.queueing_delay_ns.value, 24.6, kEps);
  EXPECT_NEAR(s.max_queueing_delay_ns.value, 12.3, kEps);
  EXPECT_NEAR(s.active_ns.value, 40.2, kEps);
  const double barrier = 113.0 + 352.0 / 31.0;
  EXPECT_NEAR(s.latency_ns.value, 40.2 + barrier, kEps);
  EXPECT_NEAR(s.max_link_utilisation, 16.4 / (40.2 + barrier), kEps);

  // sanafe: the same messages leave 35.1 ns apart (spike-out + message-out
  // for the first of each spike, message-out alone for the second), so
  // nothing waits. Core 0: input 2 x (16 + 3.8) = 39.6, update 19.4; the
  // messages leave at 59.0 + 35.1 = 94.1, 99.2, 134.3, 139.4 (spike 30,
  // message 5.1 each); the last arrives at 143.5.
  Engine e2 = MakeEngine(p);
  TimingModel t2 = MakeTiming(p, Sanafe());
  ASSERT_OK(e2.SendHostSpike(0, 0));
  ASSERT_OK(e2.SendHostSpike(0, 1));
  StepAndObserve(e2, t2);
  StepAndObserve(e2, t2);
  const StepTiming& s2 = t2.last_step();
  EXPECT_NEAR(s2.cores[0].output_ns.value, 2 * 30.0 + 4 * 5.1, kEps);
  EXPECT_NEAR(s2.queueing_delay_ns.value, 0.0, kEps);
  EXPECT_NEAR(s2.active_ns.value, 143.5, kEps);
}

TEST(TimingModelTest, LaterMessageWaitsForTheRestOfTheOccupancy) {
  // Core 0 (tile (0,0)) and core 1 (tile (1,0)) send to core 2 on tile
  // (2,0). Core 1 has a second, idle compartment: its update stage is
  // 9.7 + 6.0 = 15.7, so its message leaves at 19.8 + 15.7 + 35.1 = 70.6.
  // Core 0's leaves at 64.6, crosses (0,0)->east 64.6..68.7 and takes
  // (1,0)->east 68.7..72.8. Core 1's message reaches that router at 70.6 and
  // waits 72.8 - 70.6 = 2.2 ns, then crosses 72.8..76.9. Three tiles in use.
  Builder b;
  lnet::CoreT& c0 = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(c0, 0);
  Builder::Out(c0, 0, {AxonTarget(0, 2, 0)});
  lnet::CoreT& c1 = b.Core(1, 0, 1, 0, 0, 2, kRelay);
  Builder::Axon(c1, 0);
  Builder::Out(c1, 0, {AxonTarget(0, 2, 1)});
  lnet::CoreT& dst = b.Core(2, 0, 2, 0, 0, 1, kSink);
  Builder::Axon(dst, 0);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_OK(e.SendHostSpike(0, 0));
  ASSERT_OK(e.SendHostSpike(1, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_NEAR(s.cores[1].update_ns.value, 15.7, kEps);
  EXPECT_EQ(s.hops_east_west, 3u);
  EXPECT_NEAR(s.queueing_delay_ns.value, 2.2, kEps);
  EXPECT_NEAR(s.active_ns.value, 76.9, kEps);
  EXPECT_NEAR(s.barrier_ns.value, kSanafeBarrier3, kEps);
  // The busiest link is (1,0)->east, busy 8.2 ns.
  ASSERT_GE(s.busiest_link, 0);
  const LinkInfo& l = t.links()[static_cast<std::size_t>(s.busiest_link)];
  EXPECT_EQ(l.kind, LinkKind::kEast);
  EXPECT_EQ(l.tile_x, 1);
  EXPECT_NEAR(s.max_link_utilisation, 8.2 / (76.9 + kSanafeBarrier3), kEps);
}

TEST(TimingModelTest, NorthSouthHopsAfterEastWest) {
  // Relay on tile (0,0) to a sink on tile (1,2): XY routing, one E-W hop
  // (4.1) then two N-S hops (6.5 each): arrival 64.6 + 4.1 + 13.0 = 81.7.
  Builder b;
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(src, 0);
  Builder::Out(src, 0, {AxonTarget(0, 1, 0)});
  lnet::CoreT& dst = b.Core(1, 0, 1, 2, 0, 1, kSink);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_EQ(t.links().size(), 3u);
  EXPECT_EQ(t.links()[0].kind, LinkKind::kEast);
  EXPECT_EQ(t.links()[1].kind, LinkKind::kNorth);
  EXPECT_EQ(t.links()[1].tile_x, 1);
  EXPECT_EQ(t.links()[1].tile_y, 0);
  EXPECT_EQ(t.links()[2].tile_y, 1);
  ASSERT_OK(e.SendHostSpike(0, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_EQ(s.hops_east_west, 1u);
  EXPECT_EQ(s.hops_north_south, 2u);
  EXPECT_NEAR(s.active_ns.value, 81.7, kEps);
  // Each link busy for its own hop: the busiest is a N-S link, 6.5 ns.
  EXPECT_NEAR(s.max_link_utilisation, 6.5 / (81.7 + kSanafeBarrier2), kEps);
}

// One idle 1-compartment core per tile, on `tiles` tiles (row-major).
ir::Program IdleTiles(int tiles) {
  Builder b;
  for (int i = 0; i < tiles; ++i) {
    b.Core(static_cast<std::uint32_t>(i), 0, i % 8, i / 8, 0, 1, kSink);
  }
  return b.Take();
}

TEST(TimingModelTest, BarrierCostByTileCount) {
  struct Case {
    int tiles;
    TimingOptions options;
    double update;
    double barrier;
  };
  // One inactive update per core (sanafe 6.0, davies2018 5.3), all cores in
  // parallel, then the barrier: sanafe's step of the largest key <= tiles of
  // {1: 600, 2: 1000, 4: 1400, 29: 1800}; davies2018's line at its ends and
  // at 17 tiles, 113 + 16 x 352/31 = 294.6774193548387.
  const Case cases[] = {
      {1, Sanafe(), 6.0, 600.0},
      {2, Sanafe(), 6.0, 1000.0},
      {3, Sanafe(), 6.0, 1000.0},
      {4, Sanafe(), 6.0, 1400.0},
      {5, Sanafe(), 6.0, 1400.0},
      {28, Sanafe(), 6.0, 1400.0},
      {29, Sanafe(), 6.0, 1800.0},
      {32, Sanafe(), 6.0, 1800.0},
      {1, TimingOptions{}, 5.3, 113.0},
      {32, TimingOptions{}, 5.3, 465.0},
      {17, TimingOptions{}, 5.3, 113.0 + 16.0 * 352.0 / 31.0},
  };
  for (const Case& c : cases) {
    const ir::Program p = IdleTiles(c.tiles);
    Engine e = MakeEngine(p);
    ASSERT_EQ(e.tiles_in_use(), static_cast<std::uint32_t>(c.tiles));
    TimingModel t = MakeTiming(p, c.options);
    StepAndObserve(e, t);
    EXPECT_NEAR(t.last_step().barrier_ns.value, c.barrier, kEps) << c.tiles;
    EXPECT_NEAR(t.last_step().latency_ns.value, c.update + c.barrier, kEps) << c.tiles;
  }
  // Four cores on one tile still pay the 1-tile barrier.
  Builder b;
  for (int i = 0; i < 4; ++i) b.Core(static_cast<std::uint32_t>(i), 0, 0, 0, i, 1, kSink);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  StepAndObserve(e, t);
  EXPECT_NEAR(t.last_step().latency_ns.value, 6.0 + 600.0, kEps);
}

// ------------------------------------------------ sparse lists, back pressure

// A profile in which only message_out (1 ns), the E-W hop (10 ns) and the
// N-S hop (200 ns) take time, so that link contention is easy to follow by
// hand; barrier 0.
TimingOptions LinkOnly(int buffer, double hop_ew = 10.0, double hop_ns = 200.0) {
  TimingOptions o;
  loihi::EnergyProfile& p = o.profile;
  p.synaptic_op_ns = {0.0};
  p.synaptic_op_sparse_ns = {0.0};
  p.compartment_active_ns = {0.0};
  p.compartment_inactive_ns = {0.0};
  p.spike_out_ns = {0.0};
  p.message_out_ns = {1.0};
  p.message_in_ns = {0.0};
  p.spike_within_tile_ns = {0.0};
  p.hop_east_west_ns = {hop_ew};
  p.hop_north_south_ns = {hop_ns};
  p.barrier = {.shape = loihi::BarrierShape::kSteps, .count = 1, .points = {{{1, {0.0}}}}};
  p.link_buffer_messages = buffer;
  return o;
}

TEST(TimingModelTest, SparseListsCostTheirOwnLatency) {
  // sanafe: a dense entry takes 3.8 ns, a sparse one 4.7 ns (SANA-FE's
  // loihi_sparse_synapse); davies2018 has one cost, 3.5 ns, for both.
  // The relay (core 0) sends one message to core 1, whose input axon has
  // three synapses, dense or sparse. At step 3 core 1 takes the message:
  // input = 16 + 3 x 3.8 = 27.4 (dense) or 16 + 3 x 4.7 = 30.1 (sparse);
  // davies2018: 0 + 3 x 3.5 = 10.5 either way.
  for (const bool sparse : {false, true}) {
    Builder b;
    lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
    Builder::Axon(src, 0);
    Builder::Out(src, 0, {AxonTarget(0, 1, 0)});
    lnet::CoreT& dst = b.Core(1, 0, 1, 0, 0, 3, kSink);
    const SynapseEncoding enc = sparse ? SynapseEncoding::Sparse : SynapseEncoding::Dense;
    dst.axon_format.emplace_back(SignMode::Excitatory, 0, 8, enc);
    for (std::uint16_t c = 0; c < 3; ++c) dst.synapses.emplace_back(c, 120);
    dst.axon_synapse_offset.push_back(3);
    dst.num_input_axons = 1;
    dst.synapse_bits = static_cast<std::uint64_t>(
        loihi::SynapseListBits(
            3, 8, sparse ? loihi::SynapseEncoding::kSparse : loihi::SynapseEncoding::kDense, 2)
            .value());
    const ir::Program p = b.Take();
    for (const bool use_sanafe : {true, false}) {
      Engine e = MakeEngine(p);
      TimingModel t = MakeTiming(p, use_sanafe ? Sanafe() : TimingOptions{});
      ASSERT_OK(e.SendHostSpike(0, 0));
      StepAndObserve(e, t);
      StepAndObserve(e, t);
      StepAndObserve(e, t);
      const CoreCounters& c1 = e.counters()[1];
      EXPECT_EQ(c1[Counter::kSynapticOps], 3u);
      EXPECT_EQ(c1[Counter::kSynapticOpsSparse], sparse ? 3u : 0u);
      const double expected = use_sanafe ? (sparse ? 30.1 : 27.4) : 10.5;
      EXPECT_NEAR(t.last_step().cores[1].input_ns.value, expected, kEps)
          << "sparse " << sparse << " sanafe " << use_sanafe;
    }
  }
}

// One relay compartment (core 0, tile (0,0)) whose spike sends n_east
// messages to core 1 on tile (1,0), then `north` messages to core 2 on
// tile (0,1), in that output-axon order.
ir::Program FanOutProgram(int n_east, int north, int east_dy = 0) {
  Builder b;
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(src, 0);
  std::vector<AxonTarget> targets;
  for (int i = 0; i < n_east; ++i) targets.emplace_back(0, 1, static_cast<std::uint32_t>(i));
  for (int i = 0; i < north; ++i) targets.emplace_back(0, 2, static_cast<std::uint32_t>(i));
  Builder::Out(src, 0, targets);
  lnet::CoreT& east = b.Core(1, 0, 1, east_dy, 0, 1, kSink);
  for (int i = 0; i < n_east; ++i) Builder::Axon(east, 0);
  if (north > 0) {
    lnet::CoreT& n = b.Core(2, 0, 0, 1, 0, 1, kSink);
    for (int i = 0; i < north; ++i) Builder::Axon(n, 0);
  }
  return b.Take();
}

TEST(TimingModelTest, BackPressureStallsTheSendingCore) {
  // LinkOnly(16): 40 messages east then 1 north leave the relay's core at
  // nominal times j = 1..41 ns (j x message_out). The east link takes
  // 10 ns a message, so it is the bottleneck: m1 crosses at once (the
  // crossing message is not in the buffer) and m_k starts at 1 + 10(k-1),
  // the last east delivery at 1 + 10 x 40 = 401 ns, with or without a
  // buffer limit.
  //
  // Buffer occupancy when m_j arrives at j (before any stall): m2..m_(j-1)
  // admitted, of which floor((j-1)/10) have started, so
  // j - 2 - floor((j-1)/10) wait. That reaches 16 first at j = 19:
  // m19 is blocked at 19 ns until m3 starts at 21 (stall 2). From then on
  // every message tries 1 ns after the previous one got in and waits for
  // the next start: m_j (j >= 19) is admitted at 1 + 10(j-17), so the core's
  // stall after m_j is 1 + 10(j-17) - j = 9j - 169; after m40 it is 191 ns
  // (blocked m19: 2 ns, m20..m40: 9 ns each; 22 blockings, 191 ns).
  //
  // The north message (m41) then leaves at 41 + 191 = 232 and arrives at
  // 232 + 200 = 432 ns: back pressure makes the step 31 ns longer than with
  // unbounded buffers, where it leaves at 41 and arrives at 241 (step 401).
  // The core's output stage is 41 x 1 + 191 = 232 ns.
  //
  // Queueing (start - arrival at the router), east link only:
  //   m1..m18 arrive at k, start at 10k - 9: sum of 9k - 9 = 1377;
  //   m19 arrives at 19 and starts at 1 + 10 x 18 = 181: 162;
  //   m20..m40 arrive at 10k - 178 (1 ns after m_(k-1) got in)
  //   and start at 10k - 9: 169 each, 21 x 169 = 3549.
  //   Total 1377 + 162 + 3549 = 5088; the largest, 169.
  // Unbounded: m_k waits 9k - 9 for k = 1..40: 7020, the largest 351.
  const ir::Program p = FanOutProgram(40, 1);
  struct Case {
    int buffer;
    double active, stall, output, queueing, max_queueing;
    std::uint64_t blocked;
  };
  for (const Case& c : {Case{16, 432.0, 191.0, 232.0, 5088.0, 169.0, 22},
                        Case{0, 401.0, 0.0, 41.0, 7020.0, 351.0, 0}}) {
    Engine e = MakeEngine(p);
    TimingModel t = MakeTiming(p, LinkOnly(c.buffer));
    ASSERT_OK(e.SendHostSpike(0, 0));
    StepAndObserve(e, t);
    StepAndObserve(e, t);
    const StepTiming& s = t.last_step();
    ASSERT_EQ(s.messages, 41u);
    EXPECT_NEAR(s.active_ns.value, c.active, kEps) << c.buffer;
    EXPECT_NEAR(s.backpressure_stall_ns.value, c.stall, kEps) << c.buffer;
    EXPECT_EQ(s.blocked_messages, c.blocked) << c.buffer;
    EXPECT_NEAR(s.cores[0].output_ns.value, c.output, kEps) << c.buffer;
    EXPECT_NEAR(s.queueing_delay_ns.value, c.queueing, 1e-6) << c.buffer;
    EXPECT_NEAR(s.max_queueing_delay_ns.value, c.max_queueing, kEps) << c.buffer;
    EXPECT_NEAR(s.latency_ns.value, c.active, kEps);  // barrier 0
    // The east link is busy 40 x 10 ns either way.
    EXPECT_NEAR(s.max_link_utilisation, 400.0 / c.active, kEps);
  }
}

TEST(TimingModelTest, BackPressureHoldsTheUpstreamLink) {
  // LinkOnly(1, E-W 1 ns, N-S 10 ns): 5 messages from tile (0,0) to tile
  // (1,1): east 1 hop, then north 1 hop; they leave the core at 1..5 ns.
  // Buffers of one message (the crossing one not counted):
  //   m1: east 1..2, north 2..12.
  //   m2: east 2..3; at 3 north is busy, its buffer empty: m2 waits in it.
  //   m3: east 3..4; at 4 north's buffer is full: m3 blocks, holding the
  //       east link.  m4 at 4: east is held, its buffer empty: m4 waits in
  //       it.  m5 at 5: east's buffer is full: the core stalls.
  //   12: m1 delivered; m2 starts north 12..22; m3 takes the freed slot
  //       (blocked 8) and frees east: m4 starts east 12..13; m5 takes east's
  //       slot (blocked 7 = the core's stall).
  //   13: m4 finds north's buffer full (m3): blocks, holding east.
  //   22: m3 starts north 22..32; m4 gets in (blocked 9); m5 starts east
  //       22..23.  23: m5 blocks on north (m4's slot).
  //   32: m4 starts north 32..42, m5 gets in (blocked 9).  42: m5 north
  //       42..52; delivered at 52.
  // Blocked 4 times, 8 + 7 + 9 + 9 = 33 ns. Queueing per message (east +
  // north): m1 0, m2 0 + 9, m3 0 + 18, m4 8 + 19, m5 17 + 19 = 90, largest
  // 36. The core's output stage: 5 x 1 + 7 = 12 ns. With unbounded buffers
  // the north link alone serializes them: starts 2, 12, 22, 32, 42 against
  // arrivals 2..6, the same 90 ns of queueing and the same end, 52 ns, but
  // no stall.
  const ir::Program p = FanOutProgram(5, 0, /*east_dy=*/1);
  for (const int buffer : {1, 0}) {
    Engine e = MakeEngine(p);
    TimingModel t = MakeTiming(p, LinkOnly(buffer, 1.0, 10.0));
    ASSERT_EQ(t.links().size(), 2u);
    ASSERT_OK(e.SendHostSpike(0, 0));
    StepAndObserve(e, t);
    StepAndObserve(e, t);
    const StepTiming& s = t.last_step();
    EXPECT_NEAR(s.active_ns.value, 52.0, kEps) << buffer;
    EXPECT_NEAR(s.queueing_delay_ns.value, 90.0, kEps) << buffer;
    EXPECT_NEAR(s.max_queueing_delay_ns.value, 36.0, kEps) << buffer;
    EXPECT_EQ(s.blocked_messages, buffer == 1 ? 4u : 0u);
    EXPECT_NEAR(s.backpressure_stall_ns.value, buffer == 1 ? 33.0 : 0.0, kEps);
    EXPECT_NEAR(s.cores[0].output_ns.value, buffer == 1 ? 12.0 : 5.0, kEps);
  }
}

TEST(TimingModelTest, NegativeLinkBufferOrBadBarrierIsRejected) {
  TimingOptions o = LinkOnly(-1);
  EXPECT_STATUS(TimingModel::Create(OneHopProgram(), o).status(), StatusCode::kInvalidArgument,
                "link_buffer_messages (-1) must be >= 0");
  o = LinkOnly(16);
  o.profile.barrier.points[0].tiles = 2;
  EXPECT_STATUS(TimingModel::Create(OneHopProgram(), o).status(), StatusCode::kInvalidArgument,
                "barrier starts at 2 tiles; expected 1");
}

TEST(TimingModelTest, TwoChipPlacementOneInterChipMessage) {
  // Relay on chip 0 tile (0,0) to a sink on chip 1 tile (1,0): one E-W hop
  // on chip 0 to tile (1,0), then the chip 0 -> chip 1 link (100 ns):
  // arrival 64.6 + 4.1 + 100 = 168.7. Tiles in use: chip0 (0,0), chip1 (1,0).
  Builder b(2);
  lnet::CoreT& src = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(src, 0);
  Builder::Out(src, 0, {AxonTarget(1, 1, 0)});
  lnet::CoreT& dst = b.Core(1, 1, 1, 0, 0, 1, kSink);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_EQ(t.links().size(), 2u);
  EXPECT_EQ(t.links()[1].kind, LinkKind::kInterChip);
  EXPECT_EQ(t.links()[1].chip, 0);
  EXPECT_EQ(t.links()[1].to_chip, 1);
  EXPECT_DOUBLE_EQ(t.links()[1].occupancy_ns.value, 100.0);
  ASSERT_OK(e.SendHostSpike(0, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_EQ(s.hops_east_west, 1u);
  EXPECT_EQ(s.hops_inter_chip, 1u);
  EXPECT_NEAR(s.active_ns.value, 168.7, kEps);
  EXPECT_NEAR(s.latency_ns.value, 168.7 + kSanafeBarrier2, kEps);
  EXPECT_EQ(s.busiest_link, 1);
  EXPECT_NEAR(s.max_link_utilisation, 100.0 / (168.7 + kSanafeBarrier2), kEps);
  // The engine counts the same hops (engine.h: |dx| + |dy| + 1 inter-chip).
  EXPECT_EQ(e.counters()[0][Counter::kHopsInterChip], 1u);
  EXPECT_EQ(e.counters()[0][Counter::kHopsEastWest], 1u);
}

TEST(TimingModelTest, TwoChipMessagesShareTheInterChipLink) {
  // Core 0 (chip 0, tile (0,0)) and core 1 (chip 0, tile (1,0)) both send to
  // core 2 on chip 1, tile (1,0), leaving at 64.6. Core 1's message needs no
  // mesh hop (same tile coordinates) and holds the chip link 64.6..164.6.
  // Core 0's crosses (0,0)->east 64.6..68.7, waits 164.6 - 68.7 = 95.9 ns
  // for the chip link, crosses 164.6..264.6. Three tiles in use.
  Builder b(2);
  lnet::CoreT& c0 = b.Core(0, 0, 0, 0, 0, 1, kRelay);
  Builder::Axon(c0, 0);
  Builder::Out(c0, 0, {AxonTarget(1, 2, 0)});
  lnet::CoreT& c1 = b.Core(1, 0, 1, 0, 0, 1, kRelay);
  Builder::Axon(c1, 0);
  Builder::Out(c1, 0, {AxonTarget(1, 2, 1)});
  lnet::CoreT& dst = b.Core(2, 1, 1, 0, 0, 1, kSink);
  Builder::Axon(dst, 0);
  Builder::Axon(dst, 0);
  const ir::Program p = b.Take();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  ASSERT_OK(e.SendHostSpike(0, 0));
  ASSERT_OK(e.SendHostSpike(1, 0));
  StepAndObserve(e, t);
  StepAndObserve(e, t);
  const StepTiming& s = t.last_step();
  EXPECT_EQ(s.hops_inter_chip, 2u);
  EXPECT_EQ(s.hops_east_west, 1u);
  EXPECT_NEAR(s.queueing_delay_ns.value, 95.9, kEps);
  EXPECT_NEAR(s.active_ns.value, 264.6, kEps);
  EXPECT_NEAR(s.latency_ns.value, 264.6 + kSanafeBarrier3, kEps);
  EXPECT_NEAR(s.max_link_utilisation, 200.0 / (264.6 + kSanafeBarrier3), kEps);
}

TEST(TimingModelTest, RejectsBadInputs) {
  // A 2-chip program on a 1-chip board.
  Builder b(2);
  b.Core(0, 1, 0, 0, 0, 1, kSink);
  const ir::Program two_chip = b.Take();
  TimingOptions small = Sanafe();
  small.board.name = "one_chip";
  small.board.chips = 1;
  EXPECT_STATUS(TimingModel::Create(two_chip, small).status(), StatusCode::kInvalidArgument,
                "geometry has 2 chips; board 'one_chip' has 1");

  TimingOptions negative = Sanafe();
  negative.profile.message_in_ns = {-1.0};
  EXPECT_STATUS(TimingModel::Create(OneHopProgram(), negative).status(),
                StatusCode::kInvalidArgument, "message_in_ns (-1.000000 ns) must be finite");

  // Invalid programs get ValidateProgram's error.
  ir::Program broken = OneHopProgram();
  broken.cores[0]->out_axons[0] = AxonTarget(0, 7, 0);
  EXPECT_FALSE(TimingModel::Create(broken).ok());

  const ir::Program p = OneHopProgram();
  Engine e = MakeEngine(p);
  TimingModel t = MakeTiming(p, Sanafe());
  EXPECT_STATUS(t.Observe(e), StatusCode::kInvalidArgument, "has not run a step");

  e.Step();
  e.Step();
  EXPECT_STATUS(t.Observe(e), StatusCode::kInvalidArgument,
                "engine is at step 2 but the last observed step was 0");
  EXPECT_EQ(t.totals().steps, 0u);  // nothing recorded
  ASSERT_OK(t.Rebase(e));
  StepAndObserve(e, t);
  EXPECT_EQ(t.last_step().step, 3u);

  // An engine of another program.
  const ir::Program other = IdleTiles(3);
  Engine e3 = MakeEngine(other);
  e3.Step();
  EXPECT_STATUS(t.Observe(e3), StatusCode::kInvalidArgument, "Create both from the same Program");

  EXPECT_STATUS(PerInference(t.totals(), 0).status(), StatusCode::kInvalidArgument,
                "inferences is 0");
}

TEST(TimingModelTest, CounterResetsBetweenStepsAreRecognised) {
  // A reset of the engine's counters before a step leaves them holding just
  // that step; the timing must equal that of an engine never reset.
  const ir::Program p = OneHopProgram();
  Engine a = MakeEngine(p);
  Engine b = MakeEngine(p);
  TimingModel ta = MakeTiming(p, Sanafe());
  TimingModel tb = MakeTiming(p, Sanafe());
  for (int s = 1; s <= 6; ++s) {
    if (s % 2 == 1) {
      ASSERT_OK(a.SendHostSpike(0, 0));
      ASSERT_OK(b.SendHostSpike(0, 0));
    }
    if (s == 3 || s == 4) b.ResetCounters();
    StepAndObserve(a, ta);
    StepAndObserve(b, tb);
    EXPECT_EQ(FormatStepTiming(ta.last_step()), FormatStepTiming(tb.last_step())) << s;
  }
  // ResetState starts over at step 1.
  b.ResetState();
  a.ResetState();
  StepAndObserve(a, ta);
  StepAndObserve(b, tb);
  EXPECT_EQ(tb.last_step().step, 1u);
  EXPECT_EQ(FormatStepTiming(ta.last_step()), FormatStepTiming(tb.last_step()));
}

// Runs `inferences` SAN-shaped epochs with pseudo-random inputs (p = 0.5 at
// steps 1..5) and a reset after each; appends every step's report.
void RunSan(Engine& e, TimingModel* t, const ir::Program& p, int inferences, std::string* reports,
            std::vector<std::vector<std::uint32_t>>* spikes) {
  std::uint64_t x = 12345;
  for (int n = 0; n < inferences; ++n) {
    for (std::uint32_t s = 1; s <= 10; ++s) {
      if (s <= 5) {
        for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
          x = x * 6364136223846793005ull + 1442695040888963407ull;
          if ((x >> 40) & 1) ASSERT_OK(e.SendInput(i));
        }
      }
      e.Step();
      if (t != nullptr) {
        ASSERT_OK(t->Observe(e));
        if (reports != nullptr) *reports += FormatStepTiming(t->last_step()) + "\n";
      }
      if (spikes != nullptr) {
        spikes->emplace_back(e.last_step_spikes().begin(), e.last_step_spikes().end());
      }
    }
    for (const auto& c : p.cores) ASSERT_OK(e.ResetCompartments(c->id, 0, c->num_compartments));
  }
}

TEST(TimingModelTest, DeterministicReports) {
  auto p = MakeSyntheticProgram(SyntheticProgramSpec{});
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  std::string first;
  std::string second;
  for (std::string* out : {&first, &second}) {
    Engine e = MakeEngine(*p);
    TimingModel t = MakeTiming(*p, Sanafe());
    RunSan(e, &t, *p, 3, out, nullptr);
    *out += FormatTimingTotals(t.totals());
  }
  EXPECT_EQ(first, second);
  EXPECT_TRUE(HasSubstr(first, "step=10 "));
  // Not trivially equal: messages flowed, and core 1 took input.
  Engine e = MakeEngine(*p);
  TimingModel t = MakeTiming(*p, Sanafe());
  RunSan(e, &t, *p, 1, nullptr, nullptr);
  EXPECT_GT(t.totals().messages, 100u);
  EXPECT_GT(t.totals().cores[1].input_ns.value, 0.0);
}

TEST(TimingModelTest, FunctionalAndCycleGiveIdenticalSpikesAndCounts) {
  auto p = MakeSyntheticProgram(SyntheticProgramSpec{});
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  Engine functional = MakeEngine(*p);
  Engine cycle = MakeEngine(*p);
  TimingModel t = MakeTiming(*p, Sanafe());
  std::vector<std::vector<std::uint32_t>> fs;
  std::vector<std::vector<std::uint32_t>> cs;
  RunSan(functional, nullptr, *p, 4, nullptr, &fs);
  RunSan(cycle, &t, *p, 4, nullptr, &cs);
  EXPECT_EQ(fs, cs);
  ASSERT_EQ(functional.output_spike_counts().size(), cycle.output_spike_counts().size());
  for (std::size_t o = 0; o < functional.output_spike_counts().size(); ++o) {
    EXPECT_EQ(functional.output_spike_counts()[o], cycle.output_spike_counts()[o]);
  }
  for (std::size_t k = 0; k < functional.counters().size(); ++k) {
    EXPECT_EQ(functional.counters()[k], cycle.counters()[k]);
  }
  // The timing's message and hop totals are the engine's counters.
  const CoreCounters total = TotalCounters(cycle.counters());
  const TimingTotals& tt = t.totals();
  EXPECT_GT(tt.messages, 1000u);
  EXPECT_EQ(tt.messages, total[Counter::kMessagesOut]);
  EXPECT_EQ(tt.messages_within_tile, total[Counter::kMessagesWithinTile]);
  EXPECT_EQ(tt.hops_east_west, total[Counter::kHopsEastWest]);
  EXPECT_EQ(tt.hops_north_south, total[Counter::kHopsNorthSouth]);
  EXPECT_EQ(tt.hops_inter_chip, total[Counter::kHopsInterChip]);
  EXPECT_EQ(tt.steps, 40u);

  // Per inference: totals / 4.
  auto per = PerInference(tt, 4);
  ASSERT_TRUE(per.ok());
  EXPECT_DOUBLE_EQ(per->steps, 10.0);
  EXPECT_DOUBLE_EQ(per->latency_ns.value, tt.latency_ns.value / 4.0);
  EXPECT_DOUBLE_EQ(per->messages, static_cast<double>(tt.messages) / 4.0);
  EXPECT_DOUBLE_EQ(per->cores[1].input_ns.value, tt.cores[1].input_ns.value / 4.0);
  EXPECT_DOUBLE_EQ(per->max_link_utilisation, tt.max_link_utilisation);
  // Stage input time over the run is messages_in x 16 + dense synaptic ops
  // x 3.8 + sparse ones x 4.7.
  const CoreCounters& c1 = cycle.counters()[1];
  const auto sparse = static_cast<double>(c1[Counter::kSynapticOpsSparse]);
  EXPECT_NEAR(tt.cores[1].input_ns.value,
              static_cast<double>(c1[Counter::kMessagesIn]) * 16.0 +
                  (static_cast<double>(c1[Counter::kSynapticOps]) - sparse) * 3.8 + sparse * 4.7,
              1e-6 * tt.cores[1].input_ns.value);
  t.ResetTotals();
  EXPECT_EQ(t.totals().steps, 0u);
  EXPECT_EQ(t.totals().cores.size(), cycle.num_cores());
}

TEST(TimingModelTest, ObserveDoesNotAllocate) {
  auto p = MakeSyntheticProgram(SyntheticProgramSpec{});
  ASSERT_TRUE(p.ok());
  Engine e = MakeEngine(*p);
  TimingModel t = MakeTiming(*p, Sanafe());
  RunSan(e, &t, *p, 1, nullptr, nullptr);  // warm up
  std::uint64_t x = 99;
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  for (std::uint32_t s = 1; s <= 10; ++s) {
    if (s <= 5) {
      for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        if ((x >> 40) & 1) (void)e.SendInput(i);
      }
    }
    e.Step();
    (void)t.Observe(e);
  }
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
  EXPECT_GT(t.totals().messages, 0u);
  EXPECT_GT(t.memory_bytes(), 0u);
}

}  // namespace
}  // namespace sddpg::runtime
