// Fidelity of the emulated chip (issue 4 "Bit-exactness" and "Quantization
// fidelity", issue 3's per-neuron scaling): the engine driven by the x86 host
// epoch runner against the dequantized float model, an integer reference and
// the original float SAN, all fed the same explicit input spikes.
//
// Built twice from this file: fidelity_test (default suite, a few hundred
// inferences) and fidelity_slow_test (LABELS slow, SDDPG_FIDELITY_SLOW: the
// 10 000-inference runs, which also print the tables of docs/FIDELITY.md).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "sddpg/compiler/compile.h"
#include "sddpg/fidelity/dequantize.h"
#include "sddpg/fidelity/float_reference.h"
#include "sddpg/formats/sddpg_checkpoint.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/x86_host/encoder.h"
#include "sddpg/x86_host/epoch.h"
#include "test_util.h"

namespace sddpg::runtime {
namespace {

using compiler::CompileOptions;
using compiler::Scaling;
using ir::QuantizedLayer;
using loihi::WeightRounding;
using x86_host::ResetPolicy;

#ifdef SDDPG_FIDELITY_SLOW
constexpr int kInferences = 10000;
#else
constexpr int kInferences = 150;
#endif
constexpr int kT = 5;
constexpr int kInputs = 24;
constexpr std::uint64_t kStateSeed = 20240601;
constexpr std::uint64_t kSpikeSeed = 7;

// ------------------------------------------------------ hand-worked units

ir::SanModel TinyModel(int inputs, int outputs) {
  ir::SanModel m;
  m.num_inputs = inputs;
  m.timesteps = kT;
  ir::SanLayer l;
  l.dense.name = "fc1";
  l.dense.inputs = inputs;
  l.dense.outputs = outputs;
  l.dense.weights.assign(static_cast<std::size_t>(inputs) * outputs, 0.1f);
  l.dense.bias.assign(static_cast<std::size_t>(outputs), 0.0f);
  m.layers.push_back(l);
  return m;
}

QuantizedLayer TinyLayer(std::vector<std::int32_t> w, std::vector<std::int32_t> b,
                         std::vector<double> scale, std::vector<std::int32_t> vth, int du = 2047,
                         int dv = 1024) {
  QuantizedLayer q;
  q.weights = std::move(w);
  q.bias = std::move(b);
  q.neuron_scale = std::move(scale);
  q.neuron_vth_mant = std::move(vth);
  q.report.decay_u = du;
  q.report.decay_v = dv;
  q.report.effective_current_decay = (4095.0 - du) / 4096;
  q.report.effective_voltage_decay = (4096.0 - dv) / 4096;
  return q;
}

TEST(DequantizeTest, PerLayerDividesByTheScale) {
  const ir::SanModel source = TinyModel(2, 1);
  const std::vector<QuantizedLayer> q = {TinyLayer({100, -50}, {10}, {200}, {100})};
  auto d = fidelity::DequantizeModel(source, q);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const ir::SanLayer& l = d->layers[0];
  EXPECT_FLOAT_EQ(l.dense.weights[0], 0.5f);
  EXPECT_FLOAT_EQ(l.dense.weights[1], -0.25f);
  EXPECT_FLOAT_EQ(l.dense.bias[0], 0.05f);
  EXPECT_FLOAT_EQ(l.neuron.threshold, 0.5f);
  EXPECT_FLOAT_EQ(l.neuron.current_decay, 0.5f);
  EXPECT_FLOAT_EQ(l.neuron.voltage_decay, 0.75f);
}

TEST(DequantizeTest, BinaryUnitsUseTheNearestPowerOfTwo) {
  const ir::SanModel source = TinyModel(2, 1);
  // scale 466.2: nearest power of two 512 (log2 = 8.86).
  const std::vector<QuantizedLayer> q = {TinyLayer({255, -3}, {1}, {466.2}, {233})};
  auto d = fidelity::DequantizeModel(source, q, fidelity::DequantizeUnits::kBinary);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  EXPECT_EQ(d->layers[0].dense.weights[0], 255.0f / 512);
  EXPECT_EQ(d->layers[0].dense.weights[1], -3.0f / 512);
  EXPECT_EQ(d->layers[0].dense.bias[0], 1.0f / 512);
  EXPECT_EQ(d->layers[0].neuron.threshold, 233.0f / 512);
}

TEST(DequantizeTest, PerNeuronRowsAreRescaledToTheLayerThreshold) {
  const ir::SanModel source = TinyModel(1, 2);  // V_th = 0.5
  // Neuron 0: scale 200, vth 100 -> factor 0.5 / 100; neuron 1: 400, 200 -> 0.5 / 200.
  const std::vector<QuantizedLayer> q = {TinyLayer({40, 40}, {-20, 8}, {200, 400}, {100, 200})};
  auto d = fidelity::DequantizeModel(source, q);
  ASSERT_TRUE(d.ok()) << d.status().ToString();
  const ir::SanLayer& l = d->layers[0];
  EXPECT_FLOAT_EQ(l.dense.weights[0], 0.2f);
  EXPECT_FLOAT_EQ(l.dense.weights[1], 0.1f);
  EXPECT_FLOAT_EQ(l.dense.bias[0], -0.1f);
  EXPECT_FLOAT_EQ(l.dense.bias[1], 0.02f);
  EXPECT_FLOAT_EQ(l.neuron.threshold, 0.5f);
}

TEST(DequantizeTest, ReferenceDecaysKeep2047Of4096) {
  const ir::SanModel source = TinyModel(2, 1);
  const std::vector<QuantizedLayer> q = {TinyLayer({1, 1}, {0}, {200}, {100}, 2048, 1024)};
  auto d = fidelity::DequantizeModel(source, q);
  ASSERT_TRUE(d.ok());
  EXPECT_FLOAT_EQ(d->layers[0].neuron.current_decay, 2047.0f / 4096);
}

TEST(DequantizeTest, ErrorsNameTheProblem) {
  const ir::SanModel source = TinyModel(1, 2);
  const std::vector<QuantizedLayer> two = {TinyLayer({1, 1}, {0, 0}, {1, 1}, {1, 1}),
                                           TinyLayer({1, 1}, {0, 0}, {1, 1}, {1, 1})};
  auto a = fidelity::DequantizeModel(source, two);
  EXPECT_EQ(a.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(a.status().message().find("2 layers, expected the source's 1"), std::string::npos);

  const std::vector<QuantizedLayer> short_bias = {TinyLayer({1, 1}, {0}, {1, 1}, {1, 1})};
  auto b = fidelity::DequantizeModel(source, short_bias);
  EXPECT_EQ(b.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(b.status().message().find("expected 2/2/2/2"), std::string::npos);

  const std::vector<QuantizedLayer> zero_vth = {TinyLayer({1, 1}, {0, 0}, {1, 2}, {0, 1})};
  auto c = fidelity::DequantizeModel(source, zero_vth);
  EXPECT_EQ(c.status().code(), StatusCode::kInvalidArgument);
  EXPECT_NE(c.status().message().find("neuron 0 has threshold mantissa 0"), std::string::npos);

  auto e = fidelity::QuantizedReferenceExecutor::Create(source, zero_vth,
                                                        fidelity::DecayArithmetic::kTruncating);
  ASSERT_TRUE(e.ok());
  fidelity::QuantizedInference out;
  const std::vector<std::uint8_t> bad = {0, 2, 0, 0, 0};
  const Status s = e->Run(bad, kT, &out);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("step 2, input 0 is 2"), std::string::npos);
}

// One neuron, w = 100 (q = 6400), vth_mant 150 (vth = 9600), dU = 2047
// (halves u), dV = 1024 (keeps 3/4 of v). Spikes at steps 1 and 2:
//   t1: u = 6400, v = 6400                    no spike
//   t2: u = 3200 + 6400 = 9600, v = 4800 + 9600 = 14400 > 9600: spike
//   t3: u = 4800, v = 0 + 4800                no spike
//   t4: u = 2400, v = 3600 + 2400 = 6000
//   t5: u = 1200, v = 4500 + 1200 = 5700
TEST(QuantizedReferenceTest, FollowsHandComputedSteps) {
  const ir::SanModel source = TinyModel(1, 1);
  const std::vector<QuantizedLayer> q = {TinyLayer({100}, {0}, {300}, {150})};
  for (fidelity::DecayArithmetic mode :
       {fidelity::DecayArithmetic::kTruncating, fidelity::DecayArithmetic::kExact}) {
    auto e = fidelity::QuantizedReferenceExecutor::Create(source, q, mode);
    ASSERT_TRUE(e.ok()) << e.status().ToString();
    EXPECT_EQ(e->threshold(0, 0), 9600);
    fidelity::QuantizedInference out;
    ASSERT_TRUE(e->Run(std::vector<std::uint8_t>{1, 1, 0, 0, 0}, kT, &out, true).ok());
    EXPECT_EQ(out.output_counts()[0], 1);
    EXPECT_EQ(out.voltages[0], (std::vector<double>{6400, 14400, 4800, 6000, 5700}));
  }
}

// w = 1 (q = 64) once, then only decay: u 64, 32, 16, 8, 4 and
// v 64, 48 + 32 = 80, 60 + 16 = 76, 57 + 8 = 65, then 3/4 * 65 = 48.75,
// which the chip truncates to 48 (v = 52) and the exact decay keeps (52.75).
TEST(QuantizedReferenceTest, TruncatingAndExactDecaysDifferByTheDroppedFraction) {
  const ir::SanModel source = TinyModel(1, 1);
  const std::vector<QuantizedLayer> q = {TinyLayer({1}, {0}, {300}, {150})};
  const std::vector<std::uint8_t> spikes = {1, 0, 0, 0, 0};
  fidelity::QuantizedInference trunc, exact;
  auto a = fidelity::QuantizedReferenceExecutor::Create(source, q,
                                                        fidelity::DecayArithmetic::kTruncating);
  auto b =
      fidelity::QuantizedReferenceExecutor::Create(source, q, fidelity::DecayArithmetic::kExact);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE(a->Run(spikes, kT, &trunc, true).ok());
  ASSERT_TRUE(b->Run(spikes, kT, &exact, true).ok());
  EXPECT_EQ(trunc.voltages[0], (std::vector<double>{64, 80, 76, 65, 52}));
  EXPECT_EQ(exact.voltages[0], (std::vector<double>{64, 80, 76, 65, 52.75}));
}

// --------------------------------------------------- the reference network

// Plausible robot states (SDDPG.md 2), drawn per inference from one
// xoshiro256** stream: g_dir uniform in [-pi, pi] (inputs 0/1, one of them
// nonzero), goal term uniform in [0.03, 1], |v| uniform in [0, 0.5] and w
// uniform in [-2, 2] (inputs 3..5), 18 scan terms uniform in [0.1, 1]. The
// spikes come from the host's Poisson encoder (1/100 rates) with its own seed.
std::vector<std::uint8_t> MakeInputSpikes(int inferences) {
  Xoshiro256 rng(kStateSeed);
  x86_host::PoissonEncoder encoder(kSpikeSeed);
  std::vector<std::uint8_t> spikes(static_cast<std::size_t>(inferences) * kT * kInputs);
  std::vector<float> p(kInputs);
  constexpr double kPi = 3.14159265358979323846;
  for (int n = 0; n < inferences; ++n) {
    const double g_dir = (2 * rng.NextUniform() - 1) * kPi;
    p[0] = static_cast<float>(std::max(g_dir, 0.0) / kPi);
    p[1] = static_cast<float>(std::max(-g_dir, 0.0) / kPi);
    p[2] = static_cast<float>(0.03 + 0.97 * rng.NextUniform());
    p[3] = static_cast<float>(rng.NextUniform());  // |v| / 0.5, |v| in [0, 0.5]
    const double w = (2 * rng.NextUniform() - 1) * 2.0;
    p[4] = static_cast<float>(std::max(w, 0.0) / 2.0);
    p[5] = static_cast<float>(std::max(-w, 0.0) / 2.0);
    for (int i = 6; i < kInputs; ++i) p[i] = static_cast<float>(0.1 + 0.9 * rng.NextUniform());
    for (int t = 0; t < kT; ++t) {
      encoder.Encode(p, std::span<std::uint8_t>(spikes).subspan(
                            (static_cast<std::size_t>(n) * kT + t) * kInputs, kInputs));
    }
  }
  return spikes;
}

std::span<const std::uint8_t> Inference(const std::vector<std::uint8_t>& all, int n) {
  return std::span<const std::uint8_t>(all).subspan(static_cast<std::size_t>(n) * kT * kInputs,
                                                    static_cast<std::size_t>(kT) * kInputs);
}

class FidelityTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string weights = testing::ReferencePath("sddpg_bw_5_weights.p");
    const std::string bias = testing::ReferencePath("sddpg_bw_5_bias.p");
    if (!std::filesystem::exists(weights) || !std::filesystem::exists(bias)) return;
    auto model = formats::ReadSddpgCheckpoint(weights, bias);
    ASSERT_TRUE(model.ok()) << model.status().ToString();
    model_ = new ir::SanModel(*std::move(model));
    spikes_ = new std::vector<std::uint8_t>(MakeInputSpikes(kInferences));
    auto original = fidelity::FloatReferenceExecutor::Create(*model_);
    ASSERT_TRUE(original.ok());
    original_counts_ = new std::vector<std::vector<std::vector<int>>>(kInferences);
    fidelity::FloatInference out;
    for (int n = 0; n < kInferences; ++n) {
      ASSERT_TRUE(original->Run(Inference(*spikes_, n), kT, &out).ok());
      (*original_counts_)[n] = out.neuron_spike_counts;
    }
  }
  static void TearDownTestSuite() {
    delete model_;
    delete spikes_;
    delete original_counts_;
    model_ = nullptr;
    spikes_ = nullptr;
    original_counts_ = nullptr;
  }
  void SetUp() override {
    SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_weights.p"));
    SDDPG_REQUIRE_REFERENCE(testing::ReferencePath("sddpg_bw_5_bias.p"));
    ASSERT_NE(model_, nullptr);
  }

  static ir::SanModel* model_;
  static std::vector<std::uint8_t>* spikes_;
  static std::vector<std::vector<std::vector<int>>>* original_counts_;
};
ir::SanModel* FidelityTest::model_ = nullptr;
std::vector<std::uint8_t>* FidelityTest::spikes_ = nullptr;
std::vector<std::vector<std::vector<int>>>* FidelityTest::original_counts_ = nullptr;

struct Measurement {
  int inferences = 0;
  // Output counts identical to ...
  int same_as_intref = 0;            // the truncating integer reference
  int same_as_deq_binary = 0;        // the dequantized float model (binary units)
  int same_as_deq_float = 0;         // the dequantized float model (float units)
  int exact_same_as_deq_binary = 0;  // exact-decay integer reference vs deq. binary
  int same_as_exactref = 0;          // the exact-decay integer reference
  // Inferences where the exact-decay reference has a neuron with v == vth
  // exactly at some step: a tie that float32 rounding can break either way.
  int with_exact_tie = 0;
  int same_as_original = 0;  // the original float SAN
  // Emulator vs the exact-decay reference: inferences that differ, and of those
  // how many have a first divergence whose |v_exact - v_trunc| < 12 q units
  // with vth between the two.
  int differing_explained = 0;
  double max_truncation_gap = 0;  // q units, over explained differences
  double max_gap_over_vth = 0;
  // Against the original float SAN, per layer.
  std::vector<double> layer_total_abs_diff;   // |sum_n count| per inference, emulator
  std::vector<double> neuron_abs_diff;        // per neuron per inference, integer reference
  std::vector<double> layer_spikes_emulator;  // mean spikes per inference
  std::vector<double> layer_spikes_original;
  double action_abs_diff = 0;  // mean over inferences and outputs of |dcount| / T
  std::string label;
};

// Runs `inferences` back-to-back inferences through the compiled program and
// every reference; the first divergence analysis runs on each inference
// where the emulator and the binary dequantized model disagree.
Measurement Measure(const ir::SanModel& model, const std::vector<std::uint8_t>& spikes,
                    const std::vector<std::vector<std::vector<int>>>& original,
                    const CompileOptions& options, ResetPolicy policy, int inferences) {
  Measurement m;
  m.inferences = inferences;
  auto compiled = compiler::Compile(model, options);
  EXPECT_TRUE(compiled.ok()) << compiled.status().ToString();
  if (!compiled.ok()) return m;
  auto quantized = compiler::Quantize(model, options);
  EXPECT_TRUE(quantized.ok());
  auto engine = Engine::Create(compiled->program);
  EXPECT_TRUE(engine.ok()) << engine.status().ToString();
  auto plan = x86_host::EpochPlan::FromProgram(compiled->program, policy);
  EXPECT_TRUE(plan.ok()) << plan.status().ToString();
  auto deq_binary =
      fidelity::DequantizeModel(model, *quantized, fidelity::DequantizeUnits::kBinary);
  auto deq_float = fidelity::DequantizeModel(model, *quantized, fidelity::DequantizeUnits::kFloat);
  EXPECT_TRUE(deq_binary.ok() && deq_float.ok());
  auto float_binary = fidelity::FloatReferenceExecutor::Create(*deq_binary);
  auto float_float = fidelity::FloatReferenceExecutor::Create(*deq_float);
  auto intref = fidelity::QuantizedReferenceExecutor::Create(
      model, *quantized, fidelity::DecayArithmetic::kTruncating);
  auto exactref = fidelity::QuantizedReferenceExecutor::Create(model, *quantized,
                                                               fidelity::DecayArithmetic::kExact);
  EXPECT_TRUE(float_binary.ok() && float_float.ok() && intref.ok() && exactref.ok());
  if (!engine.ok() || !plan.ok() || !float_binary.ok() || !float_float.ok() || !intref.ok() ||
      !exactref.ok()) {
    return m;
  }
  const int layers = static_cast<int>(model.layers.size());
  m.layer_total_abs_diff.assign(layers, 0);
  m.neuron_abs_diff.assign(layers, 0);
  m.layer_spikes_emulator.assign(layers, 0);
  m.layer_spikes_original.assign(layers, 0);
  std::vector<int> counts(model.num_outputs());
  x86_host::HostWork work;
  fidelity::FloatInference fb, ff;
  fidelity::QuantizedInference qi, qe;
  double action_sum = 0;
  for (int n = 0; n < inferences; ++n) {
    const auto in = Inference(spikes, n);
    engine->ClearLayerCounts();
    EXPECT_TRUE(plan->Run(*engine, in, counts, &work).ok());
    EXPECT_TRUE(float_binary->Run(in, kT, &fb).ok());
    EXPECT_TRUE(float_float->Run(in, kT, &ff).ok());
    EXPECT_TRUE(intref->Run(in, kT, &qi).ok());
    EXPECT_TRUE(exactref->Run(in, kT, &qe, true).ok());
    auto same = [&](std::span<const int> other) {
      return std::equal(counts.begin(), counts.end(), other.begin(), other.end());
    };
    m.same_as_intref += same(qi.output_counts());
    m.same_as_deq_binary += same(fb.output_counts());
    m.same_as_deq_float += same(ff.output_counts());
    m.exact_same_as_deq_binary += std::ranges::equal(qe.output_counts(), fb.output_counts());
    m.same_as_exactref += same(qe.output_counts());
    bool tie = false;
    for (int k = 0; k < static_cast<int>(qe.voltages.size()) && !tie; ++k) {
      const int outputs = static_cast<int>(qe.neuron_spike_counts[k].size());
      for (std::size_t i = 0; i < qe.voltages[k].size() && !tie; ++i) {
        tie = qe.voltages[k][i] == exactref->threshold(k, static_cast<int>(i) % outputs);
      }
    }
    m.with_exact_tie += tie;
    const std::vector<std::vector<int>>& orig = original[n];
    m.same_as_original += same(orig.back());
    for (int j = 0; j < model.num_outputs(); ++j) {
      action_sum += std::abs(counts[j] - orig.back()[j]) / static_cast<double>(kT);
    }
    const auto layer_counts = engine->layer_spike_counts();
    for (int k = 0; k < layers; ++k) {
      long orig_total = 0;
      double neuron_diff = 0;
      for (std::size_t i = 0; i < orig[k].size(); ++i) {
        orig_total += orig[k][i];
        neuron_diff += std::abs(qi.neuron_spike_counts[k][i] - orig[k][i]);
      }
      const double emu_total = static_cast<double>(layer_counts[k]);
      m.layer_total_abs_diff[k] += std::abs(emu_total - static_cast<double>(orig_total));
      m.neuron_abs_diff[k] += neuron_diff / static_cast<double>(orig[k].size());
      m.layer_spikes_emulator[k] += emu_total;
      m.layer_spikes_original[k] += static_cast<double>(orig_total);
    }
    if (!same(qe.output_counts())) {
      // First (step, layer) where the truncating and exact integer runs
      // disagree on any spike: up to there both saw identical inputs, so the
      // only difference in v is the dropped decay fractions.
      fidelity::QuantizedInference vt, ve;
      EXPECT_TRUE(intref->Run(in, kT, &vt, true).ok());
      EXPECT_TRUE(exactref->Run(in, kT, &ve, true).ok());
      bool found = false;
      double gap = 0, gap_over_vth = 0;
      bool straddles = true;
      for (int t = 0; t < kT && !found; ++t) {
        for (int k = 0; k < layers && !found; ++k) {
          const int outputs = static_cast<int>(vt.neuron_spike_counts[k].size());
          for (int i = 0; i < outputs; ++i) {
            const double a = vt.voltages[k][static_cast<std::size_t>(t) * outputs + i];
            const double b = ve.voltages[k][static_cast<std::size_t>(t) * outputs + i];
            const double vth = intref->threshold(k, i);
            if ((a > vth) == (b > vth)) continue;
            found = true;
            gap = std::max(gap, std::abs(a - b));
            gap_over_vth = std::max(gap_over_vth, std::abs(a - b) / vth);
            straddles = straddles && std::min(a, b) <= vth && std::max(a, b) > vth;
          }
        }
      }
      if (found && straddles && gap < 12) ++m.differing_explained;
      m.max_truncation_gap = std::max(m.max_truncation_gap, gap);
      m.max_gap_over_vth = std::max(m.max_gap_over_vth, gap_over_vth);
    }
  }
  m.action_abs_diff = action_sum / (static_cast<double>(inferences) * model.num_outputs());
  for (int k = 0; k < layers; ++k) {
    m.layer_total_abs_diff[k] /= inferences;
    m.neuron_abs_diff[k] /= inferences;
    m.layer_spikes_emulator[k] /= inferences;
    m.layer_spikes_original[k] /= inferences;
  }
  return m;
}

double Pct(int part, int whole) { return 100.0 * part / whole; }

// Two markdown rows per measurement (docs/FIDELITY.md): the emulator against
// the references, then against the original float SAN.
void Print(const Measurement& m) {
  const int n = m.inferences;
  std::printf(
      "EXACT | %s | %d | %.2f%% | %.2f%% | %.2f%% | %.2f%% | %.2f%% | %.2f%% | %d of %d | %.2f "
      "(%.2e vth) |\n",
      m.label.c_str(), n, Pct(m.same_as_intref, n), Pct(m.same_as_exactref, n),
      Pct(m.same_as_deq_binary, n), Pct(m.same_as_deq_float, n), Pct(m.exact_same_as_deq_binary, n),
      Pct(m.with_exact_tie, n), m.differing_explained, n - m.same_as_exactref, m.max_truncation_gap,
      m.max_gap_over_vth);
  std::printf("FLOAT | %s | %d | %.2f%% | %.4f |", m.label.c_str(), n, Pct(m.same_as_original, n),
              m.action_abs_diff);
  for (std::size_t k = 0; k < m.layer_total_abs_diff.size(); ++k) {
    std::printf(" %.2f / %.4f |", m.layer_total_abs_diff[k], m.neuron_abs_diff[k]);
  }
  for (std::size_t k = 0; k < m.layer_total_abs_diff.size(); ++k) {
    std::printf(" %.1f / %.1f |", m.layer_spikes_emulator[k], m.layer_spikes_original[k]);
  }
  std::printf("\n");
  std::fflush(stdout);
}

CompileOptions Options(WeightRounding rounding, Scaling scaling, int profiles = 8,
                       bool reference_decays = false) {
  CompileOptions o;
  o.weight_rounding = rounding;
  o.scaling = scaling;
  o.threshold_profiles = profiles;
  o.reference_decays = reference_decays;
  return o;
}

#ifdef SDDPG_FIDELITY_SLOW
constexpr double kMinIdenticalVsDequantized = 0.995;
#else
// 150 inferences: one truncation flips must not fail the suite.
constexpr double kMinIdenticalVsDequantized = 0.99;
#endif

TEST_F(FidelityTest, EmulatorMatchesDequantizedModelAndDifferencesAreDecayTruncation) {
  for (const bool reference_decays : {false, true}) {
    Measurement m =
        Measure(*model_, *spikes_, *original_counts_,
                Options(WeightRounding::kNearestEven, Scaling::kPerLayer, 8, reference_decays),
                ResetPolicy::kStaggered, kInferences);
    m.label = reference_decays ? "round, per-layer, reference decays" : "round, per-layer";
    Print(m);
    // The engine, pipeline, routing and host schedule add nothing to the
    // integer arithmetic of the layers.
    EXPECT_EQ(m.same_as_intref, kInferences);
    // Exact decays in integer units are the dequantized float model.
    EXPECT_EQ(m.exact_same_as_deq_binary, kInferences);
    EXPECT_GE(m.same_as_deq_binary, kMinIdenticalVsDequantized * kInferences);
    // Every remaining difference starts at a neuron whose truncated and
    // exact voltages straddle its threshold, less than 12 q units apart.
    EXPECT_EQ(m.same_as_deq_binary, m.same_as_exactref);
    EXPECT_EQ(m.differing_explained, kInferences - m.same_as_exactref);
    EXPECT_LT(m.max_truncation_gap, 12);
  }
}

TEST_F(FidelityTest, BackToBackStaggeredInferencesEqualIsolatedOnes) {
  auto compiled = compiler::Compile(*model_, CompileOptions{});
  ASSERT_TRUE(compiled.ok()) << compiled.status().ToString();
  auto pipelined = Engine::Create(compiled->program);
  auto isolated = Engine::Create(compiled->program);
  auto plan = x86_host::EpochPlan::FromProgram(compiled->program, ResetPolicy::kStaggered);
  ASSERT_TRUE(pipelined.ok() && isolated.ok() && plan.ok());
  std::vector<int> a(2), b(2);
  x86_host::HostWork work;
  for (int n = 0; n < kInferences; ++n) {
    pipelined->ClearLayerCounts();
    isolated->ResetState();
    ASSERT_TRUE(plan->Run(*pipelined, Inference(*spikes_, n), a, &work).ok());
    ASSERT_TRUE(plan->Run(*isolated, Inference(*spikes_, n), b, &work).ok());
    ASSERT_EQ(a, b) << "inference " << n;
    ASSERT_TRUE(std::ranges::equal(pipelined->layer_spike_counts(), isolated->layer_spike_counts()))
        << "inference " << n;
  }
}

TEST_F(FidelityTest, QuantizationFidelityAgainstTheOriginalFloatModel) {
  struct Config {
    const char* label;
    CompileOptions options;
  };
  std::vector<Config> configs = {
      {"round, per-layer", Options(WeightRounding::kNearestEven, Scaling::kPerLayer)},
      {"truncate, per-layer", Options(WeightRounding::kTowardZero, Scaling::kPerLayer)},
      {"round, per-neuron 8", Options(WeightRounding::kNearestEven, Scaling::kPerNeuron, 8)},
  };
#ifdef SDDPG_FIDELITY_SLOW
  configs.push_back(
      {"truncate, per-neuron 8", Options(WeightRounding::kTowardZero, Scaling::kPerNeuron, 8)});
  configs.push_back({"truncate, per-layer, reference decays",
                     Options(WeightRounding::kTowardZero, Scaling::kPerLayer, 8, true)});
#endif
  std::vector<Measurement> results;
  for (const Config& c : configs) {
    Measurement m = Measure(*model_, *spikes_, *original_counts_, c.options,
                            ResetPolicy::kStaggered, kInferences);
    m.label = c.label;
    Print(m);
    EXPECT_EQ(m.same_as_intref, kInferences) << c.label;
    EXPECT_GE(m.same_as_exactref, kMinIdenticalVsDequantized * kInferences) << c.label;
    EXPECT_EQ(m.differing_explained, kInferences - m.same_as_exactref) << c.label;
    results.push_back(m);
  }
  // Per-layer 8-bit rescaling keeps 71.11 % (round) and 63.42 % (truncate)
  // of 10 000 inferences' output counts identical to the original float model
  // (docs/FIDELITY.md, section 2, measured by the slow variant of this test).
  // These inferences must agree with that within 3 binomial standard
  // deviations (150 inferences: +-11 points; 10 000: +-1.4 points). A change
  // that moves them (e.g. of the rounding) must update the document.
  const double documented_identical[] = {0.7111, 0.6342};
  for (int i : {0, 1}) {
    const double p = documented_identical[i];
    const double three_sd = 3 * std::sqrt(p * (1 - p) / kInferences) * kInferences;
    EXPECT_NEAR(results[i].same_as_original, p * kInferences, three_sd)
        << configs[i].label << ": documented " << 100 * p << " %";
  }
  // Rounding beats truncation.
  EXPECT_LT(results[0].action_abs_diff, results[1].action_abs_diff);
  // Per-neuron scaling reduces the action error of per-layer scaling.
  EXPECT_LT(results[2].action_abs_diff, results[0].action_abs_diff);
}

TEST_F(FidelityTest, ResetPolicies) {
  std::vector<Measurement> results;
  for (ResetPolicy policy : {ResetPolicy::kStaggered, ResetPolicy::kEpoch, ResetPolicy::kNone}) {
    Measurement m =
        Measure(*model_, *spikes_, *original_counts_, CompileOptions{}, policy, kInferences);
    m.label = "reset " + std::string(x86_host::ResetPolicyName(policy));
    Print(m);
    results.push_back(m);
  }
  // Only the staggered plan starts every inference from zero.
  EXPECT_EQ(results[0].same_as_intref, kInferences);
  EXPECT_LT(results[2].same_as_intref, results[0].same_as_intref);
  EXPECT_LT(results[2].same_as_original, results[0].same_as_original);
}

}  // namespace
}  // namespace sddpg::runtime
