// The engine against a deliberately naive second back end written here
// (NaiveReference): spikes, compartment states and counters, step by step,
// on synthetic programs (dense and sparse lists, both arithmetic modes, 1 to
// 3 threads, int8 rows at their extremes, lists of different lengths).
#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "engine_test_util.h"
#include "sddpg/loihi_model/synapse_memory.h"
#include "sddpg/runtime/engine.h"
#include "sddpg/runtime/synthetic_program.h"
#include "status_matchers.h"

namespace sddpg::runtime {
namespace {

using engine_test::MakeEngine;
using engine_test::State;

// The engine's last step's spikes as (core id, compartment), in its order
// (ascending global index: core order), as NaiveReference::Step returns them.
std::vector<std::pair<std::uint32_t, std::uint32_t>> SpikeAddresses(const Engine& e) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> spikes;
  for (std::uint32_t g : e.last_step_spikes()) {
    const CompartmentAddress a = e.Address(g);
    spikes.emplace_back(a.core_id, a.compartment);
  }
  return spikes;
}

// A deliberately naive second back end: per-core state straight from the
// Program, one StepCompartment per compartment per step, messages as
// (core id, axon) pairs. The engine (flattened tables, int16 weight units,
// block delivery, skipped quiet cores) must match it bit for bit.
class NaiveReference {
 public:
  explicit NaiveReference(const ir::Program& p,
                          loihi::ArithmeticMode mode = loihi::ArithmeticMode::kNengoLoihi)
      : p_(p) {
    for (const auto& c : p.cores) {
      state_.emplace_back(c->num_compartments);
      q_.emplace_back(c->num_compartments, 0);
      std::vector<loihi::StepParams> params;
      for (const auto& pr : c->profiles) {
        params.push_back(loihi::MakeStepParams(ir::ToModelProfile(pr), mode).value());
      }
      params_.push_back(params);
    }
  }
  std::size_t Index(std::uint32_t id) const {
    for (std::size_t k = 0; k < p_.cores.size(); ++k) {
      if (p_.cores[k]->id == id) return k;
    }
    return 0;
  }
  void SendInput(std::uint32_t input) {
    for (const auto& port : p_.input_ports) {
      if (port->input == input) host_.emplace_back(port->core, port->axon);
    }
  }
  // Returns the spiking compartments as (core id, compartment), in core order.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> Step() {
    for (const auto& [id, axon] : pending_) {
      const std::size_t k = Index(id);
      const lnet::CoreT& c = *p_.cores[k];
      for (std::uint32_t j = c.axon_synapse_offset[axon]; j < c.axon_synapse_offset[axon + 1];
           ++j) {
        q_[k][c.synapses[j].compartment()] +=
            loihi::SynapticInput(c.synapses[j].weight(), c.axon_format[axon].weight_exp());
        synaptic_ops_ += 1;
        core_ops_[k] += 1;
      }
      core_messages_[k] += 1;
    }
    pending_.clear();
    std::vector<std::pair<std::uint32_t, std::uint32_t>> spikes;
    for (std::size_t k = 0; k < p_.cores.size(); ++k) {
      const lnet::CoreT& c = *p_.cores[k];
      for (std::uint32_t i = 0; i < c.num_compartments; ++i) {
        const bool fired =
            loihi::StepCompartment(state_[k][i], q_[k][i], params_[k][c.compartment_profile[i]]);
        q_[k][i] = 0;
        if (!fired) continue;
        spikes.emplace_back(c.id, i);
        for (std::uint32_t j = c.out_axon_offset[i]; j < c.out_axon_offset[i + 1]; ++j) {
          pending_.emplace_back(c.out_axons[j].core(), c.out_axons[j].axon());
          messages_out_ += 1;
        }
      }
    }
    pending_.insert(pending_.end(), host_.begin(), host_.end());
    host_.clear();
    return spikes;
  }
  const loihi::CompartmentState& state(std::size_t k, std::uint32_t i) const {
    return state_[k][i];
  }
  std::uint64_t synaptic_ops() const { return synaptic_ops_; }
  // Per core (program order): synaptic ops and messages (axon spikes) in.
  const std::vector<std::uint64_t>& core_ops() const { return core_ops_; }
  const std::vector<std::uint64_t>& core_messages() const { return core_messages_; }
  std::uint64_t messages_out() const { return messages_out_; }

 private:
  std::uint64_t synaptic_ops_ = 0;
  std::uint64_t messages_out_ = 0;
  const ir::Program& p_;
  std::vector<std::uint64_t> core_ops_ = std::vector<std::uint64_t>(p_.cores.size(), 0);
  std::vector<std::uint64_t> core_messages_ = std::vector<std::uint64_t>(p_.cores.size(), 0);
  std::vector<std::vector<loihi::CompartmentState>> state_;
  std::vector<std::vector<std::int64_t>> q_;
  std::vector<std::vector<loihi::StepParams>> params_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pending_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> host_;
};

TEST(EngineTest, MatchesANaiveReferenceBitForBit) {
  // Weight exponents 0, -1, 2 with weights in [-100, 100]; and 1 with the
  // whole 8-bit mixed range [-256, 254] (mantissas -128 .. 127: the engine's
  // int8 rows at their extremes, block_add.h BlockAdd8).
  for (const int weight_exp : {0, -1, 2, 1}) {
    SyntheticProgramSpec spec;
    spec.layer_sizes = {70, 50, 3};
    spec.compartments_per_core = 37;  // odd sizes exercise the kernels' tails
    spec.weight_exp = weight_exp;
    spec.vth_mant = weight_exp == 2 ? 700 : 175;
    if (weight_exp == 1) {
      spec.weight_min = -256;
      spec.weight_max = 254;
      spec.vth_mant = 900;
    }
    spec.seed = 5 + static_cast<std::uint64_t>(weight_exp);
    auto program = MakeSyntheticProgram(spec);
    ASSERT_TRUE(program.ok()) << program.status().ToString();
    for (const SimdPath path : {SimdPath::kAuto, SimdPath::kAvx2, SimdPath::kPortable}) {
      EngineOptions o;
      o.simd_path = path;
      Engine e = MakeEngine(*program, o);
      NaiveReference ref(*program);
      std::uint64_t x = 99;
      std::size_t spikes = 0;
      for (int s = 1; s <= 60; ++s) {
        if (s % 20 < 8) {
          for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
            x = x * 6364136223846793005ull + 1442695040888963407ull;
            if ((x >> 63) != 0) {
              ASSERT_OK(e.SendInput(i));
              ref.SendInput(i);
            }
          }
        }
        e.Step();
        const auto want = ref.Step();
        const auto got = SpikeAddresses(e);
        ASSERT_EQ(got, want) << "exp " << weight_exp << " step " << s;
        ASSERT_EQ(TotalCounters(e.counters())[Counter::kSynapticOps], ref.synaptic_ops())
            << "exp " << weight_exp << " step " << s;
        spikes += got.size();
        for (std::size_t k = 0; k < program->cores.size(); ++k) {
          const lnet::CoreT& c = *program->cores[k];
          for (std::uint32_t i = 0; i < c.num_compartments; ++i) {
            ASSERT_EQ(State(e, c.id, i), ref.state(k, i))
                << "exp " << weight_exp << " step " << s << " core " << c.id << " c " << i;
          }
        }
      }
      EXPECT_GT(spikes, 200u) << "exp " << weight_exp;
    }
  }
}

// Lists of different lengths from one layer into one core (as the compiler
// writes them: zero weights are not stored), so the engine's emit phase
// sums its per-compartment counts (engine_state.h RunGroup::counts_at):
// every core's synaptic ops and messages in, step by step, against the
// naive back end's, at firing rates from sparse to dense.
TEST(EngineTest, CountersOfListsOfDifferentLengthsMatchANaiveReference) {
  SyntheticProgramSpec spec;
  spec.layer_sizes = {200, 150, 3};
  spec.compartments_per_core = 100;
  spec.seed = 17;
  auto program = MakeSyntheticProgram(spec);
  ASSERT_TRUE(program.ok()) << program.status().ToString();
  // Axon a >= 24 (the layers') loses the last a % 7 synapses of its list
  // (a dense list targets consecutive compartments: only its end can go).
  for (auto& core : program->cores) {
    std::vector<lnet::Synapse> kept;
    std::vector<std::uint32_t> offset{0};
    for (std::uint32_t a = 0; a + 1 < core->axon_synapse_offset.size(); ++a) {
      for (std::uint32_t j = core->axon_synapse_offset[a]; j < core->axon_synapse_offset[a + 1];
           ++j) {
        if (a >= 24 && j + a % 7 >= core->axon_synapse_offset[a + 1]) continue;
        kept.push_back(core->synapses[j]);
      }
      offset.push_back(static_cast<std::uint32_t>(kept.size()));
    }
    core->synapses = kept;
    core->axon_synapse_offset = offset;
    // The memory the shorter lists take (dense lists, no delays).
    core->synapse_bits = 0;
    for (std::uint32_t a = 0; a + 1 < offset.size(); ++a) {
      const std::uint32_t n = offset[a + 1] - offset[a];
      if (n == 0) continue;
      core->synapse_bits += static_cast<std::uint64_t>(
          loihi::SynapseListBits(n, core->axon_format[a].weight_bits(),
                                 loihi::SynapseEncoding::kDense, static_cast<int>(n) - 1)
              .value());
    }
  }
  Engine e = MakeEngine(*program);
  NaiveReference ref(*program);
  std::uint64_t x = 3;
  for (int s = 1; s <= 80; ++s) {
    const std::uint64_t p_in = s < 20 ? 1 : s < 40 ? 8 : 2;  // of 8: sparse, dense, sparse
    for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
      x = x * 6364136223846793005ull + 1442695040888963407ull;
      if ((x >> 61) < p_in) {
        ASSERT_OK(e.SendInput(i));
        ref.SendInput(i);
      }
    }
    e.Step();
    (void)ref.Step();
    for (std::size_t k = 0; k < program->cores.size(); ++k) {
      const std::uint32_t id = program->cores[k]->id;
      const CoreCounters* cc = nullptr;
      for (const CoreCounters& c : e.counters()) {
        if (c.core_id == id) cc = &c;
      }
      ASSERT_NE(cc, nullptr);
      ASSERT_EQ((*cc)[Counter::kSynapticOps], ref.core_ops()[k]) << "core " << id << " step " << s;
      ASSERT_EQ((*cc)[Counter::kMessagesIn], ref.core_messages()[k])
          << "core " << id << " step " << s;
    }
  }
  EXPECT_GT(ref.synaptic_ops(), 100000u);
}

// Steps `program` in `mode` on one to three threads and the naive reference
// side by side for 50 steps of pseudo-random input: spikes, states and
// synaptic ops equal at every step. Returns the spikes of the first run.
std::size_t ExpectSparseMatchesNaive(const ir::Program& program, loihi::ArithmeticMode mode,
                                     const std::string& what) {
  std::size_t first_spikes = 0;
  for (const std::uint32_t threads : {1u, 3u}) {
    EngineOptions o;
    o.threads = threads;
    o.arithmetic_mode = mode;
    Engine e = MakeEngine(program, o);
    NaiveReference ref(program, mode);
    std::uint64_t x = 7;
    std::size_t spikes = 0;
    for (int s = 1; s <= 50; ++s) {
      for (std::uint32_t i = 0; i < e.num_inputs(); ++i) {
        x = x * 6364136223846793005ull + 1442695040888963407ull;
        if ((x >> 62) != 0 && s % 25 < 15) {
          EXPECT_TRUE(e.SendInput(i).ok());
          ref.SendInput(i);
        }
      }
      e.Step();
      const auto want = ref.Step();
      const auto got = SpikeAddresses(e);
      EXPECT_EQ(got, want) << what << " threads " << threads << " step " << s;
      if (got != want) return 0;
      spikes += got.size();
      for (std::size_t k = 0; k < program.cores.size(); ++k) {
        const lnet::CoreT& c = *program.cores[k];
        for (std::uint32_t i = 0; i < c.num_compartments; ++i) {
          const auto st = State(e, c.id, i);
          EXPECT_EQ(st, ref.state(k, i))
              << what << " threads " << threads << " step " << s << " core " << c.id << " c " << i;
          if (st != ref.state(k, i)) return 0;
        }
      }
      // The reference counts the ops it delivered at the start of step s,
      // and the messages its spikes sent.
      const auto total = TotalCounters(e.counters());
      EXPECT_EQ(total[Counter::kSynapticOps], ref.synaptic_ops())
          << what << " threads " << threads << " step " << s;
      EXPECT_EQ(total[Counter::kMessagesOut], ref.messages_out())
          << what << " threads " << threads << " step " << s;
    }
    if (threads == 1) first_spikes = spikes;
    EXPECT_EQ(spikes, first_spikes) << what;
    EXPECT_GT(e.layer_spike_counts()[program.layers.size() - 1], 20u) << what;
  }
  return first_spikes;
}

// The same with sparse lists: each source reaches 5 random targets of every
// core of the next layer, so where that layer spans several cores a step's
// messages arrive interleaved by target core (and a compartment emits one
// list per core), and where it fits one core each compartment's only
// message is one list (the emit phase's kSparseSingles runs; layers 25 and
// 20). Both list forms: weight exponent 0 keeps every list narrow (one word
// a synapse), 3 makes the weights too wide for it.
// The sparse programs of the two tests below: layers 90-80-60-25-20 in cores
// of 29 compartments, 5 random targets a list per core, weights -60 .. 80.
SyntheticProgramSpec SparseSpec(int weight_exp, int vth_mant, std::uint64_t seed) {
  SyntheticProgramSpec spec;
  spec.layer_sizes = {90, 80, 60, 25, 20};
  spec.compartments_per_core = 29;
  spec.synapses_per_list = 5;
  spec.weight_exp = weight_exp;
  spec.weight_min = -60;
  spec.weight_max = 80;
  spec.vth_mant = vth_mant;
  spec.seed = seed;
  return spec;
}

TEST(EngineTest, SparseListsMatchANaiveReferenceBitForBit) {
  for (const int weight_exp : {0, 3}) {
    auto program = MakeSyntheticProgram(SparseSpec(weight_exp, weight_exp == 3 ? 1000 : 120,
                                                   11 + static_cast<std::uint64_t>(weight_exp)));
    ASSERT_TRUE(program.ok()) << program.status().ToString();
    const std::string what = "nengo-loihi exp " + std::to_string(weight_exp);
    EXPECT_GT(ExpectSparseMatchesNaive(*program, loihi::ArithmeticMode::kNengoLoihi, what), 300u)
        << what;
  }
}

// Lava's bit-accurate arithmetic (no q wrap, u wrapped to 24 bits, v clipped
// to +-(2^23 - 1)) over the same delivery paths. Exponent 6 makes every
// synaptic input 2^12 x w, so a compartment's q passes 2^21 (where
// nengo-loihi would wrap it) and the lists are wide.
TEST(EngineTest, SparseListsMatchANaiveReferenceBitForBitInLavaMode) {
  for (const int weight_exp : {0, 6}) {
    auto program = MakeSyntheticProgram(SparseSpec(weight_exp, weight_exp == 6 ? 8000 : 120,
                                                   21 + static_cast<std::uint64_t>(weight_exp)));
    ASSERT_TRUE(program.ok()) << program.status().ToString();
    const std::string what = "Lava exp " + std::to_string(weight_exp);
    EXPECT_GT(ExpectSparseMatchesNaive(*program, loihi::ArithmeticMode::kLava, what), 300u) << what;
  }
}

// -------------------------------------------------------------- counters

}  // namespace
}  // namespace sddpg::runtime
