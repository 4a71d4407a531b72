// Functional engine tests. Expected values are worked out by hand in the
// comments from LOIHI.md's arithmetic (decays truncate toward zero, u decays by
// (4095 - dU) / 4096, v by (4096 - dV) / 4096, spike when v > vth_mant * 64,
// a weight w with exponent e adds w * 2^(6 + e)), never taken from the code.
#include "sddpg/runtime/engine.h"

#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <vector>

#include "alloc_counter.h"
#include "engine_test_util.h"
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
using lnet::SynapseFormat;

using engine_test::MakeEngine;
using engine_test::State;
using ::sddpg::testing::HasSubstr;

// ---------------------------------------------------------- builders

// dU, dV, vth_mant, bias_mant, bias_exp, refract_delay; widest voltage limits.
CompartmentProfile Prof(int du, int dv, int vth, int refract = 1, int bias_mant = 0,
                        int bias_exp = 0) {
  return CompartmentProfile(static_cast<std::uint16_t>(du), static_cast<std::uint16_t>(dv), vth,
                            static_cast<std::int16_t>(bias_mant),
                            static_cast<std::uint8_t>(bias_exp), static_cast<std::uint8_t>(refract),
                            23, 7);
}
const CompartmentProfile kRelay = Prof(4095, 4095, 60);

std::unique_ptr<lnet::CoreT> NewCore(std::uint32_t id, lnet::CoreLocation loc,
                                     std::uint32_t compartments,
                                     std::vector<CompartmentProfile> profiles,
                                     std::vector<std::uint8_t> profile_of = {}) {
  auto c = std::make_unique<lnet::CoreT>();
  c->id = id;
  c->location = std::make_unique<lnet::CoreLocation>(loc);
  c->num_compartments = compartments;
  c->profiles = std::move(profiles);
  c->compartment_profile =
      profile_of.empty() ? std::vector<std::uint8_t>(compartments, 0) : std::move(profile_of);
  c->axon_synapse_offset = {0};
  c->out_axon_offset.assign(std::size_t{compartments} + 1, 0);
  return c;
}

// Appends an input axon; keeps synapse_bits consistent with the lists.
void AddAxon(lnet::CoreT& c, SignMode mode, int weight_exp, SynapseEncoding enc,
             std::vector<Synapse> syn) {
  const int bits = 8;
  c.axon_format.emplace_back(mode, static_cast<std::int8_t>(weight_exp), bits, enc);
  int lo = 4096;
  int hi = -1;
  for (const Synapse& s : syn) {
    lo = std::min<int>(lo, s.compartment());
    hi = std::max<int>(hi, s.compartment());
    c.synapses.push_back(s);
  }
  c.axon_synapse_offset.push_back(static_cast<std::uint32_t>(c.synapses.size()));
  c.num_input_axons += 1;
  if (!syn.empty()) {
    auto b = loihi::SynapseListBits(static_cast<std::int64_t>(syn.size()), bits,
                                    enc == SynapseEncoding::Dense ? loihi::SynapseEncoding::kDense
                                                                  : loihi::SynapseEncoding::kSparse,
                                    hi - lo);
    c.synapse_bits += static_cast<std::uint64_t>(b.value());
  }
}

// Sets compartment `comp`'s output axons (call in compartment order).
void SetOut(lnet::CoreT& c, std::uint32_t comp, std::vector<AxonTarget> targets) {
  for (const AxonTarget& t : targets) c.out_axons.push_back(t);
  for (std::uint32_t j = comp + 1; j < c.out_axon_offset.size(); ++j) {
    c.out_axon_offset[j] = static_cast<std::uint32_t>(c.out_axons.size());
  }
}

void AddSlice(lnet::CoreT& c, lnet::SliceRole role, std::uint32_t layer, std::uint32_t first,
              std::uint32_t count, std::uint32_t first_neuron = 0) {
  auto s = std::make_unique<lnet::NeuronSliceT>();
  s->role = role;
  s->layer = layer;
  s->first_compartment = first;
  s->count = count;
  s->first_neuron = first_neuron;
  c.slices.push_back(std::move(s));
}

ir::Program BaseProgram(std::uint16_t chips = 1) {
  ir::Program p;
  p.geometry = std::make_unique<lnet::GeometryT>();
  p.geometry->num_chips = chips;
  p.geometry->tiles_x = 8;
  p.geometry->tiles_y = 4;
  p.geometry->cores_per_tile = 4;
  auto s = std::make_unique<lnet::EpochScheduleT>();
  s->timesteps = 5;
  s->pipeline_depth = 5;
  s->epoch_length = 10;
  s->input_window = std::make_unique<lnet::StepWindow>(1, 5);
  s->output_window = std::make_unique<lnet::StepWindow>(6, 10);
  p.schedule = std::move(s);
  return p;
}

void AddInput(ir::Program& p, std::uint32_t input, std::uint32_t core, std::uint32_t axon) {
  auto in = std::make_unique<lnet::InputPortT>();
  in->input = input;
  in->chip = 0;
  in->core = core;
  in->axon = axon;
  p.input_ports.push_back(std::move(in));
  p.num_inputs = std::max(p.num_inputs, input + 1);
}

void AddOutput(ir::Program& p, std::uint32_t core, std::uint32_t compartment) {
  auto out = std::make_unique<lnet::OutputPortT>();
  out->output = p.num_outputs++;
  out->core = core;
  out->compartment = compartment;
  p.output_ports.push_back(std::move(out));
}

void AddLayer(ir::Program& p, std::uint32_t outputs) {
  auto l = std::make_unique<lnet::LayerQuantizationT>();
  l->name = "fc" + std::to_string(p.layers.size() + 1);
  l->inputs = 1;
  l->outputs = outputs;
  l->scale = 1.0;
  p.layers.push_back(std::move(l));
}

// One relay compartment, fed by input 0, is output 0.
ir::Program RelayProgram(int refract = 1) {
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 1, {Prof(4095, 4095, 60, refract)});
  AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 120)});
  p.cores.push_back(std::move(c));
  AddInput(p, 0, 0, 0);
  AddOutput(p, 0, 0);
  return p;
}

// ----------------------------------------------------------------- relay

TEST(EngineTest, RelayFedAtSteps1And3SpikesAtSteps2And4Only) {
  Engine e = MakeEngine(RelayProgram());
  EXPECT_EQ(e.current_step(), 0u);
  std::vector<int> fired;
  for (std::uint32_t s = 1; s <= 6; ++s) {
    if (s == 1 || s == 3) {
      ASSERT_OK(e.SendInput(0));
    }
    e.Step();
    EXPECT_EQ(e.current_step(), s);
    if (e.last_step_output_spikes()[0] != 0) fired.push_back(static_cast<int>(s));
    if (s == 2) {
      // q = 120 * 2^6 = 7680; u = 0 + 7680; v = 0 + 7680 > 60 * 64 = 3840:
      // spike, v = 0, u kept.
      EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{7680, 0, 0}));
    }
    if (s == 3) {
      // dU = 4095 clears u: u = 0, v = 0.
      EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{0, 0, 0}));
    }
  }
  EXPECT_EQ(fired, (std::vector<int>{2, 4}));
  EXPECT_EQ(e.output_spike_counts()[0], 2u);
}

TEST(EngineTest, SendToAxonAndSendHostSpikeBehaveLikeSendInput) {
  Engine e = MakeEngine(RelayProgram());
  ASSERT_OK(e.SendToAxon(0, 0, 0));
  e.Step();
  EXPECT_EQ(e.last_step_output_spikes()[0], 0);
  ASSERT_OK(e.SendHostSpike(0, 0));
  e.Step();
  EXPECT_EQ(e.last_step_output_spikes()[0], 1);  // from the step-1 spike
  e.Step();
  EXPECT_EQ(e.last_step_output_spikes()[0], 1);  // from the step-2 spike
  EXPECT_EQ(e.output_spike_counts()[0], 2u);
}

// ------------------------------------------------------------- the chain

// Core 0: c0 is a relay (input 0 -> axon 0), c1 a LIF with dU = 2047
// (retains 2048/4096), dV = 1024 (retains 3072/4096), vth_mant 100
// (vth = 6400). c0 -> axon 1 -> c1 with weight 50 (q = 50 * 64 = 3200).
ir::Program ChainProgram() {
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 2, {kRelay, Prof(2047, 1024, 100)}, {0, 1});
  AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 120)});
  AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(1, 50)});
  SetOut(*c, 0, {AxonTarget(0, 0, 1)});
  AddSlice(*c, lnet::SliceRole::InputRelay, 0, 0, 1);
  AddSlice(*c, lnet::SliceRole::Neuron, 0, 1, 1);
  p.cores.push_back(std::move(c));
  AddLayer(p, 1);
  AddInput(p, 0, 0, 0);
  AddOutput(p, 0, 1);
  return p;
}

TEST(EngineTest, ChainFollowsHandComputedDecays) {
  Engine e = MakeEngine(ChainProgram());
  // Host spikes at steps 1 and 2 -> relay spikes at 2 and 3 -> c1 receives
  // q = 3200 at steps 3 and 4.
  struct Want {
    std::int32_t u, v;
    bool spike;
  };
  const Want want[] = {
      {0, 0, false},        // step 1
      {0, 0, false},        // step 2
      {3200, 3200, false},  // step 3: u = 0 + 3200, v = 0 + 3200 (not > 6400)
      // step 4: u = 3200 * 2048 / 4096 + 3200 = 4800;
      //         v = 3200 * 3072 / 4096 + 4800 = 2400 + 4800 = 7200 > 6400: spike
      {4800, 0, true},
      {2400, 2400, false},  // step 5: u = 2400; v = 0 + 2400
      {1200, 3000, false},  // step 6: u = 1200; v = 1800 + 1200
      {600, 2850, false},   // step 7: u = 600;  v = 2250 + 600
      {300, 2437, false},   // step 8: u = 300;  v = trunc(2137.5) + 300
  };
  for (std::uint32_t s = 1; s <= 8; ++s) {
    if (s <= 2) {
      ASSERT_OK(e.SendInput(0));
    }
    e.Step();
    const Want& w = want[s - 1];
    EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{w.u, w.v, 0})) << "step " << s;
    EXPECT_EQ(e.last_step_output_spikes()[0], w.spike ? 1 : 0) << "step " << s;
  }
  EXPECT_EQ(e.output_spike_counts()[0], 1u);
  ASSERT_EQ(e.layer_spike_counts().size(), 1u);
  EXPECT_EQ(e.layer_spike_counts()[0], 1u);  // the relay's two spikes are not a layer's
  EXPECT_EQ(e.num_layers(), 1u);
}

TEST(EngineTest, OutputAndLayerCountsAccumulateUntilCleared) {
  Engine e = MakeEngine(ChainProgram());
  for (int s = 1; s <= 8; ++s) {
    if (s <= 2) {
      ASSERT_OK(e.SendInput(0));
    }
    e.Step();
  }
  EXPECT_EQ(e.output_spike_counts()[0], 1u);
  e.ClearOutputCounts();
  EXPECT_EQ(e.output_spike_counts()[0], 0u);
  EXPECT_EQ(e.layer_spike_counts()[0], 1u);  // cleared separately
  e.ClearLayerCounts();
  EXPECT_EQ(e.layer_spike_counts()[0], 0u);
  // Same drive again from the decayed state (u = 300, v = 2437 after step 8):
  // step 9/10 nothing arrives; the relay spikes at 10, 11; c1 gets 3200 at 11, 12.
  // step 9:  u = 150, v = 1827 + 150 = 1977 (2437 * 0.75 = 1827.75)
  // step 10: u = 75,  v = 1482 + 75 = 1557  (1977 * 0.75 = 1482.75)
  // step 11: u = 37 + 3200 = 3237, v = 1167 + 3237 = 4404 (1557 * 0.75 = 1167.75)
  // step 12: u = 1618 + 3200 = 4818, v = 3303 + 4818 = 8121 > 6400: spike
  for (int s = 9; s <= 12; ++s) {
    if (s == 9 || s == 10) {
      ASSERT_OK(e.SendInput(0));
    }
    e.Step();
    if (s == 11) {
      EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{3237, 4404, 0}));
    }
  }
  EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{4818, 0, 0}));
  EXPECT_EQ(e.output_spike_counts()[0], 1u);
  EXPECT_EQ(e.layer_spike_counts()[0], 1u);
}

// --------------------------------------------- inhibition and exponents

TEST(EngineTest, InhibitoryInputDecaysTowardZeroWithTruncation) {
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 1, {Prof(2047, 1024, 1000)});
  AddAxon(*c, SignMode::Inhibitory, 0, SynapseEncoding::Dense, {Synapse(0, -30)});
  p.cores.push_back(std::move(c));
  Engine e = MakeEngine(p);
  ASSERT_OK(e.SendHostSpike(0, 0));
  e.Step();  // step 1: nothing delivered yet
  EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{0, 0, 0}));
  // q = -30 * 64 = -1920.
  // step 2: u = -1920, v = -1920
  // step 3: u = -960,  v = -(1920 * 3072 >> 12) - 960 = -1440 - 960 = -2400
  // step 4: u = -480,  v = -1800 - 480 = -2280
  // step 5: u = -240,  v = -1710 - 240 = -1950
  // step 6: u = -120,  v = -trunc(1462.5) - 120 = -1462 - 120 = -1582
  const std::int32_t want_u[] = {-1920, -960, -480, -240, -120};
  const std::int32_t want_v[] = {-1920, -2400, -2280, -1950, -1582};
  for (int i = 0; i < 5; ++i) {
    e.Step();
    EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{want_u[i], want_v[i], 0}))
        << "step " << i + 2;
  }
}

TEST(EngineTest, WeightExponentsAndSparseLists) {
  // dU = dV = 4095 and a high threshold: after the delivery step u = q and
  // v = q (v's decay keeps 1/4096 of 0).
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 3, {Prof(4095, 4095, 100000)});
  // 5 * 2^(6+3) = 2560
  AddAxon(*c, SignMode::Excitatory, 3, SynapseEncoding::Dense, {Synapse(0, 5)});
  // floor(7 / 4) * 64 = 64
  AddAxon(*c, SignMode::Excitatory, -2, SynapseEncoding::Dense, {Synapse(1, 7)});
  // floor(-7 / 4) * 64 = -2 * 64 = -128 (floor, not toward zero)
  AddAxon(*c, SignMode::Inhibitory, -2, SynapseEncoding::Dense, {Synapse(2, -7)});
  // sparse, out of order: c2 += 10 * 64 = 640, c0 += -4 * 64 = -256
  AddAxon(*c, SignMode::Mixed, 0, SynapseEncoding::Sparse, {Synapse(2, 10), Synapse(0, -4)});
  p.cores.push_back(std::move(c));
  Engine e = MakeEngine(p);
  for (std::uint32_t a = 0; a < 4; ++a) ASSERT_OK(e.SendHostSpike(0, a));
  e.Step();
  e.Step();
  EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{2304, 2304, 0}));  // 2560 - 256
  EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{64, 64, 0}));
  EXPECT_EQ(State(e, 0, 2), (loihi::CompartmentState{512, 512, 0}));  // -128 + 640
  EXPECT_EQ(e.counters()[0][Counter::kSynapticOps], 5u);
  EXPECT_EQ(e.counters()[0][Counter::kMessagesIn], 4u);
}

// Sparse lists from spiking compartments (not the host): into two target
// cores that the messages reach out of core order, one list reached by two
// sources in the same step, the extreme 16-bit weight units (254 * 2^7), the
// last compartment of a 1024-compartment core, a duplicate target and a
// negative exponent. By hand, after the relays (core 0) spike at step 2 and
// their messages arrive at step 3 (dU = dV = 4095: u = v = q):
//   core 1 c1023: 254 * 2^(6+7) = 2080768 (axon 0, from c0 only)
//   core 1 c0: 2 * 4 * 64 = 512, c512: 2 * -6 * 64 = -768 (axon 1, both)
//   core 2 c5: (10 + 12) * 64 = 1408 (axon 0, from c0)
//   core 2 c0: floor(-10 / 4) * 64 = -192, c15: floor(8 / 4) * 64 = 128 (axon 1, c1)
// (Mixed 8-bit weights are even.)
TEST(EngineTest, SparseListsFromSpikesIntoSeveralCores) {
  ir::Program p = BaseProgram();
  auto relay = NewCore(0, {0, 0, 0, 0}, 2, {kRelay});
  AddAxon(*relay, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 120)});
  AddAxon(*relay, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(1, 120)});
  SetOut(*relay, 0, {AxonTarget(0, 2, 0), AxonTarget(0, 1, 0), AxonTarget(0, 1, 1)});
  SetOut(*relay, 1, {AxonTarget(0, 1, 1), AxonTarget(0, 2, 1)});
  auto big = NewCore(1, {0, 1, 0, 0}, 1024, {Prof(4095, 4095, 100000)});
  AddAxon(*big, SignMode::Mixed, 7, SynapseEncoding::Sparse, {Synapse(1023, 254)});
  AddAxon(*big, SignMode::Mixed, 0, SynapseEncoding::Sparse, {Synapse(512, -6), Synapse(0, 4)});
  auto small = NewCore(2, {0, 2, 0, 0}, 16, {Prof(4095, 4095, 100000)});
  AddAxon(*small, SignMode::Mixed, 0, SynapseEncoding::Sparse, {Synapse(5, 10), Synapse(5, 12)});
  AddAxon(*small, SignMode::Mixed, -2, SynapseEncoding::Sparse, {Synapse(0, -10), Synapse(15, 8)});
  p.cores.push_back(std::move(relay));
  p.cores.push_back(std::move(big));
  p.cores.push_back(std::move(small));
  AddInput(p, 0, 0, 0);
  AddInput(p, 1, 0, 1);
  AddOutput(p, 0, 0);
  for (const std::uint32_t threads : {1u, 2u, 3u}) {
    EngineOptions o;
    o.threads = threads;
    Engine e = MakeEngine(p, o);
    ASSERT_OK(e.SendInput(0));
    ASSERT_OK(e.SendInput(1));
    e.Step();
    e.Step();
    ASSERT_EQ(e.last_step_spikes().size(), 2u) << threads;
    e.Step();
    EXPECT_EQ(State(e, 1, 1023), (loihi::CompartmentState{2080768, 2080768, 0})) << threads;
    EXPECT_EQ(State(e, 1, 0), (loihi::CompartmentState{512, 512, 0})) << threads;
    EXPECT_EQ(State(e, 1, 512), (loihi::CompartmentState{-768, -768, 0})) << threads;
    EXPECT_EQ(State(e, 1, 1), (loihi::CompartmentState{0, 0, 0})) << threads;
    EXPECT_EQ(State(e, 2, 5), (loihi::CompartmentState{1408, 1408, 0})) << threads;
    EXPECT_EQ(State(e, 2, 0), (loihi::CompartmentState{-192, -192, 0})) << threads;
    EXPECT_EQ(State(e, 2, 15), (loihi::CompartmentState{128, 128, 0})) << threads;
    // Core 1: 3 messages of 1 + 2 + 2 synapses; core 2: 2 of 2 each.
    EXPECT_EQ(e.counters()[1][Counter::kMessagesIn], 3u) << threads;
    EXPECT_EQ(e.counters()[1][Counter::kSynapticOps], 5u) << threads;
    EXPECT_EQ(e.counters()[1][Counter::kSynapticOpsSparse], 5u) << threads;
    EXPECT_EQ(e.counters()[2][Counter::kMessagesIn], 2u) << threads;
    EXPECT_EQ(e.counters()[2][Counter::kSynapticOps], 4u) << threads;
    EXPECT_EQ(e.counters()[2][Counter::kSynapticOpsSparse], 4u) << threads;
    EXPECT_EQ(e.counters()[0][Counter::kMessagesOut], 5u) << threads;
  }
}

TEST(EngineTest, TwoMessagesToOneAxonInOneStepBothCount) {
  Engine e = MakeEngine(RelayProgram());
  ASSERT_OK(e.SendInput(0));
  ASSERT_OK(e.SendInput(0));
  e.Step();
  e.Step();
  // q = 2 * 7680 = 15360; spikes, u = 15360.
  EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{15360, 0, 0}));
}

TEST(EngineTest, BiasEntersVoltageEveryStep) {
  // bias = 3 * 2^4 = 48; dU = 4095, dV = 2048 (retains 1/2), vth_mant 1 (64).
  // v: 48, 24 + 48 = 72 > 64 spike -> 0, 48, 72 spike, ...
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 1, {Prof(4095, 2048, 1, 1, 3, 4)});
  p.cores.push_back(std::move(c));
  AddOutput(p, 0, 0);
  Engine e = MakeEngine(p);
  std::vector<int> v;
  std::vector<int> spikes;
  for (int s = 1; s <= 4; ++s) {
    e.Step();
    v.push_back(State(e, 0, 0).v);
    spikes.push_back(e.last_step_output_spikes()[0]);
  }
  EXPECT_EQ(v, (std::vector<int>{48, 0, 48, 0}));
  EXPECT_EQ(spikes, (std::vector<int>{0, 1, 0, 1}));
  // A compartment with a bias always has work: all 4 updates are active.
  EXPECT_EQ(e.counters()[0][Counter::kCompartmentUpdatesActive], 4u);
  EXPECT_EQ(e.counters()[0][Counter::kCompartmentUpdatesInactive], 0u);
}

TEST(EngineTest, ArithmeticModeSelectsTheClip) {
  // pos_vm_limit 0: nengo-loihi clips v to 2^9 - 1 = 511; Lava to 2^23 - 1.
  // q = 100 * 64 = 6400; dU = dV = 4095, so v = u = 6400 before the clip.
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 1, {CompartmentProfile(4095, 4095, 100000, 0, 0, 1, 23, 0)});
  AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 100)});
  p.cores.push_back(std::move(c));
  for (const auto mode : {loihi::ArithmeticMode::kNengoLoihi, loihi::ArithmeticMode::kLava}) {
    EngineOptions o;
    o.arithmetic_mode = mode;
    Engine e = MakeEngine(p, o);
    ASSERT_OK(e.SendHostSpike(0, 0));
    e.Step();
    e.Step();
    const std::int32_t want_v = mode == loihi::ArithmeticMode::kLava ? 6400 : 511;
    EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{6400, want_v, 0}));
  }
}

TEST(EngineTest, LavaModeKeepsQBeyondTwentyOneBits) {
  // 130 host axons, each one weight 255 onto compartment 0, all in one step:
  // q = 130 * 255 * 64 = 2 121 600 > 2^21 - 1. nengo-loihi wraps it to
  // 2 121 600 - 2^22 = -2 072 704; Lava adds it as is. dU = dV = 4095 leave
  // u = v = q; vth = 131071 * 64 is not reached.
  ir::Program p = BaseProgram();
  auto c = NewCore(0, {0, 0, 0, 0}, 1, {CompartmentProfile(4095, 4095, 131071, 0, 0, 1, 23, 7)});
  constexpr int kAxons = 130;
  for (int a = 0; a < kAxons; ++a) {
    AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 255)});
  }
  p.cores.push_back(std::move(c));
  for (const auto mode : {loihi::ArithmeticMode::kNengoLoihi, loihi::ArithmeticMode::kLava}) {
    EngineOptions o;
    o.arithmetic_mode = mode;
    Engine e = MakeEngine(p, o);
    for (int a = 0; a < kAxons; ++a) ASSERT_OK(e.SendHostSpike(0, static_cast<std::uint32_t>(a)));
    e.Step();
    e.Step();
    const std::int32_t want = mode == loihi::ArithmeticMode::kLava ? 2121600 : -2072704;
    EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{want, want, 0}));
  }
}

// ----------------------------------------------------------------- reset

TEST(EngineTest, ResetCompartmentsClearsUVAndCountsReset) {
  Engine e = MakeEngine(ChainProgram());
  for (int s = 1; s <= 3; ++s) {
    if (s <= 2) {
      ASSERT_OK(e.SendInput(0));
    }
    e.Step();
  }
  EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{3200, 3200, 0}));
  ASSERT_OK(e.ResetCompartments(0, 1, 1));
  EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{0, 0, 0}));
  EXPECT_EQ(e.counters()[0][Counter::kCompartmentsReset], 1u);
  // Step 4 brings the second 3200 (the message was in flight, not reset):
  // u = 3200, v = 3200, no spike (without the reset it spiked at step 4).
  e.Step();
  EXPECT_EQ(State(e, 0, 1), (loihi::CompartmentState{3200, 3200, 0}));
  EXPECT_EQ(e.output_spike_counts()[0], 0u);
}

TEST(EngineTest, ResetClearsRefractoryHold) {
  // Refractory delay 3: after a spike v is held at 0 for 2 steps.
  for (const bool reset : {false, true}) {
    Engine e = MakeEngine(RelayProgram(3));
    ASSERT_OK(e.SendInput(0));
    e.Step();
    ASSERT_OK(e.SendInput(0));
    e.Step();  // spike at 2, refractory counter 2
    EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{7680, 0, 2}));
    if (reset) {
      ASSERT_OK(e.ResetCompartments(0, 0, 1));
    }
    e.Step();  // the step-2 host spike arrives
    EXPECT_EQ(e.last_step_output_spikes()[0], reset ? 1 : 0) << "reset " << reset;
    // Held: u = 7680 (q), v = 0, counter 1.  Reset: spikes again, counter 2.
    EXPECT_EQ(State(e, 0, 0), (loihi::CompartmentState{7680, 0, std::uint8_t(reset ? 2 : 1)}));
  }
}

TEST(EngineTest, ResetStateGivesIdenticalRerunAndEnginesAreDeterministic) {
  SyntheticProgramSpec spec;
  spec.layer_sizes = {64, 32, 2};
  spec.compartments_per_core = 40;  // 64 -> 2 cores, sparse use of relays
  auto program = MakeSyntheticProgram(spec);
  ASSERT_TRUE(program.ok()) << program.status().ToString();

  auto run = [&](Engine& e) {
    std::vector<std::vector<std::uint32_t>> trace;
    std::uint64_t x = 12345;
    for (int s = 1; s <= 40; ++s) {
      for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        if ((x >> 62) == 0 && s % 10 <= 5) {
          EXPECT_TRUE(e.SendInput(i).ok());
        }
      }
      e.Step();
      auto sp = e.last_step_spikes();
      trace.emplace_back(sp.begin(), sp.end());
    }
    return trace;
  };
  Engine a = MakeEngine(*program);
  const auto t1 = run(a);
  const std::vector<CoreCounters> c1(a.counters().begin(), a.counters().end());
  const std::vector<std::uint64_t> layers1(a.layer_spike_counts().begin(),
                                           a.layer_spike_counts().end());
  for (std::uint64_t n : layers1) EXPECT_GT(n, 0u);  // the drive reaches every layer
  a.ResetState();
  EXPECT_EQ(a.current_step(), 0u);
  EXPECT_EQ(TotalCounters(a.counters()).value, CoreCounters{}.value);
  EXPECT_EQ(a.output_spike_counts()[0], 0u);
  const auto t2 = run(a);
  EXPECT_EQ(t1, t2);
  EXPECT_TRUE(std::equal(c1.begin(), c1.end(), a.counters().begin()));

  Engine b = MakeEngine(*program);
  EXPECT_EQ(run(b), t1);
  EXPECT_TRUE(std::equal(c1.begin(), c1.end(), b.counters().begin()));

  // The portable delivery kernel gives the same spikes as the default one.
  EngineOptions portable;
  portable.simd_path = SimdPath::kPortable;
  Engine c = MakeEngine(*program, portable);
  EXPECT_EQ(run(c), t1);
  EXPECT_TRUE(std::equal(c1.begin(), c1.end(), c.counters().begin()));
}

// Core 1 at chip 0 tile (0,0) holds a relay whose spike goes to
//   core 2 (tile (3,2)) axons 0 and 1, core 3 (tile (0,0), another core of
//   the same tile) axon 0 and core 4 (chip 1, tile (1,0)) axon 0.
// Per spike, by hand: messages 4; east-west 3 + 3 + 0 + 1 = 7; north-south
// 2 + 2 = 4; within tile 1 (core 3); inter-chip 1 (core 4; plus its 1 E-W).
ir::Program HopProgram() {
  ir::Program p = BaseProgram(2);
  auto a = NewCore(1, {0, 0, 0, 0}, 1, {kRelay});
  AddAxon(*a, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 120)});
  SetOut(*a, 0,
         {AxonTarget(0, 2, 0), AxonTarget(0, 2, 1), AxonTarget(0, 3, 0), AxonTarget(1, 4, 0)});
  auto b = NewCore(2, {0, 3, 2, 1}, 2, {Prof(2047, 1024, 100000)});
  AddAxon(*b, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 10), Synapse(1, 10)});
  AddAxon(*b, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(1, 10)});
  auto c = NewCore(3, {0, 0, 0, 3}, 1, {Prof(2047, 1024, 100000)});
  AddAxon(*c, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 10)});
  auto d = NewCore(4, {1, 1, 0, 0}, 1, {Prof(2047, 1024, 100000)});
  AddAxon(*d, SignMode::Excitatory, 0, SynapseEncoding::Dense, {Synapse(0, 10)});
  p.cores.push_back(std::move(a));
  p.cores.push_back(std::move(b));
  p.cores.push_back(std::move(c));
  p.cores.push_back(std::move(d));
  AddInput(p, 0, 1, 0);
  return p;
}

TEST(EngineTest, CountersForHandMadeMultiCoreProgram) {
  Engine e = MakeEngine(HopProgram());
  EXPECT_EQ(e.num_cores(), 4u);
  EXPECT_EQ(e.num_compartments(), 5u);
  EXPECT_EQ(e.tiles_in_use(), 3u);  // (0;0,0), (0;3,2), (1;1,0)
  ASSERT_OK(e.SendInput(0));
  for (int s = 1; s <= 3; ++s) e.Step();
  auto c = e.counters();
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c[0].core_id, 1u);
  EXPECT_EQ(c[1].core_id, 2u);
  // Core 1: host spike in (step 1), delivered at 2 (1 synaptic op), relay
  // spikes at 2. Updates: step 1 inactive; step 2 active (q); step 3 active
  // (u = 7680 before the update).
  CoreCounters want_a;
  want_a.core_id = 1;
  want_a[Counter::kHostSpikesIn] = 1;
  want_a[Counter::kMessagesIn] = 1;
  want_a[Counter::kSynapticOps] = 1;
  want_a[Counter::kSpikesOut] = 1;
  want_a[Counter::kMessagesOut] = 4;
  want_a[Counter::kHopsEastWest] = 7;
  want_a[Counter::kHopsNorthSouth] = 4;
  want_a[Counter::kMessagesWithinTile] = 1;
  want_a[Counter::kHopsInterChip] = 1;
  want_a[Counter::kCompartmentUpdatesActive] = 2;
  want_a[Counter::kCompartmentUpdatesInactive] = 1;
  want_a[Counter::kBarrierSyncs] = 3;
  EXPECT_EQ(c[0], want_a);
  // Core 2: 2 messages at step 3, lists of 2 and 1 synapses; its 2
  // compartments are inactive at steps 1 and 2 and active at 3.
  CoreCounters want_b;
  want_b.core_id = 2;
  want_b[Counter::kMessagesIn] = 2;
  want_b[Counter::kSynapticOps] = 3;
  want_b[Counter::kCompartmentUpdatesActive] = 2;
  want_b[Counter::kCompartmentUpdatesInactive] = 4;
  want_b[Counter::kBarrierSyncs] = 3;
  EXPECT_EQ(c[1], want_b);
  for (int k = 2; k < 4; ++k) {
    EXPECT_EQ(c[k][Counter::kMessagesIn], 1u);
    EXPECT_EQ(c[k][Counter::kSynapticOps], 1u);
    EXPECT_EQ(c[k][Counter::kCompartmentUpdatesActive], 1u);
    EXPECT_EQ(c[k][Counter::kCompartmentUpdatesInactive], 2u);
  }
  const CoreCounters total = TotalCounters(c);
  EXPECT_EQ(total[Counter::kSynapticOps], 6u);
  EXPECT_EQ(total.hops(), 12u);
  EXPECT_EQ(total[Counter::kBarrierSyncs], 12u);

  e.ResetCounters();
  EXPECT_EQ(TotalCounters(e.counters()).value, CoreCounters{}.value);
  EXPECT_EQ(e.counters()[3].core_id, 4u);
  EXPECT_EQ(e.current_step(), 3u);  // state is untouched
}

TEST(EngineTest, AddressMapsGlobalIndicesBackToCores) {
  Engine e = MakeEngine(HopProgram());
  EXPECT_EQ(e.Address(0), (CompartmentAddress{1, 0}));
  EXPECT_EQ(e.Address(1), (CompartmentAddress{2, 0}));
  EXPECT_EQ(e.Address(2), (CompartmentAddress{2, 1}));
  EXPECT_EQ(e.Address(3), (CompartmentAddress{3, 0}));
  EXPECT_EQ(e.Address(4), (CompartmentAddress{4, 0}));
  ASSERT_OK(e.SendInput(0));
  e.Step();
  e.Step();
  ASSERT_EQ(e.last_step_spikes().size(), 1u);
  EXPECT_EQ(e.Address(e.last_step_spikes()[0]), (CompartmentAddress{1, 0}));
  EXPECT_GT(e.memory_bytes(), 0u);
}

// ----------------------------------------------------------- allocation

TEST(EngineTest, StepDoesNotAllocate) {
  auto program = MakeSyntheticProgram(SyntheticProgramSpec{});
  ASSERT_TRUE(program.ok()) << program.status().ToString();
  Engine e = MakeEngine(*program);
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  std::uint64_t spikes = 0;
  for (int s = 1; s <= 1000; ++s) {
    if (s % 10 <= 5) {
      for (std::uint32_t i = 0; i < e.num_inputs(); i += 2) {
        if (!e.SendInput(i).ok()) break;
      }
    }
    e.Step();
    spikes += e.last_step_spikes().size();
    if (s % 10 == 0) {
      (void)e.ResetCompartments(1, 0, 10);
      e.ClearOutputCounts();
    }
  }
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
  EXPECT_GT(spikes, 1000u);
}

// ---------------------------------------------------------------- errors

TEST(EngineTest, CreateRejectsAnInvalidProgramWithTheValidatorsMessage) {
  ir::Program p = RelayProgram();
  p.geometry.reset();
  EXPECT_STATUS(Engine::Create(p).status(), StatusCode::kInvalidArgument, "geometry is missing");
  ir::Program q = RelayProgram();
  q.cores[0]->synapses[0] = Synapse(3, 120);
  EXPECT_STATUS(Engine::Create(q).status(), StatusCode::kInvalidArgument, "compartment 3");
}

TEST(EngineTest, PerAccumulatedSumRoundingIsUnimplementedForNegativeExponents) {
  EngineOptions o;
  o.weight_exp_rounding = loihi::WeightExpRounding::kPerAccumulatedSum;
  EXPECT_TRUE(Engine::Create(RelayProgram(), o).ok());  // exponent 0: both agree
  ir::Program p = RelayProgram();
  p.cores[0]->axon_format[0] = SynapseFormat(SignMode::Excitatory, -1, 8, SynapseEncoding::Dense);
  EXPECT_STATUS(Engine::Create(p, o).status(), StatusCode::kUnimplemented, "weight_exp -1");
}

TEST(EngineTest, HostSendErrorsNameTheProblem) {
  Engine e = MakeEngine(HopProgram());
  EXPECT_STATUS(e.SendInput(1), StatusCode::kInvalidArgument, "input 1 >= num_inputs (1)");
  EXPECT_STATUS(e.SendHostSpike(9, 0), StatusCode::kInvalidArgument, "core 9 does not exist");
  EXPECT_STATUS(e.SendHostSpike(2, 2), StatusCode::kInvalidArgument,
                "axon 2 >= core 2's num_input_axons (2)");
  EXPECT_STATUS(e.SendToAxon(0, 4, 0), StatusCode::kInvalidArgument, "core 4 is on chip 1");
  ASSERT_OK(e.SendToAxon(1, 4, 0));
  EXPECT_STATUS(e.ResetCompartments(9, 0, 1), StatusCode::kInvalidArgument, "does not exist");
  EXPECT_STATUS(e.ResetCompartments(2, 1, 2), StatusCode::kInvalidArgument, "not within core 2");
  EXPECT_STATUS(e.compartment_state(2, 2).status(), StatusCode::kInvalidArgument,
                "compartment 2 >= core 2's 2 compartments");
}

TEST(EngineTest, HostQueueCapacityIsEnforcedPerStep) {
  EngineOptions o;
  o.max_host_spikes_per_step = 2;
  Engine e = MakeEngine(RelayProgram(), o);
  ASSERT_OK(e.SendInput(0));
  ASSERT_OK(e.SendInput(0));
  EXPECT_STATUS(e.SendInput(0), StatusCode::kResourceExhausted, "exceeded max (2)");
  EXPECT_STATUS(e.SendHostSpike(0, 0), StatusCode::kResourceExhausted, "max_host_spikes_per_step");
  e.Step();
  ASSERT_OK(e.SendInput(0));  // a new step, a new budget
  EXPECT_EQ(e.counters()[0][Counter::kHostSpikesIn], 3u);
}

}  // namespace
}  // namespace sddpg::runtime
