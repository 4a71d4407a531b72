// Random feed-forward Programs for tests and benchmarks, shaped like the
// compiled SAN (spec/SDDPG.md): one core of input relays, then fully
// connected layers, each split over cores of at most compartments_per_core
// compartments, every synapse list dense and mixed-sign 8-bit. The result
// passes ir::ValidateProgram (synapse_bits follow nengo-loihi's
// accounting via loihi::SynapseListBits).
//
// Deterministic across platforms: the generator uses its own splitmix64
// stream and integer arithmetic only (no <random> distributions, whose
// output is implementation-defined).
#ifndef SDDPG_RUNTIME_SYNTHETIC_PROGRAM_H_
#define SDDPG_RUNTIME_SYNTHETIC_PROGRAM_H_

#include <cstdint>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"

namespace sddpg::runtime {

struct SyntheticProgramSpec {
  std::uint32_t num_inputs = 24;
  std::vector<std::uint32_t> layer_sizes = {256, 256, 256, 2};
  // A layer of n neurons takes ceil(n / compartments_per_core) cores.
  std::uint32_t compartments_per_core = 256;
  // Layer weights: uniform over the even integers in [weight_min,
  // weight_max] (mixed 8-bit weights are multiples of 2). With these defaults
  // and vth_mant, inputs firing with probability 0.5 at steps 1..5 of a
  // 10-step epoch (state reset after each epoch) give about 2 300 spikes and
  // 340 000 synaptic ops per epoch: the reference SAN's load at T = 5.
  int weight_min = -100;
  int weight_max = 100;
  int weight_exp = 0;
  // Layer neurons' profile.
  int decay_u = 2047;  // retains 2048/4096
  int decay_v = 1024;  // retains 3072/4096
  int vth_mant = 175;
  // Relays: dU = dV = 4095, this weight from their input axon, vth_mant 60,
  // so one host spike makes the relay spike one step later.
  int relay_weight = 120;
  std::uint32_t timesteps = 5;
  std::uint64_t seed = 1;
  // 0: every list is dense over its whole target core. k > 0: every source
  // reaches k distinct random targets per core through a sparse list, which
  // keeps wide layers within a core's synapse memory (the full-chip bench).
  std::uint32_t synapses_per_list = 0;
  // Layer neurons' voltage bias (mantissa, exponent 0): a constant drive that
  // makes them fire on their own, e.g. about every 10th step for 3000 with
  // the default decays and threshold.
  int bias_mant = 0;
};

// Core ids are 0 (relays), 1, 2, ... in layer order; core k sits on chip
// k / 128, tile ((k / 4) % 8, (k / 32) % 4), core k % 4 of its tile.
// Network input i enters relay i; the last layer's neurons are the outputs.
// InvalidArgument for an empty or zero-sized spec, or when a core would
// exceed a hardware limit (ValidateProgram's message).
StatusOr<ir::Program> MakeSyntheticProgram(const SyntheticProgramSpec& spec);

// A system of whole chips for scaling runs (bench/scaling_bench,
// `loihi-emu synthetic`): the relay core, then 128 * chips - 2 layers of
// neurons_per_core neurons, one core each, so chip c holds cores
// 128 c .. 128 c + 127, and a last core with 2 outputs. Each neuron reaches
// synapses_per_list random neurons of the next layer (even weights in
// weight_min..weight_max) and its bias (just above what it takes to fire on
// its own) drives it from the first step, on every chip at once: with the
// defaults 10.8 % of the compartments fire per step (bench/scaling_bench's
// firing_fraction, 1 and 2 chips; the slight excess of inhibition holds it
// there, -30..30 gives 14 %).
struct MultiChipShape {
  std::uint32_t chips = 1;
  std::uint32_t neurons_per_core = 1000;
  std::uint32_t synapses_per_list = 32;
  int bias_mant = 2806;
  int weight_min = -32;
  int weight_max = 30;
  std::uint64_t seed = 1;
};
SyntheticProgramSpec MultiChipSpec(const MultiChipShape& shape);

}  // namespace sddpg::runtime

#endif  // SDDPG_RUNTIME_SYNTHETIC_PROGRAM_H_
