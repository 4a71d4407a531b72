// sddpgc's compiler: a trained SanModel becomes a Loihi Program (lnet).
//
// The passes, each a function returning Status, run in this order:
//   Quantize   per-layer (or per-neuron group) rescaling of weights, biases
//              and thresholds to the 8-bit synapse and 17-bit threshold fields
//   Lower      relay compartments for the inputs, one bias neuron per layer,
//              the LIF compartments, excitatory/inhibitory synapse groups
//   Partition  compartments onto cores within every per-core limit
//              (pack | spread | reference)
//   Place      cores onto chips and the 8 x 4 tile mesh
//   Route      output axons, input axons and synapse lists (dense or sparse,
//              whichever costs fewer bits)
//   Schedule   the epoch: input window, bias trains, output window and the
//              staggered reset plan, all derived from the network's depth
//   Validate   ir::ValidateProgram, the same checks a reader applies
// The result carries the Program and a report of every decision.
#ifndef SDDPG_COMPILER_COMPILE_H_
#define SDDPG_COMPILER_COMPILE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "sddpg/base/status.h"
#include "sddpg/ir/program.h"
#include "sddpg/ir/quantized_layer.h"
#include "sddpg/ir/san_model.h"
#include "sddpg/loihi_model/arithmetic.h"

namespace sddpg::compiler {

enum class Scaling { kPerLayer, kPerNeuron };
// kSplit: positive and negative weights on separate excitatory and inhibitory
// axons (8-bit magnitudes, as the reference). kMixed: one signed axon per
// target core, which loses one LSB (weights are multiples of 2).
enum class SignHandling { kSplit, kMixed };
enum class Placement { kPack, kSpread, kReference };
// How a synapse list is stored. kAuto: whichever costs fewer synapse-memory
// bits (dense covers first..last target and stores zero weights in the
// gaps, which the chip then reads as synaptic ops); kSparse: only the
// non-zero weights, with index bits (fewer synaptic ops, as SANA-FE
// counts them); kDense: always dense.
enum class SynapseEncodingChoice { kAuto, kSparse, kDense };
// How a layer whose weights come from a convolution (SanLayer::input_channels
// > 0) is stored. kDense: the folded weight matrix as discrete lists, one per
// source (memory grows with the image). kShared: population axons whose
// spikes carry the channel as an atom into tables shared across positions
// (memory grows with the kernel; compiler/population_axons.h), where that
// costs fewer synapse bits; the delivered integers are the same.
enum class ConvLowering { kDense, kShared };

std::string_view ScalingName(Scaling s);
std::string_view SignHandlingName(SignHandling s);
std::string_view PlacementName(Placement p);
std::string_view SynapseEncodingChoiceName(SynapseEncodingChoice e);
std::string_view ConvLoweringName(ConvLowering c);

struct CompileOptions {
  int timesteps = 5;
  // Weights, biases and threshold mantissas: kNearestEven (the paper's round)
  // or kTowardZero (the reference code's int()); kFloor is accepted too.
  loihi::WeightRounding weight_rounding = loihi::WeightRounding::kNearestEven;
  Scaling scaling = Scaling::kPerLayer;
  // Distinct thresholds (scale groups) per layer under per-neuron scaling,
  // 1..8: a Loihi 1 core holds 8 VthProfileCfg registers (nengo-loihi's
  // nxsdk_objects.py), and the partitioner splits cores so that none holds
  // more than 8 distinct thresholds of all the layers it carries.
  int threshold_profiles = 8;
  SignHandling sign_handling = SignHandling::kSplit;
  // dU = 2048 and dV = 1024 as the reference deployment set them (its u kept
  // 2047/4096 per step instead of d_c = 1/2).
  bool reference_decays = false;
  Placement placement = Placement::kPack;
  SynapseEncodingChoice synapse_encoding = SynapseEncodingChoice::kAuto;
  // kSpread: the number of cores to spread the layers over (0 = one core per
  // 64 neurons of each layer).
  int spread_cores = 0;
  int max_chips = 2;  // Kapoho Bay, the board the paper ran on
  // Record where the model came from (source files, their format, the
  // importer's conversions) in the program's provenance. false keeps only
  // the compiler and its options, so the same network compiles to the same
  // bytes from any file format (e.g. SDDPG pickles and their NIR export).
  bool source_provenance = true;
  // Relay compartments: the weight of a host spike and the threshold
  // mantissa; any weight above the threshold gives exactly one relay spike.
  int relay_weight = 120;
  int relay_vth_mant = 60;
  // The host resets the whole chip state between inferences (`loihi-emu run
  // --events` does, as the NIR streams need), so nothing a recurrent layer
  // still has in flight after step T can leak into the next inference and
  // recurrent weights need no bound. false: inferences run back to back and
  // the schedule's resets must clear every layer, which holds for a
  // recurrent layer only if its positive recurrent weights per neuron sum to
  // at most V_th. Recorded as compiler option "inference_reset=host".
  bool host_resets_between_inferences = false;
  // Recorded as compiler option "conv=shared" or "conv=dense" in a program
  // with convolution layers (others keep the option list they always had).
  // Shared is the default: it is how Loihi stores a convolution, and a layer
  // where tables would not save memory stays discrete (ConvLayerReport says
  // why).
  ConvLowering conv = ConvLowering::kShared;
};

// The compiler option string a host-reset program carries.
inline constexpr char kHostResetOption[] = "inference_reset=host";

// What happened to one weighted layer.
struct CoreReport {
  std::uint32_t id = 0;
  int chip = 0, tile_x = 0, tile_y = 0, core_in_tile = 0;
  std::string contents;  // "layer1[0..127]", "relays[0..23] bias[0..3]"
  std::uint32_t compartments = 0;
  std::uint32_t input_axons = 0;
  std::uint32_t output_axons = 0;
  std::uint64_t synapses = 0;
  std::uint64_t synapse_bits = 0;
  std::uint32_t profiles = 0;
  ir::CoreDelays delays;  // synaptic delays (all 0 without)
};

// How one layer with a convolution's geometry was stored (--conv).
struct ConvLayerReport {
  std::string name;
  int atoms = 0;        // input channels: a population spike's atom
  int positions = 0;    // positions per channel
  bool shared = false;  // population axons; false: discrete lists (reason says why)
  std::string reason;
  std::uint64_t tables = 0;            // shared tables over all its cores
  std::uint64_t population_axons = 0;  // two axon-config slots each
  std::uint64_t table_entries = 0;     // synapses stored in the tables
  std::uint64_t synapse_bits = 0;      // what the layer uses (tables or lists), bits
  std::uint64_t discrete_bits = 0;     // the same layer as discrete lists (dense-folded), bits
  std::uint64_t discrete_axons = 0;    // and its discrete input axons
};

struct CompileReport {
  std::string source;  // "a.p + b.p (sddpg-pickle)"
  CompileOptions options;
  std::vector<ir::LayerReport> layers;
  std::vector<CoreReport> cores;
  int chips = 0;
  std::uint32_t epoch_length = 0;
  std::uint32_t pipeline_depth = 0;
  std::vector<std::string> warnings;
  std::vector<ConvLayerReport> conv_layers;  // empty unless a layer has input_channels
};

struct CompileResult {
  ir::Program program;
  CompileReport report;
};

StatusOr<CompileResult> Compile(const ir::SanModel& model, const CompileOptions& options);

// The human resource report (per-core table with % of each limit, totals,
// the quantization table, the schedule) and the same data as JSON text.
std::string FormatCompileReport(const CompileReport& report);
std::string CompileReportJson(const CompileReport& report);

// The quantization pass alone (also used by tests and by dequantization).
StatusOr<std::vector<ir::QuantizedLayer>> Quantize(const ir::SanModel& model,
                                                   const CompileOptions& options);

}  // namespace sddpg::compiler

#endif  // SDDPG_COMPILER_COMPILE_H_
