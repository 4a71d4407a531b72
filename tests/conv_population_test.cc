// Convolutions stored the way Loihi stores them (--conv shared: population
// axons whose spikes carry the channel as an atom into weight tables shared
// across positions) against the same network folded into discrete lists
// (--conv dense): the memory worked out by hand, and the emulator's outputs
// and counters identical.
#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "alloc_counter.h"
#include "nir_file.h"
#include "sddpg/base/random.h"
#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/program_layers.h"
#include "sddpg/formats/lnet.h"
#include "sddpg/formats/nir.h"
#include "sddpg/ir/program.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/event_runner.h"
#include "status_matchers.h"
#include "test_util.h"

namespace sddpg {
namespace {

std::string NirPaperFile(const std::string& name) {
  return testing::ReferencePath("../nir/" + name);
}

using compiler::CompileOptions;
using compiler::CompileResult;
using compiler::ConvLowering;
using runtime::Counter;

// One convolution layer, c_in x size x size -> c_out x out x out, its dense
// (out x in) matrix written out here from the definition (PyTorch's
// cross-correlation), independently of the NIR importer's composition.
ir::SanModel ConvModel(int c_in, int c_out, int size, int kernel, int stride, int pad,
                       const std::vector<float>& taps, float bias = 0) {
  const int out = (size + 2 * pad - kernel) / stride + 1;
  ir::SanModel model;
  model.num_inputs = c_in * size * size;
  ir::SanLayer layer;
  layer.dense.name = "conv";
  layer.dense.inputs = model.num_inputs;
  layer.dense.outputs = c_out * out * out;
  layer.dense.weights.assign(static_cast<std::size_t>(layer.dense.inputs) * layer.dense.outputs, 0);
  layer.dense.bias.assign(static_cast<std::size_t>(layer.dense.outputs), bias);
  for (int co = 0; co < c_out; ++co) {
    for (int oy = 0; oy < out; ++oy) {
      for (int ox = 0; ox < out; ++ox) {
        const int n = (co * out + oy) * out + ox;
        for (int ci = 0; ci < c_in; ++ci) {
          for (int ky = 0; ky < kernel; ++ky) {
            for (int kx = 0; kx < kernel; ++kx) {
              const int iy = oy * stride - pad + ky, ix = ox * stride - pad + kx;
              if (iy < 0 || iy >= size || ix < 0 || ix >= size) continue;
              const float w =
                  taps[static_cast<std::size_t>(((co * c_in + ci) * kernel + ky) * kernel + kx)];
              layer.dense.weights[static_cast<std::size_t>(n) * layer.dense.inputs +
                                  (ci * size + iy) * size + ix] = w;
            }
          }
        }
      }
    }
  }
  layer.neuron.threshold = 0.5f;
  layer.input_channels = c_in;
  model.layers.push_back(std::move(layer));
  model.timesteps = 16;
  return model;
}

CompileResult CompileAs(
    const ir::SanModel& model, ConvLowering conv,
    compiler::SynapseEncodingChoice encoding = compiler::SynapseEncodingChoice::kAuto,
    compiler::SignHandling sign = compiler::SignHandling::kSplit, int timesteps = 16) {
  CompileOptions options;
  options.timesteps = timesteps;
  options.conv = conv;
  options.synapse_encoding = encoding;
  options.sign_handling = sign;
  auto compiled = compiler::Compile(model, options);
  EXPECT_TRUE(compiled.ok()) << compiled.status().message();
  return std::move(*compiled);
}

ir::EventStreams RandomStreams(int inputs, int timesteps, int samples, double rate,
                               std::uint64_t seed) {
  Xoshiro256 rng(seed);
  ir::EventStreams e;
  e.num_inputs = inputs;
  e.timesteps = timesteps;
  e.num_samples = samples;
  e.spikes.resize(static_cast<std::size_t>(inputs) * timesteps * samples);
  for (auto& s : e.spikes) s = rng.NextUniform() < rate ? 1 : 0;
  return e;
}

std::uint64_t Total(const runtime::EventRunResult& r, Counter c) {
  std::uint64_t total = 0;
  for (const auto& core : r.counters) total += core[c];
  return total;
}

// Shared and discrete programs give the same counts, trace and every
// counter but synapse-memory-dependent ones; `dense_fill` says the discrete
// lists may store zero weights in gaps (kAuto), which the chip reads as
// extra synaptic ops there.
// `same_placement` false: the shared program needs fewer cores, so the
// message and mesh counters (one message per target core slice, hops between
// cores, barriers per core) differ; the per-compartment ones may not.
void ExpectSameRun(const ir::Program& shared, const ir::Program& folded,
                   const ir::EventStreams& events, bool dense_fill, bool same_placement = true) {
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult a, runtime::RunEvents(shared, events));
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult b, runtime::RunEvents(folded, events));
  // In lanes (functional timing): the folded program batches, the shared one
  // (population axons) runs one sample at a time; both as one at a time.
  runtime::EventRunOptions lanes;
  lanes.cycle_timing = false;
  lanes.batch = 8;
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult a8, runtime::RunEvents(shared, events, lanes));
  ASSERT_OK_AND_ASSIGN(const runtime::EventRunResult b8, runtime::RunEvents(folded, events, lanes));
  const auto all_lanes = static_cast<std::uint32_t>(std::min(events.num_samples, 8));
  EXPECT_EQ(a8.lanes, ir::UsesPopulationAxons(shared) ? 1u : all_lanes);
  EXPECT_EQ(b8.lanes, ir::UsesPopulationAxons(folded) ? 1u : all_lanes);
  EXPECT_EQ(a8.trace.values, a.trace.values);
  EXPECT_EQ(a8.counters, a.counters);
  EXPECT_EQ(b8.counts.counts, b.counts.counts);
  EXPECT_EQ(b8.trace.values, b.trace.values);
  EXPECT_EQ(b8.counters, b.counters);
  EXPECT_EQ(b8.layer_spikes, b.layer_spikes);
  EXPECT_EQ(a.counts.counts, b.counts.counts);
  EXPECT_EQ(a.trace.values, b.trace.values);
  EXPECT_EQ(a.layer_spikes, b.layer_spikes);
  std::int64_t spikes = 0;
  for (std::int64_t c : a.counts.counts) spikes += c;
  EXPECT_GT(spikes, 0) << "the test must make the layer fire";
  for (const runtime::CounterInfo& info : runtime::kCounterInfo) {
    if (info.counter == Counter::kSynapticOps || info.counter == Counter::kSynapticOpsSparse) {
      continue;
    }
    const bool placement_dependent =
        info.counter == Counter::kMessagesOut || info.counter == Counter::kMessagesIn ||
        info.counter == Counter::kHopsEastWest || info.counter == Counter::kHopsNorthSouth ||
        info.counter == Counter::kHopsInterChip || info.counter == Counter::kMessagesWithinTile ||
        info.counter == Counter::kBarrierSyncs;
    if (!same_placement && placement_dependent) continue;
    EXPECT_EQ(Total(a, info.counter), Total(b, info.counter)) << info.name;
  }
  // Population rows are sparse lists: every op reads a stored weight.
  if (dense_fill) {
    EXPECT_LE(Total(a, Counter::kSynapticOps), Total(b, Counter::kSynapticOps));
  } else {
    EXPECT_EQ(Total(a, Counter::kSynapticOps), Total(b, Counter::kSynapticOps));
    EXPECT_EQ(Total(a, Counter::kSynapticOpsSparse), Total(b, Counter::kSynapticOpsSparse));
    if (same_placement) {
      // Then the modelled chip time and energy are the same too: a
      // population spike is charged as a discrete one (docs/NIR.md).
      EXPECT_TRUE(a.timing.latency_ns == b.timing.latency_ns);
      EXPECT_TRUE(a.energy.total.total_pj() == b.energy.total.total_pj());
    }
  }
}

const lnet::CoreT& CoreWithPopulationAxons(const ir::Program& p) {
  for (const auto& c : p.cores) {
    if (!c->pop_axons.empty()) return *c;
  }
  ADD_FAILURE() << "no core has population axons";
  return *p.cores.front();
}

std::vector<float> PositiveKernel3x3() {
  return {0.1f, 0.2f, 0.3f, 0.4f, 0.5f, 0.6f, 0.7f, 0.8f, 0.9f};
}

// 1 x 5 x 5, 3 x 3 kernel, stride 1, padding 1 -> 5 x 5. By hand, per input
// pixel (iy, ix) the targets are the 3 x 3 (clipped) outputs around it, so
// the rows are equal up to their base for the 9 interior pixels, for the 3
// pixels along each edge and per corner: 9 tables. Indices relative to the
// base (output row stride 5), 8-bit weights, sparse index bits 6 (max index
// 1..63), chunks of n * 14 + 10 bits rounded up to 64:
//   interior {0,1,2,5,6,7,10,11,12}: 9 * 14 + 10 = 136 -> 192
//   edges (6 taps, max index 7 or 11): 94 -> 128, four of them
//   corners (4 taps, max index 6): 66 -> 128, four of them
//   total 192 + 8 * 128 = 1216 bits, 25 population axons (50 slots).
// The discrete lists (kAuto) cost per pixel: interior 9 taps over 13
// compartments, dense 13 * 8 + 10 = 114 -> 128 (sparse would be 192);
// edge/corner 6 or 4 taps, 128 either way: 25 * 128 = 3200 bits.
TEST(ConvPopulationTest, Stride1Padding1MemoryByHand) {
  const ir::SanModel model = ConvModel(1, 1, 5, 3, 1, 1, PositiveKernel3x3());
  const CompileResult shared = CompileAs(model, ConvLowering::kShared);
  const CompileResult folded = CompileAs(model, ConvLowering::kDense);
  ASSERT_EQ(shared.report.conv_layers.size(), 1u);
  const compiler::ConvLayerReport& r = shared.report.conv_layers[0];
  EXPECT_TRUE(r.shared) << r.reason;
  EXPECT_EQ(r.atoms, 1);
  EXPECT_EQ(r.positions, 25);
  EXPECT_EQ(r.tables, 9u);
  EXPECT_EQ(r.population_axons, 25u);
  EXPECT_EQ(r.table_entries, 9u + 4 * 6 + 4 * 4);
  EXPECT_EQ(r.synapse_bits, 1216u);
  EXPECT_EQ(r.discrete_bits, 3200u);
  EXPECT_EQ(r.discrete_axons, 25u);
  ASSERT_EQ(folded.report.conv_layers.size(), 1u);
  EXPECT_FALSE(folded.report.conv_layers[0].shared);
  EXPECT_EQ(folded.report.conv_layers[0].synapse_bits, 3200u);

  // One core: 25 relays and the bias neuron, each with its host axon and a
  // 1-entry list (64 bits); no list from the bias neuron (the bias is 0);
  // the layer. Axon-config slots: those 26 discrete axons + 2 x 25.
  ASSERT_EQ(shared.program.cores.size(), 1u);
  const lnet::CoreT& core = *shared.program.cores[0];
  EXPECT_EQ(core.num_input_axons, 26u);
  EXPECT_EQ(core.pop_axons.size(), 25u);
  EXPECT_EQ(core.pop_tables.size(), 9u);
  EXPECT_EQ(core.synapse_bits, 26u * 64 + 1216);
  EXPECT_EQ(folded.program.cores[0]->synapse_bits, 26u * 64 + 3200);
  EXPECT_EQ(shared.report.cores[0].input_axons, 26u + 2 * 25);

  const ir::EventStreams events = RandomStreams(25, 16, 6, 0.3, 7);
  ExpectSameRun(shared.program, folded.program, events, /*dense_fill=*/true);
  const CompileResult folded_sparse =
      CompileAs(model, ConvLowering::kDense, compiler::SynapseEncodingChoice::kSparse);
  ExpectSameRun(shared.program, folded_sparse.program, events, /*dense_fill=*/false);
}

// Stride 2, padding 1: 5 x 5 -> 3 x 3. Along one axis, even input rows meet
// one tap (ky = 1), odd rows two (ky = 0 and 2, outputs 1 row apart), so
// there are 4 tables (rows x columns parity), by hand:
//   (even, even) 1 tap, index 0, 0 index bits: 8 + 10 = 18 -> 64
//   (even, odd) and (odd, even) 2 taps, max index 1 or 3: 2 * 14 + 10 -> 64
//   (odd, odd) 4 taps {0, 1, 3, 4}: 4 * 14 + 10 = 66 -> 128
//   total 320 bits. Discrete: every pixel's list fits one 64-bit word
//   (dense: at most 5 entries * 8 + 10 = 50 bits): 25 * 64 = 1600 bits.
TEST(ConvPopulationTest, Stride2Padding1MemoryByHand) {
  const ir::SanModel model = ConvModel(1, 1, 5, 3, 2, 1, PositiveKernel3x3());
  const CompileResult shared = CompileAs(model, ConvLowering::kShared);
  const CompileResult folded = CompileAs(model, ConvLowering::kDense);
  ASSERT_EQ(shared.report.conv_layers.size(), 1u);
  const compiler::ConvLayerReport& r = shared.report.conv_layers[0];
  EXPECT_TRUE(r.shared) << r.reason;
  EXPECT_EQ(r.tables, 4u);
  EXPECT_EQ(r.population_axons, 25u);
  EXPECT_EQ(r.synapse_bits, 320u);
  EXPECT_EQ(r.discrete_bits, 1600u);
  const ir::EventStreams events = RandomStreams(25, 16, 6, 0.35, 8);
  ExpectSameRun(shared.program, folded.program, events, /*dense_fill=*/true);
}

// Stride 1, no padding: 5 x 5 -> 3 x 3. Every input pixel sees a different
// clipping of the kernel (5 patterns per axis), so nothing is shared: 25
// tables cost more than the discrete lists (the dense lists need no index
// bits), and the compiler keeps the layer discrete and says why.
TEST(ConvPopulationTest, NoSharingStaysDiscreteWithReason) {
  const ir::SanModel model = ConvModel(1, 1, 5, 3, 1, 0, PositiveKernel3x3());
  const CompileResult shared = CompileAs(model, ConvLowering::kShared);
  ASSERT_EQ(shared.report.conv_layers.size(), 1u);
  EXPECT_FALSE(shared.report.conv_layers[0].shared);
  EXPECT_NE(shared.report.conv_layers[0].reason.find("not fewer than the discrete lists"),
            std::string::npos)
      << shared.report.conv_layers[0].reason;
  EXPECT_FALSE(ir::UsesPopulationAxons(shared.program));
  const std::string text = compiler::FormatCompileReport(shared.report);
  EXPECT_NE(text.find("discrete lists"), std::string::npos) << text;
}

// Several channels (the atoms), signed weights (excitatory and inhibitory
// tables, or one mixed table), a bias, and a second layer reading the
// convolution: identical integers either way, and the program's layers read
// back from its cores are the same matrices.
TEST(ConvPopulationTest, MultiChannelSignedIdenticalToFolded) {
  Xoshiro256 rng(3);
  std::vector<float> taps(3 * 2 * 3 * 3);
  for (float& w : taps) w = static_cast<float>(rng.NextUniform() * 1.2 - 0.4);
  ir::SanModel model = ConvModel(2, 3, 6, 3, 1, 1, taps, 0.05f);
  ir::SanLayer out;
  out.dense.name = "fc";
  out.dense.inputs = model.layers[0].dense.outputs;
  out.dense.outputs = 4;
  for (int i = 0; i < out.dense.inputs * out.dense.outputs; ++i) {
    out.dense.weights.push_back(static_cast<float>(rng.NextUniform() * 0.6 - 0.2));
  }
  out.dense.bias.assign(4, 0.0f);
  out.neuron.threshold = 0.5f;
  model.layers.push_back(out);
  const ir::EventStreams events = RandomStreams(72, 16, 5, 0.25, 9);
  for (const auto sign : {compiler::SignHandling::kSplit, compiler::SignHandling::kMixed}) {
    SCOPED_TRACE(compiler::SignHandlingName(sign));
    const CompileResult shared =
        CompileAs(model, ConvLowering::kShared, compiler::SynapseEncodingChoice::kSparse, sign);
    const CompileResult folded =
        CompileAs(model, ConvLowering::kDense, compiler::SynapseEncodingChoice::kSparse, sign);
    ASSERT_TRUE(ir::UsesPopulationAxons(shared.program));
    ASSERT_EQ(shared.report.conv_layers.size(), 1u);
    EXPECT_TRUE(shared.report.conv_layers[0].shared);
    EXPECT_LT(shared.report.conv_layers[0].synapse_bits,
              shared.report.conv_layers[0].discrete_bits);
    const lnet::CoreT& core = CoreWithPopulationAxons(shared.program);
    for (const lnet::PopulationTable& t : core.pop_tables) EXPECT_EQ(t.atoms(), 2u);
    ExpectSameRun(shared.program, folded.program, events, /*dense_fill=*/false);
    ASSERT_OK_AND_ASSIGN(const auto a, fidelity::ExtractQuantizedLayers(shared.program));
    ASSERT_OK_AND_ASSIGN(const auto b, fidelity::ExtractQuantizedLayers(folded.program));
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t k = 0; k < a.size(); ++k) {
      EXPECT_EQ(a[k].weights, b[k].weights) << k;
      EXPECT_EQ(a[k].bias, b[k].bias) << k;
    }
  }
}

// The same convolution as a NIR file (Input (1, 5, 5) -> Conv2d -> IF):
// the importer records the channels (also through the forked, isolated
// reader), its folded weights equal the definition's, and --conv shared
// stores it in the 1216 bits worked out above.
TEST(ConvPopulationTest, NirConv2dImportsWithChannelsAndCompilesShared) {
  const std::string path = testing::TestTempDir() + "/conv_shared.nir";
  const std::vector<float> kernel = PositiveKernel3x3();
  {
    testing::NirFile f(path);
    f.String("/node/nodes/input/type", "Input");
    f.Ints("/node/nodes/input/shape", {1, 5, 5});
    const std::string c = "/node/nodes/conv";
    f.String(c + "/type", "Conv2d");
    f.Floats(c + "/weight", kernel, {1, 1, 3, 3});
    f.Floats(c + "/bias", {0.0f}, {1});
    f.Ints(c + "/stride", {1, 1});
    f.Ints(c + "/padding", {1, 1});
    f.Ints(c + "/dilation", {1, 1});
    f.Ints(c + "/groups", {1});
    f.Ints(c + "/input_shape", {5, 5});
    const std::string n = "/node/nodes/if1";
    f.String(n + "/type", "IF");
    f.Floats(n + "/r", std::vector<float>(25, 1.0f), {1, 5, 5});
    f.Floats(n + "/v_threshold", std::vector<float>(25, 0.5f), {1, 5, 5});
    f.Io("/node", "output", "Output", 25);
    f.Edges("/node", {{"input", "conv"}, {"conv", "if1"}, {"if1", "output"}});
  }
  for (const bool isolate : {false, true}) {
    SCOPED_TRACE(isolate ? "isolated reader" : "in-process reader");
    formats::NirImportOptions options;
    options.isolate = isolate;
    options.timesteps = 16;
    ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, options));
    ASSERT_EQ(model.layers.size(), 1u);
    EXPECT_EQ(model.layers[0].input_channels, 1);
    EXPECT_EQ(model.layers[0].dense.weights,
              ConvModel(1, 1, 5, 3, 1, 1, kernel).layers[0].dense.weights);
    const CompileResult shared = CompileAs(model, ConvLowering::kShared);
    ASSERT_EQ(shared.report.conv_layers.size(), 1u);
    EXPECT_TRUE(shared.report.conv_layers[0].shared);
    EXPECT_EQ(shared.report.conv_layers[0].synapse_bits, 1216u);
    EXPECT_EQ(shared.report.conv_layers[0].discrete_bits, 3200u);
  }
}

// The lnet file: a program with population axons is stamped version 2 and
// reads back equal; one without stays version 1. Corrupt references are
// refused with the field and the limit.
TEST(ConvPopulationTest, LnetRoundTripAndValidation) {
  const ir::SanModel model = ConvModel(1, 1, 5, 3, 1, 1, PositiveKernel3x3());
  const CompileResult shared = CompileAs(model, ConvLowering::kShared);
  const CompileResult folded = CompileAs(model, ConvLowering::kDense);
  ASSERT_OK_AND_ASSIGN(const auto bytes, formats::SerializeProgram(shared.program));
  ASSERT_OK_AND_ASSIGN(const ir::Program back, formats::ParseProgram(bytes, "shared.lnet"));
  EXPECT_EQ(back.schema_version, 2u);
  ASSERT_OK_AND_ASSIGN(const auto again, formats::SerializeProgram(back));
  EXPECT_EQ(bytes, again);
  ASSERT_OK_AND_ASSIGN(const auto folded_bytes, formats::SerializeProgram(folded.program));
  ASSERT_OK_AND_ASSIGN(const ir::Program folded_back,
                       formats::ParseProgram(folded_bytes, "folded.lnet"));
  EXPECT_EQ(folded_back.schema_version, 1u);

  {
    ir::Program bad = formats::ParseProgram(bytes, "x").value();
    lnet::CoreT& core = *bad.cores[0];
    ASSERT_FALSE(core.out_axon_atom.empty() && core.pop_axons.empty());
    // An atom past the table's rows (every table has 1 atom here).
    for (std::size_t e = 0; e < core.out_axons.size(); ++e) {
      if (core.out_axons[e].axon() >= core.num_input_axons) {
        if (core.out_axon_atom.empty()) core.out_axon_atom.assign(core.out_axons.size(), 0);
        core.out_axon_atom[e] = 1;
        break;
      }
    }
    const Status s = ir::ValidateProgram(bad);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find("atom 1 >= the 1 atoms"), std::string::npos) << s.message();
  }
  {
    ir::Program bad = formats::ParseProgram(bytes, "x").value();
    lnet::CoreT& core = *bad.cores[0];
    core.pop_axons[0] = lnet::PopulationAxon(core.pop_axons[0].table(), core.num_compartments);
    const Status s = ir::ValidateProgram(bad);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find("compartment_base"), std::string::npos) << s.message();
  }
  {
    ir::Program bad = formats::ParseProgram(bytes, "x").value();
    bad.cores[0]->synapse_bits -= 64;
    const Status s = ir::ValidateProgram(bad);
    EXPECT_FALSE(s.ok());
    EXPECT_NE(s.message().find("does not match its synapse lists"), std::string::npos)
        << s.message();
  }
}

// Stepping a program with population axons allocates nothing: the atoms are
// resolved when the engine is created.
TEST(ConvPopulationTest, StepDoesNotAllocate) {
  const ir::SanModel model = ConvModel(1, 1, 5, 3, 1, 1, PositiveKernel3x3());
  const CompileResult shared = CompileAs(model, ConvLowering::kShared);
  ASSERT_OK_AND_ASSIGN(runtime::Engine engine, runtime::Engine::Create(shared.program));
  for (std::uint32_t i = 0; i < 25; ++i) ASSERT_OK(engine.SendInput(i));
  engine.Step();
  testing::g_allocs = 0;
  testing::g_count_allocs = true;
  for (int step = 0; step < 20; ++step) {
    for (std::uint32_t i = 0; i < 25; i += 2) (void)engine.SendInput(i);
    engine.Step();
  }
  testing::g_count_allocs = false;
  EXPECT_EQ(testing::g_allocs.load(), 0);
  EXPECT_GT(engine.layer_spike_counts()[0], 0u);
}

// The NIR paper's CNN: its three convolutions as shared tables take a small
// fraction of the discrete lists' memory, and the dense layers stay folded.
TEST(ConvPopulationTest, CnnSinabsSharedMemory) {
  const std::string path = NirPaperFile("cnn_sinabs.nir");
  SDDPG_REQUIRE_REFERENCE(path);
  formats::NirImportOptions nir;
  nir.timesteps = 50;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, nir));
  ASSERT_EQ(model.layers.size(), 5u);
  EXPECT_EQ(model.layers[0].input_channels, 2);
  EXPECT_EQ(model.layers[1].input_channels, 16);
  EXPECT_EQ(model.layers[2].input_channels, 16);
  EXPECT_EQ(model.layers[3].input_channels, 0);  // pool + flatten + Affine: no convolution
  const CompileResult shared =
      CompileAs(model, ConvLowering::kShared, compiler::SynapseEncodingChoice::kAuto,
                compiler::SignHandling::kMixed, 50);
  std::cout << compiler::FormatCompileReport(shared.report);
  ASSERT_EQ(shared.report.conv_layers.size(), 3u);
  for (const auto& c : shared.report.conv_layers) {
    EXPECT_TRUE(c.shared) << c.name << ": " << c.reason;
    EXPECT_LT(c.synapse_bits * 4, c.discrete_bits) << c.name;
  }
  // The third convolution (2x2 sum pooling folded into a 3x3, padding 1, on
  // 8x8) sits on one core: the 2x2 pixels of one pooling window share their
  // rows, and the pooled position is interior, on one of 4 edges or in one of
  // 4 corners: 9 tables of 16 atoms, one axon per 16x16 source position
  // (mixed signs: one table per position).
  const compiler::ConvLayerReport& conv3 = shared.report.conv_layers[2];
  EXPECT_EQ(conv3.atoms, 16);
  EXPECT_EQ(conv3.positions, 256);
  EXPECT_EQ(conv3.tables, 9u);
  EXPECT_EQ(conv3.population_axons, 256u);
  std::uint64_t stored = 0;
  for (const auto& c : shared.report.cores) stored += c.synapse_bits;
  EXPECT_LT(stored, 3u * 1024 * 1024);           // the folded program stores 20.7 Mbit
  EXPECT_LE(shared.program.cores.size(), 128u);  // one chip (the folded program needs 51 cores)
}

#ifdef SDDPG_CONV_SLOW
// The NIR paper's CNN compiled both ways (mixed signs: the folded program
// needs them to fit two chips) on a few random 2 x 34 x 34 event streams:
// byte-identical output counts and traces, every counter equal but the
// synaptic ops (discrete lists may be dense with zero fill, population rows
// are sparse), and the same integer layers read back from the cores.
TEST(ConvPopulationSlowTest, CnnSinabsSharedEqualsFolded) {
  const std::string path = NirPaperFile("cnn_sinabs.nir");
  SDDPG_REQUIRE_REFERENCE(path);
  formats::NirImportOptions nir;
  nir.timesteps = 50;
  ASSERT_OK_AND_ASSIGN(const ir::SanModel model, formats::ReadNirModel(path, nir));
  const CompileResult shared =
      CompileAs(model, ConvLowering::kShared, compiler::SynapseEncodingChoice::kAuto,
                compiler::SignHandling::kMixed, 50);
  const CompileResult folded =
      CompileAs(model, ConvLowering::kDense, compiler::SynapseEncodingChoice::kAuto,
                compiler::SignHandling::kMixed, 50);
  EXPECT_EQ(shared.program.cores.size(), 25u);
  EXPECT_EQ(folded.program.cores.size(), 51u);
  const ir::EventStreams events = RandomStreams(2 * 34 * 34, 50, 4, 0.08, 21);
  ExpectSameRun(shared.program, folded.program, events, /*dense_fill=*/true,
                /*same_placement=*/false);
  ASSERT_OK_AND_ASSIGN(const auto a, fidelity::ExtractQuantizedLayers(shared.program));
  ASSERT_OK_AND_ASSIGN(const auto b, fidelity::ExtractQuantizedLayers(folded.program));
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].weights, b[k].weights) << k;
    EXPECT_EQ(a[k].bias, b[k].bias) << k;
    EXPECT_EQ(a[k].neuron_vth_mant, b[k].neuron_vth_mant) << k;
  }
}
#endif

}  // namespace
}  // namespace sddpg
